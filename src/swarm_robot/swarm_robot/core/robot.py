"""One robot, event-driven: the robot's compiled step wired for a robot that lives in time.

``robot_node`` is a thin ROS shell around ``Robot``: each callback hands its message's numbers
to a method here, and ``step`` runs one control step. Nothing here knows about ROS. The step
itself is ``kernels.step_row`` (sense, observe, decide, broadcast, receive, walk), the very
function the batch engine's trial loop calls for every robot of every trial; this class only
gathers its inputs from asynchronous messages and hands its outputs back:

- ToF: the latest range of each sensor, with its stamp.
- Sensing: the sample window of each pause. In ``request`` mode (the sim) the robot asks for
  it when a pause starts (``StepResult.sample_request``) and gets it as one message
  (``on_window``: raw samples, or the energy where the sensor model draws it directly); in
  ``stream`` mode (the radio bridge, real robots) it cuts the window from the accelerometer
  stream it buffers (``on_accel``). The window's energy (``sensors.window_energy``'s rule:
  high-pass + RMS of the float32 samples) is thresholded at ``theta_e``. A window whose
  samples are not in yet is waited for (``window_wait_s``; then the sample counts as missed).
- Checks: every input is checked against what can be true before it is used (``guard``):
  a window only for the request it answers, at the configured rate, of a length in range
  (1 sample to ``MAX_WINDOW_S``), with finite
  samples within the IMU's range; a chunk stamped within ``accel_history_s`` behind and
  ``guard.MAX_AHEAD_S`` ahead of the robot's clock; an opinion only from another roster id,
  of a kind the trial's strategy sends, stamped no later than the clock allows, and not
  more than ``MAX_SEQ_JUMP`` ahead of its sender's last. A rejection is counted by reason
  (``Counters.rejections``; their total is ``malformed_inputs``).
- Messages: every opinion heard goes through the duplicate filter, then waits in the inbox;
  a step takes the opinions stamped before it, in sender order, and puts each through the
  broadcast's link model (``LinkReplay``: the uniform that decides the copy's fate is the one
  the batch engine draws from the sender's radio stream, rebuilt here from the seed).

``ready(now, expected)`` says whether every input of the step at ``now`` is in (used by a
lock-step trial, where a step waits for its inputs, so a live robot steps exactly as its batch
twin does).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import math

import numpy as np

from . import brain, kernels, rng
from .guard import MAX_AHEAD_S, Rejections
from .params import FAULTS, RobotConfig
from .receive import RxQueue, SeqFilter
from .rng import child_seed, Streams
from .vibration import magnitude, rms_energy
from .walk import WalkState

KIND_OBSERVATION, KIND_DECISION, KIND_SOFT = 0, 1, 2
MAX_SENDERS = 65536
# the kinds of opinion each strategy sends (Opinion.KIND_*)
KINDS_OF = {'none': (KIND_OBSERVATION,), 'positive': (KIND_OBSERVATION, KIND_DECISION),
            'soft': (KIND_SOFT,)}
MAX_ACCEL = 16 * 9.80665     # m/s^2: the MPU6050's widest range, +-16 g per axis
MAX_ENERGY = 1e3             # m/s^2 RMS: far above any window of samples within MAX_ACCEL
MAX_SEQ_JUMP = 256           # how far a sender's seq may move on at once (lost in a row)
MAX_CHUNK_S = 2.0            # s of samples one accelerometer chunk may hold
MAX_WINDOW_S = 60.0          # s of samples one sample window may hold (window_s's bound)
SAMPLE_SOURCES = ('request', 'stream')
_EPS = 1e-9


@dataclass
class Outgoing:
    """A message to broadcast."""

    seq: int
    value: int
    kind: int
    stamp: float


@dataclass
class SampleRequest:
    """Ask the sensor for the window of the pause that starts now (request mode)."""

    seq: int
    stamp: float


@dataclass
class StepResult:
    """What one control step asks the node to publish."""

    v: float
    omega: float
    opinion: Outgoing | None = None
    sample_request: SampleRequest | None = None
    state_changed: bool = False
    decision_changes: list = field(default_factory=list)  # (time, old, new)
    energy: float = math.nan


@dataclass
class Counters:
    """What a RobotState reports besides the belief."""

    msgs_sent: int = 0
    msgs_received: int = 0
    msgs_dropped: int = 0
    msgs_duplicate: int = 0
    malformed_inputs: int = 0
    accel_chunks_lost: int = 0
    samples_missed: int = 0
    msgs_screened: int = 0
    rejections: Rejections = field(default_factory=Rejections)
    last_reason: str = ''

    def reject(self, reason: str) -> None:
        """Count one rejected input (``malformed_inputs`` is the total)."""
        self.rejections.add(reason)
        self.last_reason = reason
        self.malformed_inputs += 1


@dataclass(frozen=True)
class LinkParams:
    """The broadcast's link model as a robot applies it (``swarm_sim.core.radio``'s fields,
    without the range limit, which needs the sender's position)."""

    drop_prob: float = 0.0
    ge_mean_good_s: float = 30.0
    ge_mean_bad_s: float = 0.0
    ge_loss_bad: float = 1.0
    dup_prob: float = 0.0
    range_m: float = math.inf

    def __post_init__(self):
        for name in ('drop_prob', 'ge_loss_bad', 'dup_prob'):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f'{name}={v} is out of range: must be in [0, 1]')
        if self.range_m != math.inf:
            raise ValueError(f'range_m={self.range_m} is not allowed for a live robot: a '
                             "range limit needs the sender's position (batch engine only)")

    @property
    def bursty(self) -> bool:
        return self.ge_mean_bad_s > 0.0

    @property
    def ideal(self) -> bool:
        return self.drop_prob == 0.0 and not self.bursty and self.dup_prob == 0.0


