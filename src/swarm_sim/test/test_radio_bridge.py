"""radio_bridge in process, on a private rclpy Context and domain, against the virtual gateway
over a pty: sim_node's topics, wheel commands, link quality, unplug / replug, silent robots."""

import math
import os
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Range

from swarm_msgs.msg import AccelChunk, RadioFrame
from swarm_sim.core import gateway as G
from swarm_sim.core import protocol as P
from swarm_sim.radio_bridge import RadioBridge, RAW_FRAMES

pytestmark = pytest.mark.ros
G0 = 9.80665
WAIT_S = 30.0          # deadline of every wait on an event (a loaded machine is slow)


class Probe:
    """A test node that records everything the bridge publishes."""

    def __init__(self, ctx, n):
        self.node = rclpy.create_node('probe', context=ctx)
        self.lock = threading.Lock()
        self.accel = {i: [] for i in range(1, n + 1)}
        self.tof = {(i, k): [] for i in range(1, n + 1) for k in ('center', 'left', 'right')}
        self.link = []
        self.raw = []
        for i in range(1, n + 1):
            self.node.create_subscription(AccelChunk, f'/robot_{i}/accel',
                                          lambda m, i=i: self._add(self.accel[i], m),
                                          qos_profile_sensor_data)
            for k in ('center', 'left', 'right'):
                self.node.create_subscription(Range, f'/robot_{i}/tof/{k}',
                                              lambda m, key=(i, k): self._add(self.tof[key], m),
                                              qos_profile_sensor_data)
        self.node.create_subscription(DiagnosticArray, '/radio/link',
                                      lambda m: self._add(self.link, m), 10)
        self.node.create_subscription(RadioFrame, '/radio/raw_frames',
                                      lambda m: self._add(self.raw, m), RAW_FRAMES)
        self.cmd = {i: self.node.create_publisher(Twist, f'/robot_{i}/cmd_vel', 10)
                    for i in range(1, n + 1)}

    def _add(self, lst, m):
        with self.lock:
            lst.append((time.monotonic(), m))

    def status(self, name):
        """The latest DiagnosticStatus called ``name`` and its values as a dict."""
        for _, arr in reversed(self.link):
            for s in arr.status:
                if s.name == name:
                    return s, {kv.key: kv.value for kv in s.values}
        return None, {}


@pytest.fixture
def stack():
    """Virtual gateway (2 robots) + bridge + probe on a private context and random domain."""
    cmds = []
    sim = G.make_sim(2, G.StillSource(), on_command=lambda *a: cmds.append(a), seed=11,
                     idle_status_hz=5.0)
    gw = G.VirtualGateway(sim, record=True)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=1 + int.from_bytes(os.urandom(1), 'little') % 101)
    bridge = RadioBridge(context=ctx, parameter_overrides=[
        Parameter('port', value=gw.port), Parameter('n_robots', value=2),
        Parameter('ping_hz', value=5.0), Parameter('link_hz', value=5.0),
        Parameter('reconnect_s', value=0.1)])
    probe = Probe(ctx, 2)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(bridge)
    ex.add_node(probe.node)

    def spin_until(cond, timeout):
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.02)
            with probe.lock:
                if cond():
                    return True
        return False

    # the gateway opens once the probe hears every topic: it records the trial from its
    # first frame (the bridge retries the port every reconnect_s until then)
    def matched():
        return (bridge.raw_pub.get_subscription_count() >= 1
                and all(p.get_subscription_count() >= 1 for p in bridge.accel_pub.values()))
    assert spin_until(matched, WAIT_S), "the probe never matched the bridge's publishers"
    gw.start()
    s = type('Stack', (), {})()
    s.gw, s.bridge, s.probe, s.cmds, s.spin_until = gw, bridge, probe, cmds, spin_until
    try:
        yield s
    finally:
        ex.shutdown()
        bridge.destroy_node()
        probe.node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        gw.stop()
        assert gw.error is None


