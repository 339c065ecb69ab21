"""Batch engine: many trials x robots, in-process, with the robot core's compiled kernels.

``run_batch(robot_cfg, seed, trials, world=WorldConfig(), radio=RadioParams(), t_end=1200)``
runs the listed trial indices of ``seed`` and returns one tidy record per trial (see
``BatchResult``). ``robot_cfg`` is one ``RobotConfig`` for every trial, or a sequence of them,
one per trial (e.g. the 30 particles x 16 re-evaluations of a PSO iteration in one batch).

The algorithm is the robot core itself: the trial loop (``batch_kernel.run_trials``) calls, per
row, the compiled functions that ``walk.walk_step``, ``brain.observe / integrate /
make_message`` and ``receive.RxQueue`` run for a robot node (``swarm_robot.core.kernels``);
the physics and sensors are those of ``kinematics.drive``, ``tof.read_tof``,
``radio.Radio.broadcast`` and the ideal / gamma / accelerometer sensor models
(``swarm_sim.core.kernels``). A sensor model the loop does not compile is called from Python
for the rows that sample.

One step of ``dt`` of a trial (the state is at time t = step * dt before it):

1. ToF of every robot that drives forward, from the poses at t, computed only where a wall or
   another robot is within theta_c + 3 noise sd of it (the walk reads ToF only through
   ``range < theta_c`` while FORWARD, so this equals full readings; ``exact_tof=True`` computes
   full readings of every robot, and a test checks both give the same records);
2. ``walk_row`` -> commands and sampling events; ``drive_row`` moves the bodies to t + dt,
   ``undo_contacts`` resolves robot contact;
3. now = t + dt. Messages broadcast in the previous step arrive (one-step latency, dt):
   policy ``all`` integrates them (``integrate_row``, counts per receiver); ``fifo3`` pushes
   them into the row's queue in sender order;
4. rows whose pause ended observe with the sensor model at their pose (``observe_row``), then
   ``message_row``; the radio decides per receiver what arrives (next step); with fifo3 and
   ``read_per='sample'`` each sampling row then reads one queued message, with
   ``read_per='step'`` every non-empty queue gives one message;
5. a trial whose robots have all decided stops at now; every other stops at ``t_end``.

Randomness (``world.trial_setup`` and its seed layout): per robot one ``Streams`` row for the
walk and the message draws (``WALK``; the same single stream the robot node's ``Robot`` uses),
one for the sensor, one for the radio, one for ToF noise; pattern, poses and motor offsets from
their own child seeds. Nothing is drawn batch-wide and trials never interact, so trial j of
seed s gives the same record in any batch and under any other trials' parameters, and the same
pattern, start poses, motor offsets and walk across strategies.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import time
from typing import Sequence

import numpy as np
from scipy.special import betainc

from swarm_robot.core import brain, metrics
from swarm_robot.core import kernels as robot_kernels
from swarm_robot.core.belief import integer_table
from swarm_robot.core.params import RobotConfig
from swarm_robot.core.rng import RADIO, SENSOR, Streams, TOF, WALK
from swarm_robot.core.walk import FORWARD, run_duration_s, WalkState
from swarm_sim.core import batch_kernel as bk
from swarm_sim.core import kernels as sim_kernels
from swarm_sim.core import sensors as sensor_models
from swarm_sim.core.arena import morans_i, pattern_entropy
from swarm_sim.core.kinematics import Bodies
from swarm_sim.core.radio import RadioParams
from swarm_sim.core.world import (
    FAULTS,
    pattern_after,
    robot_generators,
    trial_setup,
    WorldConfig,
)

EPS_T = 1e-9
WALK_BUFFER = 1024          # uniforms buffered per row (refills are rare; values do not change)
WALK_BUFFER_TOTAL = 1 << 24  # ... but at most this many in all (128 MB), at least 64 per row
STREAM_BUFFER = 256         # the other streams' buffers (the radio's: at least 8 (R - 1))
MAX_STEPS_PER_CALL = 4000   # the trial loop returns to Python at least this often
LOG_PER_ROW = (4, 64)       # first capacity of the decision-change and sample logs, per row


@dataclass
class BatchResult:
    """Per-trial records (list of dicts, in the order of ``trials``) and run statistics."""

    records: list
    robot_steps: int
    steps: int
    wall_s: float
    sim_seconds: float
    profile: dict = field(default_factory=dict)   # seconds per part (setup, kernel, ...)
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


def _configs(robot_cfg, n_trials: int) -> tuple[list, np.ndarray]:
    """Distinct configs and each trial's index into them."""
    if isinstance(robot_cfg, RobotConfig):
        return [robot_cfg], np.zeros(n_trials, dtype=np.int64)
    cfgs = list(robot_cfg)
    if len(cfgs) != n_trials:
        raise ValueError(f'robot_cfg has {len(cfgs)} configs for {n_trials} trials: give one '
                         'RobotConfig, or one per trial')
    index: dict = {}
    pset = np.empty(n_trials, dtype=np.int64)
    for j, c in enumerate(cfgs):
        if not isinstance(c, RobotConfig):
            raise ValueError(f'robot_cfg[{j}]={c!r} is not allowed: must be a RobotConfig')
        pset[j] = index.setdefault(c, len(index))
    return list(index), pset


