"""The single-trial simulator contract: reset/step, determinism (Gymnasium style), hooks."""

import numpy as np
import pytest

from swarm_sim.core.world import trial_setup, World, WorldConfig


def _commands(rng, n):
    return np.stack((rng.uniform(0, 0.05, n), rng.uniform(-4, 4, n)), axis=1)


def _obs_equal(a, b):
    return all(np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True)
               for f in ('x', 'y', 'heading', 'tof_mm', 'tile_col', 'tile_row',
                         'on_vibrating', 'blocked')) and a.time == b.time


def test_check_step_determinism():
    # as gymnasium.utils.env_checker.check_step_determinism: two envs, same seed, same actions
    cfg = WorldConfig(n_robots=5)
    w1, w2 = World(cfg), World(cfg)
    o1, o2 = w1.reset(seed=123, trial=4), w2.reset(seed=123, trial=4)
    assert _obs_equal(o1, o2)
    rng = np.random.default_rng(0)
    for _ in range(300):
        a = _commands(rng, 5)
        o1, o2 = w1.step(a), w2.step(a)
        assert _obs_equal(o1, o2)
    assert np.array_equal(w1.sense()[0], w2.sense()[0])
    w3 = World(cfg)
    assert not _obs_equal(w3.reset(seed=124, trial=4), w1.reset(seed=123, trial=4))


def test_reset_matches_trial_setup_and_reset_restarts():
    cfg = WorldConfig(n_robots=4)
    w = World(cfg)
    o = w.reset(seed=9, trial=2)
    s = trial_setup(9, 2, cfg)
    assert np.array_equal(o.x, s.x) and np.array_equal(w.pattern, s.pattern)
    w.step(np.tile([0.05, 0.0], (4, 1)))
    assert _obs_equal(w.reset(seed=9, trial=2), o)


def test_observation_content():
    w = World(WorldConfig(n_robots=5))
    o = w.reset(seed=1)
    assert o.tof_mm.shape == (5, 3) and o.tof_mm.min() > 0
    assert np.all(w.pattern[o.tile_row, o.tile_col] == o.on_vibrating)
    obs, _ = w.sense()
    assert np.array_equal(obs, o.on_vibrating.astype(np.int8))    # ideal sensor
    with pytest.raises(ValueError, match='commands of shape'):
        w.step(np.zeros((3, 2)))


def test_pattern_file(tmp_path):
    (tmp_path / 'w.txt').write_text('0,0\n4,4\n# -1\n')
    w = World(WorldConfig(pattern_file=str(tmp_path / 'w.txt')))
    w.reset(seed=0)
    assert w.pattern.sum() == 2 and w.pattern[0, 0] and w.pattern[4, 4]
