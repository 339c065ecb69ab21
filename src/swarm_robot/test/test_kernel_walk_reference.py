"""The compiled walk equals the numpy walk it replaced, step by step.

The reference below is the numpy implementation of ``swarm_robot.core.walk`` as it was before
the kernels (commit 594c2da), kept here only as the reference: ``kernels.walk_row`` must give
the same commands, events and state for the same streams and ToF inputs. Modes, events, counts
and stream positions must be identical; floats agree to rounding: numpy's tan/arctan (SIMD
code on this machine) and the C library's, which the kernel calls, may differ in the last bit.
"""

from dataclasses import dataclass, field, fields

import numpy as np
import pytest

from swarm_robot.core.params import WalkParams
from swarm_robot.core.rng import spawn_generators, Streams
from swarm_robot.core.walk import run_duration_s, walk_step, WalkState

# -- reference (numpy, before the kernels) ---------------------------------------------------

FORWARD = np.int8(0)
TURN = np.int8(1)
AVOID = np.int8(2)
PAUSE = np.int8(3)
MODE_NAMES = ('FORWARD', 'TURN', 'AVOID', 'PAUSE')

EPS_S = 1e-9
_EMPTY = np.zeros(0, dtype=np.int64)


def ref_run_duration_s(u, params: WalkParams) -> np.ndarray:
    u = np.asarray(u, dtype=np.float64)
    loc, scale = params.gamma0_s, params.gamma_s
    lo, hi = params.run_min_s, params.run_max_s
    if params.run_clamp == 'redraw':
        if scale == 0.0:
            return np.clip(np.full_like(u, loc), lo, hi)
        f_lo = 0.5 + np.arctan((lo - loc) / scale) / np.pi
        f_hi = 0.5 + np.arctan((hi - loc) / scale) / np.pi
        x = np.tan(np.pi * (f_lo - 0.5 + u * (f_hi - f_lo)))
    else:
        x = np.tan(np.pi * (u - 0.5))
    x *= scale
    x += loc
    if params.run_clamp == 'abs':
        return np.abs(x, out=x)
    # clamp; for redraw this only guards rounding at the ends
    np.maximum(x, lo, out=x)
    return np.minimum(x, hi, out=x)


class RefWalkOutput:

    __slots__ = ('v', 'omega', 'sample_start', 'sample_done', 'start_rows', 'done_rows')

    def __init__(self, v, omega, sample_start, sample_done, start_rows=None, done_rows=None):
        self.v = v                          # forward speed command, m/s (n,)
        self.omega = omega                  # turn rate, rad/s, + = counter-clockwise (n,)
        self.sample_start = sample_start    # bool (n,): a sampling pause begins this step
        self.sample_done = sample_done      # bool (n,): the observation is taken now
        self.start_rows = _EMPTY if start_rows is None else start_rows
        self.done_rows = _EMPTY if done_rows is None else done_rows

    def __iter__(self):
        return iter((self.v, self.omega, self.sample_start, self.sample_done))

    def __len__(self) -> int:
        return 4

    def __getitem__(self, i):
        return (self.v, self.omega, self.sample_start, self.sample_done)[i]

    def __repr__(self) -> str:
        return (f'RefWalkOutput(v={self.v!r}, omega={self.omega!r}, start_rows='
                f'{self.start_rows!r}, done_rows={self.done_rows!r})')


