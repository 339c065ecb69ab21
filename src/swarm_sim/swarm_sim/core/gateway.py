"""Virtual robots and a virtual USB radio gateway speaking the swarm radio protocol over a pty.

Three layers, so that most of it is testable without any I/O:

* :class:`VirtualRobot` (pure, time handed in): the firmware of one robot as the protocol sees
  it. It samples a pluggable :data:`SensorSource` at its IMU ticks (350 Hz, its own clock with
  a settable error) and at its ToF rate, batches samples into payloads, answers pings, obeys
  wheel commands (with their dead-man timeout), start and stop, and reports its status.
* :class:`RadioSim` (pure, discrete-event): the robots plus one shared nRF24 channel (air time
  per attempt from :func:`~swarm_sim.core.protocol.transaction_time_s`, a seeded per-attempt
  loss, auto-retransmit) and the gateway's downlink by ACK payload (the latest wheel command
  per robot, other downlink messages first-in first-out). ``advance(t)`` returns the serial
  frames the gateway emits up to ``t``; ``from_pc(frame, t)`` takes what the PC sent.
* :class:`VirtualGateway` (I/O): runs a :class:`RadioSim` in real time in a thread behind a
  pseudo-terminal, at a stable path (a symlink, as a udev ``/dev/serial/by-id`` link would
  be), with :meth:`~VirtualGateway.unplug` / :meth:`~VirtualGateway.replug` to test recovery.

Sensor sources are called in non-decreasing ``t`` across all robots (one event queue), with
``t`` in seconds since the gateway started; commands reach ``on_command(robot_id, t, v, omega)``
in the same order. :class:`WorldSource` makes the simulated arena (``core.live.LiveSim``) the
robots' sensors and motors; ``virtual_swarm`` runs it behind a :class:`VirtualGateway`.
``python -m swarm_sim.core.gateway --robots 5`` runs a virtual gateway with a synthetic source
until interrupted.
"""

from __future__ import annotations

import argparse
from collections import deque
from dataclasses import dataclass
import errno
import math
import os
import select
import sys
import tempfile
import threading
import time
import tty
from typing import Callable, NamedTuple

import numpy as np

from swarm_sim.core import protocol as P

# ---------------------------------------------------------------------------------------------
# Sensor sources


class SensorSample(NamedTuple):
    """What a robot's sensors read at one instant: accel (m/s^2, sensor axes, gravity included)
    and the three ToF ranges (m; +inf = nothing in range), order center, left, right."""

    accel_mps2: tuple[float, float, float]
    tof_m: tuple[float, float, float]


#: ``source(robot_id, t) -> SensorSample``; ``t`` in seconds since the gateway started.
SensorSource = Callable[[int, float], SensorSample]
#: ``on_command(robot_id, t, v_mps, omega_rad_s)``: a robot changed its wheel command.
CommandSink = Callable[[int, float, float, float], None]


class StillSource:
    """A robot at rest on a flat floor: gravity on +z, constant ToF ranges."""

    def __init__(self, tof_m: tuple[float, float, float] = (0.5, math.inf, 0.8)):
        self.tof_m = tuple(float(r) for r in tof_m)

    def __call__(self, robot_id: int, t: float) -> SensorSample:
        """Return the constant reading."""
        return SensorSample((0.0, 0.0, P.STANDARD_GRAVITY), self.tof_m)


class SyntheticSource:
    """Gravity, white noise and, for vibrating robots, a sinusoid on z; seeded per robot.

    Args:
        generators: ``{robot_id: numpy Generator}`` (e.g. from ``SeedSequence(seed).spawn``).
        vibrating: ``vibrating(robot_id, t) -> bool``.
        noise_mps2: standard deviation of the per-axis noise, m/s^2.
        vib_mps2: vibration amplitude, m/s^2; ``vib_hz``: its frequency.
        tof_m: ``tof_m(robot_id, t) -> (c, l, r)`` metres.
    """

    def __init__(self, generators: dict, vibrating: Callable[[int, float], bool],
                 noise_mps2: float = 0.05, vib_mps2: float = 3.0, vib_hz: float = 120.0,
                 tof_m: Callable[[int, float], tuple] = lambda i, t: (0.5, math.inf, 0.8)):
        if not 0.0 <= noise_mps2 <= 10.0:
            raise ValueError(f'noise_mps2={noise_mps2} is out of range: must be in [0, 10]')
        if not 0.0 <= vib_mps2 <= 19.0:
            raise ValueError(f'vib_mps2={vib_mps2} is out of range: must be in [0, 19]')
        self._rng = dict(generators)
        self.vibrating = vibrating
        self.noise = float(noise_mps2)
        self.vib = float(vib_mps2)
        self.vib_hz = float(vib_hz)
        self.tof_m = tof_m

    def __call__(self, robot_id: int, t: float) -> SensorSample:
        """Return one reading of robot ``robot_id`` at ``t``."""
        n = self._rng[robot_id].standard_normal(3) * self.noise
        z = P.STANDARD_GRAVITY + n[2]
        if self.vibrating(robot_id, t):
            z += self.vib * math.sin(2.0 * math.pi * self.vib_hz * t)
        return SensorSample((float(n[0]), float(n[1]), float(z)), self.tof_m(robot_id, t))


