"""Batch engine: determinism, batch independence, paired strategies, sampling statistics."""

import dataclasses

import numpy as np
import pytest

from swarm_robot.core.params import preset
from swarm_sim.core.arena import flat_tile_index
from swarm_sim.core.batch import run_batch
from swarm_sim.core.radio import RadioParams
from swarm_sim.core.world import trial_setup, WorldConfig

WORLD = WorldConfig(dt=0.05)


def _cfg(strategy='none', theta_o=20, **walk):
    c = preset('paper')
    return dataclasses.replace(
        c, strategy=dataclasses.replace(c.strategy, strategy=strategy),
        decision=dataclasses.replace(c.decision, theta_o=theta_o),
        walk=dataclasses.replace(c.walk, **walk) if walk else c.walk)


def _norm(x):
    """Records with nan made comparable (nan != nan in a plain == of lists)."""
    if isinstance(x, dict):
        return {k: _norm(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_norm(v) for v in x]
    if isinstance(x, float) and x != x:
        return 'nan'
    return x


def _same(a, b):
    return _norm(a) == _norm(b)


def test_same_seed_same_records():
    a = run_batch(_cfg('soft'), 7, 12, WORLD, t_end=120)
    b = run_batch(_cfg('soft'), 7, 12, WORLD, t_end=120)
    assert _same(a.records, b.records)
    c = run_batch(_cfg('soft'), 8, 12, WORLD, t_end=120)
    assert not _same(a.records, c.records)


def test_trial_alone_equals_trial_in_batch_of_100():
    cfg = _cfg('soft')
    big = run_batch(cfg, 3, 100, WORLD, t_end=150)
    stops = [r['t_stop'] for r in big.records]
    assert min(stops) < 150 and max(stops) == 150     # compaction happened mid-run
    for j in (0, 37, 99):
        alone = run_batch(cfg, 3, [j], WORLD, t_end=150)
        assert _same(alone.records[0], big.records[j])
    sub = run_batch(cfg, 3, [99, 5, 37], WORLD, t_end=150)
    assert _same(sub.records, [big.records[99], big.records[5], big.records[37]])


def test_lossy_radio_fifo3_batch_independent():
    cfg = _cfg('soft')
    cfg = dataclasses.replace(cfg, receive=dataclasses.replace(cfg.receive, policy='fifo3'))
    radio = RadioParams(drop_prob=0.2, ge_mean_bad_s=3.0, dup_prob=0.1, range_m=0.6)
    big = run_batch(cfg, 4, 20, WORLD, radio, t_end=100)
    alone = run_batch(cfg, 4, [13], WORLD, radio, t_end=100)
    assert _same(alone.records[0], big.records[13])
    rec = big.records[13]
    assert rec['msgs_lost'] > 0 and rec['msgs_duplicates'] > 0
    assert rec['msgs_received'] + rec['msgs_queue_dropped'] <= (
        rec['msgs_sent'] * 4 - rec['msgs_lost'])


def test_cutoff_tof_gives_the_same_records_as_full_tof():
    a = run_batch(_cfg('none'), 11, 6, WORLD, t_end=80)
    b = run_batch(_cfg('none'), 11, 6, WORLD, t_end=80, exact_tof=True)
    assert _same(a.records, b.records)
    assert sum(sum(r['robot_n_avoid']) for r in a.records) > 0


def test_strategies_share_pattern_poses_and_walk():
    runs = {s: run_batch(_cfg(s), 21, 8, WORLD, t_end=60, log_samples=True)
            for s in ('none', 'positive', 'soft')}
    ref = runs['none'].records
    for s, res in runs.items():
        for r0, r in zip(ref, res.records):
            assert (r['morans_i'], r['n_vibrating']) == (r0['morans_i'], r0['n_vibrating'])
            t = min(r['t_stop'], r0['t_stop'])
            k0 = sum(1 for x in r0['samples']['time'] if x <= t)
            k = sum(1 for x in r['samples']['time'] if x <= t)
            assert k == k0 and r['samples']['x'][:k] == r0['samples']['x'][:k0]


def test_records_consistent_with_metrics():
    res = run_batch(_cfg('positive', theta_o=10), 2, 10, WORLD, t_end=200)
    for r in res.records:
        if r['all_decided']:
            assert r['decision_time'] == pytest.approx(max(r['robot_decision_time']))
            assert r['t_stop'] == pytest.approx(r['decision_time'])
        else:
            assert r['decision_time'] == 200
        assert r['cost'] == pytest.approx(sum(r['robot_cost']))
        setup = trial_setup(2, r['trial'], WORLD)
        assert r['n_vibrating'] == setup.pattern.sum()
    assert res.robot_steps == sum(r['steps'] for r in res.records) * 5


def test_idle_run_samples_near_uniform_and_tau_plus_pause_apart():
    # never decide (theta_o huge); collision-avoidance time inside tau
    cfg = _cfg('none', theta_o=10**9, ca_in_tau=True)
    res = run_batch(cfg, 5, 10, WORLD, t_end=600, log_samples=True)
    counts = np.zeros(25)
    gaps = []
    for rec in res.records:
        s = rec['samples']
        counts += np.bincount(flat_tile_index(np.array(s['x']), np.array(s['y'])),
                              minlength=25)
        rob, t = np.array(s['robot']), np.array(s['time'])
        for i in range(5):
            gaps.extend(np.diff(t[rob == i]).tolist())
    share = counts / counts.sum() * 25
    # bound: every tile within +-45 % of uniform (robots turn away from walls, so edge and
    # corner tiles are sampled less: measured 0.65..1.32 over 30 trials x 800 s)
    assert share.min() > 0.55 and share.max() < 1.45
    w = cfg.walk
    # tau is counted in whole steps (first step with count > tau), the pause too: within dt
    assert abs(np.mean(gaps) - (w.tau_s + w.pause_s)) <= WORLD.dt + 1e-9


@pytest.mark.slow
def test_dt_convergence_small():
    # smaller than the docs table (benchmarks/dt_convergence.py): 300 trials, theta_o = 20
    cfg = _cfg('none', theta_o=20)
    means = {}
    for dt in (0.01, 0.02, 0.05):
        recs = run_batch(cfg, 17, 300, WorldConfig(dt=dt), t_end=400).records
        d = np.array([r['decision_time'] for r in recs])
        means[dt] = (d.mean(), d.std(ddof=1) / np.sqrt(d.size))
    for a in means:
        for b in means:
            se = np.hypot(means[a][1], means[b][1])
            assert abs(means[a][0] - means[b][0]) < 3 * se
