"""Tests of swarm_analysis.core.experiments (settings, patterns, rows, summaries) and of the
cost the optimisers minimise."""

import json
import math

import numpy as np
import pytest

from swarm_analysis.core import experiments as ex
from swarm_analysis.core import pso
from swarm_analysis.core.executors import (
    _plan,
    EvalRequest,
    evaluate,
    InlineExecutor,
)
from swarm_robot.core.metrics import robot_costs
from swarm_robot.core.params import preset, save_config
from swarm_sim.core.arena import morans_i
from swarm_sim.core.batch import run_batch
from swarm_sim.core.world import WorldConfig

FAST = dict(t_end=120.0, dt=0.1)


# the cost function -----------------------------------------------------------------------------


def test_robot_costs_hand_cases_correct_wrong_undecided():
    # f* = 0.48: the right decision is 0. T_end = 1200 s.
    # A: decided 0 (right) at 300 s, alpha/(alpha+beta) = 10/50 = 0.2: eps_f = 1 + 0.28/0.04 = 8,
    #    eps = 8 * 300/1200 = 2
    # B: decided 1 (wrong), 30/50 = 0.6: eps_f = 1 + 0.12/0.04 = 4, eps = 4 * 5 = 20
    # C: undecided, 13/25 = 0.52: eps_f = 1 + 0.04/0.04 = 2, eps = 2
    eps = robot_costs([0, 1, -1], [300.0, 50.0, np.nan], [10, 30, 13], [40, 20, 12], 0.48,
                      1200.0)
    assert eps == pytest.approx([2.0, 20.0, 2.0])
    # f* = 0.56: the right decision is 1; a robot deciding 1 at 600 s with 14/25 = 0.56 costs
    # eps_f t / T_end = 1 * 0.5
    assert robot_costs([1], [600.0], [14], [11], 0.56, 1200.0) == pytest.approx([0.5])


def test_particle_cost_hand_computed():
    # c = [24, 20, 28]: mean 24, population std sqrt(32 / 3)
    assert pso.particle_costs([[24.0, 20.0, 28.0]]) == pytest.approx(
        [24.0 + 1.1 * math.sqrt(32.0 / 3.0)])
    # ragged lists (extra evaluations), std weight 1 (rugbotsim fitness mean + std)
    got = pso.particle_costs([[1.0, 3.0], [2.0, 2.0, 2.0, 2.0]], std_weight=1.0)
    assert got == pytest.approx([2.0 + 1.0, 2.0])


def test_sim_objective_cost_is_the_sum_of_hand_computed_robot_costs():
    setting = ex.Setting(strategy='none', **FAST)
    space = pso.SPACES['paper']
    obj = pso.SimObjective(setting, space, pso.PSO_VARIANTS['paper'].trial_index, seed=4)
    x = np.array([[3000.0, 4000.0, 1000.0, 60.0, 10.4]])   # theta_o below bound: clipped to 50
    c = obj(x, 0, np.array([0]), np.arange(2))
    rows = obj.take_rows()
    assert c.shape == (1, 2) and len(rows) == 2
    assert rows[0]['theta_o'] == 50 and rows[0]['tau_ms'] == 1000.0
    recs = evaluate(obj.config_of(x[0]), 4, [0, 1], setting.world_config(), t_end=120.0)
    for j, rec in enumerate(recs):
        fstar = rec['fill']
        right = 1 if fstar >= 0.5 else 0
        total = 0.0
        for d, t, a, b in zip(rec['robot_decision'], rec['robot_decision_time'],
                              rec['robot_alpha'], rec['robot_beta']):
            eps_f = 1.0 + abs(a / (a + b) - fstar) / 0.04
            total += eps_f if d < 0 else (eps_f * t / 120.0 if d == right else 5.0 * eps_f)
        assert c[0, j] == pytest.approx(total, rel=1e-12)


# settings ------------------------------------------------------------------------------------


def test_setting_parameters_default_to_p_star_and_files_override(tmp_path):
    cfg = ex.Setting(strategy='positive').robot_config()
    assert (cfg.walk.gamma0_ms, cfg.walk.gamma_ms, cfg.walk.tau_ms, cfg.walk.theta_c_mm,
            cfg.decision.theta_o) == (7565.0, 15000.0, 2025.0, 50.0, 85)
    assert cfg.strategy.strategy == 'positive' and cfg.strategy.eta == 1000.0
    path = tmp_path / 'p.yaml'
    save_config(preset('paper'), path)
    text = path.read_text().replace('tau_ms: 2025.0', 'tau_ms: 1500.0')
    path.write_text(text)
    cfg = ex.Setting(params_file=str(path), eta=250.0).robot_config()
    assert cfg.walk.tau_ms == 1500.0 and cfg.strategy.eta == 250.0
    cfg = ex.Setting(overrides={'theta_o': 120}).robot_config()
    assert cfg.decision.theta_o == 120


