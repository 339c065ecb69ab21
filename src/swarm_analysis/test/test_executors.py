"""Tests of swarm_analysis.core.executors: results do not depend on where or how split.

(The Ray executor is checked in test_cli_ray.py, the one slow module that starts Ray.)
"""

import json

import pytest

from swarm_analysis.core import experiments as ex
from swarm_analysis.core.executors import (
    EvalRequest,
    evaluate_many,
    InlineExecutor,
    LocalExecutor,
    make_executor,
)


def _requests():
    a = ex.Setting(strategy='none', t_end=100.0, dt=0.1)
    b = ex.Setting(strategy='soft', t_end=100.0, dt=0.1, overrides={'theta_o': 55})
    ra = ex.setting_request(a, 3, range(5))
    rb = ex.setting_request(b, 3, [4, 2, 0])
    mixed = EvalRequest((a.robot_config(), b.robot_config()) * 2, 3, (1, 1, 7, 8),
                        a.world_config(), a.radio_params(), 100.0)
    return [ra, rb, mixed]


def test_local_pool_equals_inline_for_any_number_of_workers():
    reqs = _requests()
    want = json.dumps(evaluate_many(reqs, InlineExecutor()))
    for workers in (1, 2, 3):
        with LocalExecutor(workers) as exe:
            seen = []
            got = evaluate_many(reqs, exe, progress=seen.append)
        assert json.dumps(got) == want, workers
        assert sum(seen) == sum(len(r.trials) for r in reqs)


def test_records_come_back_in_request_order():
    reqs = _requests()
    with LocalExecutor(2) as exe:
        got = evaluate_many(reqs, exe)
    assert [r['trial'] for r in got[1]] == [4, 2, 0]
    assert [r['trial'] for r in got[2]] == [1, 1, 7, 8]
    assert [r['strategy'] for r in got[2]] == ['none', 'soft', 'none', 'soft']


def test_make_executor_registry_and_validation():
    assert isinstance(make_executor('inline'), InlineExecutor)
    exe = make_executor('local', workers=2)
    assert exe.workers == 2
    exe.close()
    with pytest.raises(ValueError, match="executor='spark' is not allowed"):
        make_executor('spark')
    with pytest.raises(ValueError, match='workers=0 is out of range'):
        LocalExecutor(0)
    with pytest.raises(ValueError, match='configs has 1 entries for 2 trials'):
        EvalRequest((ex.Setting().robot_config(),), 1, (0, 1))
