"""Batch engine: many trials x robots stepped at once, in-process, with the robot core.

``run_batch(robot_cfg, seed, trials, world=WorldConfig(), radio=RadioParams(), t_end=1200)``
runs the listed trial indices of ``seed`` and returns one tidy record per trial (see
``BatchResult``). The algorithm is the robot core itself (``swarm_robot.core.walk.walk_step``,
``brain.observe / integrate / make_message``, ``receive.RxQueue``, ``metrics``); the physics is
``kinematics.drive`` and ``tof.read_tof``, the same functions ``World`` uses; sensing goes
through the ``sensors`` registry.

One step of ``dt`` (the state is at time t = step * dt before it):

1. ToF of every robot that drives forward, from the poses at t (``read_tof`` with a per-row
   cutoff of theta_c + 3 noise sd: the walk reads ToF only through ``range < theta_c`` while
   FORWARD, so the results equal those of full readings; a test checks it);
2. ``walk_step`` -> commands and sampling events; ``drive`` moves the bodies to t + dt;
3. now = t + dt. Messages broadcast in the previous step arrive (one-step latency, dt):
   policy ``all`` integrates them with ``brain.integrate`` (counts per receiver); ``fifo3``
   pushes them into the ``RxQueue`` (in sender order) and, with ``read_per='step'``, every
   non-empty queue gives one message to ``integrate``;
4. rows whose pause ended (``sample_done``) observe with the sensor model at their pose,
   ``brain.observe``, then ``brain.make_message``; the radio decides per (receiver, sender) of the
   same trial what arrives (next step); with fifo3 and ``read_per='sample'`` each sampling row
   then reads one queued message;
5. a trial whose robots have all decided stops at now; every other stops at ``t_end``.

Randomness (``world.trial_setup`` and its seed layout): per robot one ``Streams`` row for the
walk and the message draws (``WALK``; the same single stream the robot node's ``Robot`` uses),
one for the sensor, one for the radio, one for ToF noise; pattern, poses and motor offsets from
their own child seeds. Nothing is drawn batch-wide, and rows of finished trials are removed
(compaction) without touching the others, so trial j of seed s gives the same record in any
batch, and the same pattern, start poses, motor offsets and walk across strategies.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
import math
import time

import numpy as np

from swarm_robot.core import brain, metrics
from swarm_robot.core.params import RobotConfig
from swarm_robot.core.receive import RxQueue
from swarm_robot.core.rng import Streams
from swarm_robot.core.walk import FORWARD, walk_step, WalkState
from swarm_sim.core import sensors as sensor_models
from swarm_sim.core.arena import morans_i, pattern_entropy
from swarm_sim.core.kinematics import Bodies, drive, PairCandidates, rows_of_trials
from swarm_sim.core.radio import Radio, RadioParams
from swarm_sim.core.tof import read_tof, read_tof_rows
from swarm_sim.core.world import (
    RADIO,
    robot_generators,
    SENSOR,
    TOF,
    trial_setup,
    WALK,
    WorldConfig,
)

EPS_T = 1e-9


@dataclass
class BatchResult:
    """Per-trial records (list of dicts, in the order of ``trials``) and run statistics."""

    records: list
    robot_steps: int
    steps: int
    wall_s: float
    sim_seconds: float
    profile: dict = field(default_factory=dict)   # CPU seconds per part of the step
    cpu_s: float = 0.0

    def robot_rows(self) -> list:
        """One dict per robot per trial (the per-robot lists of the records, unrolled)."""
        out = []
        for rec in self.records:
            for i in range(rec['n_robots']):
                row = {k: rec[k] for k in ('seed', 'trial', 'strategy')}
                row['robot'] = i
                for k, v in rec.items():
                    if k.startswith('robot_'):
                        row[k[len('robot_'):]] = v[i]
                out.append(row)
        return out


def _take_streams(st: Streams, rows: np.ndarray) -> Streams:
    """A Streams with only ``rows`` (their generators, buffers and positions; nothing redrawn).

    Uses the class's private layout (rng.py); TODO(lead): a public ``Streams.take(rows)``.
    """
    new = Streams.__new__(Streams)
    new.__dict__.update(st.__dict__)
    new._gens = [st._gens[i] for i in rows.tolist()]
    new._n = len(new._gens)
    new._buf = st._buf[rows]
    new._pos = st._pos[rows]
    if hasattr(st, '_mark'):
        new._mark = np.zeros(new._n, dtype=np.int64)
    return new


def _take_arrays(obj, rows: np.ndarray, n: int):
    """Copy of dataclass ``obj`` with every (n, ...) array field indexed by ``rows``."""
    changes = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == n:
            changes[f.name] = v[rows]
    return dataclasses.replace(obj, **changes)


def _take_walk(ws: WalkState, rows: np.ndarray, params) -> WalkState:
    """A WalkState of ``rows``: the public fields are copied; the private caches are rebuilt by
    the next ``walk_step`` (it rebuilds them whenever it sees a params object it has not)."""
    dummy = Streams([np.random.default_rng(0)] * rows.size, buffer=1)
    new = WalkState.new(rows.size, dummy, params)
    for f in dataclasses.fields(ws):
        if not f.name.startswith('_'):
            setattr(new, f.name, getattr(ws, f.name)[rows])
    new._params = None
    return new


def _take_queue(q: RxQueue, rows: np.ndarray) -> RxQueue:
    new = RxQueue.__new__(RxQueue)
    new.__dict__.update(q.__dict__)
    for k, v in q.__dict__.items():
        if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == q.n:
            setattr(new, k, v[rows])
    new.n = rows.size
    return new


class _Batch:
    """The mutable state of one batch run (rows of the active trials only)."""

    def __init__(self, cfg: RobotConfig, seed: int, trials, world: WorldConfig,
                 radio: RadioParams, patterns, sensor_kwargs, exact_tof=False,
                 log_samples=False):
        self.exact_tof = bool(exact_tof)
        self.samples = [] if log_samples else None
        R = world.n_robots
        self.cfg, self.world, self.seed, self.R = cfg, world, int(seed), R
        self.trial_ids = np.asarray(trials, dtype=np.int64)
        T = self.trial_ids.size
        setups = [trial_setup(seed, int(j), world, None if patterns is None else patterns[k])
                  for k, j in enumerate(self.trial_ids)]
        cat = np.concatenate
        self.bodies = Bodies.new(T, R, cat([s.x for s in setups]), cat([s.y for s in setups]),
                                 cat([s.heading for s in setups]),
                                 cat([s.r_v for s in setups]), cat([s.r_a for s in setups]),
                                 world.body)
        self.patterns = np.stack([s.pattern for s in setups]).astype(float)
        self.fill = self.patterns.reshape(T, -1).mean(axis=1)
        self.meta = [dict(n_vibrating=int(s.pattern.sum()), morans_i=morans_i(s.pattern),
                          entropy=pattern_entropy(s.pattern)) for s in setups]
        self.slot = np.arange(T)                 # active position -> index into trial_ids
        self.streams = Streams(robot_generators(seed, self.trial_ids, WALK, R))
        self.sensor_streams = Streams(robot_generators(seed, self.trial_ids, SENSOR, R))
        self.tof_streams = (Streams(robot_generators(seed, self.trial_ids, TOF, R))
                            if world.tof.noise_sd_mm > 0 else None)
        radio_streams = (None if radio.ideal
                         else Streams(robot_generators(seed, self.trial_ids, RADIO, R)))
        self.radio = Radio(radio, T, R, radio_streams)
        n = T * R
        self.walk = WalkState.new(n, self.streams, cfg.walk)
        self.brain = brain.BrainState.new(n, cfg.decision)
        self.queue = (RxQueue(n, cfg.receive.depth) if cfg.receive.policy == 'fifo3'
                      else None)
        reach = world.body.radius_m + world.tof.offset_m + self._cutoff_m()
        self.pairs = PairCandidates(T, R, max(reach, 2.0 * world.body.radius_m),
                                    world.pair_skin_m)
        kwargs = dict(sensor_kwargs or {})
        kwargs.setdefault('arena', world.arena)
        self.sensor = sensor_models.make_sensor(world.sensor, **kwargs)
        self.tof = np.full((n, world.tof.n_sensors), np.inf)
        self._tof_rows = np.zeros(0, dtype=np.int64)
        self.wall_next = np.zeros(n, dtype=np.int64)
        w = cfg.walk
        self.vmax = (self.bodies.k_vv * w.speed_mps + np.abs(self.bodies.k_vw)
                     * w.turn_rate_rad_s) * (1.0 + 1e-9) + 1e-12
        self.pend_recv = np.zeros(0, dtype=np.int64)
        self.pend_val = np.zeros(0, dtype=np.int64)
        self.done = np.zeros(T, dtype=bool)      # finished but not yet compacted
        self.n_steps_of = np.zeros(T, dtype=np.int64)
        self.changes = [[] for _ in range(T)]
        self.records = [None] * T

    def _cutoff_m(self) -> float:
        return self.cfg.walk.theta_c_mm / 1000.0 + self.world.tof.noise_margin_m

    # one step ---------------------------------------------------------------------------

    def step(self, k: int, dt: float, prof) -> None:
        cfg, world, b = self.cfg, self.world, self.bodies
        clock = time.process_time
        t0 = clock()
        self.pairs.update(b.x, b.y)
        if self.exact_tof:
            read_tof(b.x, b.y, b.heading, b.n_trials, self.R, world.arena, world.tof,
                     world.body.radius_m, streams=self.tof_streams, out=self.tof)
        else:
            self._scheduled_tof(k, dt)
        t1 = clock()
        out = walk_step(self.walk, self.tof, dt, cfg.walk, self.streams)
        t2 = clock()
        drive(b, out.v, out.omega, dt, world.arena, world.body, self.pairs)
        t3 = clock()
        now = k * dt
        changed = []
        if self.pend_recv.size:
            changed.append(self._deliver(now))
        done = out.done_rows
        if done.size:
            changed.append(self._sample(done, now))
        if self.queue is not None and cfg.receive.read_per == 'step':
            changed.append(self._read_queue(np.flatnonzero(self.queue.count > 0), now))
        t4 = clock()
        for c in changed:
            if c.size:
                self._note_changes(c, now)
        prof['tof'] += t1 - t0
        prof['walk'] += t2 - t1
        prof['drive'] += t3 - t2
        prof['events'] += t4 - t3

    def _scheduled_tof(self, k: int, dt: float) -> None:
        """ToF of the FORWARD rows that can read below the cutoff (the others read inf).

        Walls: a row whose centre is ``slack`` farther than cutoff + offset from every wall cannot
        get closer than that for ``slack / (v_max dt)`` steps, so it is looked at again only
        then (``wall_next``; v_max per row bounds the body speed under the walk's commands).
        Robots: the candidate pairs closer than cutoff + offset + r (distances from ``drive``).
        """
        b, world = self.bodies, self.world
        tof = self.tof
        if self._tof_rows.size:
            tof[self._tof_rows] = np.inf
        fw = self.walk.mode == FORWARD
        cut = self._cutoff_m()
        reach = cut + world.tof.offset_m
        due = np.flatnonzero((self.wall_next <= k) & fw)
        wall_rows = due
        if due.size:
            xd, yd = b.x[due], b.y[due]
            size = world.arena.size_m
            gap = np.minimum(np.minimum(xd, size - xd), np.minimum(yd, size - yd))
            gap -= reach
            far = gap >= 0.0
            if far.any():
                rf = due[far]
                wait = np.floor(gap[far] / (self.vmax[rf] * dt))
                self.wall_next[rf] = k + np.maximum(wait, 1.0).astype(np.int64)
                wall_rows = due[~far]
        pi, pj = self.pairs.pi, self.pairs.pj
        if world.tof.see_robots and pi.size:
            lim = reach + world.body.radius_m
            near = self.pairs.d2 < lim * lim
            near &= fw[pi] | fw[pj]
            pi, pj = pi[near], pj[near]
        if pi.size:
            rows = np.concatenate((wall_rows, pi[fw[pi]], pj[fw[pj]]))
            rows = np.unique(rows)
        else:
            rows = wall_rows
        self._tof_rows = rows
        if rows.size:
            tof[rows] = read_tof_rows(b.x, b.y, b.heading, rows, pi, pj, world.arena,
                                      world.tof, world.body.radius_m, cut, reach,
                                      self.tof_streams)

    def _deliver(self, now: float) -> np.ndarray:
        recv, val = self.pend_recv, self.pend_val
        self.pend_recv = self.pend_val = np.zeros(0, dtype=np.int64)
        if self.queue is not None:
            self.queue.push(recv, val)
            return np.zeros(0, dtype=np.int64)
        n = self.bodies.n
        total = np.bincount(recv, minlength=n)
        rows = np.flatnonzero(total)
        ones = np.bincount(recv, weights=val, minlength=n)[rows].astype(np.int64)
        return brain.integrate(self.brain, rows, ones, total[rows], now, self.cfg)

    def _sample(self, rows: np.ndarray, now: float) -> np.ndarray:
        b, R = self.bodies, self.R
        slot_rows = rows // R
        xy = np.stack((b.x[rows], b.y[rows]), axis=1)
        obs, _ = self.sensor.observe(xy, b.heading[rows], self.patterns[slot_rows],
                                     np.arange(rows.size), self.sensor_streams, rows)
        ch = brain.observe(self.brain, rows, obs, now, self.cfg)
        if self.samples is not None:
            self.samples.append((self.slot[slot_rows], rows % R, np.full(rows.size, now),
                                 xy[:, 0], xy[:, 1], obs.astype(np.int8)))
        msg = brain.make_message(self.brain, rows, obs, self.cfg, self.streams)
        d = self.radio.broadcast(rows, msg, now, b.x, b.y)
        keep = ~d.duplicated
        self.pend_recv = d.receivers[keep]
        self.pend_val = d.values[keep].astype(np.int64)
        if self.queue is not None and self.cfg.receive.read_per == 'sample':
            ch2 = self._read_queue(rows, now)
            if ch2.size:
                ch = np.union1d(ch, ch2)
        return ch

    def _read_queue(self, rows: np.ndarray, now: float) -> np.ndarray:
        if rows.size == 0:
            return rows
        got, values = self.queue.pop(rows)
        r = rows[got]
        if r.size == 0:
            return r
        return brain.integrate(self.brain, r, values[got].astype(np.int64), 1, now, self.cfg)

    def _note_changes(self, rows: np.ndarray, now: float) -> None:
        st, R = self.brain, self.R
        for r in np.unique(rows).tolist():
            self.changes[r // R].append(
                (r % R, float(st.decision_time[r]), int(st.prev_d_f[r]), int(st.d_f[r])))
        slots = np.unique(rows // R)
        d = st.d_f.reshape(-1, R)[slots]
        fin = slots[(d != brain.UNDECIDED).all(axis=1)]
        if fin.size:
            self._finish(fin, now)

    # finishing and compaction -------------------------------------------------------------

    def _finish(self, slots: np.ndarray, now: float) -> None:
        """Record the trials at active positions ``slots`` as stopped at ``now``."""
        slots = slots[~self.done[slots]]
        if slots.size == 0:
            return
        R = self.R
        st = self.brain
        rows = rows_of_trials(slots, R)
        shape = (slots.size, R)
        d_f = st.d_f[rows].reshape(shape)
        dtime = st.decision_time[rows].reshape(shape)
        p = st.p[rows].reshape(shape)
        p_dec = st.p_at_decision[rows].reshape(shape)
        alpha = st.alpha[rows].reshape(shape)
        beta = st.beta[rows].reshape(shape)
        fill = self.fill[slots]
        t_end = self.t_end
        m = metrics.trial_metrics(d_f, dtime, p_dec, fill, t_end, p_end=p)
        eps = metrics.robot_costs(d_f, dtime, alpha, beta, fill, t_end)
        rc = self.radio.counts(rows)
        for i, s in enumerate(slots.tolist()):
            r = rows[i * R:(i + 1) * R]
            tid = int(self.slot[s])
            rec = dict(seed=self.seed, trial=int(self.trial_ids[tid]),
                       strategy=self.cfg.strategy.strategy, n_robots=R, dt=self.dt,
                       t_end=t_end, t_stop=float(now), steps=int(round(now / self.dt)),
                       fill=float(fill[i]), **self.meta[tid])
            for key in ('decision_time', 'accuracy', 'n_decided', 'n_correct', 'all_decided'):
                v = np.asarray(m[key])[i]
                rec[key] = v.item() if hasattr(v, 'item') else v
            rec['cost'] = float(eps[i].sum())
            q = slice(i * R, (i + 1) * R)
            rec['msgs_sent'] = int(rc['sent'][q].sum())
            rec['msgs_lost'] = int(rc['lost'][q].sum())
            rec['msgs_received'] = int(st.n_recv[r].sum())
            rec['msgs_duplicates'] = int(rc['duplicates'][q].sum())
            rec['msgs_queue_dropped'] = (int(self.queue.n_dropped[r].sum())
                                         if self.queue is not None else 0)
            rec['robot_decision'] = d_f[i].tolist()
            rec['robot_decision_time'] = dtime[i].tolist()
            rec['robot_first_decision_time'] = st.first_decision_time[r].tolist()
            rec['robot_p_at_decision'] = st.p_at_decision[r].tolist()
            rec['robot_n_changes'] = st.n_changes[r].tolist()
            rec['robot_alpha'] = alpha[i].tolist()
            rec['robot_beta'] = beta[i].tolist()
            rec['robot_p'] = p[i].tolist()
            rec['robot_n_own'] = st.n_own[r].tolist()
            rec['robot_n_recv'] = st.n_recv[r].tolist()
            rec['robot_cost'] = eps[i].tolist()
            rec['robot_msgs_sent'] = rc['sent'][q].tolist()
            rec['robot_msgs_lost'] = rc['lost'][q].tolist()
            rec['robot_n_samples'] = self.walk.n_samples[r].tolist()
            rec['robot_n_avoid'] = self.walk.n_avoid[r].tolist()
            rec['decision_changes'] = self.changes[s]
            if self.samples is not None:
                rec['samples'] = self._samples_of(tid)
            self.records[tid] = rec
        self.done[slots] = True

    def _samples_of(self, tid: int) -> dict:
        if not self.samples:
            cols = [np.zeros(0)] * 6
        else:
            cols = [np.concatenate(c) for c in zip(*self.samples)]
        sel = cols[0] == tid
        return dict(robot=cols[1][sel].astype(int).tolist(), time=cols[2][sel].tolist(),
                    x=cols[3][sel].tolist(), y=cols[4][sel].tolist(),
                    obs=cols[5][sel].astype(int).tolist())

    def compact(self) -> None:
        """Drop the rows of finished trials from every array (order of the rest kept)."""
        keep_slots = np.flatnonzero(~self.done)
        R, n = self.R, self.bodies.n
        rows = rows_of_trials(keep_slots, R)
        remap = np.full(n, -1, dtype=np.int64)
        remap[rows] = np.arange(rows.size)
        self.bodies = self.bodies.take_trials(keep_slots)
        self.walk = _take_walk(self.walk, rows, self.cfg.walk)
        self.brain = _take_arrays(self.brain, rows, n)
        self.streams = _take_streams(self.streams, rows)
        self.sensor_streams = _take_streams(self.sensor_streams, rows)
        if self.tof_streams is not None:
            self.tof_streams = _take_streams(self.tof_streams, rows)
        rs = self.radio.streams
        self.radio.take_rows(rows, keep_slots.size,
                             None if rs is None else _take_streams(rs, rows))
        if self.queue is not None:
            self.queue = _take_queue(self.queue, rows)
        self.patterns = self.patterns[keep_slots]
        self.fill = self.fill[keep_slots]
        self.changes = [self.changes[s] for s in keep_slots.tolist()]
        self.slot = self.slot[keep_slots]
        self.done = self.done[keep_slots]
        self.tof = np.full((rows.size, self.tof.shape[1]), np.inf)
        self._tof_rows = np.zeros(0, dtype=np.int64)
        self.wall_next = self.wall_next[rows]
        self.vmax = self.vmax[rows]
        if self.pend_recv.size:
            r = remap[self.pend_recv]
            ok = r >= 0
            self.pend_recv, self.pend_val = r[ok], self.pend_val[ok]
        self.pairs = PairCandidates(keep_slots.size, R, self.pairs.reach_m, self.pairs.skin_m)


_DEFAULT_WORLD = WorldConfig()
_DEFAULT_RADIO = RadioParams()


def run_batch(robot_cfg: RobotConfig, seed: int, trials, world: WorldConfig = _DEFAULT_WORLD,
              radio: RadioParams = _DEFAULT_RADIO, t_end: float = 1200.0, patterns=None,
              sensor_kwargs: dict | None = None, compact_every_s: float = 1.0,
              exact_tof: bool = False, log_samples: bool = False) -> BatchResult:
    """Run trials ``trials`` (indices, or a count n for 0..n-1) of ``seed``; see module doc.

    Args:
        robot_cfg: the robots' parameters (one set for the whole batch).
        world: arena, bodies, ToF, fill / pattern file, sensor model name, dt.
        radio: the broadcast's loss model.
        t_end: a trial stops here if not every robot has decided, s.
        patterns: optional one pattern ``(tiles, tiles)`` per trial (overrides fill/file).
        sensor_kwargs: extra arguments of the sensor model's constructor.
        compact_every_s: how often (sim time) finished trials' rows are dropped.
        exact_tof: compute full ToF readings of every robot every step (slow; the default
            cutoff readings give the same results, which a test checks).
        log_samples: add ``samples`` (robot, time, x, y, obs lists) to every record.
    """
    if isinstance(trials, (int, np.integer)):
        trials = range(int(trials))
    trials = list(trials)
    dt = world.dt
    if not (dt <= t_end <= 1e7):
        raise ValueError(f't_end={t_end} is out of range: must be in [dt={dt}, 1e7] s')
    if len(trials) == 0:
        return BatchResult([], 0, 0, 0.0, 0.0)
    wall0 = time.perf_counter()
    cpu0 = time.process_time()
    bt = _Batch(robot_cfg, seed, trials, world, radio, patterns, sensor_kwargs, exact_tof,
                log_samples)
    bt.t_end, bt.dt = float(t_end), dt
    n_steps = int(math.ceil(t_end / dt - EPS_T))
    compact_every = max(1, int(round(compact_every_s / dt)))
    prof = dict(tof=0.0, walk=0.0, drive=0.0, events=0.0, compact=0.0)
    robot_steps = 0
    sim_seconds = 0.0
    for k in range(1, n_steps + 1):
        active = int(bt.done.size - np.count_nonzero(bt.done))
        bt.step(k, dt, prof)
        robot_steps += active * bt.R
        sim_seconds += active * dt
        if k == n_steps:
            left = np.flatnonzero(~bt.done)
            if left.size:
                bt._finish(left, k * dt)
            break
        if k % compact_every == 0 and bt.done.any():
            c0 = time.process_time()
            bt.compact()
            prof['compact'] += time.process_time() - c0
            if bt.bodies.n == 0:
                break
    wall = time.perf_counter() - wall0
    return BatchResult(bt.records, robot_steps, k, wall, sim_seconds, prof,
                       time.process_time() - cpu0)
