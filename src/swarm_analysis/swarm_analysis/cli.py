"""``swarm-analysis``: the command-line front door to the batch engine, experiments and data.

Each sub-command lives in its own module that provides ``add_parser(subparsers)`` (which
registers the sub-command and sets ``func`` on its parser) and a function that takes the parsed
``argparse.Namespace`` and returns an exit code. The registry below is explicit (STYLE.md 5).
"""

from __future__ import annotations

import argparse
import importlib
import sys

# sub-command module names, in the order ``--help`` lists them
COMMAND_MODULES = (
    'bench',
    'calibrate_threshold',
    'similarity',
    'track',
    'live',
    'run',
    'compare',
    'sweep',
    'pso',
    'reproduce',
    'figures',
    'dashboard',
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='swarm-analysis',
        description='Batch simulation, experiments, optimisation, calibration and figures '
                    'for swarm-inspect.')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(f'swarm_analysis.commands.{name}').add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as exc:
        print(f'swarm-analysis {args.command}: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
