"""Every ``--help`` of swarm-analysis prints its usage and exits 0 (argparse formats each help
string with ``%``: an unescaped one crashes the whole ``--help``)."""

import contextlib
import io
import os
import subprocess
import sys

import pytest

from swarm_analysis.cli import build_parser, COMMAND_MODULES


def _subcommands() -> list:
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == 'command')
    return sorted(action.choices)


def _help(argv: list) -> tuple:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as exc:
        build_parser().parse_args(argv)
    return exc.value.code, out.getvalue()


def test_every_module_registers_a_subcommand():
    assert len(_subcommands()) >= len(COMMAND_MODULES)


@pytest.mark.parametrize('name', _subcommands())
def test_subcommand_help(name):
    code, text = _help([name, '--help'])
    assert code == 0
    assert text.startswith(f'usage: swarm-analysis {name}')
    assert 'options:' in text


def test_top_level_help_lists_every_subcommand():
    code, text = _help(['--help'])
    assert code == 0
    for name in _subcommands():
        assert name in text


def test_installed_command_help():
    """The console script users run, as its own process."""
    env = dict(os.environ)
    res = subprocess.run([sys.executable, '-m', 'swarm_analysis.cli', '--help'],
                         capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith('usage: swarm-analysis')
    res = subprocess.run([sys.executable, '-m', 'swarm_analysis.cli', 'sweep', '--help'],
                         capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    assert '0-50 %' in res.stdout