def test_topics_match_sim_node_and_commands_reach_the_robot(stack):
    s, pr = stack, stack.probe
    assert s.spin_until(lambda: all(len(pr.accel[i]) >= 30 for i in (1, 2))
                        and all(pr.tof.values()), WAIT_S)
    for i in (1, 2):
        chunks = [m for _, m in pr.accel[i]]
        m = chunks[-1]
        assert m.robot_id == i and m.header.frame_id == f'robot_{i}/imu'
        assert m.sample_rate_hz == 350.0 and len(m.az) == 13
        assert list(m.az) == pytest.approx([G0] * 13, rel=1e-6)
        assert not any(m.ax) and not any(m.ay)
        seqs = [c.seq for c in chunks]
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))       # nothing lost
        t = [c.header.stamp.sec + 1e-9 * c.header.stamp.nanosec for c in chunks[5:]]
        steps = [b - a for a, b in zip(t, t[1:])]
        # contiguous, slewed stamps: far inside robot_node's out-of-order tolerance (half a
        # sample, 1.43 ms)
        assert max(abs(d - 13 / 350) for d in steps) < 0.5e-3
    c = pr.tof[(1, 'center')][-1][1]
    assert (c.range, c.max_range, c.min_range, c.radiation_type) == (0.5, 1.0, 0.0,
                                                                     Range.INFRARED)
    assert c.field_of_view == pytest.approx(math.radians(27.0))
    assert pr.tof[(1, 'left')][-1][1].range == math.inf
    assert pr.tof[(2, 'right')][-1][1].range == pytest.approx(0.8)
    assert pr.tof[(2, 'right')][-1][1].header.frame_id == 'robot_2/tof_right'

    pr.cmd[2].publish(Twist(linear=pr.cmd[2].msg_type().linear.__class__(x=0.03),
                            angular=pr.cmd[2].msg_type().angular.__class__(z=0.7)))
    got = lambda: [c for c in s.cmds if c[0] == 2 and c[2] != 0.0]  # noqa: E731
    assert s.spin_until(lambda: got(), WAIT_S)
    assert got()[0][2:] == (pytest.approx(0.03), pytest.approx(0.7))
    # the robot's dead-man time is 1 s; the bridge refreshes at 5 Hz, so it never stops
    s.spin_until(lambda: False, 1.5)
    assert [c for c in s.cmds if c[0] == 2][-1][2:] == (pytest.approx(0.03),
                                                       pytest.approx(0.7))
    assert not [c for c in s.cmds if c[0] == 1]                 # robot 1 was never commanded

    rob, vals = pr.status('radio_bridge: robot_2')
    assert rob.level == bytes([P.LEVEL_OK]) and rob.message == 'ok'
    assert float(vals['loss_total']) == 0.0 and 0.0 < float(vals['rtt_ms']) < 100.0
    gw, gvals = pr.status('radio_bridge: gateway')
    assert gvals['connected'] == 'True' and gvals['frames_bad'] == '0'

    # every raw frame decodes to what was on the wire; the wheel commands went out
    rx = [m for _, m in pr.raw if m.direction == RadioFrame.DIRECTION_RX]
    tx = [P.decode_frame(bytes(m.data)) for _, m in pr.raw
          if m.direction == RadioFrame.DIRECTION_TX]
    assert all(m.valid for m in rx) and len(rx) > 60
    assert any(isinstance(f.message, P.WheelCmd) and f.message.robot_id == 2 for f in tx)
    written = [w[1:-1] for _, w, _ in s.gw.written]
    got_rx = [bytes(m.data) for m in rx]
    i0 = written.index(got_rx[0])                 # the probe joined a little after the start
    assert i0 < 20 and got_rx == written[i0:i0 + len(got_rx)]   # then all of them, in order


