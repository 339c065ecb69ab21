"""Progress of long commands: plain lines when stderr is not a terminal, with the given times."""

import io

import pytest

from swarm_analysis.commands.progress import interval_from_env, PlainProgress, progress
from swarm_analysis.core.executors import _plan, EvalRequest
from swarm_robot.core.params import preset


def test_plain_lines_at_most_every_interval():
    out = io.StringIO()
    p = PlainProgress('run', 100, 'trial', out, interval_s=5.0, now=10.0)
    for k in range(1, 100):          # one trial every 0.1 s: lines at 15.0, 20.0, ...
        p.update(1, now=10.0 + 0.1 * k)
    p.update(1, now=20.0)
    p.close(now=20.0)
    lines = out.getvalue().splitlines()
    assert lines[0] == 'run: 0/100 trials (0.0 %), 0.0 s elapsed'
    # the first update at or after 15 s: trial 50 at 15.0 s, ~5.0 s left for 50 more
    assert lines[1] == 'run: 50/100 trials (50.0 %), 5.0 s elapsed, ~5.0 s left'
    assert lines[-1] == 'run: 100/100 trials (100.0 %), 10.0 s elapsed'
    assert len(lines) == 3


def test_progress_writes_lines_to_a_log_and_nothing_when_disabled():
    out = io.StringIO()
    with progress('sweep', 3, stream=out, interval_s=1000) as update:
        update(3)
    assert out.getvalue().splitlines()[-1].startswith('sweep: 3/3 trials (100.0 %)')
    out = io.StringIO()
    with progress('sweep', 3, stream=out, disable=True) as update:
        update(3)
    assert out.getvalue() == ''


def test_interval_from_env(monkeypatch):
    monkeypatch.setenv('SWARM_PROGRESS_INTERVAL_S', '2.5')
    assert interval_from_env() == 2.5
    monkeypatch.setenv('SWARM_PROGRESS_INTERVAL_S', 'soon')
    with pytest.raises(ValueError, match="SWARM_PROGRESS_INTERVAL_S='soon'"):
        interval_from_env()


@pytest.mark.parametrize('n, workers, sizes', [
    (300, 2, [19] * 12 + [18] * 4),   # 16 chunks of ~300 / 16, not 2 of 150
    # ceil(100 / 16) = 7 < 16: chunks of 16 at most, so ceil(100 / 16) = 7 equal-as-can-be ones
    (100, 2, [15] * 2 + [14] * 5),
    (20, 2, [10, 10]),                # no more than an equal share per worker
])
def test_plan_cuts_many_trials_into_small_chunks(n, workers, sizes):
    req = EvalRequest(preset('paper'), 1, tuple(range(n)))
    tasks = _plan([req], workers=workers, list_ok=True)
    assert sorted((t.size for t in tasks), reverse=True) == sizes
    assert sorted(s for t in tasks for s in t.slots) == [(0, k) for k in range(n)]
