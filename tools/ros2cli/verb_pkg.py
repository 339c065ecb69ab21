"""ros2 pkg executables|list|prefix: ament-index queries, as ros2cli prints them."""

from __future__ import annotations

import sys

from ros2cli import ament


def add_parser(sub) -> None:
    p = sub.add_parser('pkg', help='Various package related sub-commands',
                       description='Various package related sub-commands')
    verbs = p.add_subparsers(dest='pkg_verb', metavar='Commands')
    ex = verbs.add_parser('executables', help='Output a list of package specific executables')
    ex.add_argument('package_name', nargs='?', help='Name of the ROS package')
    ex.add_argument('--full-path', action='store_true',
                    help='Show the full path of each executable')
    ex.set_defaults(func=executables)
    ls = verbs.add_parser('list', help='Output a list of available packages')
    ls.set_defaults(func=list_packages)
    pr = verbs.add_parser('prefix', help='Output the prefix path of a package')
    pr.add_argument('package_name', help='Name of the ROS package')
    pr.set_defaults(func=prefix)
    p.set_defaults(func=lambda args: (p.print_help(), 0)[1])


def executables(args) -> int:
    names = [args.package_name] if args.package_name else sorted(ament.packages())
    if args.package_name and ament.package_prefix(args.package_name) is None:
        print('Package not found', file=sys.stderr)
        return 1
    for name in names:
        prefix = ament.package_prefix(name)
        for exe in ament.executables(name):
            print(prefix / 'lib' / name / exe if args.full_path else f'{name} {exe}')
    return 0


def list_packages(args) -> int:
    for name in sorted(ament.packages()):
        print(name)
    return 0


def prefix(args) -> int:
    p = ament.package_prefix(args.package_name)
    if p is None:
        print('Package not found', file=sys.stderr)
        return 1
    print(p)
    return 0