def test_raw_frame_record_replays_to_the_published_chunks(stack):
    """Offline: the RX frames of /radio/raw_frames, with their stamps, through a fresh
    BridgeEndpoint, give the same accel chunks (seq, values, stamps) the bridge published."""
    s, pr = stack, stack.probe
    assert s.spin_until(lambda: len(pr.accel[1]) >= 40, WAIT_S)
    with pr.lock:
        raw = [m for _, m in pr.raw if m.direction == RadioFrame.DIRECTION_RX]
        live = {m.seq: m for _, m in pr.accel[1]}
    ep = P.BridgeEndpoint([1, 2])
    replayed = {}
    for m in raw:
        t = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
        for e in ep.on_frame(P.decode_frame(bytes(m.data)), t):
            if isinstance(e, P.AccelEvent) and e.robot_id == 1:
                replayed[e.chunk_seq] = e
    common = sorted(set(live) & set(replayed))
    assert len(common) >= 25
    for q in common:
        a, b = live[q], replayed[q]
        assert list(a.az) == list(b.az)
        stamp = a.header.stamp.sec + 1e-9 * a.header.stamp.nanosec
        # the record holds every frame from the first, each stamped with the arrival time
        # the bridge's endpoint was given: the replay's clock fit is the bridge's, and the
        # stamps agree but for float rounding of absolute times (~1e-6 s of 1.7e9 s)
        assert abs(stamp - b.t_first) < 2e-5


def test_unplug_replug_recovers_and_loses_nothing_already_read(stack):
    s, pr = stack, stack.probe
    assert s.spin_until(lambda: len(pr.accel[1]) >= 20, WAIT_S)
    pr.cmd[1].publish(Twist())
    s.gw.unplug()
    t_unplug = s.gw.sim_time()
    n_before = len(pr.accel[1])
    assert s.spin_until(lambda: pr.status('radio_bridge: gateway')[1].get('connected')
                        == 'False', WAIT_S)
    s.spin_until(lambda: False, 0.5)                  # robots keep streaming into the void
    s.gw.replug()
    assert s.spin_until(lambda: len(pr.accel[1]) >= n_before + 20
                        and len(pr.accel[2]) >= n_before + 20, WAIT_S)
    assert s.bridge.connects == 2
    seqs = [m.seq for _, m in pr.accel[1]]
    assert seqs == sorted(set(seqs))                      # strictly increasing over the gap
    gap = max(b - a for a, b in zip(seqs, seqs[1:]))
    assert gap > 0.5 * 350 / 13 * 0.7                     # >= ~0.5 s of packets went nowhere
    # nothing the bridge had read is lost: /radio/raw_frames is the gateway's own stream in
    # two unbroken runs, one up to the unplug and one from after the replug (what sat unread
    # in the port when it closed went nowhere, however late the reader thread ran)
    raw_list = [bytes(m.data) for _, m in pr.raw if m.direction == RadioFrame.DIRECTION_RX]
    written = [w[1:-1] for _, w, _ in s.gw.written]
    t_written = [t for t, _, _ in s.gw.written]
    pos, j = [], 0
    for r in raw_list:                   # each record at the gateway's next frame like it
        j = written.index(r, j)
        pos.append(j)
        j += 1
    breaks = [k for k in range(1, len(pos)) if pos[k] != pos[k - 1] + 1]
    assert len(breaks) == 1, breaks
    assert pos[0] <= 5          # the gateway's first frames may go out before the port opens
    k = breaks[0]
    assert t_written[pos[k - 1]] <= t_unplug < t_written[pos[k]]
    assert len(pos) - k >= 2 * 20                  # both robots' chunks after the replug
    assert s.spin_until(lambda: pr.status('radio_bridge: robot_1')[0] is not None
                        and pr.status('radio_bridge: robot_1')[0].level
                        == bytes([P.LEVEL_OK]), WAIT_S)
    _, vals = pr.status('radio_bridge: robot_1')
    assert int(vals['lost']) >= gap - 1


