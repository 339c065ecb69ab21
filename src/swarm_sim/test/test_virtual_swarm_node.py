"""virtual_swarm and radio_bridge's trial clock, in process on a private rclpy Context (and
virtual_swarm's main() in its own process, unplugged and replugged by signals)."""

import os
import signal
import subprocess
import sys
import threading
import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
import serial

from swarm_msgs.msg import AccelChunk, Arena
from swarm_robot import qos
from swarm_sim.core import protocol as P
from swarm_sim.radio_bridge import RadioBridge
from swarm_sim.virtual_swarm import VirtualSwarm

pytestmark = pytest.mark.ros
HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.path.abspath(os.path.join(HERE, '..', '..'))


def domain() -> int:
    return 1 + int.from_bytes(os.urandom(1), 'little') % 101


@pytest.fixture
def ctx():
    c = Context()
    rclpy.init(context=c, domain_id=domain())
    yield c
    rclpy.try_shutdown(context=c)


def spin_until(ex, cond, timeout):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.02)
        if cond():
            return True
    return False


def test_virtual_swarm_serves_the_protocol_and_unplugs_on_request(ctx, tmp_path):
    link = str(tmp_path / 'ttyV')
    node = VirtualSwarm(context=ctx, parameter_overrides=[
        Parameter('pty_link', value=link), Parameter('n_robots', value=2),
        Parameter('seed', value=4), Parameter('fill', value=0.0),
        Parameter('use_sim_time', value=True)])          # ignored: the World keeps its time
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        assert node.get_parameter('use_sim_time').value is False
        assert os.path.realpath(link).startswith('/dev/pts/')
        ep = P.BridgeEndpoint([1, 2])
        dec = P.FrameDecoder()
        with serial.Serial(link, 1_000_000, timeout=0.05) as port:
            for i in (1, 2):
                port.write(P.encode_frame(ep.start(i, tof_hz=10)))
            got = []
            t_end = time.monotonic() + 5.0
            while time.monotonic() < t_end and len(got) < 40:
                ex.spin_once(timeout_sec=0.0)
                for d in dec.feed(port.read(port.in_waiting or 1)):
                    if d.frame is not None:
                        got += [e for e in ep.on_frame(d.frame, time.monotonic())
                                if isinstance(e, P.AccelEvent)]
        assert len(got) >= 40 and {e.robot_id for e in got} == {1, 2}
        # nothing vibrates (fill 0): |a| = 1 g exactly, in counts of the MPU6050
        assert all(list(e.az) == pytest.approx([9.80665] * e.az.size, abs=1e-5) for e in got)

        node.request_plugged(False)                       # what SIGUSR1 does
        assert spin_until(ex, lambda: not os.path.lexists(link), 3.0)
        assert node.get_parameter('plugged').value is False   # kept in step with the request
        assert node.set_parameters([Parameter('plugged', value=True)])[0].successful
        assert spin_until(ex, lambda: os.path.exists(link), 3.0)
        assert node.unplugs == 1 and 'unplugs 1' in node.summary()
    finally:
        ex.shutdown()
        node.destroy_node()
    assert not os.path.lexists(link)                       # stopping removes the link


def test_virtual_swarm_names_a_missing_link(ctx):
    with pytest.raises(ValueError, match="pty_link='' is not allowed"):
        VirtualSwarm(context=ctx)


class Probe:
    def __init__(self, ctx):
        self.node = rclpy.create_node('probe', context=ctx)
        self.lock = threading.Lock()
        self.clock, self.accel, self.arena = [], [], []
        self.node.create_subscription(Clock, '/clock', lambda m: self._add(self.clock, m),
                                      qos.CLOCK)
        self.node.create_subscription(AccelChunk, '/robot_1/accel',
                                      lambda m: self._add(self.accel, m),
                                      qos_profile_sensor_data)
        self.node.create_subscription(Arena, '/arena', lambda m: self._add(self.arena, m),
                                      qos.LATCHED)

    def _add(self, lst, m):
        with self.lock:
            lst.append((time.monotonic(), m))


