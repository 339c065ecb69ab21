"""One robot, event-driven: the core functions wired for a single robot that lives in time.

``robot_node`` is a thin ROS shell around ``Robot``: each callback hands its message's numbers
to a method here, and ``step`` runs one control period. Nothing here knows about ROS. The
algorithm itself is in brain / walk / receive / vibration, which the batch engine drives over
trials x robots; this class only adds what a robot receiving asynchronous sensor streams
needs: the latest ToF ranges, a buffer of timestamped accelerometer magnitudes from which each
sample window is cut once it has fully arrived, the duplicate filter and the drop model of the
swarm broadcast, and the counters a RobotState reports.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import math

import numpy as np

from . import brain
from .params import RobotConfig
from .receive import RxQueue, SeqFilter
from .rng import Streams
from .vibration import magnitude, observation, rms_energy
from .walk import walk_step, WalkState

KIND_OBSERVATION, KIND_DECISION, KIND_SOFT = 0, 1, 2
MAX_SENDERS = 65536


@dataclass
class Outgoing:
    """A message to broadcast."""

    seq: int
    value: int
    kind: int
    stamp: float


@dataclass
class StepResult:
    """What one control step asks the node to publish."""

    v: float
    omega: float
    opinion: Outgoing | None = None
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


class Robot:
    """A single robot: belief and decision, walk controller, sensing and messaging.

    Args:
        robot_id: this robot's id (1-based); its own broadcasts are ignored on receipt.
        cfg: the robot's parameters.
        walk_streams: one-row Streams of the walk controller.
        message_streams: one-row Streams of the outgoing messages (soft feedback draws).
        radio_rng: Generator for the receive-side drop model.
        drop_prob: probability that a received broadcast is dropped (i.i.d.), [0, 1].
        accel_history_s: how much accelerometer history to keep, s.
        window_wait_s: how long after a window ends to wait for its samples, s.
        min_window_fill: fraction of a window's samples needed for an observation.
    """

    def __init__(self, robot_id: int, cfg: RobotConfig, walk_streams: Streams,
                 message_streams: Streams, radio_rng: np.random.Generator, drop_prob: float = 0.0,
                 accel_history_s: float = 3.0, window_wait_s: float = 0.5,
                 min_window_fill: float = 0.8):
        if not 0.0 <= drop_prob <= 1.0:
            raise ValueError(f'drop_prob={drop_prob} is out of range: must be in [0, 1]')
        for name, st in (('walk_streams', walk_streams), ('message_streams', message_streams)):
            if st.n != 1:
                raise ValueError(f'{name} has {st.n} rows: a Robot needs exactly 1')
        self.robot_id = int(robot_id)
        self.cfg = cfg
        self.walk_streams = walk_streams
        self.message_streams = message_streams
        self.radio_rng = radio_rng
        self.drop_prob = float(drop_prob)
        self.state = brain.BrainState.new(1, cfg.decision)
        self.walk = WalkState.new(1, walk_streams, cfg.walk)
        self.seq_filter = SeqFilter(1, MAX_SENDERS)
        self.queue = RxQueue(1, cfg.receive.depth) if cfg.receive.policy == 'fifo3' else None
        self.counters = Counters()
        self.tof_mm = np.full((1, 3), np.inf)
        self._accel_t: deque = deque()
        self._accel_a: deque = deque()
        self._accel_end = -math.inf     # time just past the newest buffered sample
        self._accel_history_s = accel_history_s
        self._next_chunk_seq: int | None = None
        self._window_start: float | None = None
        self._pending: deque = deque()  # (t0, t1) windows waiting for their samples
        self._window_wait_s = window_wait_s
        self._min_fill = min_window_fill
        self._seq = 0
        self.last_energy = math.nan
        self._rows = np.zeros(1, dtype=np.int64)
        self._change_log: list = []     # decision changes since the last step

    # inputs ---------------------------------------------------------------------------------

    def on_tof(self, index: int, range_m: float, max_range_m: float) -> bool:
        """A ToF reading of sensor ``index`` (0: 0 deg, 1: +25 deg, 2: -25 deg), m.

        Out of range (beyond ``max_range_m``) reads as nothing seen. Returns False (and counts
        it) for a malformed reading.
        """
        if index not in (0, 1, 2) or math.isnan(range_m) or range_m < 0:
            self.counters.malformed_inputs += 1
            return False
        self.tof_mm[0, index] = math.inf if range_m > max_range_m else range_m * 1000.0
        return True

    def on_accel(self, t0: float, rate_hz: float, ax, ay, az, seq: int | None = None) -> bool:
        """A chunk of accelerometer samples, the first at ``t0`` (s), at ``rate_hz``.

        Returns False (and counts it) for a malformed chunk: unequal lengths, a bad rate,
        non-finite values, or samples older than what is buffered (out of order).
        """
        ax, ay, az = (np.asarray(v, dtype=np.float64) for v in (ax, ay, az))
        if not (ax.shape == ay.shape == az.shape) or ax.ndim != 1 or ax.size == 0 or not (
                rate_hz > 0 and math.isfinite(rate_hz)) or not (
                np.isfinite(ax).all() and np.isfinite(ay).all() and np.isfinite(az).all()):
            self.counters.malformed_inputs += 1
            return False
        if t0 < self._accel_end - 0.5 / rate_hz:
            self.counters.malformed_inputs += 1
            return False
        if seq is not None:
            if self._next_chunk_seq is not None and seq > self._next_chunk_seq:
                self.counters.accel_chunks_lost += seq - self._next_chunk_seq
            self._next_chunk_seq = seq + 1
        t = t0 + np.arange(ax.size) / rate_hz
        self._accel_t.append(t)
        self._accel_a.append(magnitude(ax, ay, az))
        self._accel_end = t[-1] + 1.0 / rate_hz
        while self._accel_t and self._accel_t[0][-1] < self._accel_end - self._accel_history_s:
            self._accel_t.popleft()
            self._accel_a.popleft()
        return True

    def on_opinion(self, sender_id: int, seq: int, value: int, now: float) -> bool:
        """A broadcast heard on the swarm topic; returns True if it was integrated/queued."""
        if sender_id == self.robot_id:
            return False
        if not (1 <= sender_id < MAX_SENDERS) or value not in (0, 1) or seq < 1:
            self.counters.malformed_inputs += 1
            return False
        if not self.seq_filter.accept([0], [sender_id], [seq])[0]:
            self.counters.msgs_duplicate += 1
            return False
        if self.drop_prob > 0.0 and self.radio_rng.random() < self.drop_prob:
            self.counters.msgs_dropped += 1
            return False
        if self.queue is not None:
            if self.queue.push(self._rows, [value])[0]:
                self.counters.msgs_dropped += 1
                return False
            return True
        self.counters.msgs_received += 1
        changed = brain.integrate(self.state, self._rows, [value], [1], now, self.cfg)
        self._note_changes(changed)
        return True

    # the control loop -----------------------------------------------------------------------

    def step(self, now: float, dt: float) -> StepResult:
        """One control period ending at ``now`` (s): walk, sample windows, messages."""
        out = walk_step(self.walk, self.tof_mm, dt, self.cfg.walk, self.walk_streams)
        res = StepResult(v=float(out.v[0]), omega=float(out.omega[0]))
        sensing = self.cfg.sensing
        if out.sample_start[0]:
            self._window_start = now
        if out.sample_done[0]:
            t1 = now
            t0 = t1 - sensing.window_s
            self._pending.append((t0, t1))
            self._window_start = None
        while self._pending:
            t0, t1 = self._pending[0]
            if self._accel_end < t1 - 0.5 / sensing.rate_hz and now < t1 + self._window_wait_s:
                break  # the window's samples have not all arrived yet
            self._pending.popleft()
            energy = self._window_energy(t0, t1)
            if math.isnan(energy):
                self.counters.samples_missed += 1
                continue
            res.energy = self.last_energy = energy
            obs = observation(np.array([energy]), sensing.theta_e).astype(np.int8)
            changed = brain.observe(self.state, self._rows, obs, now, self.cfg)
            self._note_changes(changed)
            msg = brain.make_message(self.state, self._rows, obs, self.cfg,
                                     self.message_streams)
            self._seq += 1
            self.counters.msgs_sent += 1
            res.opinion = Outgoing(self._seq, int(msg[0]), self._kind(), now)
            res.state_changed = True
            if self.queue is not None and self.cfg.receive.read_per == 'sample':
                self._read_queue(now)
        if self.queue is not None and self.cfg.receive.read_per == 'step':
            self._read_queue(now)
        res.decision_changes, self._change_log = self._change_log, []
        res.state_changed = res.state_changed or bool(res.decision_changes)
        return res

    def _read_queue(self, now: float) -> None:
        got, values = self.queue.pop(self._rows)
        if got[0]:
            self.counters.msgs_received += 1
            changed = brain.integrate(self.state, self._rows, values.astype(np.int64), [1],
                                      now, self.cfg)
            self._note_changes(changed)

    def _kind(self) -> int:
        s = self.cfg.strategy.strategy
        if s == 'soft':
            return KIND_SOFT
        if s == 'positive' and self.state.d_f[0] != brain.UNDECIDED:
            return KIND_DECISION
        return KIND_OBSERVATION

    def _note_changes(self, changed) -> None:
        if len(changed):
            st = self.state
            self._change_log.append(
                (float(st.decision_time[0]), int(st.prev_d_f[0]), int(st.d_f[0])))

    def _window_energy(self, t0: float, t1: float) -> float:
        """E of the samples in [t0, t1); NaN if too few of them arrived."""
        if not self._accel_t:
            return math.nan
        t = np.concatenate(self._accel_t)
        a = np.concatenate(self._accel_a)
        sel = (t >= t0 - 1e-9) & (t < t1 - 1e-9)
        need = self.cfg.sensing.window_n
        if sel.sum() < self._min_fill * need:
            return math.nan
        return float(rms_energy(a[sel][None, :], self.cfg.sensing)[0])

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
    r = Robot(1, cfg, Streams.from_seed(0, 1), Streams.from_seed(1, 1),
              np.random.default_rng(2))
    r.on_tof(0, 0.01, 1.0)
    for k in range(1, 81):  # 4 s: runs, a collision turn, an own sample, messages
        n = 18 if k % 2 else 17  # 350 Hz in 50 ms steps
        r.on_accel(r._accel_end if k > 1 else 0.0, 350.0, np.zeros(n), np.zeros(n),
                   np.full(n, 9.81), seq=k)
        r.on_opinion(2, k, k % 2, k * 0.05)
        r.step(k * 0.05, 0.05)
        r.on_tof(0, 0.5, 1.0)  # the wall is gone after the first step
    if r.state.n_own[0] == 0:  # pragma: no cover - guards the warm-up itself
        raise RuntimeError('warm_up took no sample: it no longer reaches every kernel')
