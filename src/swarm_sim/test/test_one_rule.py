"""One rule set: a live robot steps exactly as its twin in the batch engine.

The reference is ``InProcessTrial``: the sim's World and N ``Robot`` objects stepped as the
nodes of a lock-step trial step them (ToF sent as float32 metres, windows on request, opinions
stamped and heard a step later). The batch engine runs trial 0 of the same seed. Every robot's
alpha, beta, decision, decision time and pose must be equal after every step, bit for bit.
"""

import dataclasses

import numpy as np
import pytest

from swarm_robot.core.params import preset
from swarm_robot.core.rng import child_seed, RADIO, Streams
from swarm_robot.core.robot import LinkParams, LinkReplay
from swarm_sim.core.batch import run_batch
from swarm_sim.core.live import InProcessTrial
from swarm_sim.core.radio import Radio, RadioParams
from swarm_sim.core.world import WorldConfig

T_END = 260.0


def _cfg(name, strategy, **decision):
    c = preset(name)
    return dataclasses.replace(
        c, strategy=dataclasses.replace(c.strategy, strategy=strategy),
        decision=dataclasses.replace(c.decision, **decision) if decision else c.decision)


def _same(a, b):
    return a.shape == b.shape and np.array_equal(np.nan_to_num(a, nan=-7.0),
                                                 np.nan_to_num(b, nan=-7.0))


def _first_difference(a, b):
    m = min(len(a), len(b))
    diff = ~np.all(np.nan_to_num(a[:m], nan=-7.0) == np.nan_to_num(b[:m], nan=-7.0),
                   axis=(1, 2))
    k = int(np.argmax(diff)) if diff.any() else m
    return f'shapes {a.shape} vs {b.shape}; first different step {k}'


# smaller theta_o than the presets' (and for rugbotsim's noisy sensing a clearer pattern), so
# that every case decides within T_END: the decisions are part of what is compared
@pytest.mark.slow
@pytest.mark.parametrize('sensor', ['ideal', 'gamma', 'accelerometer'])
@pytest.mark.parametrize('loss', [0.0, 0.2])
@pytest.mark.parametrize('strategy', ['none', 'positive', 'soft'])
@pytest.mark.parametrize('name,decision,seed,fill', [('paper', {'theta_o': 40}, 11, 0.48),
                                                     ('rugbotsim', {'theta_o': 150}, 8, 0.2)])
def test_live_robots_equal_batch_trial_zero(name, decision, seed, fill, strategy, loss, sensor):
    cfg = _cfg(name, strategy, **decision)
    world = WorldConfig(sensor=sensor, fill=fill)
    radio = RadioParams(drop_prob=loss)
    rec = run_batch(cfg, seed, [0], world, radio, t_end=T_END, trace=True).records[0]
    live = InProcessTrial(cfg, world, radio, t_end=T_END).run(seed)
    assert _same(rec['trace'], live['trace']), _first_difference(rec['trace'], live['trace'])
    assert rec['t_stop'] == live['t_stop']
    robots = live['robots']
    np.testing.assert_array_equal(rec['robot_decision_time'],
                                  [r.state.decision_time[0] for r in robots])
    assert rec['robot_n_own'] == [int(r.state.n_own[0]) for r in robots]
    # the test says something only if the robots decided and heard each other
    assert rec['n_decided'] >= 1
    assert sum(r.counters.msgs_received for r in robots) > 0
    if loss:
        # the batch counts a lost copy when it is sent, a robot when it would have arrived:
        # the copies of the last step's broadcasts are in the first count only
        assert 0 < sum(r.counters.msgs_dropped for r in robots) <= rec['msgs_lost']


@pytest.mark.slow
@pytest.mark.parametrize('strategy', ['none', 'positive'])
def test_the_sender_screen_and_the_tracking_mode_are_equal_too(strategy):
    # beyond the paper (docs/studies.md): both options on, a lossy radio; the screen must
    # drop some messages (else the case says nothing about it)
    c = _cfg('paper', strategy, theta_o=30, track_tau_s=60.0)
    cfg = dataclasses.replace(c, receive=dataclasses.replace(c.receive, screen_z=1.5))
    radio = RadioParams(drop_prob=0.1)
    world = WorldConfig(n_robots=4)
    rec = run_batch(cfg, 5, [0], world, radio, t_end=200.0, trace=True).records[0]
    trial = InProcessTrial(cfg, world, radio, t_end=200.0)
    live = trial.run(5)
    assert _same(rec['trace'], live['trace']), _first_difference(rec['trace'], live['trace'])
    assert sum(r.counters.msgs_screened for r in live['robots']) > 0


@pytest.mark.slow
@pytest.mark.parametrize('sensor', ['ideal', 'gamma'])
def test_a_changing_surface_with_tracking_is_equal_too(sensor):
    # beyond the paper: the World swaps in the batch's surface after the change at 60 s
    cfg = _cfg('paper', 'none', theta_o=20, track_tau_s=20.0)
    world = WorldConfig(sensor=sensor, fill=0.2, fill_after=0.8, t_change_s=60.0)
    rec = run_batch(cfg, 2, [0], world, RadioParams(), t_end=200.0, trace=True).records[0]
    live = InProcessTrial(cfg, world, RadioParams(), t_end=200.0).run(2)
    assert rec['trace'].shape[0] > 60.0 / world.dt + 1          # it ran past the change
    assert _same(rec['trace'], live['trace']), _first_difference(rec['trace'], live['trace'])