def _sensor_kwargs(extra: dict | None, world: WorldConfig, cfg: RobotConfig) -> dict:
    """Constructor arguments of the world's sensor model for robots with config ``cfg``: the
    arena, and for a model that runs the robot's own detector, the robot's sensing params."""
    kwargs = dict(extra or {})
    kwargs.setdefault('arena', world.arena)
    if sensor_models.uses_detector(world.sensor):
        kwargs.setdefault('sensing', cfg.sensing)
    return kwargs


def _sensor_kind(sensors: list) -> tuple[int, np.ndarray]:
    """The trial loop's sensor kind and parameter vector; a model it does not compile, or
    accelerometers whose constants differ between configs (other than the robots' threshold,
    which the loop reads from each config), run from Python (``SENSOR_PYTHON``)."""
    sensor = sensors[0]
    if type(sensor) is sensor_models.IdealSensor:
        return bk.SENSOR_IDEAL, np.zeros(sim_kernels.N_GAMMA)
    if type(sensor) is sensor_models.GammaSensor:
        return bk.SENSOR_GAMMA, sim_kernels.gamma_vector(sensor.params)
    if type(sensor) is sensor_models.AccelerometerSensor:
        vecs = [s.vector.copy() for s in sensors]
        for v in vecs:
            v[sim_kernels.A_THETA_E] = 0.0
        if all(np.array_equal(v, vecs[0]) for v in vecs):
            return bk.SENSOR_ACCEL, np.ascontiguousarray(vecs[0])
    return bk.SENSOR_PYTHON, np.zeros(sim_kernels.N_GAMMA)


class _Log:
    """Growable column buffers the trial loop appends to (a counter in ``n[0]``)."""

    def __init__(self, dtypes: Sequence, cap: int):
        self.cols = [np.empty(cap, dtype=d) for d in dtypes]
        self.n = np.zeros(1, dtype=np.int64)

    def arrays(self) -> tuple:
        return (*self.cols, self.n)

    def ensure(self, room: int) -> None:
        k = int(self.n[0])
        cap = self.cols[0].shape[0]
        if cap - k < room:
            new = max(2 * cap, k + room)
            for j, c in enumerate(self.cols):
                grown = np.empty(new, dtype=c.dtype)
                grown[:k] = c[:k]
                self.cols[j] = grown

    def used(self) -> list:
        k = int(self.n[0])
        return [c[:k] for c in self.cols]


_NO_BUF = (np.zeros((1, 1)), np.zeros(1, dtype=np.int64))


def _stream_arrays(streams):
    return _NO_BUF if streams is None else streams.arrays()


_DEFAULT_WORLD = WorldConfig()
_DEFAULT_RADIO = RadioParams()


