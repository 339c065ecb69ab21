"""Differential-drive bodies with motor offsets, walls and robot-robot contact.

One code path for the single-trial ``World`` and the batch engine: state arrays are over rows,
row ``r = trial * n_robots + robot``.

Body: a disc of radius ``radius_m`` (default 16.5 mm, half the 33 mm length of the real
25 x 33 x 35 mm robot). A disc makes contact rotation-invariant, so turning in place never
creates an overlap; the real robot's corners reach 4 mm beyond it.

Motor offsets (PAPER.md): per robot per trial ``r_v ~ U(0.95, 1.05)``,
``r_a ~ U(-0.125, 0.125)``; the commanded wheel speeds ``v -+ omega b / 2`` are scaled by
``r_v (1 - r_a)`` (left) and ``r_v (1 + r_a)`` (right), so the body moves with
``v' = r_v (v + r_a omega b / 2)`` and ``omega' = r_v (omega + 2 r_a v / b)``.

The arithmetic is compiled (``kernels.drive_row``, ``kernels.undo_contacts``): ``drive`` runs
it over all rows, the batch engine per trial.

Integration: exact for commands held constant over the step (an arc): the chord
``v' dt sinc(omega' dt / 2)`` along ``heading + omega' dt / 2`` (the sinc as its series to the
x^4 term: relative error below 3e-10 for ``|omega' dt| <= 0.25``, i.e. dt <= 50 ms at 5 rad/s).
Headings are kept in [-pi, pi] by subtracting 2 pi rint(h / 2 pi) every step.

Contact, enforced after every step (``no interpenetration``):
- walls: the centre is clamped to ``[r, L - r]`` (a robot slides along a wall);
- robots: any pair of the same trial closer than ``2 r`` after the move has both robots put back
  to where they were before the step (translation only; the heading still turns), repeated until
  no pair overlaps. Poses before the step never overlap, so this terminates.
Candidate pairs come from ``PairCandidates`` (a Verlet list: every pair of a trial closer than
``reach + skin``, rebuilt when the robots have moved more than ``skin / 2`` in total since).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import ClassVar

import numpy as np

from swarm_robot.core.jit import arg
from swarm_robot.core.params import ParamSpec, Validated
from swarm_sim.core import kernels
from swarm_sim.core.arena import ArenaParams


@dataclass(frozen=True)
class BodyParams(Validated):
    """Robot body, drive and motor-offset distribution."""

    radius_m: float = 0.0165
    wheel_base_m: float = 0.025
    r_v_min: float = 0.95
    r_v_max: float = 1.05
    r_a_max: float = 0.125
    start_clearance_m: float = 0.005

    SPECS: ClassVar[dict[str, ParamSpec]] = {
        'radius_m': ParamSpec('float', 0.001, 0.5, description='body radius, m'),
        'wheel_base_m': ParamSpec('float', 0.001, 1.0, description='distance between the '
                                  'wheels, m'),
        'r_v_min': ParamSpec('float', 0.0, 10.0, description='motor offset: lower bound of '
                             'the uniform speed factor r_v'),
        'r_v_max': ParamSpec('float', 0.0, 10.0, description='motor offset: upper bound of '
                             'the uniform speed factor r_v (>= r_v_min)'),
        'r_a_max': ParamSpec('float', 0.0, 0.99, description='motor offset: largest wheel '
                             'asymmetry r_a, drawn uniform in [-r_a_max, r_a_max]'),
        'start_clearance_m': ParamSpec('float', 0.0, 1.0, description='free space around '
                                       'each start pose, m'),
    }

    def _check_together(self):
        if self.r_v_max < self.r_v_min:
            raise ValueError(f'r_v_max={self.r_v_max} is out of range: must be in '
                             f'[r_v_min={self.r_v_min}, 10]')


def wrap_angle(a):
    """Wrap radians into [-pi, pi)."""
    return np.mod(np.asarray(a) + math.pi, 2.0 * math.pi) - math.pi


@dataclass
class Bodies:
    """Poses and motor coefficients of ``n_trials * n_robots`` rows (mutable)."""

    n_trials: int
    n_robots: int
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    r_v: np.ndarray
    r_a: np.ndarray
    # body velocity = (k_vv v + k_vw omega, k_wv v + k_ww omega)
    k_vv: np.ndarray
    k_vw: np.ndarray
    k_wv: np.ndarray
    k_ww: np.ndarray

    @classmethod
    def new(cls, n_trials: int, n_robots: int, x, y, heading, r_v, r_a,
            body: BodyParams) -> 'Bodies':
        """Build from pose and offset arrays (copied to float64)."""
        r_v = np.array(r_v, dtype=float)
        r_a = np.array(r_a, dtype=float)
        b = body.wheel_base_m
        return cls(n_trials, n_robots, np.array(x, dtype=float), np.array(y, dtype=float),
                   np.array(heading, dtype=float), r_v, r_a,
                   r_v.copy(), r_v * r_a * (b / 2.0), r_v * r_a * (2.0 / b), r_v.copy())

    @property
    def n(self) -> int:
        """Number of rows."""
        return self.x.shape[0]

    def take_trials(self, trials: np.ndarray) -> 'Bodies':
        """A new Bodies with only the given trials (in that order)."""
        rows = rows_of_trials(trials, self.n_robots)
        return Bodies(len(trials), self.n_robots,
                      *(getattr(self, f)[rows] for f in (
                          'x', 'y', 'heading', 'r_v', 'r_a', 'k_vv', 'k_vw', 'k_wv', 'k_ww')))


def rows_of_trials(trials, n_robots: int) -> np.ndarray:
    """Row indices of the given trial indices (trial-major)."""
    trials = np.asarray(trials, dtype=np.int64)
    return (trials[:, None] * n_robots + np.arange(n_robots)).ravel()


def draw_motor_offsets(rng: np.random.Generator, n_robots: int, body: BodyParams):
    """``(r_v, r_a)`` arrays for one trial's robots, in robot order."""
    r_v = rng.uniform(body.r_v_min, body.r_v_max, n_robots)
    r_a = rng.uniform(-body.r_a_max, body.r_a_max, n_robots)
    return r_v, r_a


