"""The ros2 front end against a fake ament prefix built in a temporary folder."""

import os
from pathlib import Path
import stat
import subprocess
import sys

import pytest

from ros2cli import ament
from ros2cli.main import main

TOOLS = Path(__file__).resolve().parents[2]


def make_prefix(root: Path, pkg: str, exes: dict[str, str]) -> Path:
    (root / 'share/ament_index/resource_index/packages').mkdir(parents=True)
    (root / 'share/ament_index/resource_index/packages' / pkg).write_text('')
    lib = root / 'lib' / pkg
    lib.mkdir(parents=True)
    for name, body in exes.items():
        f = lib / name
        f.write_text(body)
        f.chmod(f.stat().st_mode | stat.S_IXUSR)
    (lib / 'not_executable.txt').write_text('data')
    return root


@pytest.fixture
def fake_prefixes(tmp_path, monkeypatch):
    a = make_prefix(tmp_path / 'a', 'pkg_a', {
        'echo_args': '#!/bin/sh\necho "args:$*"\n',
        'exit3': '#!/bin/sh\nexit 3\n'})
    b = make_prefix(tmp_path / 'b', 'pkg_b', {'tool': '#!/bin/sh\necho b\n'})
    # pkg_a also in b: the first prefix on the path must win
    make_prefix(tmp_path / 'c', 'pkg_a', {'shadowed': '#!/bin/sh\n'})
    monkeypatch.setenv('AMENT_PREFIX_PATH', os.pathsep.join(map(str, [a, b, tmp_path / 'c'])))
    return a, b


def run_cli(*args):
    env = dict(os.environ, PYTHONPATH=str(TOOLS))
    return subprocess.run([sys.executable, '-m', 'ros2cli', *args], env=env,
                          capture_output=True, text=True, timeout=60)


def test_executables_are_executable_files_of_the_first_prefix(fake_prefixes):
    assert ament.executables('pkg_a') == ['echo_args', 'exit3']
    assert ament.executables('pkg_b') == ['tool']
    assert ament.executables('missing') == []


def test_pkg_executables_prints_package_and_name(fake_prefixes, capsys):
    assert main(['pkg', 'executables']) == 0
    assert capsys.readouterr().out.splitlines() == [
        'pkg_a echo_args', 'pkg_a exit3', 'pkg_b tool']
    assert main(['pkg', 'executables', 'pkg_b']) == 0
    assert capsys.readouterr().out == 'pkg_b tool\n'
    assert main(['pkg', 'executables', 'nope']) == 1
    assert 'Package not found' in capsys.readouterr().err


def test_run_passes_every_argument_through_and_keeps_the_exit_code(fake_prefixes):
    r = run_cli('run', 'pkg_a', 'echo_args', 'x', '--ros-args', '-p', 'a:=1', '-r', '__ns:=/r1')
    assert r.returncode == 0, r.stderr
    assert r.stdout == 'args:x --ros-args -p a:=1 -r __ns:=/r1\n'
    assert run_cli('run', 'pkg_a', 'exit3').returncode == 3


def test_run_reports_missing_package_or_executable(fake_prefixes):
    r = run_cli('run', 'nope', 'x')
    assert r.returncode == 1 and 'Package not found' in r.stderr
    r = run_cli('run', 'pkg_a', 'not_executable.txt')
    assert r.returncode == 1 and 'No executable found' in r.stderr


def test_unknown_verb_says_what_is_covered(fake_prefixes):
    r = run_cli('daemon', 'start')
    assert r.returncode == 2
    assert 'not a command of this stand-in' in r.stderr and 'run' in r.stderr


def test_help_says_it_is_a_stand_in(fake_prefixes):
    r = run_cli('--help')
    assert r.returncode == 0
    assert 'stand-in' in r.stdout and 'ros2 run' in r.stdout