def test_silent_robot_is_reported_and_recovers(stack):
    s, pr = stack, stack.probe
    # silent for 2.7 s before lost: a link report (5 Hz) falls in that stretch however late
    # a loaded machine runs the bridge's timer
    res = s.bridge.set_parameters([Parameter('silent_after_s', value=0.3),
                                   Parameter('lost_after_s', value=3.0)])
    assert all(r.successful for r in res)
    bad = s.bridge.set_parameters([Parameter('lost_after_s', value=0.1)])
    assert not bad[0].successful and 'lost_after_s=0.1 is out of range' in bad[0].reason
    assert s.spin_until(lambda: len(pr.accel[2]) >= 10, WAIT_S)
    with pr.lock:
        n0 = len(pr.link)
    s.gw.sim.mute(2)
    level = lambda: pr.status('radio_bridge: robot_2')[0].level  # noqa: E731

    def levels_since_mute():
        return [st.level for _, arr in pr.link[n0:] for st in arr.status
                if st.name == 'radio_bridge: robot_2']
    # silent, then lost: both reports are seen, in that order, however late the probe spins
    assert s.spin_until(lambda: bytes([P.LEVEL_ERROR]) in levels_since_mute(), WAIT_S)
    seen = levels_since_mute()
    assert bytes([P.LEVEL_WARN]) in seen
    assert seen.index(bytes([P.LEVEL_WARN])) < seen.index(bytes([P.LEVEL_ERROR]))
    assert pr.status('radio_bridge: robot_2')[0].message.startswith('lost: silent for')
    assert pr.status('radio_bridge: robot_1')[0].level == bytes([P.LEVEL_OK])
    s.gw.sim.mute(2, False)
    assert s.spin_until(lambda: level() == bytes([P.LEVEL_OK]), WAIT_S)


def test_bad_parameters_are_rejected_at_start():
    ctx = Context()
    rclpy.init(context=ctx, domain_id=1 + int.from_bytes(os.urandom(1), 'little') % 101)
    try:
        with pytest.raises(ValueError, match="accel_mode='raw' is not allowed"):
            RadioBridge(context=ctx, parameter_overrides=[
                Parameter('port', value='/nonexistent'), Parameter('accel_mode', value='raw')])
    finally:
        rclpy.try_shutdown(context=ctx)


def test_main_runs_and_stops_cleanly_on_sigint():
    """The Jazzy main() in its own process: it connects, starts the robots, and on SIGINT
    sends Stop to every robot and exits 0 (no thread publishing into a dead context)."""
    import signal
    import subprocess
    import sys

    cmds = []
    sim = G.make_sim(2, G.StillSource(), on_command=lambda *a: cmds.append(a), seed=2,
                     idle_status_hz=5.0)
    with G.VirtualGateway(sim) as gw:
        here = os.path.dirname(os.path.abspath(__file__))
        src = os.path.abspath(os.path.join(here, '..', '..'))
        env = dict(os.environ, ROS_DOMAIN_ID=str(1 + int.from_bytes(os.urandom(1), 'little')
                                                 % 101),
                   PYTHONPATH=os.pathsep.join([os.path.join(src, 'swarm_sim'),
                                               os.path.join(src, 'swarm_robot'),
                                               os.environ.get('PYTHONPATH', '')]))
        p = subprocess.Popen([sys.executable, '-m', 'swarm_sim.radio_bridge', '--ros-args',
                              '-p', f'port:={gw.port}', '-p', 'n_robots:=2'], env=env,
                             stderr=subprocess.PIPE, text=True)
        try:
            t_end = time.monotonic() + 15.0
            while not all(r.running for r in sim.robots) and time.monotonic() < t_end:
                time.sleep(0.05)
            assert all(r.running for r in sim.robots)
            p.send_signal(signal.SIGINT)
            assert p.wait(timeout=10) == 0
            t_end = time.monotonic() + 3.0       # Stop rides on each robot's next uplink
            while any(r.running for r in sim.robots) and time.monotonic() < t_end:
                time.sleep(0.05)
            assert not any(r.running for r in sim.robots)
            assert 'Traceback' not in p.stderr.read()
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
