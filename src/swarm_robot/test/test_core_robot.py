"""core.robot.Robot: a robot fed from asynchronous inputs (the node's ROS-free half)."""

import math

import numpy as np
import pytest

from swarm_robot.core.params import preset
from swarm_robot.core.robot import LinkParams, LinkReplay, Robot
from swarm_robot.core.vibration import magnitude, rms_energy

CFG = preset('paper')
DT = 0.05
M = CFG.sensing.window_n


def robot(**kw):
    kw.setdefault('n_robots', 3)
    return Robot(1, CFG, seed=4, **kw)


def free_tof(r, now):
    for i in range(3):
        r.on_tof(i, 0.9, 1.0, now)


def test_tof_is_latched_with_its_stamp_and_out_of_range_is_nothing_seen():
    r = robot()
    assert r.on_tof(0, 0.04, 1.0, 2.0) and r.tof_mm[0, 0] == pytest.approx(40.0)
    assert r.on_tof(1, 1.5, 1.0, 2.0) and r.tof_mm[0, 1] == math.inf
    assert r.tof_stamp[0] == 2.0
    for bad in ((3, 0.5), (0, math.nan), (0, -0.1)):
        assert not r.on_tof(bad[0], bad[1], 1.0, 2.0)
    assert r.counters.malformed_inputs == 3


def test_opinions_from_outside_the_trial_or_malformed_are_counted_and_dropped():
    r = robot()
    assert not r.on_opinion(1, 1, 1, 0.0)            # its own: ignored, not malformed
    assert r.counters.malformed_inputs == 0
    for sender, seq, value, stamp in ((4, 1, 1, 0.0), (0, 1, 1, 0.0), (2, 0, 1, 0.0),
                                      (2, 1, 2, 0.0), (2, 1, 1, math.nan)):
        assert not r.on_opinion(sender, seq, value, stamp)
    assert r.counters.malformed_inputs == 5
    assert r.on_opinion(2, 1, 1, 0.0)
    assert not r.on_opinion(2, 1, 1, 0.0)             # the same seq again
    assert r.counters.msgs_duplicate == 1 and r.heard(2) == 1 and r.heard(3) == 0


def test_an_opinion_is_integrated_at_the_first_step_after_it_was_sent():
    r = robot()
    free_tof(r, 0.0)
    r.on_opinion(2, 1, 1, 0.0)
    r.step(0.0, DT)                                   # sent at this step: not yet
    assert r.counters.msgs_received == 0 and r.state.alpha[0] == 1.0
    free_tof(r, DT)
    r.step(DT, DT)
    assert r.counters.msgs_received == 1 and r.state.alpha[0] == 2.0
    # the paper preset: p waits for the robot's own next sample
    assert r.state.p[0] == 0.5


def test_a_window_is_requested_when_a_pause_starts_and_sensed_when_it_is_over():
    r = robot()
    req = None
    k = 0
    while req is None:
        free_tof(r, k * DT)
        req = r.step(k * DT, DT).sample_request
        k += 1
    assert req.seq == 1 and r.windows_requested == 1
    # a vibrating window: the robot's own detector finds E far above theta_e
    t = np.arange(M) / 350.0
    az = (9.81 + 20.0 * np.sin(2 * np.pi * 90.0 * t)).astype(np.float32)
    assert not r.on_window(2, np.zeros(M), np.zeros(M), az)   # never asked for
    assert r.on_window(1, np.zeros(M), np.zeros(M), az)
    e = float(rms_energy(magnitude(np.zeros(M), np.zeros(M), az)[None, :], CFG.sensing)[0])
    sensed = []
    for _ in range(20):
        free_tof(r, k * DT)
        assert r.ready(k * DT, {})
        res = r.step(k * DT, DT)
        k += 1
        if not math.isnan(res.energy):
            sensed.append(res)
    assert len(sensed) == 1 and sensed[0].energy == e and sensed[0].opinion is not None
    assert r.state.n_own[0] == 1 and r.state.alpha[0] == 2.0


def test_ready_waits_for_the_steps_tof_its_window_and_every_listed_opinion():
    r = robot()
    assert not r.ready(0.0, {})                       # no ToF of t = 0 yet
    free_tof(r, 0.0)
    assert r.ready(0.0, {})
    assert not r.ready(0.0, {2: 1})                   # robot 2 sent one we have not heard
    r.on_opinion(2, 1, 0, -DT)
    assert r.ready(0.0, {2: 1, 1: 7})                 # its own count is not waited for


def test_a_window_that_never_comes_is_missed_after_window_wait_s():
    r = robot(window_wait_s=0.2)
    k = 0
    while r.windows_requested == 0:
        free_tof(r, k * DT)
        r.step(k * DT, DT)
        k += 1
    for _ in range(40):
        free_tof(r, k * DT)
        r.step(k * DT, DT)
        k += 1
    assert r.counters.samples_missed == 1 and r.state.n_own[0] == 0


def test_stream_mode_cuts_the_window_from_the_accelerometer_stream():
    r = robot(sample_source='stream')
    k = 0
    sent = 0
    t = np.arange(100000) / 350.0
    az = (9.81 + 20.0 * np.sin(2 * np.pi * 90.0 * t)).astype(np.float32)
    while r.state.n_own[0] == 0 and k < 400:
        now = k * DT
        upto = int(math.floor(now * 350.0 + 1e-9))
        if upto > sent:
            r.on_accel(sent / 350.0, 350.0, np.zeros(upto - sent), np.zeros(upto - sent),
                       az[sent:upto], seq=k)
            sent = upto
        free_tof(r, now)
        r.step(now, DT)
        k += 1
    assert r.state.n_own[0] == 1 and r.state.alpha[0] == 2.0  # the vibration was seen
    assert r.counters.accel_chunks_lost == 0
    assert not r.on_accel(0.0, 350.0, np.zeros(3), np.zeros(3), np.zeros(3))  # out of order
    assert not r.on_accel(1e3, 0.0, np.zeros(3), np.zeros(3), np.zeros(3))    # bad rate


def test_link_replay_rejects_what_it_cannot_be():
    with pytest.raises(ValueError, match='range_m'):
        LinkParams(range_m=2.0)
    with pytest.raises(ValueError, match='drop_prob'):
        LinkParams(drop_prob=1.5)
    lr = LinkReplay(1, 0, 3, LinkParams(drop_prob=0.5))
    lr.fate(1, 3, 0.0)
    with pytest.raises(ValueError, match='already decided'):
        lr.fate(1, 2, 0.0)
    with pytest.raises(ValueError, match='not another robot'):
        lr.fate(0, 1, 0.0)
    # a lossless link decides nothing and draws nothing
    assert LinkReplay(1, 0, 3, LinkParams()).fate(2, 10, 0.0) == (True, False)


def test_loss_one_means_no_message_arrives():
    r = Robot(1, CFG, seed=2, n_robots=2, link=LinkParams(drop_prob=1.0))
    for k in range(30):
        free_tof(r, k * DT)
        r.on_opinion(2, k + 1, 1, (k - 1) * DT)
        r.step(k * DT, DT)
    assert r.counters.msgs_received == 0 and r.counters.msgs_dropped == 30
