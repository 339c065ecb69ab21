"""Tests of swarm_analysis.core.pso on analytic functions (and the bookkeeping around it)."""

import dataclasses

import numpy as np
import pytest

from swarm_analysis.core import pso

BOX2 = pso.SearchSpace(('a', 'b'), (-5.0, -5.0), (5.0, 5.0), (False, False), (4.0, 4.0))
BOX5 = pso.SearchSpace(tuple('abcde'), (-5.0,) * 5, (5.0,) * 5, (False,) * 5, (4.0,) * 5)


def sphere(X, k, particles, slots):
    return np.repeat((X ** 2).sum(axis=1)[:, None], len(slots), axis=1)


def noisy_rastrigin(X, k, particles, slots, sd=0.5):
    # the noise of (iteration, particle) comes from its own seed: reproducible, order-free
    f = 10.0 * X.shape[1] + (X ** 2 - 10.0 * np.cos(2.0 * np.pi * X)).sum(axis=1)
    noise = np.stack([np.random.default_rng([k, int(i), 99]).normal(0.0, sd, 64)[slots]
                      for i in particles])
    return f[:, None] + noise


def test_sphere_converges():
    opt = pso.PSO(BOX5, pso.PSOParams(particles=30, iterations=100, evals=1), seed=1)
    ck = pso.run_optimiser(opt, sphere)
    x, c = opt.best()
    # noise-free sphere from a start in [-5, 5]^5: C* < 1e-4 after 100 iterations
    assert c < 1e-4 and np.abs(x).max() < 1e-2
    # the paper's observation: the mean personal best converges to the global best
    last = ck.logs[-1]
    assert last.pbest_costs.mean() - last.gbest_cost < 0.05
    assert ck.logs[0].gbest_cost > 1.0


def test_noisy_rastrigin_finds_the_global_basin():
    # 2-D Rastrigin with N(0, 0.5) noise, 16 evaluations, the paper's weights: local minima sit
    # at the integer points; the global one at 0. Expect >= 8 of 10 seeds in |x| < 0.5.
    found = 0
    for seed in range(10):
        opt = pso.PSO(BOX2, pso.PSOParams(particles=30, iterations=50, evals=16), seed)
        pso.run_optimiser(opt, noisy_rastrigin)
        found += np.abs(opt.best()[0]).max() < 0.5
    assert found >= 8, found


def test_one_update_by_hand():
    # first iteration: p_best = x, v = 0, so v' = c_g r2 (g_best - x), x' = clip(x + v')
    p = pso.PSOParams(particles=5, iterations=3, evals=1)
    opt = pso.PSO(BOX2, p, seed=7)
    rng = pso.opt_rng(7, 0)
    x = rng.uniform(BOX2.lo, BOX2.hi, size=(5, 2))
    x[0] = BOX2.start
    assert np.array_equal(opt.state.x, x)
    f = (x ** 2).sum(axis=1)
    g = x[np.argmin(f)]
    r = rng.random((2, 5, 2))
    want = np.clip(x + 1.5 * r[1] * (g - x), -5.0, 5.0)
    log = opt.step(sphere)
    assert log.costs == pytest.approx(f)
    assert log.gbest_cost == pytest.approx(f.min())
    assert np.allclose(opt.state.x, want, rtol=0, atol=1e-12)
    assert np.allclose(opt.state.v, 1.5 * r[1] * (g - x), rtol=0, atol=1e-12)


def test_bounds_and_integer_rounding():
    sp = pso.SPACES['paper']
    opt = pso.PSO(sp, pso.PSOParams(particles=10, iterations=20, evals=1), seed=3)

    def far_corner(X, k, parts, slots):     # pulls every particle past the upper bounds
        return np.repeat(-(sp.to_unit(X).sum(axis=1))[:, None], len(slots), axis=1)

    ck = pso.run_optimiser(opt, far_corner)
    for lg in ck.logs:
        assert np.all(lg.positions >= sp.lo) and np.all(lg.positions <= sp.hi)
        assert np.all(lg.positions[:, 4] == np.rint(lg.positions[:, 4]))
    assert opt.best()[0] == pytest.approx(sp.hi)
    prm = sp.params([2000.0, 0.0, 1000.0, 50.0, 84.5])
    assert prm['theta_o'] == 84 and isinstance(prm['theta_o'], int)      # half to even
    assert sp.params([2000.0, 0.0, 1000.0, 50.0, 85.5])['theta_o'] == 86
    assert sp.params([1.0, -3.0, 9999.0, 50.0, 250.0]) == {
        'gamma0_ms': 2000.0, 'gamma_ms': 0.0, 'tau_ms': 3000.0, 'theta_c_mm': 50.0,
        'theta_o': 200}


