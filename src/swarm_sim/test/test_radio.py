"""Radio model: drop rate, range, Gilbert-Elliott bursts, duplicates, seeding."""

import math

import numpy as np
import pytest

from swarm_robot.core.rng import Streams
from swarm_sim.core.radio import Radio, RadioParams

T, R = 50, 5


def _run(params, steps=400, seed=0, x=None, y=None, dt=0.5):
    radio = Radio(params, T, R, None if params.ideal else Streams.from_seed(seed, T * R))
    x = np.full(T * R, 0.5) if x is None else x
    y = np.full(T * R, 0.5) if y is None else y
    got = []
    for k in range(steps):
        senders = np.arange(k % R, T * R, R)       # one sender per trial per step
        d = radio.broadcast(senders, np.ones(senders.size, dtype=np.int8), k * dt, x, y)
        got.append(d)
    return radio, got


def test_ideal_radio_delivers_all_to_the_same_trial():
    radio, got = _run(RadioParams(), steps=5)
    d = got[0]
    assert d.receivers.size == T * (R - 1)
    assert np.all(d.receivers // R == d.senders // R) and np.all(d.receivers != d.senders)
    assert radio.lost.sum() == 0


def test_iid_drop_rate():
    radio, _ = _run(RadioParams(drop_prob=0.3))
    offered = radio.sent.sum() * (R - 1)
    rate = radio.lost.sum() / offered
    sd = math.sqrt(0.3 * 0.7 / offered)
    assert abs(rate - 0.3) < 4 * sd


def test_range_limit():
    x = np.tile(np.array([0.1, 0.2, 0.3, 0.9, 0.95]), T)
    radio, got = _run(RadioParams(range_m=0.15), steps=5, x=x, y=np.full(T * R, 0.5))
    d = got[0]    # sender robot 0 at x = 0.1 reaches robot 1 only
    assert set((d.receivers % R).tolist()) == {1}


def test_gilbert_elliott_loss_rate_and_bursts():
    p = RadioParams(drop_prob=0.05, ge_mean_good_s=20.0, ge_mean_bad_s=5.0, ge_loss_bad=0.9)
    radio, got = _run(p, steps=2000, dt=0.5)
    pi_b = (1 / 20) / (1 / 20 + 1 / 5)
    expected = pi_b * 0.9 + (1 - pi_b) * 0.05
    rate = radio.lost.sum() / (radio.sent.sum() * (R - 1))
    assert abs(rate - expected) < 0.02
    # burstiness: a link's loss after a loss is far more likely than its mean loss rate
    lost = np.zeros((2000 // R, T, R - 1), dtype=bool)
    for k, d in enumerate(got):
        if k % R == 0:  # sender robot 0 of each trial
            ok = np.zeros((T, R), dtype=bool)
            ok[d.receivers // R, d.receivers % R] = True
            lost[k // R] = ~ok[:, 1:]
    after = lost[1:][lost[:-1]].mean()
    assert after > expected + 0.2


def test_duplicates_flagged_and_seeded():
    p = RadioParams(dup_prob=0.25)
    a, ga = _run(p, steps=200, seed=3)
    b, gb = _run(p, steps=200, seed=3)
    assert all(np.array_equal(x.duplicated, y.duplicated) for x, y in zip(ga, gb))
    rate = a.duplicates.sum() / a.received.sum()
    assert abs(rate - 0.25) < 0.02


def test_validation():
    with pytest.raises(ValueError, match='drop_prob=1.5 is out of range'):
        RadioParams(drop_prob=1.5)