def test_setting_validation_names_the_parameter():
    with pytest.raises(ValueError, match="strategy='x' is not allowed"):
        ex.Setting(strategy='x')
    with pytest.raises(ValueError, match='loss=1.5 is out of range'):
        ex.Setting(loss=1.5)
    with pytest.raises(ValueError, match='n_robots=0 is out of range'):
        ex.Setting(robots=0)
    with pytest.raises(ValueError, match='unknown parameter'):
        ex.Setting(overrides={'speed': 1.0})


def test_world_presets():
    w = ex.Setting(preset='rugbotsim').world_config()
    assert w.tof.angles_deg == (0.0, 27.0, -27.0) and w.body.r_a_max == 0.1
    assert w.sensor == 'gamma'
    w = ex.Setting().world_config()
    assert w.tof.angles_deg == (0.0, 25.0, -25.0) and w.sensor == 'ideal'
    assert ex.Setting(sensor='accelerometer').world_config().sensor == 'accelerometer'


def test_sweep_settings():
    base = ex.Setting()
    eta = ex.sweep_settings('eta', [100, 1000], base)
    assert [(s.strategy, s.eta) for s in eta] == [('none', None), ('positive', None),
                                                 ('soft', 100.0), ('soft', 1000.0)]
    rob = ex.sweep_settings('robots', [5, 10], base, ['none'])
    assert [s.robots for s in rob] == [5, 10]
    with pytest.raises(ValueError, match='must be an integer'):
        ex.sweep_settings('robots', [5.5], base)
    with pytest.raises(ValueError, match="'speed' is not allowed"):
        ex.sweep_settings('speed', [1], base)


def test_study_settings_reach_the_engine():
    # the options of docs/studies.md: arena side 1 m x sqrt(N / 5), bursts whose stationary
    # bad share is the mean loss L (pi_bad = bad / (good + bad) = L), the robot parameters
    for n, side in ((5, 1.0), (20, 2.0), (45, 3.0)):
        w = ex.Setting(robots=n, density=True).world_config()
        assert w.arena.size_m == pytest.approx(side) and w.arena.tiles_per_side == 5
    r = ex.Setting(loss=0.2, burst_s=8.0).radio_params()
    assert r.drop_prob == 0.0 and r.ge_loss_bad == 1.0 and r.ge_mean_bad_s == 8.0
    assert r.ge_mean_bad_s / (r.ge_mean_bad_s + r.ge_mean_good_s) == pytest.approx(0.2)
    assert ex.Setting(loss=0.0, burst_s=8.0).radio_params().ideal
    assert ex.Setting(range_m=0.5).radio_params().range_m == 0.5
    s = ex.Setting(faulty=2, fault='liar', screen_z=3.0, track_tau_s=60.0, fill_after=0.6)
    w = s.world_config()
    assert (w.faulty, w.fault, w.fill_after, w.t_change_s) == (2, 'liar', 0.6, 600.0)
    c = s.robot_config()
    assert c.receive.screen_z == 3.0 and c.decision.track_tau_s == 60.0
    with pytest.raises(ValueError, match='faulty=6 is out of range'):
        ex.Setting(faulty=6)
    with pytest.raises(ValueError, match='burst_s=-1 is out of range'):
        ex.Setting(burst_s=-1)
    fl = ex.sweep_settings('faulty', [0, 2], ex.Setting(fault='fixed1'), ['none'])
    assert [(s.faulty, s.fault) for s in fl] == [(0, 'fixed1'), (2, 'fixed1')]


# pattern difficulty ----------------------------------------------------------------------------


def test_morans_i_many_matches_the_engine():
    rng = np.random.default_rng(3)
    grids = rng.random((50, 5, 5)) < 0.5
    assert ex._morans_i_many(grids) == pytest.approx([morans_i(g) for g in grids])


@pytest.mark.parametrize('target', [-0.6, 0.0, 0.6])
def test_difficulty_patterns_reach_the_target(target):
    pats = ex.difficulty_patterns(7, range(6), 0.48, target, tol=0.05)
    again = ex.difficulty_patterns(7, range(6), 0.48, target, tol=0.05)
    for p, q in zip(pats, again):
        assert np.array_equal(p, q)                  # the trial's own generator
        assert p.sum() == 12                         # round(0.48 * 25) tiles kept
        assert abs(morans_i(p) - target) <= 0.05     # the engine's Moran's I
    with pytest.raises(ValueError, match='was not reached'):
        ex.pattern_with_morans_i(pats[0], 0.95, np.random.default_rng(0), max_steps=50)


# running, rows, summaries -----------------------------------------------------------------------


