"""The repository names no machine folder: every file is found relative to the repository.

Greps every tracked text file (code, tests, scripts, docs, configuration) for absolute paths
into machine folders (the file-system root's work, home, root and tmp folders), which hold in
one checkout on one machine only. A test's scratch folder is pytest's `tmp_path`; a data set
lives under `data/`.
"""

from pathlib import Path
import re
import subprocess

ROOT = Path(__file__).resolve().parents[1]
# a slash that starts a path (not inside a word, URL or relative path), then a machine folder
MACHINE_PATH = re.compile(r'(?<![\w.~-])/(?:work|home|root|tmp)/')
UNTRACKED = {'.git', '.venv', 'build', 'install', 'log', '__pycache__', '.pytest_cache',
             '.ruff_cache', 'out', 'results'}


def repository_files():
    """Tracked files (git ls-files), or, outside a git checkout, the tree minus build output."""
    try:
        r = subprocess.run(['git', '-C', str(ROOT), 'ls-files', '-z'], capture_output=True,
                           timeout=60, check=True)
        files = [ROOT / f for f in r.stdout.decode().split('\0') if f]
    except (OSError, subprocess.CalledProcessError):
        files = [p for p in ROOT.rglob('*')
                 if p.is_file() and not UNTRACKED & set(p.relative_to(ROOT).parts)]
    return [p for p in files if p.is_file()]


def machine_paths(text):
    """(line number, line) of every line naming a machine folder."""
    return [(i, line.strip()) for i, line in enumerate(text.splitlines(), 1)
            if MACHINE_PATH.search(line)]


def _root(name: str) -> str:
    """'/<name>/' (built, so this file does not name a machine folder itself)."""
    return '/' + name + '/'


def test_the_pattern_finds_machine_paths_and_only_those():
    line = f"DATA = Path('{_root('work')}shared/data')"
    assert machine_paths(line) == [(1, line)]
    text = f"a\ncd {_root('home')}me/x\n--out {_root('tmp')}mini\n{_root('root')}.x"
    assert [n for n, _ in machine_paths(text)] == [2, 3, 4]
    for fine in ('lib/home/x.py', f'https://example.org{_root("tmp")}x', 'data/real-calibration/',
                 f'~{_root("work")}x', '../shared/data/', 'rm -rf "$tmp_dir"/x'):
        assert machine_paths(fine) == [], fine


def test_no_file_names_a_machine_folder():
    files = repository_files()
    assert len(files) > 100, f'only {len(files)} files found under {ROOT}'
    found = []
    for path in files:
        try:
            text = path.read_text(encoding='utf-8')
        except UnicodeDecodeError:
            continue
        found += [f'{path.relative_to(ROOT)}:{n}: {line}' for n, line in machine_paths(text)]
    assert not found, 'machine paths (find files relative to the repository):\n' + '\n'.join(
        found)