class WorldSource:
    """The simulated arena as the sensors and motors of virtual robots (``virtual_swarm``).

    Robot ``i`` of the radio is row ``i - 1`` of ``live``'s World; radio time ``t`` is World
    time. Use the object as the :data:`SensorSource` and its :meth:`on_command` as the
    :data:`CommandSink` of :func:`make_sim`. The World is the one ``sim_node`` steps for the
    same seed (pattern, start poses, motor offsets, accelerometer and ToF streams); here it is
    stepped lazily, at its ``dt`` with the latest wheel command of every robot, as far as the
    readings asked for need. An accelerometer sample at ``t`` is the World's sample nearest
    ``t`` (the World samples at ``live.sensing.rate_hz`` on its own grid; a robot's crystal
    error makes it skip or repeat one about every ``1 / (rate * ppm)`` s), and LiveSim
    synthesises a chunk of samples at the end of its period from the poses then, so the World
    runs at most one ``accel_chunk_s`` ahead of the radio; a command received at ``t`` drives
    the World from its next step on (at most ``dt`` late, as in ``sim_node``). ToF readings are
    those of the World's current step.

    Args:
        live: a ``swarm_sim.core.live.LiveSim``; it is reset here to trial 0 of ``seed``.
        seed: the trial seed.
        history_s: accelerometer samples kept for robots whose clocks lag the others, s.
    """

    def __init__(self, live, seed: int, history_s: float = 1.0):
        if not 0.01 <= history_s <= 60.0:
            raise ValueError(f'history_s={history_s} is out of range: must be in [0.01, 60]')
        self.live = live
        live.reset(int(seed))
        self.n = int(live.config.n_robots)
        self.rate = float(live.sensing.rate_hz)
        self.commands = np.zeros((self.n, 2))
        self.steps = 0
        self.commands_received = 0
        self._history = max(1, int(round(history_s * self.rate)))
        self._chunks: deque = deque()     # (j0, j1, ax, ay, az): World samples [j0, j1)
        self._j_end = 0
        self._tof_m: np.ndarray | None = None

    @property
    def time(self) -> float:
        """The World's time, s."""
        return float(self.live.time)

    def _step(self) -> None:
        out = self.live.step(self.commands)
        self.steps += 1
        self._tof_m = None
        a = out.accel
        if a is not None:
            j0 = int(round(a.t0 * a.rate_hz))
            j1 = j0 + int(a.az.shape[1])
            self._chunks.append((j0, j1, a.ax, a.ay, a.az))
            self._j_end = j1

    def advance(self, t: float) -> None:
        """Step the World until its time reaches ``t`` (never back)."""
        while self.live.time < t - 1e-9:
            self._step()

    def on_command(self, robot_id: int, t: float, v_mps: float, omega_rad_s: float) -> None:
        """A robot's wheel command changed at ``t``: the World drives it from now on."""
        self._row(robot_id)
        self.advance(t)
        self.commands[robot_id - 1] = (v_mps, omega_rad_s)
        self.commands_received += 1

    def _row(self, robot_id: int) -> int:
        if not 1 <= robot_id <= self.n:
            raise ValueError(f'robot_id={robot_id} is out of range: must be in [1, {self.n}]')
        return robot_id - 1

    def __call__(self, robot_id: int, t: float) -> SensorSample:
        """The reading of robot ``robot_id`` at ``t``."""
        i = self._row(robot_id)
        self.advance(t)
        j = max(0, int(round(t * self.rate)))
        while self._j_end <= j:
            self._step()
        while len(self._chunks) > 1 and self._chunks[0][1] <= j - self._history:
            self._chunks.popleft()
        accel = None
        for j0, j1, ax, ay, az in reversed(self._chunks):
            if j0 <= j < j1:
                k = j - j0
                accel = (float(ax[i, k]), float(ay[i, k]), float(az[i, k]))
                break
        if accel is None:      # older than the history: the oldest sample kept
            _, _, ax, ay, az = self._chunks[0]
            accel = (float(ax[i, 0]), float(ay[i, 0]), float(az[i, 0]))
        if self._tof_m is None:
            self._tof_m = self.live.world.tof() / 1000.0
        tof = self._tof_m[i]
        return SensorSample(accel, (float(tof[0]), float(tof[1]), float(tof[2])))


# ---------------------------------------------------------------------------------------------
# One virtual robot (pure)


