"""The studies beyond the paper (docs/studies.md): lossy radio, faulty robots and the defence,
a changing surface and the tracking mode. Each mechanism on a small case known by hand."""

import dataclasses
import json

import numpy as np
import pytest
from scipy.special import betainc

from swarm_robot.core.params import preset
from swarm_sim.core.arena import ArenaParams
from swarm_sim.core.batch import run_batch
from swarm_sim.core.radio import RadioParams
from swarm_sim.core.world import change_pattern, WorldConfig


def _cfg(strategy='none', theta_o=85, screen_z=0.0, track_tau_s=0.0):
    c = preset('paper')
    return dataclasses.replace(
        c, strategy=dataclasses.replace(c.strategy, strategy=strategy),
        decision=dataclasses.replace(c.decision, theta_o=theta_o, track_tau_s=track_tau_s),
        receive=dataclasses.replace(c.receive, screen_z=screen_z))


# lossy radio ---------------------------------------------------------------------------------

def test_loss_one_means_no_message_is_received():
    recs = run_batch(_cfg(), seed=3, trials=3, radio=RadioParams(drop_prob=1.0),
                     t_end=300.0).records
    for r in recs:
        assert r['msgs_received'] == 0 and r['msgs_sent'] > 0
        assert r['msgs_lost'] == r['msgs_sent'] * (r['n_robots'] - 1)
        for a, b, n_own, n_recv in zip(r['robot_alpha'], r['robot_beta'], r['robot_n_own'],
                                       r['robot_n_recv']):
            assert n_recv == 0 and a + b == 2 + n_own      # only the robot's own samples


def test_a_radio_that_loses_nothing_changes_nothing():
    # why loss 1e-6 gave exactly the loss-0 numbers: the link model draws from each sender's
    # own RADIO stream, which nothing else reads, so a lossy radio that happens to lose no copy
    # leaves every trial as it was; at 1e-6 one copy in about 10^6 is lost (1 in 1000 trials)
    ideal = run_batch(_cfg('positive'), seed=5, trials=12, t_end=600.0).records
    lossy = run_batch(_cfg('positive'), seed=5, trials=12, t_end=600.0,
                      radio=RadioParams(drop_prob=1e-12)).records
    assert all(r['msgs_lost'] == 0 for r in lossy)
    assert json.dumps(ideal) == json.dumps(lossy)      # NaN written as NaN on both sides


def test_without_loss_every_robot_holds_the_swarms_pooled_evidence():
    # the cause of u+ deciding faster with loss (docs/studies.md): at loss 0 every robot
    # integrates every other robot's message one step after it was sent, so the robots'
    # Beta counts differ by at most the R - 1 messages in flight at the end: the swarm is
    # one estimator and its robots cross p_c together. Loss gives each robot its own
    # sample of the evidence, so one crosses early, and under u+ it then herds the others.
    def spread(drop):
        recs = run_batch(_cfg('none'), seed=9, trials=10, t_end=600.0,
                         radio=RadioParams(drop_prob=drop)).records
        out = []
        for r in recs:
            a = np.array(r['robot_alpha'])
            b = np.array(r['robot_beta'])
            out.append(max(np.ptp(a), np.ptp(b)))
        return np.array(out), recs[0]['n_robots']

    s0, R = spread(0.0)
    assert s0.max() <= R - 1
    s1, _ = spread(0.1)
    assert np.median(s1) > R - 1


def test_bursty_loss_keeps_the_mean_loss():
    # Gilbert-Elliott bursts of mean 10 s, all lost in the bad state, mean good time
    # 10 (1 - L) / L: the long-run loss is L = 0.3 (binomial SE over ~1e4 copies < 0.005,
    # but copies within a burst are correlated: tolerance 0.05)
    L = 0.3
    radio = RadioParams(ge_mean_bad_s=10.0, ge_loss_bad=1.0, ge_mean_good_s=10.0 * (1 - L) / L)
    recs = run_batch(_cfg('none', theta_o=10**6), seed=2, trials=4, radio=radio,
                     t_end=600.0).records
    offered = sum(r['msgs_sent'] * (r['n_robots'] - 1) for r in recs)
    lost = sum(r['msgs_lost'] for r in recs)
    assert offered > 4000
    assert abs(lost / offered - L) < 0.05


