"""Virtual robots and the discrete-event radio (no I/O): what reaches the PC and the robots."""

import math

import numpy as np
import pytest

from swarm_sim.core import gateway as G
from swarm_sim.core import protocol as P

G0 = 16384          # counts of 1 g at +-2 g full scale (MPU6050 datasheet)


def run(sim, t, pc=()):
    """Send ``pc`` frames at time 0, then advance to ``t``; return the emitted frames."""
    for f in pc:
        sim.from_pc(f, 0.0)
    return sim.advance(t)


def msgs(out, cls, robot_id=None):
    return [f.message for _, f in out if isinstance(f, P.RadioRx)
            and isinstance(f.message, cls) and robot_id in (None, f.message.robot_id)]


def one_robot(source=None, on_command=None, **kw):
    robot = G.VirtualRobot(G.VirtualRobotParams(1, **kw), source or G.StillSource(), on_command)
    return G.RadioSim([robot]), robot


def test_idle_robot_sends_status_only():
    sim, _ = one_robot(idle_status_hz=1.0)
    out = run(sim, 3.5)
    st = msgs(out, P.Status)
    assert [s.seq for s in st] == [0, 1, 2, 3]              # t = 0, 1, 2, 3 s at 1 Hz
    assert all(s.state == P.STATE_IDLE for s in st)
    assert len(out) == 4 + 3                                # + gateway status at 1, 2, 3 s
    assert not msgs(out, P.AccelMag)


def test_magnitude_stream_is_contiguous_and_exact_for_gravity():
    sim, robot = one_robot(boot_ticks=65530)                # the 16-bit tick wraps at once
    ep = P.BridgeEndpoint([1])
    out = run(sim, 2.0, [ep.start(1, tof_hz=10)])
    acc = msgs(out, P.AccelMag)
    # 350 Hz from about t = 0 for 2 s: 700 samples = 53 full packets of 13
    assert 52 <= len(acc) <= 54
    assert [a.seq for a in acc] == list(range(len(acc)))
    assert all(a.n == 13 and set(a.mag) == {G0} for a in acc)
    ticks = [a.tick for a in acc]
    assert all((b - a) % 65536 == 13 for a, b in zip(ticks, ticks[1:]))
    assert len(msgs(out, P.Tof)) in (20, 21)                 # 10 Hz for 2 s
    assert msgs(out, P.Tof)[0].range_mm == (500, P.TOF_NO_TARGET, 800)


def test_xyz_stream_carries_the_axes():
    sim, _ = one_robot()
    out = run(sim, 0.5, [P.BridgeEndpoint([1]).start(1, P.ACCEL_XYZ)])
    acc = msgs(out, P.AccelXyz)
    assert 42 <= len(acc) <= 44                              # 175 samples / 4 per packet
    assert all(a.xyz == (0, 0, G0) * 4 for a in acc)


def test_decoded_samples_match_the_source_at_their_true_times():
    """The PC's stamps and values, against the source evaluated at the robot's true tick times
    (robot clock 80 ppm fast, booted long ago)."""
    def source(i, t):
        return G.SensorSample((1.5 * math.sin(2 * math.pi * 7 * t), 0.3,
                               9.8 + 2.0 * math.sin(2 * math.pi * 110 * t)), (0.2, 0.3, 0.4))

    sim, robot = one_robot(source, clock_ppm=80.0, boot_ticks=123456)
    ep = P.BridgeEndpoint([1])
    out = run(sim, 3.0, [ep.start(1)])
    worst_t = worst_a = 0.0
    n = 0
    for t, f in out:
        events = [e for e in ep.on_frame(f, t) if isinstance(e, P.AccelEvent)]
        if not events or t < 1.0:          # the clock estimate converges within the first second
            continue
        n += 1
        e = events[0]
        k = P.unwrap(f.message.tick, robot.tick_at(t))     # the packet's own first tick
        worst_t = max(worst_t, abs(e.t_first - robot.tick_time(k)))
        for j, a in enumerate(e.az):
            ax, ay, az = source(1, robot.tick_time(k + j)).accel_mps2
            worst_a = max(worst_a, abs(a - math.sqrt(ax * ax + ay * ay + az * az)))
    assert n > 50
    assert worst_t < 0.5e-3                 # stamps within 0.5 ms (idle channel: no queueing)
    assert worst_a < 1.5 * P.ACCEL_LSB_MPS2  # quantisation: <= 0.5 LSB per axis + rounding


def test_wheel_commands_latest_wins_and_deadman():
    got = []
    sim, _ = one_robot(on_command=lambda *a: got.append(a))
    ep = P.BridgeEndpoint([1])
    sim.from_pc(ep.start(1), 0.0)
    for v in (0.01, 0.02, 0.03):           # queued before the robot's next uplink
        sim.from_pc(ep.wheel(1, v, -0.5, timeout_s=0.25), 0.0)
    sim.advance(1.0)
    assert [(g[2], g[3]) for g in got] == [(pytest.approx(0.03), pytest.approx(-0.5)),
                                          (0.0, 0.0)]
    t_cmd, t_stop = got[0][1], got[1][1]
    assert t_stop - t_cmd == pytest.approx(0.25)            # the dead-man timeout
    assert sim.counters.tx_dropped == 2                     # two superseded commands