class LinkReplay:
    """The fate of each copy of a broadcast that reaches robot ``me`` (0-based) of ``n``.

    The batch engine offers sender s's k-th broadcast (seq k) to the other robots in robot
    order, one uniform each from s's radio stream (``child_seed(seed, 0, RADIO, s)``): the
    copy for receiver r is decided by uniform (k - 1)(n - 1) + (r if r < s else r - 1) of that
    stream, through ``kernels.radio_link`` with the link's burst state. This class draws that
    same uniform, so a live robot loses exactly the copies its batch twin loses.
    """

    def __init__(self, seed: int, me: int, n: int, params: LinkParams):
        if not 0 <= me < n:
            raise ValueError(f'robot index {me} is out of range: must be in [0, {n - 1}]')
        self.seed, self.me, self.n, self.params = int(seed), int(me), int(n), params
        self.rp = kernels.radio_vector(params)
        self._gen: dict = {}
        self._drawn: dict = {}
        self._bad: dict = {}
        self._time: dict = {}
        self._out = (np.zeros(1, dtype=np.bool_), np.zeros(1, dtype=np.bool_),
                     np.zeros(1, dtype=np.bool_))

    def fate(self, sender: int, seq: int, stamp: float) -> tuple[bool, bool]:
        """``(arrived, duplicated)`` of the copy of ``sender``'s (0-based) broadcast ``seq``."""
        if self.params.ideal:
            return True, False
        if not 0 <= sender < self.n or sender == self.me:
            raise ValueError(f'sender {sender} is not another robot of this trial')
        if sender not in self._gen:
            self._gen[sender] = np.random.default_rng(child_seed(self.seed, 0, rng.RADIO,
                                                                 sender))
            self._drawn[sender] = 0
            self._bad[sender] = False
            self._time[sender] = -math.inf
        idx = self.me if self.me < sender else self.me - 1
        j = (int(seq) - 1) * (self.n - 1) + idx
        skip = j - self._drawn[sender]
        if skip < 0:
            raise ValueError(f'copy {seq} of sender {sender} was already decided')
        u = self._gen[sender].random(skip + 1)[-1]
        self._drawn[sender] = j + 1
        ok, dup, bad = self._out
        kernels.link_rows(np.array([u]), np.array([self._bad[sender]]),
                          np.array([self._time[sender]]), np.array([float(stamp)]), self.rp,
                          ok, dup, bad)
        if self.rp[kernels.R_BURSTY] != 0.0:
            self._bad[sender] = bool(bad[0])
            self._time[sender] = float(stamp)
        return bool(ok[0]), bool(dup[0])