@dataclass(frozen=True)
class VirtualRobotParams:
    """Fixed properties of a virtual robot.

    ``clock_ppm``: its crystal's error (its ticks come that much faster); ``boot_ticks``: its
    tick counter at gateway time 0; ``tx_queue``: payloads its firmware buffers for sending;
    ``idle_status_hz``: status rate before a Start.
    """

    robot_id: int
    rate_hz: float = P.IMU_RATE_HZ
    clock_ppm: float = 0.0
    boot_ticks: int = 0
    battery_mv: int = 3900
    fw_version: int = 1
    tx_queue: int = 64
    idle_status_hz: float = 2.0

    def __post_init__(self):
        P._check('robot_id', self.robot_id, P.MIN_ROBOT_ID, P.MAX_ROBOT_ID)
        if not 1.0 <= self.rate_hz <= 2000.0:
            raise ValueError(f'rate_hz={self.rate_hz} is out of range: must be in [1, 2000]')
        if not -1000.0 <= self.clock_ppm <= 1000.0:
            raise ValueError(f'clock_ppm={self.clock_ppm} is out of range: '
                             'must be in [-1000, 1000]')
        P._check('boot_ticks', self.boot_ticks, 0, 2**31)
        P._check('tx_queue', self.tx_queue, 1, 4096)
        if not 0.0 < self.idle_status_hz <= 10.0:
            raise ValueError(f'idle_status_hz={self.idle_status_hz} is out of range: '
                             'must be in (0, 10]')


class _Pong(NamedTuple):
    t_rx: float
    echo_us: int


