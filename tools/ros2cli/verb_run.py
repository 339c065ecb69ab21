"""ros2 run <package> <executable> [argv ...]: run an executable of a package.

As ros2cli does: the executable is ``<prefix>/lib/<package>/<executable>`` for the prefix of
AMENT_PREFIX_PATH whose ament index lists the package; every argument after the executable
(including --ros-args ...) is passed through; the process replaces this one (exec), so signals
reach the node directly.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys

from ros2cli import ament


def add_parser(sub) -> None:
    p = sub.add_parser('run', help='Run a package specific executable',
                       description='Run a package specific executable')
    p.add_argument('--prefix', help='Prefix command, which should go before the executable. '
                                    "Command must be wrapped in quotes if it contains spaces "
                                    "(e.g. --prefix 'gdb -ex run --args').")
    p.add_argument('package_name', help='Name of the ROS package')
    p.add_argument('executable_name', help='Name of the executable')
    p.add_argument('argv', nargs=argparse.REMAINDER,
                   help='Pass arbitrary arguments to the executable')
    p.set_defaults(func=run)


def run(args) -> int:
    prefix = ament.package_prefix(args.package_name)
    if prefix is None:
        print('Package not found', file=sys.stderr)
        return 1
    if args.executable_name not in ament.executables(args.package_name):
        print('No executable found', file=sys.stderr)
        return 1
    path = str(prefix / 'lib' / args.package_name / args.executable_name)
    cmd = (shlex.split(args.prefix) if args.prefix else []) + [path] + list(args.argv)
    sys.stdout.flush()
    os.execvp(cmd[0], cmd)
    return 1  # not reached
