"""The virtual gateway over a real pseudo-terminal, read with pyserial as the bridge does."""

import os
import threading
import time

import pytest
import serial

from swarm_sim.core import gateway as G
from swarm_sim.core import protocol as P


def read_frames(port, seconds, dec, until=None):
    """Read from an open serial port for ``seconds`` (or until ``until(frames)``)."""
    out = []
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        data = port.read(port.in_waiting or 1)
        out += [d.frame for d in dec.feed(data) if d.frame is not None]
        if until is not None and until(out):
            break
    return out


def n_accel(robot_id, n):
    return lambda frames: sum(m.robot_id == robot_id for m in rx(frames, P.AccelMag)) >= n


def rx(frames, cls):
    return [f.message for f in frames if isinstance(f, P.RadioRx) and isinstance(f.message, cls)]


@pytest.fixture
def gateway():
    cmds = []
    lock = threading.Lock()

    def on_command(*a):
        with lock:
            cmds.append(a)

    sim = G.make_sim(2, G.StillSource(), on_command=on_command, seed=3,
                     idle_status_hz=5.0)
    gw = G.VirtualGateway(sim, record=True).start()
    gw.cmds = cmds
    yield gw
    gw.stop()
    assert gw.error is None


def test_status_stream_commands_and_wheel_over_the_pty(gateway):
    ep = P.BridgeEndpoint([1, 2])
    with serial.Serial(gateway.port, 1_000_000, timeout=0.05) as port:
        dec = P.FrameDecoder()
        first = read_frames(port, 1.1, dec)
        assert {m.robot_id for m in rx(first, P.Status)} == {1, 2}
        assert any(isinstance(f, P.GatewayStatus) for f in first)
        for i in (1, 2):
            port.write(P.encode_frame(ep.start(i, tof_hz=10)))
        port.write(P.encode_frame(ep.wheel(2, 0.03, 0.7, timeout_s=0.0)))
        port.write(b'\x00garbage\x00')                      # counted by the gateway, harmless
        both = lambda f: n_accel(1, 15)(f) and n_accel(2, 15)(f)  # noqa: E731
        more = read_frames(port, 3.0, dec, until=both)
    acc = rx(more, P.AccelMag)
    assert {m.robot_id for m in acc} == {1, 2}
    per_robot = {i: [m.seq for m in acc if m.robot_id == i] for i in (1, 2)}
    for seqs in per_robot.values():
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs))) and len(seqs) >= 15
    assert rx(more, P.Tof)
    assert (2, pytest.approx(0.03), pytest.approx(0.7)) in [(c[0], c[2], c[3])
                                                            for c in gateway.cmds]
    assert gateway.sim.counters.serial_bad == 1
    assert dec.stats.frames_bad == 0


def test_unplug_then_replug_at_the_same_path(gateway):
    ep = P.BridgeEndpoint([1, 2])
    port = serial.Serial(gateway.port, timeout=0.05)
    port.write(P.encode_frame(ep.start(1)))
    dec = P.FrameDecoder()
    before = read_frames(port, 2.0, dec, until=n_accel(1, 10))
    assert rx(before, P.AccelMag)
    gateway.unplug()
    assert not os.path.exists(gateway.port)
    with pytest.raises(serial.SerialException):
        t_end = time.monotonic() + 2.0
        while time.monotonic() < t_end:
            port.read(64)
    port.close()
    time.sleep(0.3)                                         # robots keep sending meanwhile
    gateway.replug()
    with serial.Serial(gateway.port, timeout=0.05) as port2:
        dec2 = P.FrameDecoder()
        after = read_frames(port2, 2.0, dec2, until=n_accel(1, 5))
    a0, a1 = rx(before, P.AccelMag), rx(after, P.AccelMag)
    assert a1, 'the robot kept streaming: frames arrive after the replug'
    gap = a1[0].seq - a0[-1].seq
    assert gap > 5                                          # ~0.3 s of packets went nowhere
    assert dec2.stats.frames_bad <= 1                       # at most a partial first chunk
    # everything the gateway wrote while plugged in reached us, except what was still in the
    # pty when it vanished
    dropped = [t for t, _, _ in gateway.dropped]
    assert dropped and min(dropped) > max(t for t, _, f in gateway.written
                                          if f in before) - 1e-9
