"""The simulated arena as the virtual robots' sensors and motors (core.gateway.WorldSource), in
the discrete-event radio (no I/O): the World sim_node steps, seen through the protocol."""

import math

import numpy as np
import pytest

from swarm_sim.core import gateway as G
from swarm_sim.core import protocol as P
from swarm_sim.core.live import LiveSim
from swarm_sim.core.world import WorldConfig

RATE = 350.0
LSB = 9.80665 / 16384          # m/s^2 per count at +-2 g (MPU6050 datasheet)


def live(n=3, fill=0.48, model='ideal', chunk=0.05):
    return LiveSim(WorldConfig(n_robots=n, fill=fill), accel_model=model, accel_chunk_s=chunk)


def test_samples_are_the_worlds_samples_of_the_same_seed():
    """Asked at the World's sample times, the source returns exactly the samples a LiveSim of
    the same seed, stepped as sim_node steps it, synthesises (the noisy model, so the streams
    must line up draw by draw), and the ToF of the World's poses."""
    src = G.WorldSource(live(model='accelerometer'), seed=7)
    ref = live(model='accelerometer')
    ref.reset(7)
    chunks = []
    while ref.time < 1.0 - 1e-9:
        out = ref.step(np.zeros((3, 2)))
        if out.accel is not None:
            chunks.append(out.accel)
    want = {k: np.concatenate([getattr(c, k) for c in chunks], axis=1) for k in ('ax', 'ay', 'az')}
    assert want['az'].shape == (3, 350)
    got = np.zeros((3, 3, 349))
    for j in range(349):
        for i in range(3):
            got[:, i, j] = src(i + 1, j / RATE).accel_mps2
    for k, name in enumerate(('ax', 'ay', 'az')):
        np.testing.assert_array_equal(got[k], want[name][:, :349])
    assert np.std(got[2]) > 0.0                                 # noisy: a real comparison
    tof = np.array([src(i + 1, 349 / RATE).tof_m for i in range(3)])
    np.testing.assert_array_equal(tof, ref.world.tof() / 1000.0)  # nobody moved


def test_commands_drive_the_world_as_sim_node_steps_it():
    src = G.WorldSource(live(), seed=3)
    ref = live()
    ref.reset(3)
    x0 = ref.world.poses.copy()
    src.on_command(1, 0.0, 0.05, 0.3)
    src.on_command(2, 0.0, 0.0, -1.0)
    src.advance(2.0)
    src.on_command(1, 2.0, 0.0, 0.0)
    src.advance(3.0)
    cmd = np.zeros((3, 2))
    cmd[0], cmd[1] = (0.05, 0.3), (0.0, -1.0)
    for _ in range(40):
        ref.step(cmd)
    cmd[0] = 0.0
    for _ in range(20):
        ref.step(cmd)
    assert src.steps == 60 and src.time == pytest.approx(3.0)
    np.testing.assert_array_equal(src.live.world.poses, ref.world.poses)
    moved = np.hypot(*(ref.world.poses[:, :2] - x0[:, :2]).T)
    # robot 1 drove 2 s at 5 cm/s (motor offsets and walls aside: between 1 and 11 cm);
    # robot 2 turned on the spot (its motor offsets make it drift by a few mm at most),
    # robot 3 stood still
    assert 0.01 < moved[0] < 0.11 and moved[1] < 0.005 and moved[2] == 0.0
    assert abs(ref.world.poses[1, 2] - x0[1, 2]) > 0.5
    with pytest.raises(ValueError, match='robot_id=4 is out of range'):
        src(4, 3.0)


def _closed_form_counts():
    """Magnitude counts of the ideal vibrating tile: |g + 20 sin(2 pi 90 t)| at t = j / 350,
    quantised and clipped at the +-2 g full scale; 90 / 350 = 9 / 35, so 35 phases."""
    t = np.arange(35) / RATE
    az = 9.80665 + 20.0 * np.sin(2 * np.pi * 90.0 * t)
    return {min(32767, abs(int(round(a / LSB)))) for a in az}


@pytest.mark.parametrize('fill', [0.0, 1.0])
def test_the_radio_carries_the_worlds_accelerometer(fill):
    src = G.WorldSource(live(n=2, fill=fill), seed=5)
    sim = G.make_sim(2, src, src.on_command, seed=5)
    ep = P.BridgeEndpoint([1, 2])
    for i in (1, 2):
        sim.from_pc(ep.start(i, P.ACCEL_MAG, P.GATE_ALWAYS, tof_hz=10), 0.0)
    mags = [m for _, f in sim.advance(2.0) if isinstance(f, P.RadioRx)
            and isinstance(f.message, P.AccelMag) for m in f.message.mag]
    assert len(mags) > 2 * 650
    if fill == 0.0:
        assert set(mags) == {16384}                     # 1 g exactly, nothing vibrates
    else:
        want = _closed_form_counts()
        assert set(mags) == want and 32767 in want       # every phase, clipped at +2 g


def test_wheel_commands_and_the_dead_man_reach_the_world():
    src = G.WorldSource(live(n=2), seed=9)
    sim = G.make_sim(2, src, src.on_command, seed=9)
    ep = P.BridgeEndpoint([1, 2])
    x0 = src.live.world.poses.copy()
    for i in (1, 2):
        sim.from_pc(ep.start(i), 0.0)
    sim.advance(0.5)
    sim.from_pc(ep.wheel(1, 0.05, 0.0, timeout_s=0.0), 0.5)      # until told otherwise
    sim.from_pc(ep.wheel(2, 0.05, 0.0, timeout_s=0.2), 0.5)      # dead man after 0.2 s
    sim.advance(2.5)
    d = np.hypot(*(src.live.world.poses[:, :2] - x0[:, :2]).T)
    # robot 1: ~2 s at 5 cm/s; robot 2: 0.2 s (+ one ACK wait and one step) at 5 cm/s
    assert 0.05 < d[0] < 0.12
    assert 0.005 < d[1] < 0.05 * (0.2 + 0.05 + 0.1) * 1.2
    assert src.commands_received == 3                  # 1 go, 2 go, 2 stopped by itself
    np.testing.assert_array_equal(src.commands, [[0.05, 0.0], [0.0, 0.0]])


def test_time_scale_runs_the_gateway_faster_than_its_clock():
    now = [100.0]
    sim = G.make_sim(1, G.StillSource(), seed=1)
    with G.VirtualGateway(sim, clock=lambda: now[0], time_scale=2.5) as gw:
        now[0] = 104.0
        assert gw.sim_time() == pytest.approx(10.0)
        assert gw.t0 == 100.0
    with pytest.raises(ValueError, match=r'time_scale=0 is out of range: must be in \[0.01'):
        G.VirtualGateway(sim, time_scale=0)
    with pytest.raises(ValueError, match='history_s=0 is out of range'):
        G.WorldSource(live(), seed=0, history_s=0)
    assert math.isfinite(gw.sim_time())
