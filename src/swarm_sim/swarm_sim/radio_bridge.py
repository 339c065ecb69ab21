"""radio_bridge: physical robots over an nRF24 USB serial gateway, with sim_node's topics.

Opens the gateway's serial port (pyserial), reads it in a reader thread off the executor,
decodes the radio protocol (swarm_sim.core.protocol, docs/radio-protocol.md) and publishes what
sim_node publishes, so robot_node cannot tell the two apart; forwards each robot's cmd_vel as
wheel commands, refreshed so the robot's dead-man timer never fires while the PC side is up.
A missing or unplugged port is retried every ``reconnect_s``; a robot that falls silent is
reported on /radio/link. The node holds no protocol logic: BridgeEndpoint does that.

Time. The bridge is a time source, never a /clock follower (use_sim_time is forced false).
By default it stamps in wall (system) time and publishes no /clock: run the robot nodes with
``use_sim_time:=false`` next to it. With ``publish_clock`` (what scripts/run_trial.sh does) it
publishes /clock itself, as sim_node does, in *trial time*: seconds since it first connected to
the gateway, times ``time_scale``. Every stamp is then in trial time, so the robot nodes,
trial_monitor and the recorder run on ``use_sim_time:=true`` exactly as in a simulated trial.
/clock starts once every robot has been heard (or ``wait_for_robots_s`` after the node
started) and then runs on, also while the gateway is unplugged. ``time_scale`` != 1 is for
virtual robots only (virtual_swarm at the same ``rtf``). Stamps are the receiver-clock times of
the samples, from the robot's IMU tick counter through a minimum-delay clock filter.

Publications (robot i in 1..n_robots):
    /robot_<i>/accel (swarm_msgs/AccelChunk, best-effort, depth 100): one chunk per radio
        packet (13 samples in 'mag' mode, 4 in 'xyz'); stamp = time of the first sample; seq = the
        robot's accel packet counter (gaps = lost packets); frame 'robot_<i>/imu'. In 'mag'
        mode the robot sends |a| only: ax = ay = 0 and az = |a| (robot_node uses |a|).
    /robot_<i>/tof/center, tof/left, tof/right (sensor_msgs/Range, sensor QoS): ToF at 0, +25,
        -25 deg, m (+inf = no target), field of view 27 deg, min 0, max 1 m, frames
        'robot_<i>/tof_<name>'.
    /radio/link (diagnostic_msgs/DiagnosticArray, reliable): every 1 / link_hz s, one status
        per robot ('radio_bridge: robot_<i>', level OK / WARN silent or lossy / ERROR lost or
        never heard; values loss (since the previous report), loss_total, received, lost,
        rtt_ms (ping round trip, PC -> robot -> PC, median of the last 32), delay_p50_ms and
        delay_p99_ms (data delay above the fastest recent packet), last_heard_age_s, restarts,
        state, battery_mv, tx_retries, tx_failed) and one for the gateway ('radio_bridge:
        gateway': connected, port, connects, frames_ok, frames_bad and per reason, tx_dropped).
    /radio/raw_frames (swarm_msgs/RadioFrame, reliable, depth 2000) if record_raw: every chunk
        read (direction RX, valid = it decoded) or written (TX), COBS form without delimiters.
    /clock (rosgraph_msgs/Clock, best-effort, depth 1) if publish_clock: trial time, every
        1 / clock_hz s.
    /arena (swarm_msgs/Arena, transient-local) if world_file: the physical arena's tile map
        (a world.txt file), f* and seed 0 (read from a file); latched.
Subscriptions:
    /robot_<i>/cmd_vel (geometry_msgs/Twist, best-effort, depth 1): linear.x m/s, angular.z rad/s.
Parameters (read-only unless noted; ranges enforced):
    port (string, default '/dev/ttyACM0'): the gateway's serial device (a stable by-id path).
    baudrate (int, 1200..12000000, default 1000000): ignored by USB CDC gateways.
    n_robots (int, 1..250, default 5): robots 1..n.
    accel_mode (string, 'mag' | 'xyz' | 'off', default 'mag'); accel_gate (string, 'always' |
        'stopped', default 'always'): what the robots stream (link budget: docs/radio-protocol.md).
    tof_hz (int, 0..50, default 20); status_hz (int, 1..10, default 1): robot report rates.
    ping_hz (double, 0..20, default 2.0): pings per robot for the round-trip time.
    link_hz (double, 0.1..20, default 1.0): /radio/link rate.
    cmd_refresh_hz (double, 0..50, default 5.0): re-send of the latest command per robot.
    cmd_timeout_s (double, 0..3600, default 0 = hold, as sim_node): no cmd_vel for that long
        sends zero. Changeable at run time.
    deadman_ms (int, 0..65535, default 1000): the robot stops by itself after that long without
        a command (0 = never).
    silent_after_s (double, default 1.0), lost_after_s (double, default 5.0): link levels.
        Changeable at run time.
    reconnect_s (double, 0.01..60, default 0.5): retry period of a missing port.
    clock_window_s (double, 0.1..600, default 5.0): window of the stamp clock filter.
    autostart (bool, default true): send Start on connection and to robots that report idle.
    stop_on_exit (bool, default true): send Stop to every robot when the node shuts down.
    record_raw (bool, default true): publish /radio/raw_frames.
    raw_readers (int, 0..100, default 0): the gateway's port is first opened once
        /radio/raw_frames has matched this many readers (run_trial.sh gives 1 when it
        records: the bag then holds the trial from its first frame), or wait_for_robots_s
        after the start (a warning says so).
    publish_clock (bool, default false): publish /clock and stamp in trial time (see Time).
    clock_hz (double, 1..1000, default 100.0): /clock rate.
    time_scale (double, 0.1..10, default 1.0): trial seconds per wall second; only with
        publish_clock, for virtual robots at the same rtf.
    wait_for_robots_s (double, 0..3600, default 20.0): /clock starts when every robot has been
        heard, or this long after the start.
    world_file (string, default ''): world.txt of the arena, published on /arena.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import queue
import sys
import threading
import time
from typing import ClassVar

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Range
import serial

from swarm_msgs.msg import AccelChunk, Arena, RadioFrame
from swarm_robot import qos
from swarm_robot.core.params import dataclass_specs, ParamSpec, Validated
from swarm_robot.node_utils import declare, run_node, to_time
from swarm_sim.core import protocol as P
from swarm_sim.core.arena import ArenaParams, load_world
from swarm_sim.node_params import TIME_SCALE

TOF_NAMES = ('center', 'left', 'right')
TOF_FOV_RAD = math.radians(27.0)
TOF_MAX_M = 1.0

# A recorder must see every raw frame: reliable, with room for seconds of them (~250 / s).
RAW_FRAMES = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)

RUNTIME = {'cmd_timeout_s', 'silent_after_s', 'lost_after_s'}


@dataclass(frozen=True)
class ClockParams(Validated):
    """How radio_bridge keeps time and which arena it announces (parameters of these names)."""

    publish_clock: bool = False
    clock_hz: float = 100.0
    time_scale: float = 1.0
    wait_for_robots_s: float = 20.0
    world_file: str = ''

    SPECS: ClassVar[dict[str, ParamSpec]] = {
        'publish_clock': ParamSpec('bool', description='publish /clock in trial time'),
        'clock_hz': ParamSpec('float', 1.0, 1000.0, description='/clock rate, Hz'),
        'time_scale': TIME_SCALE._replace(description='trial s per wall s (virtual robots '
                                          'only; needs publish_clock)'),
        'wait_for_robots_s': ParamSpec('float', 0.0, 3600.0, description='longest wait for '
                                       'every robot before /clock starts, s'),
        'world_file': ParamSpec('str', description="world.txt of the arena for /arena ('' = "
                                'none)'),
    }

    def _check_together(self):
        if self.time_scale != 1.0 and not self.publish_clock:
            raise ValueError(f'time_scale={self.time_scale} is not allowed without '
                             'publish_clock: wall-clock stamps run at the rate of the wall')


def _kv(key: str, value) -> KeyValue:
    if isinstance(value, float):
        value = f'{value:.6g}'
    return KeyValue(key=key, value=str(value))


class RadioBridge(Node):
    """The bridge node; see the module docstring for its ROS API."""

    def __init__(self, **kwargs):
        # a time source: it never follows a /clock, whatever a shared parameter file says
        kwargs['parameter_overrides'] = [p for p in kwargs.get('parameter_overrides', [])
                                         if p.name != 'use_sim_time']
        kwargs['parameter_overrides'].append(Parameter('use_sim_time', value=False))
        super().__init__('radio_bridge', **kwargs)
        self._created = time.monotonic()
        self._mono0: float | None = None         # trial time 0: the first connection
        self._ros0_ns: int | None = None         # this node's clock then, ns
        specs = dataclass_specs(P.BridgeParams)
        values = declare(self, {k: v for k, v in specs.items() if k not in RUNTIME})
        values.update(declare(self, {k: v for k, v in specs.items() if k in RUNTIME},
                              read_only=False))
        self.cfg = P.BridgeParams(**values)
        self.clock_cfg = ClockParams(**declare(self, dataclass_specs(ClockParams)))
        self.arena = (self._load_arena(self.clock_cfg.world_file)
                      if self.clock_cfg.world_file else None)
        self.clock_started = False
        self.add_on_set_parameters_callback(self._on_set_parameters)
        cfg = self.cfg
        self.ids = cfg.robot_ids
        self._lock = threading.Lock()                 # endpoint, hold, counters
        self.endpoint = P.BridgeEndpoint(self.ids, clock_window_s=cfg.clock_window_s)
        self.hold = P.CommandHold(self.ids, cfg.cmd_refresh_hz, cfg.cmd_timeout_s)
        self.decoder = P.FrameDecoder()
        self.connected = False
        self.connects = 0
        self.tx_dropped = 0
        self.tx_written = 0
        self.published = 0

        self.accel_pub, self.tof_pub = {}, {}
        for i in self.ids:
            ns = f'/robot_{i}'
            self.accel_pub[i] = self.create_publisher(AccelChunk, f'{ns}/accel', qos.ACCEL)
            self.tof_pub[i] = [self.create_publisher(Range, f'{ns}/tof/{n}', qos.SENSOR)
                               for n in TOF_NAMES]
            self.create_subscription(Twist, f'{ns}/cmd_vel',
                                     lambda m, i=i: self._on_cmd(i, m), qos.COMMAND)
        self.link_pub = self.create_publisher(DiagnosticArray, '/radio/link', qos.STATE)
        self._raw_lock = threading.Lock()
        self.raw_pub = (self.create_publisher(RadioFrame, '/radio/raw_frames', RAW_FRAMES)
                        if cfg.record_raw else None)
        if self.arena is not None:
            self.arena_pub = self.create_publisher(Arena, '/arena', qos.LATCHED)
            self.arena_pub.publish(self.arena)
        if self.clock_cfg.publish_clock:
            self.clock_pub = self.create_publisher(ClockMsg, '/clock', qos.CLOCK)
            self.create_timer(1.0 / self.clock_cfg.clock_hz, self._publish_clock,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))

        self.create_timer(1.0 / cfg.link_hz, self._publish_link)
        if cfg.ping_hz > 0:
            self.create_timer(1.0 / cfg.ping_hz, self._ping)
        self.create_timer(0.02, self._downlink)        # commands due, starts due

        self._out: queue.Queue = queue.Queue(maxsize=1000)
        self._port: serial.Serial | None = None
        self._port_lock = threading.Lock()
        self._stop = threading.Event()
        self._reader = threading.Thread(target=self._read_loop, name='radio-reader', daemon=True)
        self._writer = threading.Thread(target=self._write_loop, name='radio-writer',
                                        daemon=True)
        self._reader.start()
        self._writer.start()
        self.get_logger().info(
            f'{len(self.ids)} robots on {cfg.port}, accel {cfg.accel_mode} / {cfg.accel_gate}, '
            f'ToF {cfg.tof_hz} Hz, '
            + (f'/clock in trial time x{self.clock_cfg.time_scale:g}'
               if self.clock_cfg.publish_clock else 'wall-clock stamps')
            + (f', arena f={self.arena.fill:.2f} from {self.clock_cfg.world_file}'
               if self.arena is not None else ''))

    def _load_arena(self, path: str) -> Arena:
        """The Arena message of a world.txt file (ValueError naming the file if it is bad)."""
        a = ArenaParams()
        try:
            pattern = load_world(path, a)
        except OSError as e:
            raise ValueError(f'world_file={path!r} cannot be read: {e.strerror}') from None
        msg = Arena()
        msg.header.frame_id = 'arena'
        msg.size_m = float(a.size_m)
        msg.tiles_per_side = int(a.tiles_per_side)
        msg.vibrating = [int(v) for v in pattern.astype(np.uint8).reshape(-1)]
        msg.fill = float(pattern.mean())
        msg.seed = 0
        return msg

    # --- parameters ----------------------------------------------------------------------

    def _on_set_parameters(self, params) -> SetParametersResult:
        changes = {p.name: p.value for p in params if p.name in RUNTIME}
        try:
            new = P.BridgeParams(**{**self.cfg.__dict__, **changes})
        except (ValueError, TypeError) as e:
            return SetParametersResult(successful=False, reason=str(e))
        with self._lock:
            self.cfg = new
            self.hold.timeout_s = new.cmd_timeout_s
        return SetParametersResult(successful=True)

    # --- time ----------------------------------------------------------------------------

    def now(self) -> float:
        """The bridge's protocol clock, s: trial time (monotonic seconds since the first
        connection to the gateway, times time_scale; 0 before it). Every time handed to the
        endpoint and the command hold is on it."""
        if self._mono0 is None:
            return 0.0
        return (time.monotonic() - self._mono0) * self.clock_cfg.time_scale

    def _stamp(self, t: float):
        """The ROS stamp of protocol-clock instant ``t``: the trial time itself with
        publish_clock, else this node's (wall) clock at the first connection plus ``t``."""
        if self.clock_cfg.publish_clock:
            return to_time(t)
        if self._ros0_ns is None:
            return self.get_clock().now().to_msg()
        # one fixed offset (this node's clock at the first connection): the same instant gets
        # the same stamp on every topic, however late the thread that publishes it runs
        return Time(nanoseconds=self._ros0_ns + int(round(t * 1e9))).to_msg()

    def _publish_clock(self) -> None:
        if not self.clock_started:
            with self._lock:
                heard = all(link.last_heard is not None
                            for link in self.endpoint.links.values())
            waited = time.monotonic() - self._created >= self.clock_cfg.wait_for_robots_s
            if not (heard or waited):
                return
            self.clock_started = True
            self.get_logger().info(f'/clock starts at t={self.now():.3f} s ('
                                   + ('every robot heard' if heard else 'not every robot '
                                      f'heard within {self.clock_cfg.wait_for_robots_s} s')
                                   + ')')
        self._publish(self.clock_pub, ClockMsg(clock=to_time(self.now())))

    # --- downlink (executor thread) ------------------------------------------------------

    def _send(self, frame: P.Frame) -> None:
        try:
            self._out.put_nowait(frame)
        except queue.Full:
            with self._lock:
                self.tx_dropped += 1

    def _on_cmd(self, robot_id: int, msg: Twist) -> None:
        v, w = float(msg.linear.x), float(msg.angular.z)
        if not (math.isfinite(v) and math.isfinite(w)):
            self.get_logger().warning(f'rejected a non-finite cmd_vel of robot {robot_id}',
                                      throttle_duration_sec=5.0)
            return
        with self._lock:
            self.hold.set(robot_id, v, w, self.now())
        self._downlink()

    def _downlink(self) -> None:
        if not self.connected:
            return
        now = self.now()
        with self._lock:
            frames = []
            if self.cfg.autostart:
                mode, gate = P.ACCEL_MODES[self.cfg.accel_mode], P.ACCEL_GATES[self.cfg.accel_gate]
                frames += [self.endpoint.start(i, mode, gate, self.cfg.tof_hz,
                                               self.cfg.status_hz)
                           for i in self.endpoint.starts_due(now)]
            frames += [self.endpoint.wheel(i, v, w, self.cfg.deadman_ms / 1000.0)
                       for i, v, w in self.hold.due(now)]
        for f in frames:
            self._send(f)

    def _ping(self) -> None:
        if not self.connected:
            return
        now = self.now()
        with self._lock:
            frames = [self.endpoint.ping(i, now) for i in self.ids]
        for f in frames:
            self._send(f)

    # --- serial I/O (threads) ------------------------------------------------------------

    def _open(self) -> bool:
        try:
            port = serial.Serial(self.cfg.port, self.cfg.baudrate, timeout=0.05,
                                 write_timeout=0.5)
        except (serial.SerialException, OSError, ValueError) as e:
            if self.connects == 0:
                self.get_logger().warning(f'cannot open {self.cfg.port}: {e}; retrying every '
                                          f'{self.cfg.reconnect_s} s',
                                          throttle_duration_sec=30.0)
            return False
        if self._mono0 is None:
            self._mono0 = time.monotonic()    # nothing was timed before: trial time starts now
            self._ros0_ns = self.get_clock().now().nanoseconds
        with self._port_lock:
            self._port = port
        self.decoder.reset()
        with self._lock:
            self.connects += 1
            self.endpoint.forget_starts()
            self.hold.resend_all(self.now())
        self.connected = True
        self.get_logger().info(f'connected to {self.cfg.port} (connection {self.connects})')
        return True

    def _raw_readers_matched(self) -> bool:
        """Whether the first connection may be made: raw_readers readers of
        /radio/raw_frames matched (a best-effort-free record from the first frame), or
        wait_for_robots_s gone by."""
        if self._mono0 is not None or self.raw_pub is None or not self.cfg.raw_readers:
            return True
        if self.raw_pub.get_subscription_count() >= self.cfg.raw_readers:
            return True
        if time.monotonic() - self._created < self.clock_cfg.wait_for_robots_s:
            return False
        self.get_logger().warning(
            f'/radio/raw_frames has {self.raw_pub.get_subscription_count()} of '
            f'raw_readers={self.cfg.raw_readers} readers after {self.clock_cfg.wait_for_robots_s}'
            ' s: opening the port anyway (the record misses what came before its reader)',
            throttle_duration_sec=3600.0)
        return True

    def _close(self, why: str) -> None:
        self.connected = False
        with self._port_lock:
            port, self._port = self._port, None
        if port is not None:
            try:
                port.close()
            except (serial.SerialException, OSError):
                pass
            if self._stop.is_set():
                self.get_logger().info(f'closed {self.cfg.port}')
            else:
                self.get_logger().warning(f'lost {self.cfg.port}: {why}; reconnecting')

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            port = self._port
            if port is None:
                if not self._raw_readers_matched() or not self._open():
                    self._stop.wait(self.cfg.reconnect_s)
                continue
            try:
                data = port.read(port.in_waiting or 1)
            except (serial.SerialException, OSError, TypeError, AttributeError) as e:
                # TypeError / AttributeError: pyserial racing a close of its own fd
                if not self._stop.is_set():
                    self._close(str(e))
                continue
            if data:
                try:
                    self._on_bytes(data, self.now())
                except Exception as e:  # a bug must not silently end the reader thread
                    self.get_logger().error(f'dropped {len(data)} bytes: {e!r}',
                                            throttle_duration_sec=5.0)

    def _write_loop(self) -> None:
        while not self._stop.is_set():
            try:
                frame = self._out.get(timeout=0.1)
            except queue.Empty:
                continue
            self._write(frame)

    def _write(self, frame: P.Frame) -> bool:
        wire = P.encode_frame(frame)
        with self._port_lock:
            port = self._port
        if port is None:
            with self._lock:
                self.tx_dropped += 1
            return False
        try:
            port.write(wire)
        except (serial.SerialException, OSError, TypeError, AttributeError):
            with self._lock:
                self.tx_dropped += 1
            return False
        with self._lock:
            self.tx_written += 1
        self._raw(RadioFrame.DIRECTION_TX, wire[1:-1], True, self.now())
        return True

    # --- uplink (reader thread) ----------------------------------------------------------

    def _publish(self, pub, msg) -> bool:
        """Publish from any thread; after the context has shut down (SIGINT races the I/O
        threads) quietly do nothing."""
        if not self.context.ok():
            return False
        try:
            pub.publish(msg)
        except Exception:
            if self.context.ok():
                raise
            return False
        return True

    def _raw(self, direction: int, data: bytes, valid: bool, t: float) -> None:
        if self.raw_pub is None or not self.context.ok():
            return
        msg = RadioFrame(direction=direction, data=bytes(data), valid=valid)
        msg.header.stamp = self._stamp(t)
        msg.header.frame_id = 'radio_gateway'
        with self._raw_lock:
            self._publish(self.raw_pub, msg)

    def _on_bytes(self, data: bytes, now: float) -> None:
        for d in self.decoder.feed(data):
            self._raw(RadioFrame.DIRECTION_RX, d.raw, d.frame is not None, now)
            if d.frame is None:
                continue
            with self._lock:
                events = self.endpoint.on_frame(d.frame, now)
            for e in events:
                self._publish_event(e)

    def _publish_event(self, e) -> None:
        if isinstance(e, P.AccelEvent):
            msg = AccelChunk()
            msg.header.stamp = self._stamp(e.t_first)
            msg.header.frame_id = f'robot_{e.robot_id}/imu'
            msg.robot_id = e.robot_id
            msg.seq = e.chunk_seq & 0xFFFFFFFF
            msg.sample_rate_hz = float(e.rate_hz)
            msg.ax, msg.ay, msg.az = e.ax, e.ay, e.az
            self._publish(self.accel_pub[e.robot_id], msg)
            self.published += 1
        elif isinstance(e, P.TofEvent):
            stamp = self._stamp(e.t)
            for j, pub in enumerate(self.tof_pub[e.robot_id]):
                r = Range()
                r.header.stamp = stamp
                r.header.frame_id = f'robot_{e.robot_id}/tof_{TOF_NAMES[j]}'
                r.radiation_type = Range.INFRARED
                r.field_of_view = TOF_FOV_RAD
                r.min_range = 0.0
                r.max_range = TOF_MAX_M
                r.range = float(e.ranges_m[j])
                self._publish(pub, r)
            self.published += 1

    # --- link report (executor thread) ---------------------------------------------------

    def _publish_link(self) -> None:
        now = self.now()
        arr = DiagnosticArray()
        arr.header.stamp = self._stamp(now)
        with self._lock:
            reports = self.endpoint.link_report(now)
            cfg = self.cfg
            for rep in reports:
                level, text = P.link_level(rep, cfg.silent_after_s, cfg.lost_after_s)
                st = self.endpoint.links[rep.robot_id].status
                s = DiagnosticStatus(level=bytes([level]), message=text,
                                     name=f'radio_bridge: robot_{rep.robot_id}',
                                     hardware_id=f'robot_{rep.robot_id}')
                s.values = [_kv('loss', rep.loss), _kv('loss_total', rep.loss_total),
                            _kv('received', rep.received), _kv('lost', rep.lost),
                            _kv('rtt_ms', rep.rtt_ms), _kv('delay_p50_ms', rep.delay_p50_ms),
                            _kv('delay_p99_ms', rep.delay_p99_ms),
                            _kv('last_heard_age_s', rep.age_s), _kv('restarts', rep.restarts),
                            _kv('state', rep.state),
                            _kv('battery_mv', st.battery_mv if st else -1),
                            _kv('tx_retries', st.tx_retries if st else -1),
                            _kv('tx_failed', st.tx_failed if st else -1)]
                arr.status.append(s)
            stats = self.decoder.stats
            gw = DiagnosticStatus(
                level=bytes([P.LEVEL_OK if self.connected else P.LEVEL_ERROR]),
                name='radio_bridge: gateway', hardware_id=cfg.port,
                message='connected' if self.connected else 'disconnected')
            gw.values = [_kv('connected', self.connected), _kv('port', cfg.port),
                         _kv('connects', self.connects), _kv('frames_ok', stats.frames_ok),
                         _kv('frames_bad', stats.frames_bad), _kv('tx_written', self.tx_written),
                         _kv('tx_dropped', self.tx_dropped),
                         _kv('unknown_robot', self.endpoint.unknown)]
            gw.values += [_kv(f'bad_{k}', v) for k, v in stats.errors.items() if v]
            if self.endpoint.gateway is not None:
                g = self.endpoint.gateway
                gw.values += [_kv('gw_rx_packets', g.rx_packets), _kv('gw_tx_loaded', g.tx_loaded),
                              _kv('gw_tx_dropped', g.tx_dropped),
                              _kv('gw_serial_bad', g.serial_bad),
                              _kv('gw_heard_age_s', now - self.endpoint.gateway_heard)]
            arr.status.append(gw)
        self._publish(self.link_pub, arr)

    # --- shutdown ------------------------------------------------------------------------

    def shutdown(self) -> None:
        """Stop the threads (sending Stop to every robot first if stop_on_exit)."""
        if self._stop.is_set():
            return
        if self.cfg.stop_on_exit and self.connected:
            with self._lock:
                frames = [self.endpoint.stop(i) for i in self.ids]
            for f in frames:
                self._write(f)
        self._stop.set()
        self._reader.join(timeout=2.0)
        self._writer.join(timeout=2.0)
        if self._port is not None:
            self._close('shut down')

    def destroy_node(self):
        """Stop the I/O threads, then destroy the node."""
        self.shutdown()
        return super().destroy_node()


def main(args=None):
    """Entry point: ``ros2 run swarm_sim radio_bridge --ros-args -p port:=/dev/ttyACM0``.

    Spins like every node of the project (swarm_robot.node_utils.spin); the node's work is in
    its own threads, its executor only runs a few timers and the cmd_vel subscriptions.
    """
    return run_node('radio_bridge', RadioBridge, args)

if __name__ == '__main__':
    sys.exit(main())
