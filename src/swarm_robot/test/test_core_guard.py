"""Input checks of the ROS-free core: forged, replayed or impossible inputs are rejected by
reason and cannot poison what comes after them (docs/reliability.md)."""

import math

import numpy as np
import pytest

from swarm_robot.core.guard import ClockGuard, state_problem
from swarm_robot.core.params import preset
from swarm_robot.core.receive import SeqFilter
from swarm_robot.core.robot import MAX_SEQ_JUMP, Robot

FORGED = 2 ** 32 - 1


def test_one_forged_seq_does_not_make_the_real_stream_stale():
    f = SeqFilter(1, 3, max_ahead=MAX_SEQ_JUMP)
    assert f.accept([0, 0], [1, 1], [1, 2]).tolist() == [True, True]
    assert not f.accept([0], [1], [FORGED])[0]
    assert f.n_jumps[0] == 1
    # every real message after it is taken, duplicates still caught
    assert f.accept([0, 0, 0], [1, 1, 1], [3, 4, 4]).tolist() == [True, True, False]
    assert f.n_duplicates[0] == 1 and f.n_stale[0] == 0


def test_a_forged_first_message_does_not_anchor_the_sender():
    # the forged seq arrives before any real message of the sender (seen in a live trial)
    f = SeqFilter(1, 3, max_ahead=MAX_SEQ_JUMP)
    assert not f.accept([0], [2], [FORGED])[0]
    assert f.accept([0, 0], [2, 2], [1, 2]).all()


def test_without_a_bound_the_forged_seq_poisons_the_sender():
    # the unbounded filter (the batch engine's ideal stream) shows what the bound prevents
    f = SeqFilter(1, 3)
    f.accept([0], [1], [1])
    f.accept([0], [1], [FORGED])
    assert not f.accept([0], [1], [2])[0]


def test_a_run_of_consistent_jumps_resyncs_and_a_replay_never_goes_back():
    f = SeqFilter(1, 2, max_ahead=10, resync_after=3)
    assert f.accept([0] * 5, [1] * 5, [1, 2, 3, 4, 5]).all()
    # a sender whose 100 messages were all lost: the third in a row re-anchors it
    assert f.accept([0] * 4, [1] * 4, [106, 107, 108, 109]).tolist() == [False, False, True,
                                                                         True]
    assert f.n_resyncs[0] == 1 and f.n_jumps[0] == 2
    # replaying three (or any number of) captured old messages: stale, never a resync back
    assert not f.accept([0] * 5, [1] * 5, [1, 2, 3, 4, 5]).any()
    assert f.n_resyncs[0] == 1
    # jumps that do not follow one another never resync
    g = SeqFilter(1, 2, max_ahead=10, resync_after=3)
    g.accept([0], [1], [1])
    assert not g.accept([0] * 4, [1] * 4, [500, 900, 10_000, FORGED]).any()
    assert g.accept([0], [1], [2])[0]


def test_clock_guard_ignores_one_forged_time_and_replays():
    g = ClockGuard(max_jump_s=30.0, resync_after=3)
    assert g.accept(0.05) is None and g.accept(0.10) is None
    assert g.accept(100000.0) == 'clock_jump'
    assert g.accept(0.15) is None and g.time == 0.15
    assert g.accept(0.05) == 'clock_back'
    assert g.accept(math.nan) == 'clock_not_finite'
    # a reader that was stopped while the clock ran on takes the time after three messages
    assert [g.accept(t) for t in (200.0, 200.05, 200.1)] == ['clock_jump', 'clock_jump', None]
    assert g.time == 200.1


def _robot(strategy='soft', source='request'):
    cfg = preset('paper')
    cfg = type(cfg)(**{**cfg.__dict__, 'strategy': type(cfg.strategy)(
        **{**cfg.strategy.__dict__, 'strategy': strategy})})
    return Robot(1, cfg, seed=0, n_robots=5, sample_source=source), cfg


def _window(cfg, value=9.81):
    m = cfg.sensing.window_n
    return np.zeros(m), np.zeros(m), np.full(m, value)