@dataclass
class RefWalkState:

    mode: np.ndarray          # int8: FORWARD, TURN, AVOID, PAUSE
    time_left: np.ndarray     # s left in the current segment (run, turn or pause)
    run_left: np.ndarray      # s of the forward run left, kept while avoiding
    turn_dir: np.ndarray      # +1.0 / -1.0: direction of the current or latest turn
    tau_timer: np.ndarray     # s of counted time since the last sample
    resume_mode: np.ndarray   # int8: mode to resume after a pause
    resume_left: np.ndarray   # s left in the resumed segment
    n_runs: np.ndarray        # int64: runs started (the first one included)
    n_avoid: np.ndarray       # int64: collision-avoidance turns started
    n_samples: np.ndarray     # int64: observations taken (sample_done)
    _params: WalkParams | None = field(default=None, repr=False)
    # Per-row caches of what the mode implies, and the per-mode tables they come from.
    _c_row: np.ndarray = field(default=None, repr=False)   # theta_c if FORWARD else -inf
    _rate: np.ndarray = field(default=None, repr=False)    # 1.0 if the mode counts for tau
    _v_cmd: np.ndarray = field(default=None, repr=False)
    _w_cmd: np.ndarray = field(default=None, repr=False)
    _tab_c: np.ndarray = field(default=None, repr=False)
    _tab_rate: np.ndarray = field(default=None, repr=False)
    _tab_v: np.ndarray = field(default=None, repr=False)
    _tab_w: np.ndarray = field(default=None, repr=False)
    _out: RefWalkOutput = field(default=None, repr=False)
    _tmp: np.ndarray = field(default=None, repr=False)
    _hit: np.ndarray = field(default=None, repr=False)
    _due: np.ndarray = field(default=None, repr=False)
    _end: np.ndarray = field(default=None, repr=False)
    _ev: np.ndarray = field(default=None, repr=False)

    @classmethod
    def new(cls, n: int, streams: Streams, params: WalkParams) -> 'RefWalkState':
        n = int(n)
        if streams.n != n:
            raise ValueError(f'streams has {streams.n} rows, the walk {n}')
        z = np.zeros(n, dtype=np.int64)
        st = cls(mode=np.full(n, FORWARD, dtype=np.int8),
                 time_left=ref_run_duration_s(streams.uniform(np.arange(n)), params),
                 run_left=np.zeros(n), turn_dir=np.ones(n), tau_timer=np.zeros(n),
                 resume_mode=np.full(n, FORWARD, dtype=np.int8), resume_left=np.zeros(n),
                 n_runs=np.ones(n, dtype=np.int64), n_avoid=z.copy(), n_samples=z.copy())
        st._tmp = np.empty(n)
        st._hit = np.zeros(n, dtype=bool)
        st._due = np.zeros(n, dtype=bool)
        st._end = np.zeros(n, dtype=bool)
        st._ev = np.zeros(n, dtype=bool)
        st._out = RefWalkOutput(np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool),
                             np.zeros(n, dtype=bool), _EMPTY, _EMPTY)
        st._apply_params(params)
        return st

    @property
    def n(self) -> int:
        return self.mode.shape[0]

    def take(self, rows) -> 'RefWalkState':
        rows = np.asarray(rows)
        rows = np.flatnonzero(rows) if rows.dtype == bool else rows.astype(np.int64)
        k = rows.size
        new = RefWalkState(**{f.name: getattr(self, f.name)[rows] for f in fields(self)
                           if not f.name.startswith('_')})
        new._params = self._params
        for name in ('_tab_c', '_tab_rate', '_tab_v', '_tab_w'):
            setattr(new, name, getattr(self, name))
        for name in ('_c_row', '_rate', '_v_cmd', '_w_cmd'):
            setattr(new, name, getattr(self, name)[rows])
        new._tmp = np.empty(k)
        new._hit = np.zeros(k, dtype=bool)
        new._due = np.zeros(k, dtype=bool)
        new._end = np.zeros(k, dtype=bool)
        new._ev = np.zeros(k, dtype=bool)
        new._out = RefWalkOutput(np.zeros(k), np.zeros(k), np.zeros(k, dtype=bool),
                              np.zeros(k, dtype=bool), _EMPTY, _EMPTY)
        return new

    def _apply_params(self, params: WalkParams) -> None:
        # Per-row caches that depend on the parameters; rebuilt when another params object
        # is passed (a segment in progress keeps its time left).
        self._params = params
        w = params.turn_rate_rad_s
        self._tab_c = np.array([params.theta_c_mm, -np.inf, -np.inf, -np.inf])
        self._tab_rate = np.array([1.0, float(params.turn_in_tau), float(params.ca_in_tau),
                                   0.0])
        self._tab_v = np.array([params.speed_mps, 0.0, 0.0, 0.0])
        self._tab_w = np.array([0.0, w, w, 0.0])
        m = self.mode
        self._c_row = self._tab_c[m]
        self._rate = self._tab_rate[m]
        self._v_cmd = self._tab_v[m]
        self._w_cmd = self._tab_w[m] * self.turn_dir