class VirtualRobot:
    """The protocol behaviour of one robot's firmware; every method takes the time ``t``.

    Outgoing payloads wait in :attr:`outbox` (``(ready_t, payload-or-pending-pong)``) for the
    channel; :meth:`build` turns the head into bytes at the moment it is sent.
    """

    def __init__(self, params: VirtualRobotParams, source: SensorSource,
                 on_command: CommandSink | None = None):
        self.p = params
        self.id = params.robot_id
        self.source = source
        self.on_command = on_command
        self._rate = params.rate_hz * (1.0 + params.clock_ppm * 1e-6)
        self.running = False
        self.mode = P.ACCEL_OFF
        self.gate = P.GATE_ALWAYS
        self.tof_hz = 0
        self.status_hz = params.idle_status_hz
        self.cmd = (0, 0)                  # WheelCmd counts (v, omega)
        self.outbox: deque = deque()
        self.tx_retries = 0
        self.tx_failed = 0
        self.rx_ok = 0
        self.rx_lost = 0
        self.overflow = 0
        self._seq = {t: 0 for t in P.UPLINK_TYPES}
        self._rx_seq = {t: P.SeqTracker() for t in P.DOWNLINK_TYPES}
        self._buf: list = []               # pending samples (counts)
        self._buf_tick = 0
        self._k_next = 0                   # next tick to sample
        self._t_sample = math.inf
        self._t_tof = math.inf
        self._t_status = 0.0
        self._t_deadman = math.inf
        self.sent: dict = {t: 0 for t in P.UPLINK_TYPES}   # payloads built, per type

    # --- clock -----------------------------------------------------------------------------

    def tick_time(self, k: float) -> float:
        """Gateway time of this robot's IMU tick ``k``."""
        return (k - self.p.boot_ticks) / self._rate

    def tick_at(self, t: float) -> int:
        """This robot's tick counter at gateway time ``t`` (the last tick at or before t)."""
        return self.p.boot_ticks + math.floor(t * self._rate + 1e-9)

    def _first_tick_from(self, t: float) -> int:
        return self.p.boot_ticks + math.ceil(t * self._rate - 1e-9)

    # --- schedule --------------------------------------------------------------------------

    @property
    def streaming(self) -> bool:
        """Whether accel samples are being taken now."""
        return (self.running and self.mode != P.ACCEL_OFF
                and (self.gate == P.GATE_ALWAYS or self.cmd == (0, 0)))

    @property
    def per_packet(self) -> int:
        """Samples in a full accel payload in the current mode."""
        return P.XYZ_PER_PACKET if self.mode == P.ACCEL_XYZ else P.MAG_PER_PACKET

    def next_time(self) -> float:
        """Time of this robot's next internal event."""
        return min(self._t_sample, self._t_tof, self._t_status, self._t_deadman)

    def next_emit_time(self) -> float:
        """Time at which the robot will next queue a payload by itself (for wake-ups)."""
        t = min(self._t_tof, self._t_status, self._t_deadman)
        if self._t_sample < math.inf:
            t = min(t, self.tick_time(self._k_next + self.per_packet - len(self._buf) - 1))
        return t

    def step(self, t: float) -> None:
        """Process every internal event due at ``t`` (call with ``t == next_time()``)."""
        if self._t_deadman <= t:
            self._t_deadman = math.inf
            if self.cmd != (0, 0):
                self._set_cmd((0, 0), t)
        if self._t_sample <= t:
            self._sample(t)
        if self._t_tof <= t:
            s = self.source(self.id, self._t_tof)
            mm = tuple(P.range_to_mm(r) for r in s.tof_m)
            self._queue(t, P.Tof(self.id, self._next(P.T_TOF), self.tick_at(t) & 0xFFFF, mm))
            self._t_tof += 1.0 / self.tof_hz
        if self._t_status <= t:
            self._queue(t, self._status(t))
            self._t_status += 1.0 / self.status_hz

    def _sample(self, t: float) -> None:
        k = self._k_next
        s = self.source(self.id, self.tick_time(k))
        c = [max(-0x8000, min(0x7FFF, round(a / P.ACCEL_LSB_MPS2))) for a in s.accel_mps2]
        if not self._buf:
            self._buf_tick = k
        if self.mode == P.ACCEL_XYZ:
            self._buf.extend(c)
            full = len(self._buf) // 3 >= P.XYZ_PER_PACKET
        else:
            self._buf.append(min(0xFFFF, round(math.sqrt(c[0] ** 2 + c[1] ** 2 + c[2] ** 2))))
            full = len(self._buf) >= P.MAG_PER_PACKET
        if full:
            self._flush(t)
        self._k_next = k + 1
        self._t_sample = self.tick_time(self._k_next)

    def _flush(self, t: float) -> None:
        if not self._buf:
            return
        tick = self._buf_tick & 0xFFFF
        if self.mode == P.ACCEL_XYZ:
            msg = P.AccelXyz(self.id, self._next(P.T_ACCEL_XYZ), tick, tuple(self._buf))
        else:
            msg = P.AccelMag(self.id, self._next(P.T_ACCEL_MAG), tick, tuple(self._buf))
        self._buf = []
        self._queue(t, msg)

    def _next(self, typ: int) -> int:
        s = self._seq[typ]
        self._seq[typ] = (s + 1) & 0xFFFF
        return s

    def _queue(self, t: float, item) -> None:
        if len(self.outbox) >= self.p.tx_queue:
            self.outbox.popleft()
            self.overflow += 1
            self.tx_failed += 1
        if isinstance(item, _Pong):
            self.outbox.appendleft((t, item))
        else:
            self.outbox.append((t, P.encode_payload(item)))

    def _status(self, t: float) -> P.Status:
        st = P.STATE_RUNNING if self.running else P.STATE_IDLE
        return P.Status(self.id, self._next(P.T_STATUS), self.tick_at(t) & 0xFFFFFFFF,
                        self.p.battery_mv, st, self.mode, self.gate,
                        self.tx_retries & 0xFFFF, self.tx_failed & 0xFFFF, self.rx_ok & 0xFFFF,
                        self.rx_lost & 0xFFFF, self.p.fw_version)

    def _update_stream(self, t: float, was: bool) -> None:
        now = self.streaming
        if now and not was:
            self._buf = []
            self._k_next = self._first_tick_from(t)
            self._t_sample = self.tick_time(self._k_next)
        elif was and not now:
            self._flush(t)
            self._t_sample = math.inf

    def _set_cmd(self, cmd: tuple[int, int], t: float) -> None:
        was = self.streaming
        changed = cmd != self.cmd
        self.cmd = cmd
        self._update_stream(t, was)
        if changed and self.on_command is not None:
            self.on_command(self.id, t, cmd[0] * P.V_UNIT_MPS, cmd[1] * P.OMEGA_UNIT_RAD_S)

    # --- radio -----------------------------------------------------------------------------

    def build(self, item, t: float) -> bytes:
        """The bytes of an outbox item sent at ``t`` (a pong gets its hold time now)."""
        if isinstance(item, _Pong):
            hold = max(0, round((t - item.t_rx) * 1e6))
            msg = P.Heartbeat(self.id, self._next(P.T_HEARTBEAT), self.tick_at(t) & 0xFFFFFFFF,
                              item.echo_us, min(hold, 0xFFFFFFFF))
            item = P.encode_payload(msg)
        self.sent[item[0] & 0x0F] += 1
        return item

    def receive(self, payload: bytes, t: float) -> None:
        """A downlink payload arrived at ``t`` (in the ACK of one of our packets)."""
        try:
            msg = P.decode_payload(payload)
        except P.ProtocolError:
            return
        if msg.robot_id != self.id or msg.TYPE not in P.DOWNLINK_TYPES:
            return
        use, lost = self._rx_seq[msg.TYPE].update(msg.seq)
        self.rx_ok += 1
        self.rx_lost += lost
        if not use:
            return
        if isinstance(msg, P.WheelCmd):
            self._t_deadman = t + msg.timeout_ms / 1000.0 if msg.timeout_ms else math.inf
            self._set_cmd((msg.v, msg.omega), t)
        elif isinstance(msg, P.Ping):
            self._queue(t, _Pong(t, msg.pc_us))
        elif isinstance(msg, P.Start):
            was = self.streaming
            if was and msg.accel_mode != self.mode:
                self._flush(t)
            self.running = True
            self.mode, self.gate = msg.accel_mode, msg.accel_gate
            self.tof_hz = msg.tof_hz
            self._t_tof = t if msg.tof_hz else math.inf
            self.status_hz = msg.status_hz if msg.status_hz else self.p.idle_status_hz
            self._t_status = min(self._t_status, t + 1.0 / self.status_hz)
            self._update_stream(t, was and msg.accel_mode == self.mode)
        elif isinstance(msg, P.Stop):
            was = self.streaming
            self.running = False
            self._t_tof = math.inf
            self._t_deadman = math.inf
            self.status_hz = self.p.idle_status_hz
            self._update_stream(t, was)
            self._set_cmd((0, 0), t)