def test_rugbotsim_variant_extra_evaluations_and_inertia():
    p = dataclasses.replace(pso.PSO_VARIANTS['rugbotsim'], iterations=4)
    assert p.n_extra_particles == 5 and p.trials_per_iteration == 25 * 10 + 5 * 10
    calls = []

    def rec(X, k, parts, slots):
        calls.append((k, np.array(parts), np.array(slots)))
        return sphere(X, k, parts, slots) + np.arange(len(slots))[None, :] * 0.0

    opt = pso.PSO(pso.SPACES['rugbotsim'], p, seed=2)
    ck = pso.run_optimiser(opt, rec)
    assert len(calls) == 8
    k, parts, slots = calls[1]
    first = (ck.logs[0].positions ** 2).sum(axis=1)
    assert sorted(parts.tolist()) == sorted(np.argsort(first, kind='stable')[:5].tolist())
    assert slots.tolist() == list(range(10, 20))
    assert sorted(ck.logs[0].n_evals.tolist()) == [10] * 20 + [20] * 5
    assert [lg.inertia for lg in ck.logs] == pytest.approx([1.0, 0.8, 0.6, 0.4])
    # common patterns: evaluation j of iteration k is the same trial for every particle
    assert np.array_equal(p.trial_index(1, np.arange(3)[:, None], np.arange(2)),
                          np.array([[20, 21]] * 3))


def test_trial_indices_are_fresh_per_particle():
    p = pso.PSO_VARIANTS['paper']
    ids = p.trial_index(np.arange(3)[:, None, None], np.arange(30)[None, :, None],
                        np.arange(16)[None, None, :])
    assert np.unique(ids).size == 3 * 30 * 16 and ids.min() == 0


def test_checkpoint_resume_is_bit_identical(tmp_path):
    p = pso.PSOParams(particles=8, iterations=4, evals=3)
    straight = pso.run_optimiser(pso.PSO(BOX2, p, 5), noisy_rastrigin, tmp_path / 'a', {'s': 1})
    short = dataclasses.replace(p, iterations=2)
    part = pso.PSO(BOX2, short, 5)
    pso.run_optimiser(part, noisy_rastrigin, tmp_path / 'b', {'s': 1})
    ck = pso.load_checkpoint(tmp_path / 'b', {'s': 1})
    ck.optimiser.params = p                      # extend the run to 4 iterations
    pso.save_checkpoint(ck, tmp_path / 'b')
    resumed = pso.run_optimiser(None, noisy_rastrigin, tmp_path / 'b', {'s': 1}, resume=True)
    assert len(resumed.logs) == 4
    for a, b in zip(straight.logs, resumed.logs):
        assert np.array_equal(a.positions, b.positions) and np.array_equal(a.costs, b.costs)
    with pytest.raises(ValueError, match='other settings'):
        pso.load_checkpoint(tmp_path / 'b', {'s': 2})


def test_cmaes_reproducible_bounded_and_improving(tmp_path):
    p = pso.CMAParams(popsize=10, iterations=25, evals=2)
    a = pso.CMAES(BOX2, p, seed=4)
    ck = pso.run_optimiser(a, sphere, tmp_path / 'c', {})
    b = pso.CMAES(BOX2, p, seed=4)
    pso.run_optimiser(b, sphere)
    assert np.array_equal(a.best()[0], b.best()[0]) and a.best()[1] == b.best()[1]
    assert a.best()[1] < 1e-2 < ck.logs[0].gbest_cost     # from (4, 4): cost 32
    for lg in ck.logs:
        assert np.all(np.abs(lg.positions) <= 5.0)
    again = pso.load_checkpoint(tmp_path / 'c', {})       # the pickle round-trips
    assert again.optimiser.best()[1] == a.best()[1]


def test_same_budget_cmaes():
    c = pso.CMAParams.same_budget(pso.PSO_VARIANTS['paper'])
    assert (c.popsize, c.iterations, c.evals, c.std_weight) == (30, 50, 16, 1.1)
    c = pso.CMAParams.same_budget(pso.PSO_VARIANTS['rugbotsim'])
    assert (c.popsize, c.evals, c.trials_per_iteration) == (25, 12, 300)


def test_params_validation():
    with pytest.raises(ValueError, match='particles=0 is out of range'):
        pso.PSOParams(particles=0)
    with pytest.raises(ValueError, match='start a=9.0 is out of range'):
        pso.SearchSpace(('a',), (0.0,), (1.0,), (False,), (9.0,))
