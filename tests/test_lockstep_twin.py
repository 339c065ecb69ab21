"""System tier: a lock-step trial through the full ROS graph is its batch twin, robot by robot.

Each trial is scripts/run_trial.sh --lockstep (every node its own process); its twin is the
batch engine's trial 0 of the same seed and parameters (swarm_analysis.core.live.batch_twin).
Every robot's decision, decision time, alpha and beta must be equal, and
`swarm-analysis live-vs-batch --json` must report an identical fraction of 1.0. The trials
run with a CPU-bound process on each core: lock-step is exact however slow the machine.
"""

import json
import os
from pathlib import Path
import subprocess
import sys

from procs import ROOT
import pytest

from swarm_analysis.core.live import batch_twin

pytestmark = [pytest.mark.system, pytest.mark.slow]
SCRIPT = ROOT / 'scripts' / 'run_trial.sh'
# three seeds, one strategy each, one of them with a lossy broadcast
TRIALS = [('none', 3, '0'), ('positive', 5, '0.2'), ('soft', 8, '0')]


@pytest.fixture(scope='module')
def busy_cores():
    """One CPU-bound process per core for the module's trials, stopped by pid after."""
    burners = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
               for _ in range(os.cpu_count() or 2)]
    yield
    for p in burners:
        p.kill()
    for p in burners:
        p.wait(timeout=30)


@pytest.fixture(scope='module')
def trials(tmp_path_factory, busy_cores):
    root = tmp_path_factory.mktemp('lockstep_twins')
    params = root / 'params.yaml'
    params.write_text('theta_o: 30\n')  # decisions after ~60 s of sim time
    outs = []
    for strategy, seed, loss in TRIALS:
        out = root / f'{strategy}_{seed}'
        env = dict(os.environ)
        env.pop('ROS_DOMAIN_ID', None)
        # generous: ~70 s of sim time at a lock-step pace of ~2x on a loaded machine
        r = subprocess.run(['bash', str(SCRIPT), '--out', str(out), '--strategy', strategy,
                            '--fill', '0.48', '--seed', str(seed), '--robots', '5',
                            '--t-end', '150', '--lockstep', '--no-record', '--loss', loss,
                            '--params', str(params)],
                           env=env, capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, r.stderr[-3000:]
        outs.append(out)
    return root, outs


def test_every_robot_is_its_batch_twin(trials):
    _, outs = trials
    for out in outs:
        res = json.loads((out / 'result.json').read_text())
        twin = batch_twin(out)
        live = [(r['decision'], r['decision_time'], r['alpha'], r['beta'])
                for r in res['robots']]
        batch = [(d, t, a, b) for d, t, a, b in zip(
            twin['robot_decision'], twin['robot_decision_time'], twin['robot_alpha'],
            twin['robot_beta'])]
        assert live == batch, out.name
        assert res['decision_time'] == twin['decision_time']
        assert any(d != -1 for d, *_ in live), 'the test needs decisions to compare'


def test_live_vs_batch_reports_identical_pairs(trials):
    root, _ = trials
    r = subprocess.run(['swarm-analysis', 'live-vs-batch', str(root), '--json'],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    doc = json.loads(r.stdout)
    assert set(doc) == {'none', 'positive', 'soft'}
    for strategy, v in doc.items():
        assert v['paired']['robots'] == 5
        assert v['paired']['identical_fraction'] == 1.0, strategy
        assert v['paired']['spearman'] == pytest.approx(1.0) or v['paired']['spearman'] != \
            v['paired']['spearman']  # NaN when every robot decided at the same step


def test_lockstep_logs_no_late_step(trials):
    _, outs = trials
    for out in outs:
        log = Path(out / 'logs' / 'sim_node.log').read_text()
        assert 'late lock-step steps 0' in log, log[-1500:]