# ---------------------------------------------------------------------------------------------
# The swarm, the channel and the gateway (pure, discrete-event)


@dataclass(frozen=True)
class ChannelParams:
    """The shared radio channel.

    ``loss``: probability that one attempt (packet or its ACK) is lost; ``retries``: the
    nRF24's auto-retransmit count (ARC); ``retry_delay_s``: its delay (ARD);
    ``downlink_depth``: non-wheel downlink messages the gateway holds per robot.
    """

    loss: float = 0.0
    retries: int = 3
    retry_delay_s: float = 500e-6
    downlink_depth: int = 4
    status_period_s: float = 1.0
    air: P.AirParams = P.AirParams()

    def __post_init__(self):
        if not 0.0 <= self.loss <= 1.0:
            raise ValueError(f'loss={self.loss} is out of range: must be in [0, 1]')
        P._check('retries', self.retries, 0, 15)
        if not 250e-6 <= self.retry_delay_s <= 4000e-6:
            raise ValueError(f'retry_delay_s={self.retry_delay_s} is out of range: '
                             'must be in [250e-6, 4000e-6]')
        P._check('downlink_depth', self.downlink_depth, 1, 64)
        if not 0.05 <= self.status_period_s <= 60.0:
            raise ValueError(f'status_period_s={self.status_period_s} is out of range: '
                             'must be in [0.05, 60]')


@dataclass
class GatewayCounters:
    """What the virtual gateway counts (reported in GatewayStatus and used by tests)."""

    rx_packets: int = 0
    lost_packets: int = 0        # uplink packets given up after all retries
    tx_loaded: int = 0           # downlink payloads delivered in an ACK
    tx_dropped: int = 0          # downlink payloads dropped (queue full, unknown robot)
    serial_bad: int = 0          # frames from the PC that did not decode
    serial_in: int = 0           # frames from the PC that did


class _Tx(NamedTuple):
    robot: VirtualRobot
    payload: bytes
    ack: P.DownlinkMessage | None
    end: float
    ok: bool
    attempts: int


