"""ros2: swarm-inspect's own front end for the ros2 command line.

The real ros2cli (and rosbag2) cannot be installed from PyPI, so this project ships a small
stand-in with the same syntax for the verbs its scripts use. Where a real ``ros2`` is on PATH,
scripts/setup.sh does not install this one and the real one is used.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# verb -> module in this package; each module has add_parser(subparsers)
VERBS = {
    'run': 'ros2cli.verb_run',
    'pkg': 'ros2cli.verb_pkg',
    'topic': 'ros2cli.verb_topic',
    'bag': 'ros2cli.verb_bag',
}

EPILOG = """\
This is swarm-inspect's stand-in for ros2cli, installed because no real `ros2` was found on PATH.
It covers: ros2 run, ros2 pkg executables|list|prefix%s:
  ros2 topic list|echo|hz       (no daemon: each call discovers the graph itself)
  ros2 bag record|info|play|reindex   (rosbag2 folders, MCAP or sqlite3, through rosbags)
Anything else fails with a message; install ROS 2 Jazzy for the full command line.
"""


def build_parser() -> argparse.ArgumentParser:
    extra = ''
    for verb in VERBS:
        if verb not in ('run', 'pkg'):
            extra += f', ros2 {verb} ...'
    parser = argparse.ArgumentParser(
        prog='ros2', description='ros2 is an extensible command-line tool for ROS 2 '
                                 '(swarm-inspect stand-in).',
        epilog=EPILOG % extra, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest='verb', metavar='Commands')
    for verb, module in VERBS.items():
        importlib.import_module(module).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    if argv and not argv[0].startswith('-') and argv[0] not in VERBS:
        print(f"ros2: '{argv[0]}' is not a command of this stand-in (it covers: "
              f"{', '.join(VERBS)}). Install ROS 2 Jazzy for the full ros2 command line.",
              file=sys.stderr)
        return 2
    args = parser.parse_args(argv)
    if not getattr(args, 'func', None):
        parser.print_help()
        return 0 if not argv else 2
    return int(args.func(args) or 0)