def draw_start_poses(rng: np.random.Generator, n_robots: int, arena: ArenaParams,
                     body: BodyParams, max_tries: int = 10000):
    """Non-overlapping uniform start poses for one trial: ``(x, y, heading)``.

    Robot i is drawn until it keeps ``start_clearance_m`` from the walls and from every earlier
    robot (sequential rejection); heading ~ U(-pi, pi).
    """
    r = body.radius_m
    c = body.start_clearance_m
    lo, hi = r + c, arena.size_m - r - c
    if hi <= lo:
        raise ValueError(f'radius_m={r} is out of range: the arena of {arena.size_m} m has no '
                         'room for a robot')
    min_d2 = (2 * r + c) ** 2
    xs = np.empty(n_robots)
    ys = np.empty(n_robots)
    for i in range(n_robots):
        for _ in range(max_tries):
            px, py = rng.uniform(lo, hi, 2)
            if i == 0 or np.all((xs[:i] - px) ** 2 + (ys[:i] - py) ** 2 >= min_d2):
                xs[i], ys[i] = px, py
                break
        else:
            raise ValueError(f'n_robots={n_robots} is out of range: no non-overlapping start '
                             f'pose found for robot {i} after {max_tries} tries')
    heading = rng.uniform(-math.pi, math.pi, n_robots)
    return xs, ys, heading


