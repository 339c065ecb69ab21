"""The one module that starts Ray (slow): the Ray executor gives what the local pool gives.

A local Ray instance with 2 CPUs is started once for the module's tests (session-scoped
fixture) and shut down at the end.
"""

import json

import pytest
import ray

from swarm_analysis.cli import main
from swarm_analysis.core import experiments as ex
from swarm_analysis.core.executors import evaluate_many, LocalExecutor, RayExecutor

pytestmark = pytest.mark.slow


@pytest.fixture(scope='session')
def ray_session():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        yield ray
    finally:
        ray.shutdown()


def _requests():
    a = ex.Setting(strategy='positive', t_end=100.0, dt=0.1)
    b = ex.Setting(strategy='soft', t_end=100.0, dt=0.1, overrides={'tau_ms': 1500.0})
    return [ex.setting_request(a, 6, range(4)), ex.setting_request(b, 6, [3, 1, 2])]


def test_ray_equals_local(ray_session):
    reqs = _requests()
    exe = RayExecutor('auto')          # uses the running session, leaves it running
    assert exe.workers == 2
    got = evaluate_many(reqs, exe)
    exe.close()
    assert ray_session.is_initialized()
    with LocalExecutor(2) as local:
        want = evaluate_many(reqs, local)
    assert json.dumps(got) == json.dumps(want)


def test_cli_same_json_on_ray_and_local(ray_session, capsys):
    argv = ['compare', '--trials', '3', '--t-end', '100', '--dt', '0.1', '--seed', '2',
            '--json', '--no-progress']
    assert main(argv + ['--executor', 'ray', '--address', 'auto']) == 0
    on_ray = json.loads(capsys.readouterr().out)
    assert main(argv + ['--executor', 'local', '--workers', '2']) == 0
    local = json.loads(capsys.readouterr().out)
    on_ray.pop('wall_s')
    local.pop('wall_s')
    assert on_ray == local