def run_batch(robot_cfg: RobotConfig | Sequence[RobotConfig], seed: int, trials,
              world: WorldConfig = _DEFAULT_WORLD, radio: RadioParams = _DEFAULT_RADIO,
              t_end: float = 1200.0, patterns=None, sensor_kwargs: dict | None = None,
              exact_tof: bool = False,
              log_samples: bool = False, trace: bool = False) -> BatchResult:
    """Run trials ``trials`` (indices, or a count n for 0..n-1) of ``seed``; see module doc.

    Args:
        robot_cfg: the robots' parameters: one ``RobotConfig`` for every trial, or a sequence
            with one per trial (in the order of ``trials``); all robots of a trial share it.
        world: arena, bodies, ToF, fill / pattern file, sensor model name, dt.
        radio: the broadcast's loss model.
        t_end: a trial stops here if not every robot has decided, s.
        patterns: optional one pattern ``(tiles, tiles)`` per trial (overrides fill/file).
        sensor_kwargs: extra arguments of the sensor model's constructor.
        exact_tof: compute full ToF readings of every robot every step (slower; the default
            cutoff readings give the same results, which a test checks).
        log_samples: add ``samples`` to every record: lists robot, time, x, y, obs, energy
            (NaN where the sensor model has none: ideal), and the robot's alpha, beta, p,
            d_f after it integrated that observation.
        trace: add ``trace`` to every record: an array (steps + 1, robots, 7) of every robot's
            (alpha, beta, decision, decision_time, x, y, heading) after it acted at each step
            (for equality tests; memory grows with t_end / dt x trials x robots).
    """
    if isinstance(trials, (int, np.integer)):
        trials = range(int(trials))
    trials = list(trials)
    dt = world.dt
    if not (dt <= t_end <= 1e7):
        raise ValueError(f't_end={t_end} is out of range: must be in [dt={dt}, 1e7] s')
    cfgs, pset = _configs(robot_cfg, len(trials))
    if len(trials) == 0:
        return BatchResult([], 0, 0, 0.0, 0.0)
    wall0 = time.perf_counter()
    cpu0 = time.process_time()
    prof = dict(setup=0.0, kernel=0.0, python=0.0, records=0.0)
    R = world.n_robots
    T = len(trials)
    n = T * R
    trial_ids = np.asarray(trials, dtype=np.int64)
    setups = [trial_setup(seed, int(j), world, None if patterns is None else patterns[k])
              for k, j in enumerate(trial_ids)]
    cat = np.concatenate
    bodies = Bodies.new(T, R, cat([s.x for s in setups]), cat([s.y for s in setups]),
                        cat([s.heading for s in setups]), cat([s.r_v for s in setups]),
                        cat([s.r_a for s in setups]), world.body)
    grids = np.ascontiguousarray(np.stack([s.pattern for s in setups]).astype(np.float64))
    fill = grids.reshape(T, -1).mean(axis=1)
    meta = [dict(n_vibrating=int(s.pattern.sum()), morans_i=morans_i(s.pattern),
                 entropy=pattern_entropy(s.pattern)) for s in setups]

    sensors = [sensor_models.make_sensor(world.sensor, **_sensor_kwargs(sensor_kwargs, world, c))
               for c in cfgs]
    for c, sensor in zip(cfgs, sensors):
        sensor.check_threshold(c.sensing.theta_e)
    sensor_kind, gp = _sensor_kind(sensors)
    changing = world.fill_after is not None
    if changing and sensor_kind == bk.SENSOR_PYTHON:
        raise ValueError(f'sensor={world.sensor!r} is not allowed with a changing surface '
                         '(fill_after): must be a compiled sensor model')
    tile_m, k_tiles = float(world.arena.tile_m), int(world.arena.tiles_per_side)

    walk_buffer = int(min(WALK_BUFFER, max(64, WALK_BUFFER_TOTAL // n)))
    walk_streams = Streams(robot_generators(seed, trial_ids, WALK, R), buffer=walk_buffer)
    sensor_streams = (None if sensor_kind == bk.SENSOR_IDEAL
                      else Streams(robot_generators(seed, trial_ids, SENSOR, R), STREAM_BUFFER))
    tof_streams = (Streams(robot_generators(seed, trial_ids, TOF, R), STREAM_BUFFER)
                   if world.tof.noise_sd_mm > 0 else None)
    radio_streams = (None if radio.ideal else
                     Streams(robot_generators(seed, trial_ids, RADIO, R),
                             buffer=max(STREAM_BUFFER, 8 * (R - 1))))

    walk, state = _initial_states(n, R, walk_streams, cfgs, pset)
    prm = np.ascontiguousarray(np.stack([robot_kernels.pack_config(c) for c in cfgs]))
    depth = max(int(c.receive.depth) for c in cfgs)
    qbuf = np.zeros((n, depth), dtype=np.int8)
    queue = (qbuf, np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64),
             np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64),
             np.zeros(n, dtype=np.int64))
    n_steps = int(math.ceil(t_end / dt - EPS_T))
    integer = [c for c in cfgs if c.decision.alpha0 == int(c.decision.alpha0)
               and c.decision.beta0 == int(c.decision.beta0)]
    if integer:
        # a row takes at most R messages a step (its own and one per other robot): the table
        # covers every n = alpha + beta - 1 the batch can reach (up to the table's n_max), so a
        # belief comes from the table exactly when it would in a one-trial call
        prior = max(c.decision.alpha0 + c.decision.beta0 for c in integer)
        integer_table().ensure(int(prior) - 1 + n_steps * max(R, 2))
    tbl = integer_table().arrays()
    body = (bodies.x, bodies.y, bodies.heading, bodies.k_vv, bodies.k_vw, bodies.k_wv,
            bodies.k_ww, np.empty(n), np.empty(n), np.zeros(n, dtype=bool))
    rad = (np.zeros((n, R), dtype=bool), np.full((n, R), -np.inf),
           np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64),
           np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64))
    pend_val = np.zeros((2, n, max(R - 1, 1)), dtype=np.int8)   # inboxes of this / next step
    pend_n = np.zeros((2, n), dtype=np.int64)
    iu, ju = np.triu_indices(R, 1)
    base = (np.arange(T, dtype=np.int64) * R)[:, None]
    pi = np.ascontiguousarray((base + iu).ravel(), dtype=np.int64)
    pj = np.ascontiguousarray((base + ju).ravel(), dtype=np.int64)
    tp, ca, sa = sim_kernels.tof_vector(world.tof)
    rp = robot_kernels.radio_vector(radio)
    ns = ca.size
    npair = iu.size
    scratch = (np.full(n, np.inf), np.zeros(n), np.zeros(n), np.zeros(max(pi.size, 1)),
               np.zeros(max(npair, 1), dtype=np.int64), np.zeros(ns), np.zeros(ns),
               np.zeros(ns), np.zeros(max(R, 1), dtype=np.int64), np.zeros(max(R, 1), dtype=bool),
               np.zeros((2, 2), dtype=np.int64), np.zeros(0, dtype=np.float32))
    trial_k = np.zeros(T, dtype=np.int64)
    status = np.zeros(T, dtype=np.int8)
    t_stop = np.zeros(T)
    changes = _Log((np.int64, np.int64, np.float64, np.int8, np.int8), LOG_PER_ROW[0] * n + 1)
    samples = _Log((np.int64, np.int64, np.float64, np.float64, np.float64, np.int8,
                    np.float64, np.float64, np.float64, np.float64, np.int8),
                   (LOG_PER_ROW[1] * n + 1) if log_samples else 1)
    sdue = np.zeros(n, dtype=bool)       # rows whose sample window is complete: they sense
    obs_in = np.zeros(n, dtype=np.int8)
    noise_margin = world.tof.noise_margin_m
    tr = (np.full((n_steps + 1, n, 7), np.nan) if trace
          else np.zeros((0, 0, 7)))
    need_tof = ns if world.tof.noise_sd_mm > 0 else 0
    ext, grids_after = _extensions(seed, trial_ids, world, cfgs, setups, T, R)
    t1 = time.perf_counter()
    prof['setup'] = t1 - wall0

    while True:
        k0 = time.perf_counter()
        left = bk.run_trials(
            MAX_STEPS_PER_CALL, float(dt), n_steps, R, float(world.arena.size_m),
            float(world.body.radius_m), float(noise_margin), bool(exact_tof),
            bool(log_samples), sensor_kind, tile_m, k_tiles, prm, pset, grids, pi, pj, tp, ca,
            sa, rp, gp, walk.arrays(), state.arrays(), tbl, body, rad, queue, pend_val, pend_n,
            walk_streams.arrays(), _stream_arrays(radio_streams), _stream_arrays(tof_streams),
            _stream_arrays(sensor_streams), trial_k, status, t_stop, changes.arrays(),
            samples.arrays(), sdue, obs_in, scratch, tr, ext)
        k1 = time.perf_counter()
        prof['kernel'] += k1 - k0
        if left == 0:
            break
        need = np.flatnonzero(status == bk.NEED_PY)
        if need.size:
            # refill to at least half a buffer (and at least what one step takes)
            rows = (need[:, None] * R + np.arange(R)).ravel()
            for streams, per_step in ((walk_streams, 2), (radio_streams, R - 1),
                                      (tof_streams, need_tof),
                                      (sensor_streams if sensor_kind == bk.SENSOR_GAMMA
                                       else None, 1),
                                      (sensor_streams if sensor_kind == bk.SENSOR_ACCEL
                                       else None, sim_kernels.ACCEL_DRAWS)):
                if streams is not None:
                    streams.top_up(max(per_step, streams.buffer_size // 2), rows)
            changes.ensure(2 * R * (need.size + 1))
            if log_samples:
                samples.ensure(R * 256 * need.size)
            status[need] = bk.RUN
        grow = np.flatnonzero(status == bk.NEED_LOG)
        if grow.size:
            changes.ensure(2 * R * (grow.size + 1))
            if log_samples:
                samples.ensure(R * (grow.size + 1))
            status[grow] = bk.RESUME
        wait = np.flatnonzero(status == bk.AWAIT)
        if wait.size:
            rows = (wait[:, None] * R + np.arange(R)).ravel()
            rows = rows[sdue[rows]]
            slot = rows // R
            for c in np.unique(pset[slot]):
                sel = rows[pset[slot] == c]
                xy = np.stack((bodies.x[sel], bodies.y[sel]), axis=1)
                obs, _ = sensors[c].observe(xy, bodies.heading[sel], grids[sel // R],
                                            np.arange(sel.size), sensor_streams, sel,
                                            theta_e=cfgs[c].sensing.theta_e)
                obs_in[sel] = obs
            status[wait] = bk.RESUME
        prof['python'] += time.perf_counter() - k1

    r0 = time.perf_counter()
    if changing:
        fill = grids_after.reshape(T, -1).mean(axis=1)
    records = _records(seed, trial_ids, cfgs, pset, R, dt, float(t_end), trial_k, t_stop,
                       fill, meta, state, walk, rad, queue, changes, samples, log_samples,
                       world)
    if trace:
        for i, rec in enumerate(records):
            rec['trace'] = tr[:int(trial_k[i]) + 1, i * R:(i + 1) * R].copy()
    prof['records'] = time.perf_counter() - r0
    robot_steps = int(trial_k.sum()) * R
    wall = time.perf_counter() - wall0
    return BatchResult(records, robot_steps, int(trial_k.max()), wall,
                       float(trial_k.sum()) * dt, prof, time.process_time() - cpu0)


def _extensions(seed, trial_ids, world: WorldConfig, cfgs, setups, T: int, R: int):
    """The trial loop's ``ext`` (faulty robots, the defence's counts, the changing surface)
    and the surfaces after the change (None for a fixed surface)."""
    n = T * R
    fault = np.zeros(n, dtype=np.int8)
    if world.faulty:
        fault.reshape(T, R)[:, :world.faulty] = FAULTS.index(world.fault) + 1
    screen = any(c.receive.screen_z > 0 for c in cfgs)
    shape = (n, R) if screen else (1, 1)
    n_from = np.zeros(shape, dtype=np.int64)
    ones_from = np.zeros(shape, dtype=np.int64)
    pend_src = np.zeros((2, n, max(R - 1, 1)) if screen else (2, 1, 1), dtype=np.int64)
    k = world.arena.tiles_per_side
    xp = np.zeros(2)
    grids_after = None
    if world.fill_after is not None:
        grids_after = np.stack([pattern_after(seed, int(j), world, s.pattern)
                                for j, s in zip(trial_ids, setups)])
        xp[bk.X_T_CHANGE] = world.t_change_s
        xp[bk.X_CORRECT_AFTER] = float(metrics.correct_decision(
            grids_after[0].mean()))
        ga = np.ascontiguousarray(grids_after.astype(np.float64))
    else:
        ga = np.zeros((0, k, k))
    return (fault, n_from, ones_from, pend_src, ga, xp), grids_after


def _initial_states(n: int, R: int, walk_streams: Streams, cfgs: list, pset: np.ndarray):
    """Walk and brain states of all rows, each row with its trial's config: what
    ``WalkState.new`` and ``BrainState.new`` give for one config (the first run drawn from
    the row's walk stream)."""
    u0 = walk_streams.uniform(np.arange(n))
    rows_cfg = np.repeat(pset, R)
    time_left = np.empty(n)
    alpha = np.empty(n)
    beta = np.empty(n)
    for c, cfg in enumerate(cfgs):
        sel = rows_cfg == c
        time_left[sel] = run_duration_s(u0[sel], cfg.walk)
        alpha[sel] = float(cfg.decision.alpha0)
        beta[sel] = float(cfg.decision.beta0)
    z = np.zeros(n, dtype=np.int64)
    walk = WalkState(mode=np.full(n, FORWARD, dtype=np.int8), time_left=time_left,
                     run_left=np.zeros(n), turn_dir=np.ones(n), tau_timer=np.zeros(n),
                     resume_mode=np.full(n, FORWARD, dtype=np.int8), resume_left=np.zeros(n),
                     n_runs=np.ones(n, dtype=np.int64), n_avoid=z.copy(), n_samples=z.copy())
    state = brain.BrainState.new(n, cfgs[0].decision)
    state.alpha[:] = alpha
    state.beta[:] = beta
    state.p[:] = betainc(alpha, beta, 0.5)
    return walk, state


def _records(seed, trial_ids, cfgs, pset, R, dt, t_end, trial_k, t_stop, fill, meta, st,
             walk, rad, queue, changes, samples, log_samples, world=_DEFAULT_WORLD) -> list:
    T = trial_ids.size
    shape = (T, R)
    d_f = st.d_f.reshape(shape)
    dtime = st.decision_time.reshape(shape)
    p = st.p.reshape(shape)
    p_dec = st.p_at_decision.reshape(shape)
    alpha = st.alpha.reshape(shape)
    beta = st.beta.reshape(shape)
    h = slice(world.faulty, R)          # the honest robots: the trial's metrics are theirs
    m = metrics.trial_metrics(d_f[:, h], dtime[:, h], p_dec[:, h], fill, t_end, p_end=p[:, h])
    m = {k: np.atleast_1d(np.asarray(v)) for k, v in m.items()}
    acc_end = np.atleast_1d(metrics.trial_metrics(d_f[:, h], dtime[:, h], p_dec[:, h], fill,
                                                  t_end, p_end=p[:, h],
                                                  accuracy_at='end')['accuracy'])
    if world.fill_after is not None:
        # a changing surface: the swarm's decision is the moment every honest robot holds the
        # decision correct after the change (the trial stops then), T_end if it never does
        want = np.array([metrics.correct_decision(f) for f in fill])
        held = (t_stop >= world.t_change_s - 1e-9) & np.all(d_f[:, h] == want[:, None], axis=1)
        m['decision_time'] = np.where(held, t_stop, t_end)
        m['all_decided'] = held
    at_end = np.array([cfgs[c].decision.accuracy_at == 'end' for c in pset])
    acc_dec = m['accuracy']
    m['accuracy'] = np.where(at_end, acc_end, acc_dec)
    eps = metrics.robot_costs(d_f, dtime, alpha, beta, fill, t_end)
    sent = rad[2].reshape(shape)
    lost = rad[3].reshape(shape)
    dups = rad[5].reshape(shape)
    n_recv = st.n_recv.reshape(shape)
    qdrop = queue[4].reshape(shape)
    per_robot = {
        'robot_decision': d_f, 'robot_decision_time': dtime,
        'robot_first_decision_time': st.first_decision_time.reshape(shape),
        'robot_p_at_decision': p_dec, 'robot_n_changes': st.n_changes.reshape(shape),
        'robot_alpha': alpha, 'robot_beta': beta, 'robot_p': p,
        'robot_n_own': st.n_own.reshape(shape), 'robot_n_recv': n_recv, 'robot_cost': eps,
        'robot_msgs_sent': sent, 'robot_msgs_lost': lost,
        'robot_n_samples': walk.n_samples.reshape(shape),
        'robot_n_avoid': walk.n_avoid.reshape(shape),
        'robot_fault': np.where(np.arange(R) < world.faulty, world.fault, 'honest')[None, :]
        .repeat(T, axis=0)}
    per_robot = {k: v.tolist() for k, v in per_robot.items()}
    ch = _group(changes.used(), T)
    sm = _group(samples.used(), T) if log_samples else None
    strategies = [c.strategy.strategy for c in cfgs]
    records = []
    for i in range(T):
        k = int(trial_k[i])
        rec = dict(seed=int(seed), trial=int(trial_ids[i]), strategy=strategies[pset[i]],
                   n_robots=R, dt=dt, t_end=t_end, t_stop=float(t_stop[i]), steps=k,
                   fill=float(fill[i]), **meta[i])
        rec['decision_time'] = float(m['decision_time'][i])
        rec['accuracy'] = float(m['accuracy'][i])
        rec['accuracy_at_decision'] = float(acc_dec[i])
        rec['accuracy_at_end'] = float(acc_end[i])
        rec['n_faulty'] = int(world.faulty)
        rec['n_decided'] = int(m['n_decided'][i])
        rec['n_correct'] = int(m['n_correct'][i])
        rec['all_decided'] = bool(m['all_decided'][i])
        rec['cost'] = float(eps[i].sum())
        rec['msgs_sent'] = int(sent[i].sum())
        rec['msgs_lost'] = int(lost[i].sum())
        rec['msgs_received'] = int(n_recv[i].sum())
        rec['msgs_duplicates'] = int(dups[i].sum())
        rec['msgs_queue_dropped'] = int(qdrop[i].sum())
        for key, v in per_robot.items():
            rec[key] = v[i]
        c = ch[i]
        rec['decision_changes'] = ([] if c is None else
                                   list(zip(c[1].tolist(), c[2].tolist(), c[3].tolist(),
                                            c[4].tolist())))
        if log_samples:
            s = sm[i]
            names = ('robot', 'time', 'x', 'y', 'obs', 'energy', 'alpha', 'beta', 'p', 'd_f')
            rec['samples'] = ({k: [] for k in names} if s is None else
                              {k: s[j + 1].tolist() for j, k in enumerate(names)})
        records.append(rec)
    return records


def _group(cols: list, T: int) -> list:
    """Split log columns (column 0 = trial) into one tuple of columns per trial, in order."""
    out = [None] * T
    if cols[0].size == 0:
        return out
    order = np.argsort(cols[0], kind='stable')
    cols = [c[order] for c in cols]
    cuts = np.searchsorted(cols[0], np.arange(T + 1))
    for t in range(T):
        a, b = cuts[t], cuts[t + 1]
        if b > a:
            out[t] = tuple(c[a:b] for c in cols)
    return out