class Robot:
    """A single robot: its compiled step fed from asynchronous inputs.

    Args:
        robot_id: this robot's id (1-based; robot index ``robot_id - 1`` of the seed layout).
        cfg: the robot's parameters.
        seed: the trial seed: the robot draws from the streams its batch twin (robot
            ``robot_id - 1`` of trial 0 of ``seed``) has.
        n_robots: robots in the trial (the link model's offsets); senders are ids 1..n_robots.
        link: the broadcast's link model (default: lossless).
        sample_source: 'request' (the sim sends each window on request) or 'stream'.
        accel_history_s: stream mode: how much accelerometer history to keep, s.
        window_wait_s: how long after a window ends to wait for its samples, s.
        min_window_fill: stream mode: fraction of a window's samples needed.
        fault: 'honest', or a fault of ``params.FAULTS`` (beyond the paper: a stuck sensor, a
            silent radio, a liar, a fixed opinion; ``kernels.faulty_obs`` /
            ``faulty_message``, as the batch engine's faulty robots).
    """

    def __init__(self, robot_id: int, cfg: RobotConfig, seed: int = 0, n_robots: int = 1,
                 link: LinkParams | None = None, sample_source: str = 'request',
                 accel_history_s: float = 3.0, window_wait_s: float = 0.5,
                 min_window_fill: float = 0.8, fault: str = 'honest'):
        if sample_source not in SAMPLE_SOURCES:
            raise ValueError(f'sample_source={sample_source!r} is not allowed: must be one of '
                             f'{", ".join(SAMPLE_SOURCES)}')
        if fault not in ('honest',) + FAULTS:
            raise ValueError(f'fault={fault!r} is not allowed: must be one of honest, '
                             f'{", ".join(FAULTS)}')
        self._fault = 0 if fault == 'honest' else FAULTS.index(fault) + 1
        if not 1 <= robot_id <= n_robots:
            raise ValueError(f'robot_id={robot_id} is out of range: must be in [1, n_robots='
                             f'{n_robots}]')
        self.robot_id = int(robot_id)
        self.n_robots = int(n_robots)
        self.cfg = cfg
        self.seed = int(seed)
        self.link = LinkReplay(seed, robot_id - 1, n_robots, LinkParams() if link is None
                               else link)
        self.sample_source = sample_source
        self.walk_streams = Streams([np.random.default_rng(
            child_seed(seed, 0, rng.WALK, robot_id - 1))])
        self.state = brain.BrainState.new(1, cfg.decision)
        self.walk = WalkState.new(1, self.walk_streams, cfg.walk)
        self.seq_filter = SeqFilter(1, MAX_SENDERS, max_ahead=MAX_SEQ_JUMP)
        self.chunk_seq = SeqFilter(1, 1, max_ahead=MAX_SEQ_JUMP)
        self.queue = RxQueue(1, cfg.receive.depth)
        self.counters = Counters()
        self._P = kernels.pack_config(cfg)
        self.tof_mm = np.full((1, 3), np.inf)
        self.tof_stamp = np.full(3, -math.inf)
        self._inbox: list = []            # (stamp, sender, seq, value) waiting for a step
        self._heard: dict = {}            # sender id -> highest seq heard
        self._window_due = False          # the last step ended a pause: sense at the next
        self._due_since: float | None = None
        self._req_seq = 0                 # windows requested
        self._windows: dict = {}          # request seq -> energy (request mode)
        self._answered = 0                # the last request seq a window was taken for
        self._accel_t: deque = deque()
        self._accel_a: deque = deque()
        self._accel_end = -math.inf
        self._accel_history_s = accel_history_s
        self._window_wait_s = window_wait_s
        self._min_fill = min_window_fill
        self._seq = 0
        self.last_energy = math.nan
        self.last_step: float | None = None
        self._rows = np.zeros(1, dtype=np.int64)
        self._buf_in = np.zeros((1, max(n_robots, 2)), dtype=np.int8)
        self._out_f = np.zeros((1, 2))
        self._out_i = np.zeros((1, 4), dtype=np.int64)
        self._chg = np.zeros((1, 2, 2), dtype=np.int64)
        # the sender screen (receive.screen_z > 0): messages heard from each sender, and ones
        self._screen = (np.zeros((1, n_robots), dtype=np.int64),
                        np.zeros((1, n_robots), dtype=np.int64))
        self._keep = np.zeros(1, dtype=bool)

    # inputs ---------------------------------------------------------------------------------

    def on_tof(self, index: int, range_m: float, max_range_m: float,
               stamp: float = -math.inf) -> bool:
        """A ToF reading of sensor ``index`` (0: 0 deg, 1: +25 deg, 2: -25 deg), m, taken at
        ``stamp``. Out of range (beyond ``max_range_m``) reads as nothing seen. Returns False
        (and counts it) for a malformed reading."""
        if index not in (0, 1, 2) or math.isnan(range_m) or range_m < 0:
            self.counters.reject('tof_value')
            return False
        self.tof_mm[0, index] = math.inf if range_m > max_range_m else range_m * 1000.0
        self.tof_stamp[index] = stamp
        return True

    def on_window(self, seq: int, ax, ay, az, energy: float = math.nan,
                  rate_hz: float | None = None) -> bool:
        """Request mode: the samples (or the drawn energy) of requested window ``seq``, taken
        at ``rate_hz`` (None: not checked). Returns False (and counts the reason) for a window
        that answers no open request, or whose rate, length or values cannot be the IMU's."""
        reason = self._window_problem(seq, ax, ay, az, energy, rate_hz)
        if reason is not None:
            self.counters.reject(reason)
            return False
        self._answered = seq
        if math.isfinite(energy):
            self._windows[seq] = float(energy)
        else:
            a = magnitude(*(np.asarray(v, dtype=np.float32) for v in (ax, ay, az)))
            self._windows[seq] = float(rms_energy(a[None, :], self.cfg.sensing)[0])
        return True

    def _window_problem(self, seq, ax, ay, az, energy, rate_hz) -> str | None:
        if self.sample_source != 'request':
            return 'window_unexpected'
        if seq != self._req_seq or seq <= self._answered:
            return 'window_seq'        # only the open request's, once
        if rate_hz is not None and not abs(rate_hz - self.cfg.sensing.rate_hz) <= (
                1e-6 * self.cfg.sensing.rate_hz):
            return 'window_rate'
        if math.isfinite(energy):
            return None if 0.0 <= energy <= MAX_ENERGY else 'window_energy'
        if not math.isnan(energy):
            return 'window_energy'
        ax, ay, az = (np.asarray(v, dtype=np.float32) for v in (ax, ay, az))
        if not (ax.shape == ay.shape == az.shape) or ax.ndim != 1 or not (
                0 < ax.size <= MAX_WINDOW_S * self.cfg.sensing.rate_hz):
            return 'window_length'
        if not all(np.isfinite(v).all() and np.abs(v).max() <= MAX_ACCEL for v in (ax, ay, az)):
            return 'window_values'
        return None

    def on_accel(self, t0: float, rate_hz: float, ax, ay, az, seq: int | None = None,
                 now: float | None = None) -> bool:
        """Stream mode: a chunk of accelerometer samples, the first at ``t0`` (s), received at
        robot time ``now`` (None: not checked).

        Returns False (and counts the reason) for a malformed chunk: unequal lengths or more
        than ``MAX_CHUNK_S`` of samples, a rate other than the IMU's, values beyond its range,
        a stamp outside [now - accel_history_s, now + MAX_AHEAD_S], samples older than what
        is buffered (out of order), or a seq far ahead of the last one's.
        """
        reason = self._chunk_problem(t0, rate_hz, ax, ay, az, now)
        if reason is not None:
            self.counters.reject(reason)
            return False
        if seq is not None:
            last = self.chunk_seq.newest(0, 0)
            resyncs = int(self.chunk_seq.n_resyncs[0])
            if not self.chunk_seq.accept([0], [0], [seq])[0]:
                self.counters.reject('chunk_seq')
                return False
            if last is not None and seq > last + 1 and self.chunk_seq.n_resyncs[0] == resyncs:
                self.counters.accel_chunks_lost += seq - last - 1
        ax, ay, az = (np.asarray(v, dtype=np.float32) for v in (ax, ay, az))
        t = t0 + np.arange(ax.size) / rate_hz
        self._accel_t.append(t)
        self._accel_a.append(magnitude(ax, ay, az))
        self._accel_end = t[-1] + 1.0 / rate_hz
        while self._accel_t and self._accel_t[0][-1] < self._accel_end - self._accel_history_s:
            self._accel_t.popleft()
            self._accel_a.popleft()
        return True

    def _chunk_problem(self, t0, rate_hz, ax, ay, az, now) -> str | None:
        ax, ay, az = (np.asarray(v, dtype=np.float32) for v in (ax, ay, az))
        rate = self.cfg.sensing.rate_hz
        if not (math.isfinite(rate_hz) and abs(rate_hz - rate) <= 1e-6 * rate):
            return 'chunk_rate'
        if not (ax.shape == ay.shape == az.shape) or ax.ndim != 1 or not (
                0 < ax.size <= MAX_CHUNK_S * rate):
            return 'chunk_length'
        if not all(np.isfinite(v).all() and np.abs(v).max() <= MAX_ACCEL for v in (ax, ay, az)):
            return 'chunk_values'
        if not math.isfinite(t0) or (now is not None and not (
                now - self._accel_history_s <= t0 <= now + MAX_AHEAD_S)):
            return 'chunk_stamp'
        if t0 < self._accel_end - 0.5 / rate_hz:
            return 'chunk_order'
        return None

    def on_opinion(self, sender_id: int, seq: int, value: int, stamp: float,
                   kind: int | None = None, now: float | None = None) -> bool:
        """A broadcast heard on the swarm topic, sent at ``stamp`` and heard at robot time
        ``now`` (None: not checked); True if it was kept for the next step (where the link
        model decides whether it arrived). ``kind`` (None: not checked) must be one the
        trial's strategy sends."""
        if sender_id == self.robot_id:
            return False
        reason = None
        if not 1 <= sender_id <= self.n_robots:
            reason = 'opinion_sender'
        elif value not in (0, 1):
            reason = 'opinion_value'
        elif kind is not None and kind not in KINDS_OF[self.cfg.strategy.strategy]:
            reason = 'opinion_kind'
        elif not math.isfinite(stamp) or (now is not None and stamp > now + MAX_AHEAD_S):
            reason = 'opinion_stamp'
        elif seq < 1:
            reason = 'opinion_seq'
        if reason is not None:
            self.counters.reject(reason)
            return False
        jumps = int(self.seq_filter.n_jumps[0])
        if not self.seq_filter.accept([0], [sender_id], [seq])[0]:
            if self.seq_filter.n_jumps[0] > jumps:
                self.counters.reject('opinion_seq_jump')
            else:
                self.counters.msgs_duplicate += 1
            return False
        self._inbox.append((float(stamp), int(sender_id), int(seq), int(value)))
        self._heard[sender_id] = max(self._heard.get(sender_id, 0), int(seq))
        return True

    # lock-step ------------------------------------------------------------------------------

    @property
    def windows_requested(self) -> int:
        """Sample windows asked for so far (request mode)."""
        return self._req_seq

    def heard(self, sender_id: int) -> int:
        """The highest seq of ``sender_id`` that reached this robot (0: none)."""
        return self._heard.get(int(sender_id), 0)

    def ready(self, now: float, sent: dict | None = None) -> bool:
        """Whether every input of the step at ``now`` is in: the ToF of ``now``, the window
        to sense (if one is due), and every opinion of ``sent`` (sender id -> highest seq
        broadcast before ``now``)."""
        if not np.all(np.abs(self.tof_stamp - now) < 1e-6):
            return False
        if self._window_due and not self._window_ready(now):
            return False
        if sent:
            for sid, seq in sent.items():
                if sid != self.robot_id and seq > self.heard(sid):
                    return False
        return True

    # the control loop -----------------------------------------------------------------------

    def step(self, now: float, dt: float) -> StepResult:
        """One control step at ``now`` (s): the command for the next ``dt`` and what to send."""
        sensed, obs, energy = self._sense(now)
        if self._fault:
            obs = int(kernels.faulty_obs(self._fault, obs))
        n_in = self._take_inbox(now)
        tofmin = float(np.min(self.tof_mm[0])) if not np.isnan(self.tof_mm).any() else math.nan
        self.walk_streams.top_up(2)
        buf, pos = self.walk_streams.arrays()
        self._chg[:] = 0
        st = self.state
        tb = brain._table(self.cfg, st.alpha[0] + st.beta[0] + n_in + 2)
        kernels.step_rows(self._rows, float(now), float(dt), np.array([tofmin]),
                          np.array([sensed]), np.array([obs], dtype=np.int64), self._buf_in,
                          np.array([n_in], dtype=np.int64), self._P, self.walk.arrays(),
                          st.arrays(), tb, self.queue.arrays(),
                          buf, pos, self._out_f, self._out_i, self._chg)
        v, w = float(self._out_f[0, 0]), float(self._out_f[0, 1])
        start, done, msg, nch = (int(x) for x in self._out_i[0])
        if self._fault:
            msg = int(kernels.faulty_message(self._fault, msg, obs))
        res = StepResult(v=v, omega=w)
        self.last_step = now
        if sensed:
            res.energy = self.last_energy = energy
            res.state_changed = True
        if msg >= 0:
            self._seq += 1
            self.counters.msgs_sent += 1
            res.opinion = Outgoing(self._seq, msg, self._kind(), now)
        if start and self.sample_source == 'request':
            self._req_seq += 1
            res.sample_request = SampleRequest(self._req_seq, now)
        if done:
            self._window_due = True
            self._due_since = now + dt
        for c in range(nch):
            res.decision_changes.append((float(now), int(self._chg[0, c, 0]),
                                         int(self._chg[0, c, 1])))
        res.state_changed = res.state_changed or bool(nch)
        return res

    def _sense(self, now: float) -> tuple[bool, int, float]:
        """(sensed, observation, energy) of the window due now, if it is complete."""
        if not self._window_due:
            return False, 0, math.nan
        energy = self._due_energy(now)
        if energy is None:
            if now < self._due_since + self._window_wait_s - _EPS:
                return False, 0, math.nan      # wait for the window's samples
            self._window_due = False
            self.counters.samples_missed += 1
            self._windows.pop(self._req_seq, None)
            return False, 0, math.nan
        self._window_due = False
        return True, int(energy > self.cfg.sensing.theta_e), energy

    def _window_ready(self, now: float) -> bool:
        if self.sample_source == 'request':
            return self._req_seq in self._windows
        return self._accel_end >= self._due_since - 0.5 / self.cfg.sensing.rate_hz

    def _due_energy(self, now: float) -> float | None:
        if self.sample_source == 'request':
            return self._windows.pop(self._req_seq, None)
        if not self._window_ready(now):
            return None
        t1 = self._due_since
        e = self._stream_energy(t1 - self.cfg.sensing.window_s, t1)
        return None if math.isnan(e) else e

    def _stream_energy(self, t0: float, t1: float) -> float:
        """E of the buffered samples in [t0, t1); NaN if too few of them arrived."""
        if not self._accel_t:
            return math.nan
        t = np.concatenate(self._accel_t)
        a = np.concatenate(self._accel_a)
        sel = (t >= t0 - _EPS) & (t < t1 - _EPS)
        if sel.sum() < self._min_fill * self.cfg.sensing.window_n:
            return math.nan
        return float(rms_energy(a[sel][None, :], self.cfg.sensing)[0])

    def _take_inbox(self, now: float) -> int:
        """Put the opinions sent before ``now`` through the link model, in (time, sender)
        order, into the step's inbox; returns how many arrived."""
        due = [m for m in self._inbox if m[0] < now - _EPS]
        if not due:
            return 0
        self._inbox = [m for m in self._inbox if m[0] >= now - _EPS]
        due.sort(key=lambda m: (m[0], m[1], m[2]))
        k = 0
        for stamp, sid, seq, value in due:
            ok, dup = self.link.fate(sid - 1, seq, stamp)
            if not ok:
                self.counters.msgs_dropped += 1
                continue
            if dup:
                self.counters.msgs_duplicate += 1
            if self.cfg.receive.screen_z > 0.0 and not self._screened(sid, value):
                self.counters.msgs_screened += 1
                continue
            if k >= self._buf_in.shape[1]:
                grown = np.zeros((1, 2 * self._buf_in.shape[1]), dtype=np.int8)
                grown[:, :k] = self._buf_in[:, :k]
                self._buf_in = grown
            self._buf_in[0, k] = value
            k += 1
        self.counters.msgs_received += k
        return k

    def _screened(self, sender_id: int, value: int) -> bool:
        """The defence (``kernels.screen_row``, as the batch engine runs it): True if the
        message is used."""
        kernels.screen_rows(self._rows, np.array([sender_id - 1], dtype=np.int64),
                            np.array([value], dtype=np.int64), self._P, self.state.arrays(),
                            self._screen, self._keep)
        return bool(self._keep[0])

    def _kind(self) -> int:
        s = self.cfg.strategy.strategy
        if s == 'soft':
            return KIND_SOFT
        if s == 'positive' and self.state.d_f[0] != brain.UNDECIDED:
            return KIND_DECISION
        return KIND_OBSERVATION

    # reporting ------------------------------------------------------------------------------

    def snapshot(self) -> dict:
        """The numbers of a RobotState message."""
        st = self.state
        return {
            'alpha': float(st.alpha[0]), 'beta': float(st.beta[0]), 'belief': float(st.p[0]),
            'decision': int(st.d_f[0]), 'decision_time': float(st.decision_time[0]),
            'belief_at_decision': float(st.p_at_decision[0]),
            'decision_changes': int(st.n_changes[0]), 'own_observations': int(st.n_own[0]),
            'own_positive': int(st.n_own_pos[0]), 'msgs_sent': self.counters.msgs_sent,
            'msgs_received': self.counters.msgs_received,
            'msgs_dropped': self.counters.msgs_dropped,
            'msgs_duplicate': self.counters.msgs_duplicate,
            'malformed_inputs': self.counters.malformed_inputs,
            'rejected_reasons': [k for k, _ in self.counters.rejections.items()],
            'rejected_counts': [n for _, n in self.counters.rejections.items()],
            'samples_missed': self.counters.samples_missed,
            'accel_chunks_lost': self.counters.accel_chunks_lost,
            'last_energy': self.last_energy,
        }


def warm_up() -> None:
    """Run every compiled path of a robot once, so its kernels are compiled and cached.

    Scripts call this once before starting many robot nodes, which would otherwise all compile
    the same kernels at the same moment after a change to the core.
    """
    from .params import preset
    cfg = preset('paper')
    r = Robot(1, cfg, seed=0, n_robots=2, link=LinkParams(drop_prob=0.1))
    m = cfg.sensing.window_n
    for k in range(0, 81):  # 4 s: runs, a collision turn, a sample, messages
        now = k * 0.05
        for i in range(3):
            r.on_tof(i, 0.01 if k == 0 else 0.5, 1.0, now)
        r.on_opinion(2, k + 1, k % 2, now - 0.05)
        res = r.step(now, 0.05)
        if res.sample_request is not None:
            r.on_window(res.sample_request.seq, np.zeros(m), np.zeros(m),
                        np.full(m, 9.81, dtype=np.float32))
    if r.state.n_own[0] == 0:  # pragma: no cover - guards the warm-up itself
        raise RuntimeError('warm_up took no sample: it no longer reaches every kernel')
