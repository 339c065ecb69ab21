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
  doing. Counted time: FORWARD always; TURN if ``turn_in_tau``; AVOID if ``ca_in_tau``; PAUSE
  if ``pause_in_tau`` (the count then restarts at the pause's first step, so with all three
  a sample starts every tau of the robot's clock, the paper's "every tau ms"; with
  ``pause_in_tau`` false it restarts after the pause). ``tau_reset_on_turn`` restarts the
  count after every random-walk turn.

Time is discrete: a step is spent in one mode. A segment (run, turn, pause) that ends inside
a step gives a partial command in that step (v or omega scaled by the fraction of the step it
needs), so distances and angles are exact; the rest of that step is idle. A segment of length L
therefore lasts ceil(L / dt) steps. Comparisons of times allow 1e-9 s, so that sums of dt do
not flip them.

The state machine is the compiled ``kernels.walk_row`` (one row at a time); ``walk_step`` runs
it over every row, and the batch engine calls the same function from its trial loop.
Random numbers: one uniform per row per event from ``streams`` (rows never draw twice in a
step), so a row's path depends only on its own stream and inputs, not on the batch it is in.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from . import kernels
from .jit import arg
from .params import WalkParams
from .rng import Streams

FORWARD = np.int8(kernels.FORWARD)
TURN = np.int8(kernels.TURN)
AVOID = np.int8(kernels.AVOID)
PAUSE = np.int8(kernels.PAUSE)
MODE_NAMES = ('FORWARD', 'TURN', 'AVOID', 'PAUSE')

EPS_S = kernels.EPS_S
_EMPTY = np.zeros(0, dtype=np.int64)


def run_duration_s(u, params: WalkParams) -> np.ndarray:
    """Run durations (s) from uniforms ``u`` by inverse transform of Cauchy(gamma0, gamma).

    clamp: clip to [run_min_s, run_max_s]. abs: |X| (no bounds). redraw: X conditioned on
    [run_min_s, run_max_s], drawn by inverse transform of the truncated distribution, which
    is exactly the law of redrawing until inside, with one uniform per run.
    """
    u = np.asarray(u, dtype=np.float64)
    flat = arg(u.reshape(-1))
    out = np.empty(flat.size)
    kernels.run_durations(flat, kernels.pack_walk(params), out)
    return out.reshape(u.shape)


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

    @classmethod
    def empty(cls, n: int) -> 'WalkOutput':
        """Zeroed buffers for ``n`` rows."""
        return cls(np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool), np.zeros(n, dtype=bool))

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
    _out: WalkOutput = field(default=None, repr=False)

    def __post_init__(self):
        if self._out is None:
            self._out = WalkOutput.empty(self.mode.shape[0])

    @classmethod
    def new(cls, n: int, streams: Streams, params: WalkParams) -> 'WalkState':
        """``n`` rows driving FORWARD, each with a first run drawn from its stream.

        Row i of the state draws from row i of ``streams`` (here and in ``walk_step``).
        """
        n = int(n)
        if streams.n != n:
            raise ValueError(f'streams has {streams.n} rows, the walk {n}')
        z = np.zeros(n, dtype=np.int64)
        return cls(mode=np.full(n, FORWARD, dtype=np.int8),
                   time_left=run_duration_s(streams.uniform(np.arange(n)), params),
                   run_left=np.zeros(n), turn_dir=np.ones(n), tau_timer=np.zeros(n),
                   resume_mode=np.full(n, FORWARD, dtype=np.int8), resume_left=np.zeros(n),
                   n_runs=np.ones(n, dtype=np.int64), n_avoid=z.copy(), n_samples=z.copy())

    @property
    def n(self) -> int:
        """Number of rows."""
        return self.mode.shape[0]

    def arrays(self) -> tuple:
        """The state arrays in field order, as the compiled kernels take them."""
        return (self.mode, self.time_left, self.run_left, self.turn_dir, self.tau_timer,
                self.resume_mode, self.resume_left, self.n_runs, self.n_avoid, self.n_samples)

    def take(self, rows) -> 'WalkState':
        """A WalkState of only ``rows`` (index array, in that order), continuing exactly.

        Pair it with ``streams.take(rows)``. Pending sampling flags are not carried over.
        """
        rows = np.asarray(rows)
        rows = np.flatnonzero(rows) if rows.dtype == bool else rows.astype(np.int64)
        return WalkState(**{f.name: getattr(self, f.name)[rows] for f in fields(self)
                            if not f.name.startswith('_')})


def walk_step(state: WalkState, tof_mm, dt: float, params: WalkParams,
              streams: Streams) -> WalkOutput:
    """Advance every row by ``dt`` seconds; return the commands and sampling events.

    ``tof_mm`` (n, 3): ranges of the ToF sensors at 0, +25, -25 deg, in mm, ``inf`` when nothing
    is in range. The returned arrays are reused by the next call (see ``WalkOutput``).
    """
    dt = float(dt)
    if not dt > 0.0:
        raise ValueError(f'dt={dt} is out of range: must be > 0')
    n = state.mode.shape[0]
    tof = np.asarray(tof_mm, dtype=np.float64)
    if tof.shape != (n, 3):
        raise ValueError(f'tof_mm has shape {tof.shape}, expected ({state.n}, 3)')
    if streams.n != n:
        raise ValueError(f'streams has {streams.n} rows, the walk {n}')
    tof = arg(tof)
    streams.top_up(1)
    buf, pos = streams.arrays()
    out = state._out
    kernels.walk_rows(dt, tof, kernels.pack_walk(params), state.arrays(), buf, pos, out.v,
                      out.omega, out.sample_start, out.sample_done)
    out.start_rows = np.flatnonzero(out.sample_start)
    out.done_rows = np.flatnonzero(out.sample_done)
    return out
