"""Levy-type random walk with collision avoidance and pause-sample-move, vectorised over rows.

A state machine per row, stepped with ``walk_step(state, tof_mm, dt, params, streams)``:

- FORWARD: drive at ``speed_mps`` for a run duration drawn from Cauchy(gamma0, gamma), made
  usable by ``run_clamp`` (clamp to [run_min_s, run_max_s] / absolute value / redraw until
  inside). When the run is over: TURN.
- TURN: turn in place by |phi|, phi ~ U(-pi, pi), in the direction sign(phi), at
  ``turn_rate_rad_s``; then a new run.
- AVOID: while FORWARD, any ToF range < theta_c_mm starts, in the same step, a turn by |phi|
  (phi ~ U(-pi, pi)) in sign(phi); then the interrupted run continues with the time it had left.
- PAUSE: once more than tau of counted time has passed since the last sample, the robot stops
  for ``pause_ms`` (v = omega = 0): ``sample_start`` in the first step of the pause,
  ``sample_done`` in its last (the observation is taken then); then it resumes what it was
  doing. Counted time: FORWARD always; TURN if ``turn_in_tau``; AVOID if ``ca_in_tau``; never
  PAUSE. ``tau_reset_on_turn`` restarts the count after every random-walk turn.

Time is discrete: a step is spent in one mode. A segment (run, turn, pause) that ends inside
a step gives a partial command in that step (v or omega scaled by the fraction of the step it
needs), so distances and angles are exact; the rest of that step is idle. A segment of length L
therefore lasts ceil(L / dt) steps. Comparisons of times allow 1e-9 s, so that sums of dt do
not flip them.

Speed: per step a handful of full-array numpy operations (no Python loop over rows); the work
of the sparse events (a run or turn ending, a wall, a sample) is done on those rows only.
Random numbers: one uniform per row per event from ``streams`` (rows never draw twice in a
step), so a row's path depends only on its own stream and inputs, not on the batch it is in.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from .params import WalkParams
from .rng import Streams

FORWARD = np.int8(0)
TURN = np.int8(1)
AVOID = np.int8(2)
PAUSE = np.int8(3)
MODE_NAMES = ('FORWARD', 'TURN', 'AVOID', 'PAUSE')

EPS_S = 1e-9
_EMPTY = np.zeros(0, dtype=np.int64)


def run_duration_s(u, params: WalkParams) -> np.ndarray:
    """Run durations (s) from uniforms ``u`` by inverse transform of Cauchy(gamma0, gamma).

    clamp: clip to [run_min_s, run_max_s]. abs: |X| (no bounds). redraw: X conditioned on
    [run_min_s, run_max_s], drawn by inverse transform of the truncated distribution, which
    is exactly the law of redrawing until inside, with one uniform per run.
    """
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


class WalkOutput:
    """Commands and sampling events of one step: ``(v, omega, sample_start, sample_done)``.

    Unpacks and indexes like that 4-tuple; ``start_rows``/``done_rows`` add the sorted index
    arrays of the True entries of ``sample_start``/``sample_done``. The arrays are buffers
    owned by the WalkState and overwritten by the next ``walk_step``: copy what you keep.
    """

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
        return (f'WalkOutput(v={self.v!r}, omega={self.omega!r}, start_rows='
                f'{self.start_rows!r}, done_rows={self.done_rows!r})')


@dataclass
class WalkState:
    """Per-row walk state (arrays of shape (n,)); build with ``WalkState.new``."""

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
    _out: WalkOutput = field(default=None, repr=False)
    _tmp: np.ndarray = field(default=None, repr=False)
    _hit: np.ndarray = field(default=None, repr=False)
    _due: np.ndarray = field(default=None, repr=False)
    _end: np.ndarray = field(default=None, repr=False)
    _ev: np.ndarray = field(default=None, repr=False)

    @classmethod
    def new(cls, n: int, streams: Streams, params: WalkParams) -> 'WalkState':
        """``n`` rows driving FORWARD, each with a first run drawn from its stream.

        Row i of the state draws from row i of ``streams`` (here and in ``walk_step``).
        """
        n = int(n)
        if streams.n != n:
            raise ValueError(f'streams has {streams.n} rows, the walk {n}')
        z = np.zeros(n, dtype=np.int64)
        st = cls(mode=np.full(n, FORWARD, dtype=np.int8),
                 time_left=run_duration_s(streams.uniform(np.arange(n)), params),
                 run_left=np.zeros(n), turn_dir=np.ones(n), tau_timer=np.zeros(n),
                 resume_mode=np.full(n, FORWARD, dtype=np.int8), resume_left=np.zeros(n),
                 n_runs=np.ones(n, dtype=np.int64), n_avoid=z.copy(), n_samples=z.copy())
        st._tmp = np.empty(n)
        st._hit = np.zeros(n, dtype=bool)
        st._due = np.zeros(n, dtype=bool)
        st._end = np.zeros(n, dtype=bool)
        st._ev = np.zeros(n, dtype=bool)
        st._out = WalkOutput(np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool),
                             np.zeros(n, dtype=bool), _EMPTY, _EMPTY)
        st._apply_params(params)
        return st

    @property
    def n(self) -> int:
        """Number of rows."""
        return self.mode.shape[0]

    def take(self, rows) -> 'WalkState':
        """A WalkState of only ``rows`` (index array, in that order), continuing exactly.

        Pair it with ``streams.take(rows)``. Pending sampling flags are not carried over.
        """
        rows = np.asarray(rows)
        rows = np.flatnonzero(rows) if rows.dtype == bool else rows.astype(np.int64)
        k = rows.size
        new = WalkState(**{f.name: getattr(self, f.name)[rows] for f in fields(self)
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
        new._out = WalkOutput(np.zeros(k), np.zeros(k), np.zeros(k, dtype=bool),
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


def walk_step(state: WalkState, tof_mm, dt: float, params: WalkParams,
              streams: Streams) -> WalkOutput:
    """Advance every row by ``dt`` seconds; return the commands and sampling events.

    ``tof_mm`` (n, 3): ranges of the ToF sensors at 0, +25, -25 deg, in mm, ``inf`` when nothing
    is in range. The returned arrays are reused by the next call (see ``WalkOutput``).
    """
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
        starts, dones = _events(state, idx, pre, dt, params, streams)
    else:
        starts = dones = _EMPTY
    out.start_rows = starts
    out.done_rows = dones
    return out


def _events(st: WalkState, idx, pre, dt, params, streams):
    """Handle the rows ``idx`` that have an event this step (all work is on those rows)."""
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
        st.time_left[rt] = run_duration_s(u[nh + nf:], params)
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
