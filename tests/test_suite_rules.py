"""The suite's own rules (conftest.py): a skip fails, a tier is left out only by the command.

Each case runs pytest in a subprocess on small test modules in a scratch folder, with the
repository's conftest.py loaded as a plugin, and checks the outcome pytest reports.
"""

import os
from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]


def run_pytest(folder: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONDONTWRITEBYTECODE='1')
    return subprocess.run([sys.executable, '-m', 'pytest', '-p', 'conftest', '-q',
                           '-p', 'no:cacheprovider', *args, str(folder)],
                          cwd=folder, env=env, capture_output=True, text=True, timeout=120)


def test_a_skip_fails_with_a_message_saying_what_to_do(tmp_path):
    (tmp_path / 'a').mkdir()
    (tmp_path / 'a' / 'test_a.py').write_text(
        'import pytest\n\n\ndef test_skips():\n    pytest.skip("no data")\n\n\n'
        'def test_passes():\n    assert True\n')
    r = run_pytest(tmp_path / 'a')
    out = r.stdout + r.stderr
    assert r.returncode == 1, out
    assert 'test_a.py::test_skips was skipped (' in out and 'no data' in out
    assert out.splitlines()[-1].startswith('1 failed, 1 passed'), out
    (tmp_path / 'b').mkdir()
    (tmp_path / 'b' / 'test_b.py').write_text(
        'import pytest\n\nnp = pytest.importorskip("no_such_module_xyz")\n')
    r = run_pytest(tmp_path / 'b')
    out = r.stdout + r.stderr
    assert r.returncode == 2, out                 # a collection error interrupts the run
    assert 'test_b.py was skipped at collection' in out and 'no_such_module_xyz' in out


def test_a_missing_dependency_fails_unless_its_tier_is_deselected(tmp_path):
    (tmp_path / 'test_ros_tier.py').write_text(
        'import no_such_module_xyz  # noqa\nimport pytest\n\npytestmark = pytest.mark.ros\n\n\n'
        'def test_node():\n    assert no_such_module_xyz\n')
    (tmp_path / 'test_core.py').write_text('def test_core():\n    assert 1 + 1 == 2\n')
    r = run_pytest(tmp_path)
    assert r.returncode != 0 and "No module named 'no_such_module_xyz'" in r.stdout + r.stderr
    r = run_pytest(tmp_path, '-m', 'not ros')
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.splitlines()[-1].startswith('1 passed')
    r = run_pytest(tmp_path, '-m', 'ros')
    assert r.returncode != 0 and "No module named 'no_such_module_xyz'" in r.stdout + r.stderr