# faulty robots and the defence ---------------------------------------------------------------

TWO = WorldConfig(n_robots=2, fill=0.0)         # nothing vibrates: every honest O is 0


def _two(fault, strategy='none', screen_z=0.0, t_end=400.0):
    w = dataclasses.replace(TWO, faulty=1, fault=fault)
    return run_batch(_cfg(strategy, screen_z=screen_z), seed=4, trials=2, world=w,
                     t_end=t_end).records


@pytest.mark.parametrize('fault', ['liar', 'fixed1', 'stuck1'])
def test_one_liar_among_two_robots(fault):
    # robot 0 is faulty, robot 1 honest; with nothing vibrating the honest robot observes only
    # 0s and hears only 1s: alpha - 1 = messages received, beta - 1 = own samples
    for r in _two(fault):
        assert r['robot_fault'] == [fault, 'honest']
        a, b = r['robot_alpha'][1], r['robot_beta'][1]
        assert a - 1 == r['robot_n_recv'][1] > 0
        assert b - 1 == r['robot_n_own'][1]
        # the faulty robot: a liar hears the truth (0s) and sees 0s; a stuck sensor sees 1s
        fa, fb = r['robot_alpha'][0], r['robot_beta'][0]
        if fault == 'stuck1':
            assert (fa - 1, fb - 1) == (r['robot_n_own'][0], r['robot_n_recv'][0])
        else:
            assert (fa - 1, fb - 1) == (0, r['robot_n_own'][0] + r['robot_n_recv'][0])
        # as many 1s heard as 0s seen (to a sample): p stays near 1/2, the honest robot never
        # decides, and the trial's metrics are its alone: censored at T_end
        assert r['n_faulty'] == 1
        assert abs(a - b) <= 1 and r['robot_decision'][1] == -1
        assert not r['all_decided'] and r['decision_time'] == 400.0


def test_silent_and_stuck0_robots():
    for r in _two('silent'):
        assert r['robot_msgs_sent'][0] == 0 and r['robot_n_recv'][1] == 0
        sent = r['robot_msgs_sent'][1]
        assert sent - 1 <= r['robot_n_recv'][0] <= sent      # the last one may be in flight
    for r in _two('stuck0'):
        assert r['robot_alpha'] == [1.0, 1.0]            # every O and every message is 0


def test_the_screen_stops_a_fixed_liar_and_the_honest_robot_decides():
    # without the defence the honest robot hears as many 1s as it sees 0s: p stays near 1/2
    # and it never decides; with screen_z = 3 (screen_min 10) the liar's share of ones (1.0)
    # is far from the robot's own (1 / (n + 2)) once both counts reach 10, so at most the
    # first 10 or 11 of its messages count (the two clocks may be a sample apart) and the
    # honest robot decides 0 at its 86th own sample: p = I_0.5(alpha, 87) > 0.95
    for r in _two('fixed1', t_end=400.0):
        assert r['robot_decision'][1] == -1
        assert 0.2 < r['robot_p'][1] < 0.8
    for r in _two('fixed1', screen_z=3.0, t_end=400.0):
        a = r['robot_alpha'][1]
        assert 9 <= a - 1 <= 11
        assert r['robot_decision'][1] == 0 and r['decision_time'] < 400.0
        assert r['robot_n_own'][1] == 86 and r['all_decided']


