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
    'fit_physical',
    'export',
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


class OneLineParser(argparse.ArgumentParser):
    """argparse whose usage errors are one line, ``<prog>: error: <message>``, exit 2 (its
    sub-command parsers are of the same class)."""

    def error(self, message: str):
        self.exit(2, f'{self.prog}: error: {message}\n')


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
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
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:  # --help, or a bad option (one line on stderr)
        return int(stop.code or 0)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as exc:
        print(f'swarm-analysis {args.command}: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