def test_a_window_is_taken_only_for_the_open_request_and_as_the_imu_makes_it():
    r, cfg = _robot()
    rate = cfg.sensing.rate_hz
    assert not r.on_window(1, *_window(cfg), rate_hz=rate)        # nothing asked for yet
    r._req_seq = 1
    ax, ay, az = _window(cfg)
    assert not r.on_window(1, ax[:-1], ay, az, rate_hz=rate)
    assert not r.on_window(1, [], [], [], rate_hz=rate)
    assert not r.on_window(1, *_window(cfg), rate_hz=1e-30)
    assert not r.on_window(1, *_window(cfg, 1e6), rate_hz=rate)
    assert not r.on_window(1, [], [], [], energy=-1.0, rate_hz=rate)
    assert not r.on_window(1, [], [], [], energy=math.inf, rate_hz=rate)
    assert r.on_window(1, *_window(cfg), rate_hz=rate)
    assert not r.on_window(1, *_window(cfg), rate_hz=rate)        # once
    assert dict(r.counters.rejections.items()) == {
        'window_seq': 2, 'window_length': 2, 'window_rate': 1, 'window_values': 1,
        'window_energy': 2}
    assert r.counters.malformed_inputs == 8


def test_a_forged_chunk_does_not_blind_the_robot_or_fake_its_losses():
    r, cfg = _robot(source='stream')
    rate = cfg.sensing.rate_hz
    n = 35
    chunk = (np.zeros(n), np.zeros(n), np.full(n, 9.81))
    assert r.on_accel(0.0, rate, *chunk, seq=1, now=0.1)
    # the attacks: a chunk stamped 1e6 s, one at 1e-30 Hz, one with seq 2^32 - 1
    assert not r.on_accel(1e6, rate, *chunk, seq=2, now=0.15)
    assert not r.on_accel(0.1, 1e-30, *chunk, seq=2, now=0.15)
    assert not r.on_accel(0.1, rate, *chunk, seq=FORGED, now=0.15)
    # every genuine chunk after them is taken, and nothing was lost
    for k in range(2, 12):
        assert r.on_accel((k - 1) * 0.1, rate, *chunk, seq=k, now=(k - 1) * 0.1 + 0.05)
    assert r.counters.accel_chunks_lost == 0
    assert dict(r.counters.rejections.items()) == {'chunk_stamp': 1, 'chunk_rate': 1,
                                                   'chunk_seq': 1}
    # a real gap is still counted
    assert r.on_accel(1.3, rate, *chunk, seq=14, now=1.35)
    assert r.counters.accel_chunks_lost == 2


@pytest.mark.parametrize('strategy,kinds', [('none', {0}), ('positive', {0, 1}),
                                            ('soft', {2})])
def test_opinions_only_from_the_roster_of_the_strategys_kind(strategy, kinds):
    r, _ = _robot(strategy)
    seq = 0
    for kind in range(4):
        seq += 1
        assert r.on_opinion(2, seq, 1, 0.0, kind=kind, now=0.05) == (kind in kinds)
    assert not r.on_opinion(1000, 1, 1, 0.0, kind=min(kinds), now=0.05)
    assert not r.on_opinion(2, seq + 1, 7, 0.0, kind=min(kinds), now=0.05)
    assert not r.on_opinion(2, seq + 1, 1, 50.0, kind=min(kinds), now=0.05)   # from the future
    assert not r.on_opinion(2, FORGED, 1, 0.0, kind=min(kinds), now=0.05)
    assert r.on_opinion(2, seq + 1, 1, 0.0, kind=min(kinds), now=0.05)
    got = dict(r.counters.rejections.items())
    assert got == {'opinion_kind': 4 - len(kinds), 'opinion_sender': 1, 'opinion_value': 1,
                   'opinion_stamp': 1, 'opinion_seq_jump': 1}


def _state(**kw):
    s = {'stamp': 10.0, 'alpha': 3.0, 'beta': 5.0, 'belief': 0.77, 'decision': -1,
         'decision_time': math.nan, 'belief_at_decision': math.nan, 'own_observations': 6,
         'own_positive': 2, 'msgs_sent': 6, 'msgs_received': 0, 'msgs_dropped': 0,
         'msgs_duplicate': 0, 'malformed_inputs': 0, 'samples_missed': 0,
         'accel_chunks_lost': 0, 'decision_changes': 0}
    s.update(kw)
    return s


def test_state_problem_names_what_cannot_be_true():
    ok = _state()
    assert state_problem(ok, None, 10.0) is None
    assert state_problem(_state(stamp=100.0), None, 10.0) == 'state_stamp'
    assert state_problem(_state(belief=1.5), None, 10.0) == 'state_values'
    assert state_problem(_state(alpha=-1.0), None, 10.0) == 'state_values'
    assert state_problem(_state(decision=3), None, 10.0) == 'state_decision'
    assert state_problem(_state(decision=1), None, 10.0) == 'state_decision'   # no time
    assert state_problem(_state(decision=1, decision_time=9.0, belief_at_decision=0.01),
                         ok, 10.5) is None
    assert state_problem(_state(stamp=9.0), ok, 10.0) == 'state_order'
    assert state_problem(_state(stamp=11.0, own_observations=2), ok, 11.0) == 'state_counters'