def test_the_screen_costs_honest_messages_as_z_shrinks():
    # five honest robots under u- that never decide (300 s each): the screen keeps a share of
    # the honest messages that grows with z (measured, seed 6, 20 trials: 0.61 at z = 2, 0.79
    # at z = 3, 0.94 at z = 5). Honest senders do stray: successive samples of a robot fall
    # on the same tiles, so its share of ones varies more than the binomial SE says.
    def kept(z):
        c = _cfg('none', theta_o=10**6, screen_z=z)
        recs = run_batch(c, seed=6, trials=20, t_end=300.0).records
        return sum(sum(r['robot_n_recv']) for r in recs)

    full = kept(0.0)
    k2, k3, k5 = (kept(z) / full for z in (2.0, 3.0, 5.0))
    assert k2 < k3 < k5 <= 1.0
    assert k5 > 0.9


def test_faulty_must_fit_the_swarm():
    with pytest.raises(ValueError, match='faulty=6 is out of range'):
        WorldConfig(n_robots=5, faulty=6)
    with pytest.raises(ValueError, match='fault'):
        WorldConfig(fault='sleepy')


# a changing surface and the tracking mode ----------------------------------------------------

def test_change_pattern_switches_tiles_on_and_off():
    rng = np.random.default_rng(0)
    arena = ArenaParams()
    before = np.zeros((5, 5), dtype=bool)
    before.ravel()[:10] = True
    up = change_pattern(before, 0.6, rng, arena)
    assert up.sum() == 15 and np.all(up[before])         # the 10 stay on, 5 more
    down = change_pattern(up, 0.4, rng, arena)
    assert down.sum() == 10 and not np.any(down & ~up)


def _one_robot(track_tau_s, t_end=700.0):
    w = WorldConfig(n_robots=1, fill=0.0, fill_after=1.0, t_change_s=300.0)
    return run_batch(_cfg('none', track_tau_s=track_tau_s), seed=8, trials=1, world=w,
                     t_end=t_end, log_samples=True).records[0]


def test_a_change_seen_by_one_robot_without_tracking_is_never_followed():
    # the paper's robot decides 0 on the still surface (its 86th sample, before t_c = 300 s)
    # and u- never revises: the swarm never holds the new correct decision (censored)
    r = _one_robot(0.0)
    assert r['robot_decision'] == [0] and r['robot_decision_time'][0] < 300.0
    assert r['decision_time'] == 700.0 and not r['all_decided'] and r['fill'] == 1.0


def test_a_change_seen_by_one_robot_with_tracking_is_followed_when_hand_replay_says():
    # replay by hand: the evidence decays by g = exp(-dt / tau) every step, an own sample adds
    # O; the decision is checked after each own sample (count > theta_o = 85, p_c = 0.95)
    tau = 30.0
    r = _one_robot(tau)
    dt = r['dt']
    g = np.exp(-dt / tau)
    s = r['samples']
    steps = np.rint(np.array(s['time']) / dt).astype(int)
    obs = np.array(s['obs'])
    assert np.all(obs[np.array(s['time']) < 300.0] == 0) and np.all(
        obs[np.array(s['time']) >= 300.0] == 1)
    a = b = 0.0
    last = 0
    d_f = -1
    changes = []
    for n, (k, o) in enumerate(zip(steps, obs), start=1):
        a *= g ** (k - last)
        b *= g ** (k - last)
        last = k
        a += o
        b += 1 - o
        p = betainc(1 + a, 1 + b, 0.5)
        if n > 85:
            new = 0 if p > 0.95 else (1 if 1 - p > 0.95 else d_f)
            if new != d_f:
                changes.append((k * dt, d_f, new))
                d_f = new
    assert [c[1:] for c in changes] == [(-1, 0), (0, 1)]
    got = [(t, old, new) for _, t, old, new in r['decision_changes']]
    assert len(got) == 2
    for (t0, o0, n0), (t1, o1, n1) in zip(changes, got):
        assert (o0, n0) == (o1, n1) and t0 == pytest.approx(t1, abs=1e-9)
    # the trial stops once the robot holds the new correct decision
    assert r['all_decided'] and r['decision_time'] == pytest.approx(changes[1][0])
    assert 300.0 < r['decision_time'] < 300.0 + 3 * tau