def ref_walk_step(state: RefWalkState, tof_mm, dt: float, params: WalkParams,
              streams: Streams) -> RefWalkOutput:
    if params is not state._params:
        state._apply_params(params)
    dt = float(dt)
    if not dt > 0.0:
        raise ValueError(f'dt={dt} is out of range: must be > 0')
    tof = np.asarray(tof_mm)
    if tof.shape != (state.mode.shape[0], 3):
        raise ValueError(f'tof_mm has shape {tof.shape}, expected ({state.n}, 3)')
    out = state._out
    if out.start_rows.size:
        out.sample_start[out.start_rows] = False
    if out.done_rows.size:
        out.sample_done[out.done_rows] = False
    np.copyto(out.v, state._v_cmd)
    np.copyto(out.omega, state._w_cmd)

    # Events, on full arrays: a wall ahead while FORWARD, tau passed, a segment ending.
    tmin = state._tmp
    hit, due, end, ev = state._hit, state._due, state._end, state._ev
    np.minimum(tof[:, 0], tof[:, 1], out=tmin)
    np.minimum(tmin, tof[:, 2], out=tmin)
    np.less(tmin, state._c_row, out=hit)
    np.greater(state.tau_timer, params.tau_s + EPS_S, out=due)
    np.less_equal(state.time_left, dt + EPS_S, out=end)
    np.logical_or(hit, due, out=ev)
    np.logical_or(ev, end, out=ev)
    idx = np.flatnonzero(ev)
    if idx.size:
        pre = (state.mode[idx], state.time_left[idx], hit[idx], due[idx], end[idx])
    # Time passes for every row in the mode it started the step in; event rows are corrected.
    state.time_left -= dt
    np.multiply(state._rate, dt, out=tmin)
    state.tau_timer += tmin
    if idx.size:
        starts, dones = _ref_events(state, idx, pre, dt, params, streams)
    else:
        starts = dones = _EMPTY
    out.start_rows = starts
    out.done_rows = dones
    return out


