"""Test-run rules for every tier: isolation, explicit tier selection, no silent skips.

- One random ROS_DOMAIN_ID per run and localhost discovery, set here at import, before any test
  imports rclpy, so in-process nodes and every process a system test starts (they inherit the
  environment) share the run's private domain.
- A tier (marker `ros` or `system`) is left out only by the command, e.g. `-m 'not system'`;
  a module of a deselected tier is then not imported at all, so the other tiers run on a
  machine without rclpy. Otherwise a missing dependency is an import error that fails the run.
- A skipped test fails: a missing dependency, data set or tool must never turn into a quiet
  skip (deselect the tier instead, or fix the set-up).
"""

import os
import re

import pytest

if 'SWARM_TEST_DOMAIN_ID' in os.environ:
    _domain = int(os.environ['SWARM_TEST_DOMAIN_ID'])
else:
    # 102..232: the upper half of Fast DDS's usable range, away from interactive use (0) and
    # from ad-hoc runs that pick 1..101
    _domain = 102 + int.from_bytes(os.urandom(2), 'little') % 131
os.environ['ROS_DOMAIN_ID'] = str(_domain)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_LOCALHOST_ONLY', None)

_MODULE_MARK = re.compile(r'^pytestmark\s*=\s*(.+)$', re.M)
_MARK = re.compile(r'\bmark\.(\w+)\b')


def pytest_report_header(config):
    return f'ROS_DOMAIN_ID={_domain} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST'


def module_marks(text: str) -> tuple:
    """(marks of the module-level `pytestmark` line, every mark named anywhere in the module)."""
    m = _MODULE_MARK.search(text)
    return set(_MARK.findall(m.group(1))) if m else set(), set(_MARK.findall(text))


def _selects(markexpr: str, marks: set) -> bool:
    from _pytest.mark.expression import Expression

    expr = Expression.compile(markexpr)
    try:
        return expr.evaluate(lambda name, **kw: name in marks)
    except TypeError:
        return expr.evaluate(lambda name: name in marks)


def pytest_ignore_collect(collection_path, config):
    """Do not import a test module that `-m` deselects whole (e.g. `-m 'not ros'`)."""
    markexpr = config.getoption('markexpr', '')
    if not markexpr or collection_path.suffix != '.py':
        return None
    if not collection_path.name.startswith('test_'):
        return None
    module, anywhere = module_marks(collection_path.read_text(encoding='utf-8'))
    if module and not _selects(markexpr, module) and not _selects(markexpr, anywhere):
        return True
    return None


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    if rep.skipped and not hasattr(rep, 'wasxfail'):
        reason = rep.longrepr[2] if isinstance(rep.longrepr, tuple) else str(rep.longrepr)
        rep.outcome = 'failed'
        rep.longrepr = (f'{item.nodeid} was skipped ({reason}); a skip hides what is missing: '
                        'fix the set-up, or deselect the tier explicitly (-m)')


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    rep = outcome.get_result()
    if rep.skipped:
        reason = rep.longrepr[2] if isinstance(rep.longrepr, tuple) else str(rep.longrepr)
        rep.outcome = 'failed'
        rep.longrepr = (f'{collector.nodeid} was skipped at collection ({reason}); fix the '
                        'set-up, or deselect the tier explicitly (-m)')