@pytest.mark.slow
@pytest.mark.parametrize('fault', ['stuck1', 'silent', 'liar', 'fixed0'])
def test_faulty_robots_are_equal_too(fault):
    # beyond the paper: robots 0 and 1 of 5 faulty (Robot(fault=...) as robot_node's
    # parameter), the batch's faulty robots
    cfg = _cfg('paper', 'positive', theta_o=30)
    world = WorldConfig(faulty=2, fault=fault)
    radio = RadioParams(drop_prob=0.1)
    rec = run_batch(cfg, 6, [0], world, radio, t_end=200.0, trace=True).records[0]
    live = InProcessTrial(cfg, world, radio, t_end=200.0).run(6)
    assert _same(rec['trace'], live['trace']), _first_difference(rec['trace'], live['trace'])
    assert rec['robot_fault'][:3] == [fault, fault, 'honest']


@pytest.mark.slow
def test_fifo_queue_and_bursty_duplicating_radio_are_equal_too():
    c = _cfg('paper', 'soft', theta_o=30)
    cfg = dataclasses.replace(c, receive=dataclasses.replace(c.receive, policy='fifo3'))
    radio = RadioParams(drop_prob=0.1, ge_mean_bad_s=4.0, ge_loss_bad=0.8, dup_prob=0.1)
    world = WorldConfig(sensor='gamma', n_robots=4)
    rec = run_batch(cfg, 3, [0], world, radio, t_end=200.0, trace=True).records[0]
    live = InProcessTrial(cfg, world, radio, t_end=200.0).run(3)
    assert _same(rec['trace'], live['trace']), _first_difference(rec['trace'], live['trace'])


def test_link_replay_loses_the_copies_the_sender_side_radio_loses():
    """The receiver's replay of the sender's stream against swarm_sim's Radio, which draws at
    the sender: the same copies arrive, the same are duplicated, bursts included."""
    R, seed = 4, 21
    p = RadioParams(drop_prob=0.2, ge_mean_bad_s=3.0, ge_mean_good_s=10.0, ge_loss_bad=0.9,
                    dup_prob=0.15)
    streams = Streams([np.random.default_rng(child_seed(seed, 0, RADIO, i)) for i in range(R)])
    radio = Radio(p, 1, R, streams)
    replay = [LinkReplay(seed, me, R, LinkParams(drop_prob=p.drop_prob,
                                                 ge_mean_good_s=p.ge_mean_good_s,
                                                 ge_mean_bad_s=p.ge_mean_bad_s,
                                                 ge_loss_bad=p.ge_loss_bad,
                                                 dup_prob=p.dup_prob))
              for me in range(R)]
    seq = np.zeros(R, dtype=int)
    rng = np.random.default_rng(0)
    n_lost = n_dup = 0
    for step in range(400):
        now = 0.5 * step
        senders = np.flatnonzero(rng.random(R) < 0.5)
        d = radio.broadcast(senders, np.ones(senders.size, dtype=np.int64), now,
                            np.zeros(R), np.zeros(R))
        got = {(int(s), int(r)): bool(u) for s, r, u in zip(d.senders, d.receivers,
                                                             d.duplicated)}
        for s in senders:
            seq[s] += 1
            for r in range(R):
                if r == s:
                    continue
                ok, dup = replay[r].fate(int(s), int(seq[s]), now)
                assert ok == ((int(s), r) in got), (step, s, r)
                if ok:
                    assert dup == got[(int(s), r)]
                n_lost += not ok
                n_dup += ok and dup
    assert n_lost > 100 and n_dup > 20


def test_theta_e_is_the_robots_in_the_batch_engine():
    """The gamma sensor thresholds at the robot's theta_e: 0.5 calls almost every sample
    vibrating, 3.0 almost none (the energies' bulk lies between), so the beliefs and the
    accuracy at f = 0.48 move apart."""
    base = _cfg('paper', 'none', theta_o=10**6)
    world = WorldConfig(sensor='gamma')

    def run(theta_e):
        cfg = dataclasses.replace(base, sensing=dataclasses.replace(base.sensing,
                                                                    theta_e=theta_e))
        recs = run_batch(cfg, 5, 6, world, t_end=120.0).records
        own = sum(r['robot_n_own'][0] for r in recs)
        return recs, own

    low, n = run(0.5)
    high, _ = run(3.0)
    alpha_low = np.mean([r['robot_alpha'] for r in low])
    alpha_high = np.mean([r['robot_alpha'] for r in high])
    assert n > 100
    assert alpha_low > 4 * alpha_high
    assert np.mean([r['accuracy'] for r in low]) != np.mean([r['accuracy'] for r in high])


def test_a_threshold_the_ideal_sensor_cannot_honour_is_an_error():
    cfg = _cfg('paper', 'none')
    bad = dataclasses.replace(cfg, sensing=dataclasses.replace(cfg.sensing, theta_e=500.0))
    with pytest.raises(ValueError, match='theta_e=500.0 is out of range for the ideal sensor'):
        run_batch(bad, 1, 1, WorldConfig(sensor='ideal'), t_end=10.0)


def test_accelerometer_with_sample_logging_over_many_trials_keeps_every_sample():
    """The resumed trials of a Python sensor model write into the shared logs (a fault
    corrupted memory here): 50 trials, every own sample logged once."""
    cfg = _cfg('paper', 'soft', theta_o=10)
    res = run_batch(cfg, 2, 50, WorldConfig(sensor='accelerometer'), t_end=60.0,
                    log_samples=True)
    for rec in res.records:
        assert len(rec['samples']['time']) == sum(rec['robot_n_own'])