def test_gate_stopped_streams_only_while_stopped():
    sim, robot = one_robot()
    ep = P.BridgeEndpoint([1])
    sim.from_pc(ep.start(1, accel_gate=P.GATE_STOPPED), 0.0)
    sim.from_pc(ep.wheel(1, 0.05, 0.0, timeout_s=0.0), 0.0)
    out = sim.advance(1.0)
    moving = msgs(out, P.AccelMag)
    assert len(moving) <= 1                                 # at most a flush from before
    sim.from_pc(ep.wheel(1, 0.0, 0.0, timeout_s=0.0), 1.0)
    out = sim.advance(1.6)
    stopped = msgs(out, P.AccelMag)
    assert len(stopped) >= 10                               # ~0.55 s of samples
    sim.from_pc(ep.wheel(1, 0.05, 0.0, timeout_s=0.0), 1.6)
    out = sim.advance(2.5)
    after = msgs(out, P.AccelMag)
    assert len(after) <= 2 and (not after or after[-1].n <= 13)
    assert not robot.streaming


def test_ping_answered_with_hold_time_and_rtt_bounds():
    sim, robot = one_robot()
    ep = P.BridgeEndpoint([1])
    sim.from_pc(ep.start(1), 0.0)
    sim.advance(0.5)
    rtts = []
    for k in range(10):
        t = 0.5 + 0.1 * k
        sim.from_pc(ep.ping(1, t), t)
        for tt, f in sim.advance(t + 0.1):
            ep.on_frame(f, tt)
        rtts.append(ep.links[1].rtt_s[-1])
    # the ping waits for the robot's next uplink (every 1/27 s or sooner), then both legs take
    # at least one transaction each
    lo = P.transaction_time_s(8, 0) + P.transaction_time_s(16, 8)
    assert all(lo - 1e-6 <= r <= 13 / 350 + 0.01 for r in rtts)
    assert len(ep.links[1].rtt_s) == 10


def test_loss_model_matches_binomial_and_is_counted_by_the_endpoint():
    p, retries = 0.3, 1
    sim = G.make_sim(5, G.StillSource(), channel=G.ChannelParams(loss=p, retries=retries),
                     seed=7)
    ep = P.BridgeEndpoint(range(1, 6))
    out = run(sim, 10.0, [ep.start(i) for i in range(1, 6)])
    for t, f in out:
        ep.on_frame(f, t)
    sent = sim.counters.rx_packets + sim.counters.lost_packets
    frac = sim.counters.lost_packets / sent
    q = p ** (retries + 1)                                  # both attempts lost
    assert abs(frac - q) < 4 * math.sqrt(q * (1 - q) / sent)
    lost_seen = sum(link.lost for link in ep.links.values())
    # gaps are seen for every loss except those after the last packet received of a stream
    assert lost_seen <= sim.counters.lost_packets <= lost_seen + 5 * 3


def test_same_seed_same_bytes():
    def frames(seed):
        src = G.SyntheticSource({i: np.random.default_rng(seed * 10 + i) for i in (1, 2, 3)},
                                vibrating=lambda i, t: i == 2)
        sim = G.make_sim(3, src, channel=G.ChannelParams(loss=0.2), seed=seed)
        ep = P.BridgeEndpoint([1, 2, 3])
        return [(t, P.encode_frame(f)) for t, f in run(sim, 2.0, [ep.start(i) for i in (1, 2, 3)])]

    a, b, c = frames(4), frames(4), frames(5)
    assert a == b and a != c


def test_synthetic_vibration_energy_separates_robots():
    """Robot 2 vibrates (3 m/s^2 at 120 Hz), robot 1 does not: the RMS of the received
    magnitudes minus their mean is ~3/sqrt(2) vs ~noise."""
    gens = {i: np.random.default_rng(i) for i in (1, 2)}
    src = G.SyntheticSource(gens, vibrating=lambda i, t: i == 2, noise_mps2=0.05)
    sim = G.make_sim(2, src, seed=1)
    ep = P.BridgeEndpoint([1, 2])
    out = run(sim, 2.0, [ep.start(i) for i in (1, 2)])
    mags = {1: [], 2: []}
    for t, f in out:
        for e in ep.on_frame(f, t):
            if isinstance(e, P.AccelEvent):
                mags[e.robot_id].extend(e.az)
    rms = {i: float(np.std(v)) for i, v in mags.items()}
    assert rms[2] == pytest.approx(3.0 / math.sqrt(2), rel=0.05)
    assert rms[1] < 0.1


def test_stop_halts_and_status_reports_idle():
    got = []
    sim, robot = one_robot(on_command=lambda *a: got.append(a))
    ep = P.BridgeEndpoint([1])
    sim.from_pc(ep.start(1, status_hz=5), 0.0)
    sim.from_pc(ep.wheel(1, 0.04, 0.0, timeout_s=0.0), 0.0)
    sim.advance(0.5)
    sim.from_pc(ep.stop(1), 0.5)
    out = sim.advance(3.0)
    assert got[-1][2:] == (0.0, 0.0) and not robot.running
    late = [m for m in msgs(out, P.Status)][-2:]
    assert all(s.state == P.STATE_IDLE for s in late)
    t_last_acc = max(t for t, f in out if isinstance(f, P.RadioRx)
                     and isinstance(f.message, P.AccelMag))
    assert t_last_acc < 0.7


def test_parameter_validation_messages():
    with pytest.raises(ValueError, match=r'loss=1.5 is out of range: must be in \[0, 1\]'):
        G.ChannelParams(loss=1.5)
    with pytest.raises(ValueError, match=r'clock_ppm=5000 is out of range'):
        G.VirtualRobotParams(1, clock_ppm=5000)
    with pytest.raises(ValueError, match='rng is required'):
        G.RadioSim([], G.ChannelParams(loss=0.1))
