"""Batch engine: determinism, batch independence, paired strategies, sampling statistics."""

import dataclasses

import numpy as np
import pytest

from swarm_robot.core.params import preset
from swarm_sim.core import sensors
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
    cfg = _cfg('none', theta_o=10**9, ca_in_tau=True, pause_in_tau=False)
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
    # smaller than the table of `benchmarks/bench_batch.py dt-table` (docs/batch-engine.md):
    # 300 trials, theta_o = 20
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


# -- one config per trial, the compiled trial loop's pauses, the kernels' compilation ----------

def _mixed_configs():
    a = _cfg('none')
    b = _cfg('soft', theta_o=12, gamma0_ms=3000.0, tau_ms=1500.0, theta_c_mm=80.0)
    c = _cfg('positive', theta_o=30)
    c = dataclasses.replace(c, receive=dataclasses.replace(c.receive, policy='fifo3'))
    return [a, b, c]


def test_one_config_per_trial_equals_separate_batches():
    cfgs = _mixed_configs()
    trials = list(range(12))
    per_trial = [cfgs[j % 3] for j in trials]
    radio = RadioParams(drop_prob=0.1)
    mixed = run_batch(per_trial, 6, trials, WORLD, radio, t_end=120)
    for k, cfg in enumerate(cfgs):
        mine = [j for j in trials if j % 3 == k]
        alone = run_batch(cfg, 6, mine, WORLD, radio, t_end=120)
        assert _same(alone.records, [mixed.records[j] for j in mine])
        assert all(r['strategy'] == cfg.strategy.strategy for r in alone.records)
    # and as a tuple; a single config in a list is the same as the config itself
    assert _same(run_batch(tuple(per_trial), 6, trials, WORLD, radio, t_end=120).records,
                 mixed.records)
    assert _same(run_batch([cfgs[0]] * 2, 6, 2, WORLD, t_end=60).records,
                 run_batch(cfgs[0], 6, 2, WORLD, t_end=60).records)


def test_config_sequence_must_match_the_trials():
    with pytest.raises(ValueError, match='3 configs for 2 trials'):
        run_batch(_mixed_configs(), 1, 2, WORLD, t_end=1)
    with pytest.raises(ValueError, match=r'robot_cfg\[1\]'):
        run_batch([_cfg(), 'paper'], 1, 2, WORLD, t_end=1)


def test_refills_log_growth_and_pauses_change_nothing(monkeypatch):
    import swarm_sim.core.batch as batch
    cfg = _cfg('soft', theta_o=15)
    radio = RadioParams(drop_prob=0.2, ge_mean_bad_s=2.0, dup_prob=0.05)
    world = WorldConfig(dt=0.05, tof=dataclasses.replace(WORLD.tof, noise_sd_mm=3.0))
    ref = run_batch(cfg, 9, 6, world, radio, t_end=200, log_samples=True)
    monkeypatch.setattr(batch, 'WALK_BUFFER', 4)
    monkeypatch.setattr(batch, 'STREAM_BUFFER', 4)
    monkeypatch.setattr(batch, 'MAX_STEPS_PER_CALL', 37)
    monkeypatch.setattr(batch, 'LOG_PER_ROW', (0, 0))       # the logs start (nearly) empty
    small = run_batch(cfg, 9, 6, world, radio, t_end=200, log_samples=True)
    assert _same(small.records, ref.records)
    assert sum(len(r['decision_changes']) for r in ref.records) > 10


class _PythonGamma(sensors.GammaSensor):
    """The gamma model called from Python (a subclass is not run inside the trial loop)."""


class _PythonIdeal(sensors.IdealSensor):
    """The ideal model called from Python."""


@pytest.mark.parametrize('name,cls', [('gamma', _PythonGamma), ('ideal', _PythonIdeal)])
def test_sensor_inside_the_trial_loop_equals_the_python_model(monkeypatch, name, cls):
    # the in-loop sensor (kernels.ideal_obs / gamma_energy) gives what the model's observe
    # gives when the loop pauses for Python at every sample (the accelerometer's path)
    monkeypatch.setitem(sensors.SENSOR_MODELS, name + '_py', cls)
    cfg = _cfg('soft', theta_o=10)
    a = run_batch(cfg, 4, 5, WorldConfig(dt=0.05, sensor=name), t_end=150)
    b = run_batch(cfg, 4, 5, WorldConfig(dt=0.05, sensor=name + '_py'), t_end=150)
    assert _same(a.records, b.records)
    assert b.profile['python'] > 0 and sum(r['n_decided'] for r in a.records) > 0


def test_accelerometer_sensor_batch_independent():
    cfg = _cfg('none', theta_o=5)
    world = WorldConfig(dt=0.05, sensor='accelerometer')
    big = run_batch(cfg, 2, 4, world, t_end=20)
    alone = run_batch(cfg, 2, [2], world, t_end=20)
    assert _same(alone.records[0], big.records[2])
    assert big.records[2]['robot_n_own'][0] > 3


def test_each_kernel_is_compiled_for_one_signature():
    # the numpy-level API and the batch engine call every kernel with the same types, so a
    # process compiles (or loads) each once; a second signature means a second compile
    from swarm_robot.core import kernels as rk
    from swarm_sim.core import batch_kernel
    from swarm_sim.core import kernels as sk
    run_batch(_mixed_configs(), 1, 3, WORLD, RadioParams(drop_prob=0.1), t_end=30)
    for mod in (rk, sk, batch_kernel):
        for name, obj in vars(mod).items():
            sigs = getattr(obj, 'signatures', None)
            if sigs is not None:
                assert len(sigs) <= 1, (mod.__name__, name, sigs)


@pytest.mark.slow
def test_a_fresh_process_loads_the_kernels_from_the_cache():
    # numba caches compiled kernels on disk: once this process has compiled (or loaded) them,
    # a fresh process compiles nothing
    import subprocess
    import sys

    from swarm_robot.core.walk import run_duration_s
    run_batch(preset('paper'), 0, 1, t_end=1.0)
    run_duration_s([0.5], preset('paper').walk)
    code = ('from swarm_robot.core.params import preset\n'
            'from swarm_robot.core import kernels as rk\n'
            'from swarm_sim.core import batch_kernel as bk\n'
            'from swarm_sim.core.batch import run_batch\n'
            'run_batch(preset("paper"), 0, 1, t_end=1.0)\n'
            's = [bk.run_trials.stats, rk.run_durations.stats]\n'
            'print(sum(sum(x.cache_misses.values()) for x in s),'
            ' sum(sum(x.cache_hits.values()) for x in s))\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, timeout=300)
    misses, hits = (int(v) for v in out.stdout.split()[-2:])
    assert (misses, hits) == (0, 2)