def test_strategies_share_trials_and_rows_are_tidy():
    sets = [ex.Setting(strategy=s, **FAST) for s in ('none', 'soft')]
    res = ex.run_experiment(sets, 2, range(3), InlineExecutor(), log_samples=True)
    a, b = res.trials
    assert [r['trial'] for r in a] == [0, 1, 2] == [r['trial'] for r in b]
    for ra, rb in zip(a, b):                         # same pattern for both strategies
        assert (ra['fill'], ra['morans_i']) == (rb['fill'], rb['morans_i'])
        assert ra['strategy'] == 'none' and rb['strategy'] == 'soft'
        assert not any(isinstance(v, (list, dict)) for v in ra.values())
        assert ra['code_version'].startswith('swarm_analysis')
    assert len(res.robots[0]) == 3 * 5
    s = res.samples[0]
    assert s and {'col', 'row', 'obs', 'x', 'y'} <= set(s[0])
    assert all(0 <= r['col'] < 5 and 0 <= r['row'] < 5 for r in s)


def test_difficulty_setting_uses_the_target_pattern():
    st = ex.Setting(strategy='none', morans_i=0.6, **FAST)
    rows = ex.run_experiment([st], 5, range(2)).trials[0]
    assert all(abs(r['morans_i'] - 0.6) <= 0.05 for r in rows)


def test_summarize_hand_computed():
    rows = [dict(decision_time=100.0, accuracy=0.9, all_decided=True, n_correct=5,
                 n_decided=5, n_robots=5, cost=1.0),
            dict(decision_time=200.0, accuracy=0.7, all_decided=True, n_correct=4,
                 n_decided=5, n_robots=5, cost=3.0),
            dict(decision_time=1200.0, accuracy=0.5, all_decided=False, n_correct=0,
                 n_decided=3, n_robots=5, cost=8.0)]
    s = ex.summarize(rows)
    assert s['decision_time']['mean'] == pytest.approx(500.0)
    assert s['decision_time']['median'] == pytest.approx(200.0)
    assert s['accuracy']['mean'] == pytest.approx(0.7)
    assert s['undecided_fraction'] == pytest.approx(1 / 3)
    assert s['correct_fraction'] == pytest.approx(9 / 15)
    assert s['robot_undecided_fraction'] == pytest.approx(2 / 15)
    assert s['cost'] == pytest.approx(4.0)


@pytest.mark.parametrize('fmt', ['parquet', 'csv'])
def test_write_and_read_tables(tmp_path, fmt):
    rows = [{'a': 1, 'b': 0.5, 's': 'x'}, {'a': 2, 'b': math.nan, 's': 'y'}]
    files = ex.write_results(tmp_path, {'trials': rows, 'empty': []}, {'kind': 'run',
                                                                      'x': math.nan}, fmt)
    assert files == {'trials': f'trials.{fmt}'}
    df = ex.read_table(ex.find_table(tmp_path, 'trials'))
    assert df['a'].tolist() == [1, 2] and math.isnan(df['b'][1])
    doc = json.loads((tmp_path / 'summary.json').read_text())
    assert doc['x'] is None and doc['files'] == files


# the evaluate function: grouping by config until run_batch takes a list -------------------------


def test_evaluate_groups_configs_and_keeps_order():
    c1 = preset('paper')
    c2 = ex.Setting(strategy='none', overrides={'theta_o': 60}).robot_config()
    world = WorldConfig(dt=0.1)
    cfgs = [c1, c2, c1, c2, c2]
    trials = [3, 3, 1, 0, 3]                     # trial 3 under both configs, and twice
    got = evaluate(cfgs, 9, trials, world, t_end=100.0, list_ok=False)
    a = run_batch(c1, 9, [3, 1], world, t_end=100.0).records
    b = run_batch(c2, 9, [3, 0], world, t_end=100.0).records
    want = [a[0], b[0], a[1], b[1], b[0]]
    assert json.dumps(got) == json.dumps(want)


def test_one_batch_with_per_trial_configs_equals_grouped_batches():
    c1 = preset('paper')
    c2 = ex.Setting(strategy='soft', overrides={'theta_o': 60, 'tau_ms': 1500.0}).robot_config()
    world = WorldConfig(dt=0.1)
    cfgs = [c1, c2, c2, c1, c2]
    trials = [2, 2, 5, 0, 6]
    one = evaluate(cfgs, 4, trials, world, t_end=100.0, list_ok=True)
    grouped = evaluate(cfgs, 4, trials, world, t_end=100.0, list_ok=False)
    assert json.dumps(one) == json.dumps(grouped)


def test_plan_with_and_without_config_lists():
    c1, c2 = preset('paper'), preset('rugbotsim')
    req = EvalRequest((c1, c2, c1, c2), 1, (0, 1, 2, 3), WorldConfig())
    grouped = _plan([req], workers=2, list_ok=False)
    assert sorted(t.trials for t in grouped) == [(0, 2), (1, 3)]
    assert all(not isinstance(t.configs, tuple) for t in grouped)
    one = _plan([req, req], workers=2, list_ok=True)      # 8 trials, 2 workers: 2 batches
    assert [t.size for t in one] == [4, 4]
    assert all(isinstance(t.configs, tuple) and len(t.configs) == 4 for t in one)
    slots = sorted(s for t in one for s in t.slots)
    assert slots == [(r, k) for r in range(2) for k in range(4)]