class RadioSim:
    """Robots + one shared channel + the gateway, as one discrete-event simulation.

    The channel serves the oldest ready packet of any robot (an ideal scheduler, as the TDMA
    slots of docs/radio-protocol.md approximate); each attempt occupies the channel for its
    transaction time and fails with probability ``loss`` (one uniform from ``rng``).
    """

    def __init__(self, robots: list[VirtualRobot], params: ChannelParams = ChannelParams(),
                 rng: np.random.Generator | None = None, fw_version: int = 1):
        if params.loss > 0 and rng is None:
            raise ValueError('rng is required when loss > 0')
        self.robots = list(robots)
        self.by_id = {r.id: r for r in self.robots}
        if len(self.by_id) != len(self.robots):
            raise ValueError('robot ids must be unique')
        self.params = params
        self.rng = rng
        self.fw_version = fw_version
        self.counters = GatewayCounters()
        self.now = 0.0
        self._tx: _Tx | None = None
        self._free_at = 0.0
        self._wheel: dict = {}                  # robot_id -> pending WheelCmd
        self._ctrl: dict = {r.id: deque() for r in self.robots}
        self._t_gw_status = params.status_period_s
        self._pipe = {r.id: min(i, 5) for i, r in enumerate(self.robots)}
        self.muted: set = set()

    def mute(self, robot_id: int, muted: bool = True) -> None:
        """Make a robot unreachable (out of range, battery out): every attempt of it fails,
        without drawing from ``rng``. Thread-safe enough for tests (one set operation)."""
        (self.muted.add if muted else self.muted.discard)(robot_id)

    # --- PC side ---------------------------------------------------------------------------

    def from_pc(self, frame, t: float) -> None:
        """A decoded frame (or ``None`` for a bad one) arrived from the PC at ``t``."""
        if not isinstance(frame, P.RadioTx):
            self.counters.serial_bad += 1
            return
        self.counters.serial_in += 1
        msg = frame.message
        if msg.robot_id not in self.by_id:
            self.counters.tx_dropped += 1
            return
        if isinstance(msg, P.WheelCmd):
            if msg.robot_id in self._wheel:
                self.counters.tx_dropped += 1    # superseded before it could be delivered
            self._wheel[msg.robot_id] = msg
            return
        q = self._ctrl[msg.robot_id]
        if len(q) >= self.params.downlink_depth:
            q.popleft()
            self.counters.tx_dropped += 1
        q.append(msg)

    # --- event loop ------------------------------------------------------------------------

    def _downlink_head(self, rid: int):
        q = self._ctrl[rid]
        if q:
            return q[0]
        return self._wheel.get(rid)

    def _try_start(self, t: float) -> None:
        if self._tx is not None:
            return
        best = None
        for r in self.robots:
            if r.outbox and (best is None or r.outbox[0][0] < best.outbox[0][0]):
                best = r
        if best is None:
            return
        start = max(best.outbox[0][0], self._free_at, t)
        if start > t:
            return
        _, item = best.outbox.popleft()
        payload = best.build(item, start)
        ack = self._downlink_head(best.id)
        ack_len = 0 if ack is None else len(P.encode_payload(ack))
        p = self.params
        dur = 0.0
        ok = False
        attempts = 0
        muted = best.id in self.muted
        for a in range(p.retries + 1):
            attempts += 1
            dur += P.transaction_time_s(len(payload), ack_len, p.air)
            if not muted and (p.loss <= 0.0 or self.rng.random() >= p.loss):
                ok = True
                break
            dur += p.retry_delay_s
        self._tx = _Tx(best, payload, ack, start + dur, ok, attempts)

    def _channel_time(self) -> float:
        if self._tx is not None:
            return self._tx.end
        ready = [r.outbox[0][0] for r in self.robots if r.outbox]
        return max(min(ready), self._free_at) if ready else math.inf

    def next_time(self) -> float:
        """Time of the next event of any kind."""
        return min(min((r.next_time() for r in self.robots), default=math.inf),
                   self._channel_time(), self._t_gw_status)

    def next_wake(self) -> float:
        """Earliest time at which :meth:`advance` may produce a frame (for a real-time loop)."""
        t = min(self._channel_time(), self._t_gw_status)
        for r in self.robots:
            t = min(t, r.next_emit_time())
        return t

    def gw_us(self, t: float) -> int:
        """The gateway's microsecond clock at ``t``."""
        return int(round(t * 1e6)) & 0xFFFFFFFF

    def advance(self, t: float) -> list[tuple[float, P.Frame]]:
        """Run every event up to ``t``; return the frames the gateway sends, in time order."""
        out: list[tuple[float, P.Frame]] = []
        while True:
            t_robot = math.inf
            robot = None
            for r in self.robots:
                tr = r.next_time()
                if tr < t_robot:
                    t_robot, robot = tr, r
            t_chan = self._channel_time()
            t_next = min(t_robot, t_chan, self._t_gw_status)
            if t_next > t:
                break
            self.now = t_next
            if t_chan <= t_next and self._tx is None:
                self._try_start(t_next)
            elif t_chan <= t_next:
                out.extend(self._complete(t_next))
            elif t_robot <= t_next:
                robot.step(t_next)
            else:
                c = self.counters
                out.append((t_next, P.GatewayStatus(
                    self.gw_us(t_next), c.rx_packets & 0xFFFFFFFF, 0,
                    c.tx_loaded & 0xFFFFFFFF, c.tx_dropped & 0xFFFF, c.serial_bad & 0xFFFF,
                    self.fw_version)))
                self._t_gw_status += self.params.status_period_s
        self.now = max(self.now, t)
        return out

    def _complete(self, t: float) -> list[tuple[float, P.Frame]]:
        tx = self._tx
        self._tx = None
        self._free_at = t
        r = tx.robot
        r.tx_retries += tx.attempts - 1
        if not tx.ok:
            r.tx_failed += 1
            self.counters.lost_packets += 1
            return []
        self.counters.rx_packets += 1
        out = []
        try:
            msg = P.decode_payload(tx.payload)
            flags = P.RX_FLAG_RPD | (P.RX_FLAG_ACK_PAYLOAD if tx.ack is not None else 0)
            out.append((t, P.RadioRx(msg, self.gw_us(t), self._pipe[r.id], flags)))
        except P.ProtocolError:  # pragma: no cover - our own robots send valid payloads
            pass
        if tx.ack is not None:
            q = self._ctrl[r.id]
            if q and q[0] is tx.ack:
                q.popleft()
            elif self._wheel.get(r.id) is tx.ack:
                del self._wheel[r.id]
            self.counters.tx_loaded += 1
            r.receive(P.encode_payload(tx.ack), t)
        return out