def _s(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


@pytest.mark.parametrize('rtf', [1.0, 2.0])
def test_bridge_publishes_trial_time_and_the_arena_of_a_world_file(ctx, tmp_path, rtf):
    link = str(tmp_path / 'ttyV')
    world = tmp_path / 'world.txt'
    world.write_text('0,0\n4,4\n2,3   # three vibrating tiles\n# -1\n')
    swarm = VirtualSwarm(context=ctx, parameter_overrides=[
        Parameter('pty_link', value=link), Parameter('n_robots', value=2),
        Parameter('world_file', value=str(world)), Parameter('rtf', value=rtf)])
    t_wall0 = time.monotonic()
    bridge = RadioBridge(context=ctx, parameter_overrides=[
        Parameter('port', value=link), Parameter('n_robots', value=2),
        Parameter('publish_clock', value=True), Parameter('world_file', value=str(world)),
        Parameter('time_scale', value=rtf),
        Parameter('use_sim_time', value=True)])          # ignored: it is the clock
    # what the bridge publishes, with its own trial time and the wall time at that moment:
    # timing judged where it is made, not after a busy executor delivered it to the probe
    published = []
    publish = bridge._publish

    def spy(pub, msg):
        published.append((pub, bridge.now(), time.monotonic(), msg))
        return publish(pub, msg)

    bridge._publish = spy
    probe = Probe(ctx)
    ex = SingleThreadedExecutor(context=ctx)
    for n in (swarm, bridge, probe.node):
        ex.add_node(n)
    try:
        # generous deadline: 30 chunks and 50 clocks take ~3 s; a busy machine takes longer
        assert spin_until(ex, lambda: len(probe.accel) >= 30 and len(probe.clock) >= 50
                          and probe.arena, 60.0)
        clocks = [(w, _s(m.clock)) for pub, _t, w, m in list(published)
                  if pub is bridge.clock_pub]
        accel = [(now, m) for _pub, now, _w, m in list(published) if isinstance(m, AccelChunk)]
        (_, arena), = probe.arena
        # the tile map of the file: index row * 5 + col of (col, row) = (0,0), (4,4), (2,3)
        assert [i for i, v in enumerate(arena.vibrating) if v] == [0, 17, 24]
        assert arena.fill == pytest.approx(3 / 25) and arena.seed == 0
        assert arena.tiles_per_side == 5 and arena.size_m == 1.0
        # trial time: from ~0 at the connection, at rtf times the wall's rate, never back
        t = [c for _, c in clocks]
        assert all(b >= a for a, b in zip(t, t[1:]))
        assert 0.0 <= t[0] < rtf * (time.monotonic() - t_wall0)
        rate = (t[-1] - t[0]) / (clocks[-1][0] - clocks[0][0])
        assert rate == pytest.approx(rtf, rel=0.1)
        # sample stamps are on that clock: the last sample of a chunk (13 at 350 Hz of trial
        # time) lies within a second of the bridge's trial time when it published the chunk.
        # A stamp on another clock (the device's time since boot, the wall's since 1970) would
        # be off by that clock's offset. Closer is the stamp filter's precision, which depends
        # on how late the pty delivers packets (it starts from the first packet's delay and
        # slews by 0.1 ms a packet): on a busy machine stamps ran up to 24 ms ahead, so no
        # tighter bound is asserted here
        for now, m in accel[5:]:
            age = now - (_s(m.header.stamp) + 12 / 350)
            assert abs(age) < 1.0, age
        assert bridge.get_parameter('use_sim_time').value is False
    finally:
        ex.shutdown()
        for n in (bridge, probe.node, swarm):
            n.destroy_node()


def test_bridge_rejects_a_time_scale_without_its_clock(ctx):
    with pytest.raises(ValueError, match='time_scale=2.0 is not allowed without publish_clock'):
        RadioBridge(context=ctx, parameter_overrides=[
            Parameter('port', value='/nonexistent'), Parameter('time_scale', value=2.0)])
    with pytest.raises(ValueError, match="world_file='/nonexistent/w.txt' cannot be read"):
        RadioBridge(context=ctx, parameter_overrides=[
            Parameter('port', value='/nonexistent'),
            Parameter('world_file', value='/nonexistent/w.txt')])


def test_main_unplugs_on_sigusr1_replugs_on_sigusr2_and_stops_on_sigint(tmp_path):
    link = str(tmp_path / 'ttyV')
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain()),
               PYTHONPATH=os.pathsep.join([os.path.join(SRC, 'swarm_sim'),
                                           os.path.join(SRC, 'swarm_robot'),
                                           os.environ.get('PYTHONPATH', '')]))
    p = subprocess.Popen([sys.executable, '-m', 'swarm_sim.virtual_swarm', '--ros-args',
                          '-p', f'pty_link:={link}', '-p', 'n_robots:=2'], env=env,
                         stderr=subprocess.PIPE, text=True)

    lines = []
    reader = threading.Thread(target=lambda: lines.extend(iter(p.stderr.readline, '')),
                              daemon=True)
    reader.start()

    def wait(cond, timeout):
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end and not cond():
            time.sleep(0.02)
        return cond()

    def logged(text):
        return lambda: any(text in line for line in list(lines))

    try:
        assert wait(logged('2 virtual robots on'), 20.0) and os.path.exists(link)
        p.send_signal(signal.SIGUSR1)
        assert wait(logged('unplugged the gateway'), 3.0)
        assert not os.path.lexists(link)
        p.send_signal(signal.SIGUSR2)
        assert wait(logged('replugged the gateway'), 3.0)
        assert os.path.realpath(link).startswith('/dev/pts/')
        p.send_signal(signal.SIGINT)
        assert p.wait(timeout=10) == 0
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    reader.join(timeout=5.0)
    assert wait(logged('unplugs 1'), 1.0), lines[-5:]
    assert not os.path.lexists(link)