def _ref_events(st: RefWalkState, idx, pre, dt, params, streams):
    m0, tl0, hit, due, end = pre
    out = st._out
    v, w = out.v, out.omega
    c_row, rate, v_cmd, w_cmd = st._c_row, st._rate, st._v_cmd, st._w_cmd
    pause_s = params.pause_s
    starts = dones = rp_short = _EMPTY

    # 1. Samples due: start a pause (or sample on the spot when pause_ms = 0).
    if np.count_nonzero(due):
        rd = idx[due]
        starts = rd
        out.sample_start[rd] = True
        if pause_s > EPS_S:
            st.tau_timer[rd] = 0.0
            st.resume_mode[rd] = m0[due]
            st.resume_left[rd] = tl0[due]
            st.mode[rd] = PAUSE
            c_row[rd] = -np.inf
            rate[rd] = 0.0
            v_cmd[rd] = 0.0
            w_cmd[rd] = 0.0
            st.time_left[rd] = pause_s - dt
            v[rd] = 0.0
            w[rd] = 0.0
            keep = ~due
            hit = hit & keep
            end = end & keep
            if pause_s <= dt + EPS_S:
                rp_short = rd
        else:
            # sampled on the spot at the start of the step: the step's motion counts
            st.tau_timer[rd] = st._tab_rate[m0[due]] * dt
            dones = rd
            out.sample_done[rd] = True
            st.n_samples[rd] += 1

    # 2. A wall ahead while driving (and not stopping to sample): avoidance turn, this step.
    # 3. Segments ending in this step (those started in it are added below).
    if np.count_nonzero(hit):
        rh = idx[hit]
        end = end & ~hit
    else:
        rh = _EMPTY
    e_idx = idx[end]
    e_m = m0[end]
    rf = e_idx[e_m == FORWARD]
    rt = e_idx[e_m == TURN]
    nh, nf, nt = rh.size, rf.size, rt.size
    if nh + nf + nt:
        # rows are unique: the three sets are disjoint and each comes from the unique ``idx``
        u = streams.uniform(np.concatenate((rh, rf, rt)), assume_unique=True)
    r_end = e_idx
    frac = tl0[end]
    turn_k = 2.0 * np.pi / params.turn_rate_rad_s   # |phi| / rate = |u - 1/2| * turn_k
    if nh:
        x = u[:nh] - 0.5
        d = np.copysign(1.0, x)
        length = np.abs(x) * turn_k
        st.turn_dir[rh] = d
        st.mode[rh] = AVOID
        c_row[rh] = -np.inf
        rate[rh] = st._tab_rate[AVOID]
        v_cmd[rh] = 0.0
        wr = d * params.turn_rate_rad_s
        w_cmd[rh] = wr
        v[rh] = 0.0
        w[rh] = wr
        st.run_left[rh] = tl0[hit]
        st.time_left[rh] = length - dt
        corr = (st._tab_rate[AVOID] - st._tab_rate[FORWARD]) * dt
        if corr:
            st.tau_timer[rh] += corr
        st.n_avoid[rh] += 1
        short = length <= dt + EPS_S
        if np.count_nonzero(short):
            r_end = np.concatenate((r_end, rh[short]))
            frac = np.concatenate((frac, length[short]))
    if rp_short.size:
        r_end = np.concatenate((r_end, rp_short))
        frac = np.concatenate((frac, np.full(rp_short.size, pause_s)))
    if r_end.size == 0:
        return starts, dones
    # the part of the step the ending segment still needs
    frac = frac * (1.0 / dt)
    np.minimum(frac, 1.0, out=frac)
    np.maximum(frac, 0.0, out=frac)
    v[r_end] *= frac
    w[r_end] *= frac

    # Transitions at the end of the step: the new segment starts in the next step.
    mode_end = st.mode[r_end]
    if nf:                                        # run over: random-walk turn
        x = u[nh:nh + nf] - 0.5
        d = np.copysign(1.0, x)
        st.turn_dir[rf] = d
        st.mode[rf] = TURN
        rate[rf] = st._tab_rate[TURN]
        c_row[rf] = -np.inf
        v_cmd[rf] = 0.0
        w_cmd[rf] = d * params.turn_rate_rad_s
        st.time_left[rf] = np.abs(x) * turn_k
    ra = r_end[mode_end == AVOID]                 # avoidance over: the run goes on
    if ra.size:
        st.time_left[ra] = st.run_left[ra]
    if nt:                                        # turn over: a new run
        st.time_left[rt] = ref_run_duration_s(u[nh + nf:], params)
        st.n_runs[rt] += 1
        if params.tau_reset_on_turn:
            st.tau_timer[rt] = 0.0
        if ra.size:
            ra = np.concatenate((ra, rt))
        else:
            ra = rt
    if ra.size:                                   # both drive forward from the next step
        st.mode[ra] = FORWARD
        c_row[ra] = params.theta_c_mm
        rate[ra] = 1.0
        v_cmd[ra] = params.speed_mps
        w_cmd[ra] = 0.0
    rp = r_end[mode_end == PAUSE]                 # pause over: observe, resume
    if rp.size:
        out.sample_done[rp] = True
        st.n_samples[rp] += 1
        if dones.size:
            dones = np.sort(np.concatenate((dones, rp)))
        else:
            dones = np.sort(rp) if rp_short.size else rp    # r_end is sorted but for those
        st.time_left[rp] = st.resume_left[rp]
        rm = st.resume_mode[rp]
        st.mode[rp] = rm
        c_row[rp] = st._tab_c[rm]
        rate[rp] = st._tab_rate[rm]
        v_cmd[rp] = st._tab_v[rm]
        w_cmd[rp] = st._tab_w[rm] * st.turn_dir[rp]
    return starts, dones