def make_sim(n_robots: int, source: SensorSource, on_command: CommandSink | None = None,
             channel: ChannelParams = ChannelParams(), seed: int = 0,
             clock_ppm: float = 30.0, **robot_params) -> RadioSim:
    """A :class:`RadioSim` of robots 1..n with seeded clock errors and boot times.

    Robot ``i`` gets a clock error uniform in ``[-clock_ppm, clock_ppm]`` and a boot tick
    count uniform in [0, 10 min), from child ``i`` of ``SeedSequence(seed)``; the channel's
    loss stream is child ``n``. ``robot_params`` go to every :class:`VirtualRobotParams`.
    """
    if not 1 <= n_robots <= P.MAX_ROBOT_ID:
        raise ValueError(f'n_robots={n_robots} is out of range: must be in [1, 250]')
    gens = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(n_robots + 1)]
    robots = []
    for i in range(n_robots):
        g = gens[i]
        ppm = float(g.uniform(-clock_ppm, clock_ppm))
        boot = int(g.integers(0, int(600 * P.IMU_RATE_HZ)))
        robots.append(VirtualRobot(VirtualRobotParams(i + 1, clock_ppm=ppm, boot_ticks=boot,
                                                      **robot_params), source, on_command))
    return RadioSim(robots, channel, gens[n_robots])


# ---------------------------------------------------------------------------------------------
# The virtual gateway behind a pseudo-terminal (I/O)


