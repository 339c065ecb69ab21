"""Every repository path a doc, script or docstring names exists in the repository.

A path is a word that starts with one of the repository's top folders (``src/``,
``scripts/``, ``docs/``, ``benchmarks/``, ``tests/``, ``tools/``, ``data/``, ``.ci/``); it
must be a tracked file or folder. Patterns (``*``, ``<i>``, ``{a,b}``) and paths cut at a
name's variable part (``CAL_``, ``test_``) are not checked.
"""

from pathlib import Path
import re

from test_no_machine_paths import repository_files, ROOT

NAMED = re.compile(r'(?<![\w./-])((?:src|scripts|docs|benchmarks|tests|tools|data|\.ci)'
                   r'/[\w./-]*[\w/])')
TEXT = ('.md', '.py', '.sh', '.yaml', '.yml', '.cfg', '.txt', '.toml', '.xml')


def named_paths(text):
    """(line number, path) of every repository path named in ``text``."""
    out = []
    for i, line in enumerate(text.splitlines(), 1):
        for m in NAMED.finditer(line):
            path = m.group(1).rstrip('/.')
            if not any(c in line[m.end():m.end() + 1] for c in '*<{') and path[-1] != '_':
                out.append((i, path))
    return out


def test_the_pattern_finds_paths_and_skips_patterns():
    s, d = 'scripts' + '/', 'docs' + '/'      # built, so this file names no missing path
    text = (f'see {s}run.sh and {d}x.md.\n'
            'CAL_*: data/real-calibration/CAL_{1,2}.csv, src/a/test/test_{b,c}.py\n'
            f'not this: foo/src/x.py, ../shared/{d}y.md, https://h.org/{d}z')
    assert named_paths(text) == [(1, s + 'run.sh'), (1, d + 'x.md')]


def test_every_named_path_exists():
    files = [p for p in repository_files() if p.suffix in TEXT]
    have = {p.relative_to(ROOT).as_posix() for p in repository_files()}
    folders = {str(Path(f).parents[i].as_posix()) for f in have
               for i in range(len(Path(f).parents) - 1)}
    assert len(have) > 100
    missing = []
    for path in files:
        try:
            text = path.read_text(encoding='utf-8')
        except UnicodeDecodeError:
            continue
        for n, named in named_paths(text):
            if named not in have and named not in folders:
                missing.append(f'{path.relative_to(ROOT)}:{n}: {named}')
    assert not missing, 'named but not in the repository:\n' + '\n'.join(missing)