# -- tests -------------------------------------------------------------------------------------

DT = 0.05
PARAMS = [
    WalkParams(),
    WalkParams(gamma0_ms=600.0, gamma_ms=800.0, run_min_s=0.1, tau_ms=700.0, pause_ms=200.0,
               ca_in_tau=True),
    WalkParams(run_clamp='abs', gamma0_ms=300.0, gamma_ms=900.0, tau_ms=500.0, pause_ms=0.0),
    WalkParams(run_clamp='redraw', gamma0_ms=2000.0, gamma_ms=3000.0, run_min_s=0.5,
               run_max_s=4.0, tau_ms=400.0, pause_ms=30.0, turn_in_tau=False,
               tau_reset_on_turn=True, ca_in_tau=True),
    WalkParams(run_clamp='redraw', gamma_ms=0.0, tau_ms=300.0, pause_ms=120.0),
]


def _close(a, b, name):
    # equal to rounding: differences come only from the last bit of tan/arctan
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12, err_msg=name)


@pytest.mark.parametrize('k', range(len(PARAMS)))
def test_walk_kernel_equals_numpy_reference(k):
    p = PARAMS[k]
    n, steps = 400, 400
    rng = np.random.default_rng(10 + k)
    tofs = [np.where(rng.random((n, 3)) < 0.03, rng.uniform(0, 120, (n, 3)), np.inf)
            for _ in range(steps)]
    s_new = Streams(spawn_generators(k, n), buffer=16)
    s_ref = Streams(spawn_generators(k, n), buffer=16)
    new = WalkState.new(n, s_new, p)
    ref = RefWalkState.new(n, s_ref, p)
    events = 0
    for t in tofs:
        a = walk_step(new, t, DT, p, s_new)
        b = ref_walk_step(ref, t, DT, p, s_ref)
        for name in ('sample_start', 'sample_done', 'start_rows', 'done_rows'):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        for name in ('v', 'omega'):
            _close(getattr(a, name), getattr(b, name), name)
        np.testing.assert_array_equal(new.mode, ref.mode)
        events += b.done_rows.size + b.start_rows.size
    for f in fields(RefWalkState):
        if not f.name.startswith('_'):
            a, b = getattr(new, f.name), getattr(ref, f.name)
            if a.dtype.kind == 'f':
                _close(a, b, f.name)
            else:
                np.testing.assert_array_equal(a, b, err_msg=f.name)
    for _ in range(3):          # both streams stand at the same place of every row's sequence
        np.testing.assert_array_equal(s_new.uniform(), s_ref.uniform())
    assert events > 1000 and ref.n_avoid.sum() > 100 and ref.n_runs.sum() > n


@pytest.mark.parametrize('k', range(len(PARAMS)))
def test_run_duration_kernel_equals_numpy_reference(k):
    u = np.random.default_rng(k).random(5000)
    u[:3] = (0.0, 0.5, np.nextafter(1.0, 0.0))
    # x = loc + scale tan(.): the last bit of tan shows as up to an ulp of the sum's terms
    np.testing.assert_allclose(run_duration_s(u, PARAMS[k]), ref_run_duration_s(u, PARAMS[k]),
                               rtol=1e-15, atol=1e-14)