class PairCandidates:
    """Verlet list of same-trial robot pairs closer than ``reach_m + skin_m``.

    ``pi``, ``pj`` are flat row indices (``pi < pj``); ``d2`` their squared distances at the
    poses of the latest ``update`` rebuild or ``drive``. Call ``moved(step_max_m)`` after every
    step with the largest displacement of any row; the list is rebuilt lazily by ``update``
    once the accumulated displacement exceeds ``skin_m / 2`` (so no pair that gets within
    ``reach_m`` is ever missing). Which pairs are candidates never changes a result: every
    user re-checks the actual distance.
    """

    def __init__(self, n_trials: int, n_robots: int, reach_m: float, skin_m: float = 0.03):
        iu, ju = np.triu_indices(n_robots, 1)
        base = (np.arange(n_trials, dtype=np.int64) * n_robots)[:, None]
        self.all_i = (base + iu).ravel()
        self.all_j = (base + ju).ravel()
        self.reach_m = float(reach_m)
        self.skin_m = float(skin_m)
        self._limit2 = (self.reach_m + self.skin_m) ** 2
        self._moved = math.inf
        self.pi = self.all_i
        self.pj = self.all_j
        self.d2 = None          # squared distances of (pi, pj) at the latest poses
        self.n_rebuilds = 0

    def moved(self, step_max_m: float) -> None:
        """Account for one step in which no row moved more than ``step_max_m``."""
        self._moved += step_max_m

    def update(self, x: np.ndarray, y: np.ndarray) -> None:
        """Rebuild the list if the robots may have moved more than ``skin_m / 2``."""
        if 2.0 * self._moved <= self.skin_m or self.all_i.size == 0:
            return
        dx = x[self.all_i] - x[self.all_j]
        dy = y[self.all_i] - y[self.all_j]
        d2 = dx * dx + dy * dy
        keep = np.flatnonzero(d2 < self._limit2)
        self.pi = self.all_i[keep]
        self.pj = self.all_j[keep]
        self.d2 = d2[keep]
        self._moved = 0.0
        self.n_rebuilds += 1


def drive(bodies: Bodies, v, omega, dt: float, arena: ArenaParams, body: BodyParams,
          pairs: PairCandidates | None = None) -> np.ndarray:
    """Move every row for ``dt`` s under commands ``v`` (m/s), ``omega`` (rad/s), in place.

    Applies the motor offsets, integrates the arc, clamps to the walls and resolves robot
    contact (see the module docstring), with the compiled ``kernels.drive_row`` and
    ``kernels.undo_contacts`` (the batch engine's). Returns the bool mask of rows whose
    translation was undone by a robot contact this step.
    """
    b = bodies
    n = b.n
    v = _f64(v, n)
    omega = _f64(omega, n)
    r = float(body.radius_m)
    nx = np.empty(n)
    ny = np.empty(n)
    step_max = kernels.drive_rows(v, omega, float(dt), b.x, b.y, b.heading, b.k_vv, b.k_vw,
                                  b.k_wv, b.k_ww, nx, ny, r, float(arena.size_m) - r)
    blocked = np.zeros(n, dtype=bool)
    if pairs is not None:
        pi, pj = pairs.pi, pairs.pj
        d2 = np.empty(pi.size)
        kernels.undo_contacts(nx, ny, b.x, b.y, pi, pj, 0, pi.size, (2.0 * r) ** 2, blocked,
                              d2, np.empty(pi.size, dtype=np.int64))
        pairs.d2 = d2
    b.x, b.y = nx, ny
    if pairs is not None:
        pairs.moved(float(step_max))
    return blocked


def _f64(a, n: int) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.shape != (n,):
        a = np.broadcast_to(a, (n,))
    return arg(a)


def min_pair_distance(x, y, n_trials: int, n_robots: int) -> float:
    """Smallest centre distance between two robots of the same trial (inf if < 2 robots)."""
    if n_robots < 2:
        return math.inf
    xs = np.asarray(x).reshape(n_trials, n_robots)
    ys = np.asarray(y).reshape(n_trials, n_robots)
    iu, ju = np.triu_indices(n_robots, 1)
    d = np.hypot(xs[:, iu] - xs[:, ju], ys[:, iu] - ys[:, ju])
    return float(d.min())