class VirtualGateway:
    """A :class:`RadioSim` in real time behind a pty, reachable at a stable path.

    Args:
        sim: the simulation to run; its time 0 is :meth:`start`.
        link_path: path of the symlink to the pty (default: in a fresh temporary folder).
        clock: monotonic clock, seconds.
        record: keep ``(t, wire bytes, frame)`` of every frame written to the PC in
            :attr:`written` (and of those dropped while unplugged in :attr:`dropped`).
        max_pending: bytes of output held while the PC does not read; beyond it frames drop.
        time_scale: simulated seconds per second of ``clock`` (a real-time factor: 2.0 runs
            the robots, their IMU clocks and the channel twice as fast as the wall).
    """

    def __init__(self, sim: RadioSim, link_path: str | None = None,
                 clock: Callable[[], float] = time.monotonic, record: bool = False,
                 max_pending: int = 65536, time_scale: float = 1.0):
        if not 0.01 <= time_scale <= 100.0:
            raise ValueError(f'time_scale={time_scale} is out of range: must be in [0.01, 100]')
        self.time_scale = float(time_scale)
        self.sim = sim
        self._tmpdir = None
        if link_path is None:
            self._tmpdir = tempfile.mkdtemp(prefix='vgw-')
            link_path = os.path.join(self._tmpdir, 'ttyVGW0')
        self.port = link_path
        self.clock = clock
        self.record = record
        self.max_pending = max_pending
        self.written: list = []
        self.dropped: list = []
        self.overflow_frames = 0
        self.decoder = P.FrameDecoder()
        self._lock = threading.Lock()
        self._master = -1
        self._slave = -1
        self._pending = bytearray()
        self._want_plugged = True
        self._plugged = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._wake_r, self._wake_w = os.pipe()
        self._t0 = 0.0
        self.error: BaseException | None = None

    # --- control (any thread) --------------------------------------------------------------

    def start(self) -> 'VirtualGateway':
        """Create the pty and start the thread; returns self."""
        self._t0 = self.clock()
        self._plug()
        self._thread = threading.Thread(target=self._run, name='virtual-gateway', daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread, close the pty, remove the link."""
        self._stop.set()
        self._wake()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._unplug()
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        if self._tmpdir is not None:
            try:
                os.rmdir(self._tmpdir)
            except OSError:
                pass

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    @property
    def t0(self) -> float:
        """The clock's reading at simulation time 0 (true sample times are
        ``t0 + tick_time / time_scale``)."""
        return self._t0

    def sim_time(self) -> float:
        """Simulated seconds since :meth:`start`: ``(clock() - t0) * time_scale``."""
        return (self.clock() - self._t0) * self.time_scale

    @property
    def plugged(self) -> bool:
        """Whether the pty currently exists."""
        return self._plugged

    def unplug(self) -> None:
        """Pull the USB cable: the pty and the link disappear, output is dropped."""
        self._want_plugged = False
        self._wake()
        self._wait_for(False)

    def replug(self) -> None:
        """Plug it back in: a new pty behind the same link path."""
        self._want_plugged = True
        self._wake()
        self._wait_for(True)

    def _wait_for(self, state: bool, timeout: float = 5.0) -> None:
        t_end = time.monotonic() + timeout
        while self._plugged != state and time.monotonic() < t_end:
            if self._thread is None or not self._thread.is_alive():
                (self._plug if state else self._unplug)()
                return
            time.sleep(0.002)

    def _wake(self) -> None:
        try:
            os.write(self._wake_w, b'x')
        except OSError:
            pass

    # --- pty ---------------------------------------------------------------------------------

    def _plug(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        tmp = self.port + '.new'
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        os.symlink(os.ttyname(slave), tmp)
        os.replace(tmp, self.port)
        with self._lock:
            self._master, self._slave = master, slave
            self._pending.clear()
            self.decoder.reset()
            self._plugged = True

    def _unplug(self) -> None:
        with self._lock:
            m, s = self._master, self._slave
            self._master = self._slave = -1
            self._plugged = False
            self._pending.clear()
        try:
            os.unlink(self.port)
        except FileNotFoundError:
            pass
        for fd in (m, s):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass

    # --- the loop ------------------------------------------------------------------------------

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                if self._want_plugged != self._plugged:
                    (self._plug if self._want_plugged else self._unplug)()
                now = self.sim_time()
                if self._plugged:
                    self._read(now)
                for t, frame in self.sim.advance(now):
                    self._emit(t, frame)
                if self._plugged and self._pending:
                    self._flush()
                wait = (self.sim.next_wake() - self.sim_time()) / self.time_scale
                wait = min(max(wait, 0.0), 0.05)
                rlist = [self._wake_r] + ([self._master] if self._plugged else [])
                wlist = [self._master] if self._plugged and self._pending else []
                r, _, _ = select.select(rlist, wlist, [], wait)
                if self._wake_r in r:
                    os.read(self._wake_r, 4096)
        except BaseException as e:  # noqa: B036 - reported to the owner, never silently lost
            self.error = e
            raise

    def _read(self, now: float) -> None:
        while True:
            try:
                data = os.read(self._master, 4096)
            except BlockingIOError:
                return
            except OSError as e:
                if e.errno == errno.EIO:     # no reader attached yet / it closed: fine
                    return
                raise
            if not data:
                return
            for d in self.decoder.feed(data):
                self.sim.from_pc(d.frame, now)

    def _emit(self, t: float, frame: P.Frame) -> None:
        wire = P.encode_frame(frame)
        if not self._plugged:
            if self.record:
                self.dropped.append((t, wire, frame))
            return
        if len(self._pending) + len(wire) > self.max_pending:
            self.overflow_frames += 1
            if self.record:
                self.dropped.append((t, wire, frame))
            return
        self._pending += wire
        if self.record:
            self.written.append((t, wire, frame))

    def _flush(self) -> None:
        try:
            n = os.write(self._master, self._pending)
        except BlockingIOError:
            return
        except OSError as e:
            if e.errno == errno.EIO:
                return
            raise
        del self._pending[:n]


# ---------------------------------------------------------------------------------------------
# Command line: a virtual gateway for manual runs of the whole stack


SOURCES = {
    'still': lambda n, seed: StillSource(),
    'synthetic': lambda n, seed: SyntheticSource(
        {i + 1: np.random.default_rng(s)
         for i, s in enumerate(np.random.SeedSequence(seed).spawn(n))},
        vibrating=lambda i, t: i % 2 == 1),
}


def main(argv: list[str] | None = None) -> int:
    """Run a virtual gateway until interrupted (or for ``--duration`` seconds)."""
    ap = argparse.ArgumentParser(prog='python -m swarm_sim.core.gateway', description=__doc__
                                 .split('\n')[0])
    ap.add_argument('--robots', type=int, default=5, help='robots 1..N (default 5)')
    ap.add_argument('--link', default=None, help='symlink path to the pty (default: a temp dir)')
    ap.add_argument('--source', choices=sorted(SOURCES), default='synthetic')
    ap.add_argument('--loss', type=float, default=0.0, help='per-attempt loss probability')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--duration', type=float, default=0.0, help='seconds; 0 = until Ctrl-C')
    a = ap.parse_args(argv)
    src = SOURCES[a.source](a.robots, a.seed)
    sim = make_sim(a.robots, src, channel=ChannelParams(loss=a.loss), seed=a.seed)
    gw = VirtualGateway(sim, a.link).start()
    print(f'virtual gateway: {a.robots} robots at {gw.port} t0={gw.t0:.9f}', flush=True)
    try:
        t_end = time.monotonic() + a.duration if a.duration > 0 else math.inf
        while time.monotonic() < t_end and gw.error is None:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        gw.stop()
    return 0 if gw.error is None else 1


if __name__ == '__main__':
    sys.exit(main())
