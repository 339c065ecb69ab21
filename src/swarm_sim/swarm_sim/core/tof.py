"""Time-of-flight range sensors: three cones seeing the walls and the other robots.

Model: each sensor sits at the front of the body (``offset_m`` ahead of the centre, default the
disc radius) and looks along ``heading + angle`` (angles ``(0, +25, -25)`` deg, + is
counter-clockwise, i.e. left). It reports the shortest distance to any wall or other robot
along any ray inside its cone of ``fov_deg`` (27 deg full angle), in mm; ``inf`` when that is
beyond ``max_range_m`` (1 m). The minimum over the cone is computed in closed form:

- wall with outward normal n at perpendicular distance d: if the normal lies inside the cone the
  range is d, else d / cos(delta), delta the angle from the nearest cone edge to n (no hit when
  delta >= 90 deg). Inside the convex arena the first wall a ray meets is the one with the
  smallest such distance, so the minimum over the four walls is exact;
- disc of radius r at distance D and bearing beta from the sensor axis: D - r if |beta| is within
  the half-angle h, else the ray at the cone edge, delta = |beta| - h off the centre line, hits at
  D cos(delta) - sqrt(r^2 - D^2 sin^2(delta)) when D sin(delta) <= r (the hit distance grows
  with delta, so the edge ray is the nearest).

Optional noise: Gaussian with ``noise_sd_mm``, truncated at 3 sd, on in-range readings (then
clipped at 0; a noisy reading beyond the range is inf). Noise draws come from a per-robot
``Streams`` (three uniforms per read row, by inverse transform).

``cutoff_m`` (per row) asks for readings only below it: a reading >= cutoff is reported inf and
rows with nothing within the cutoff are not computed at all. The batch engine uses
cutoff = theta_c + 3 noise sd, because the walk reads ToF only through ``range < theta_c``;
readings below the cutoff are bit-identical to the full computation.

The geometry is compiled (``kernels.sensor_pose``, ``walls_full`` / ``walls_near``,
``cone_disc``, ``tof_finish``); ``read_tof`` runs it over rows, the batch engine per row.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from swarm_robot.core.jit import arg
from swarm_robot.core.params import ParamSpec, Validated
from swarm_sim.core import kernels
from swarm_sim.core.arena import ArenaParams


@dataclass(frozen=True)
class ToFParams(Validated):
    """Three ToF sensors."""

    angles_deg: tuple = (0.0, 25.0, -25.0)
    fov_deg: float = 27.0
    max_range_m: float = 1.0
    offset_m: float = 0.0165
    noise_sd_mm: float = 0.0
    see_robots: bool = True

    SPECS: ClassVar[dict[str, ParamSpec]] = {
        'angles_deg': ParamSpec('floats', -180.0, 180.0, description='sensor directions '
                                'relative to the heading, deg (at least one)'),
        'fov_deg': ParamSpec('float', 0.0, 180.0, hi_open=True, description='full field of '
                             'view of each sensor, deg'),
        'max_range_m': ParamSpec('float', 0.0, 100.0, lo_open=True, description='range limit, '
                                 'm (beyond it: nothing seen)'),
        'offset_m': ParamSpec('float', 0.0, 1.0, description='sensor distance from the '
                              'robot centre, m'),
        'noise_sd_mm': ParamSpec('float', 0.0, 1000.0, description='Gaussian range noise, '
                                 'standard deviation, mm (0 = exact)'),
        'see_robots': ParamSpec('bool', description='the sensors see other robots, not only '
                                'the walls'),
    }

    def _check_together(self):
        if len(self.angles_deg) < 1:
            raise ValueError(f'angles_deg={self.angles_deg} is out of range: need >= 1 sensor')

    @property
    def n_sensors(self) -> int:
        """Number of sensors."""
        return len(self.angles_deg)

    @property
    def noise_margin_m(self) -> float:
        """Largest amount the noise can lower a reading (3 sd), in m."""
        return 3.0 * self.noise_sd_mm / 1000.0


def _vectors(p: ToFParams):
    v = _VEC.get(p)
    if v is None:
        v = _VEC[p] = kernels.tof_vector(p)
    return v


_VEC: dict = {}


def _c(a) -> np.ndarray:
    return arg(a, np.float64)


def sensor_axes(heading: np.ndarray, p: ToFParams):
    """``(cos, sin)`` of every sensor axis: two arrays ``(k, n_sensors)``."""
    tp, ca, sa = _vectors(p)
    h = _c(heading).reshape(-1)
    cphi = np.empty((h.size, ca.size))
    sphi = np.empty((h.size, ca.size))
    kernels.axes_rows(h, ca, sa, cphi, sphi)
    return cphi, sphi


def wall_ranges(sx, sy, cphi, sphi, arena: ArenaParams, p: ToFParams) -> np.ndarray:
    """Cone ranges (m) to the arena walls: ``(k, n_sensors)``; inf when no wall is hit.

    ``sx``, ``sy``: sensor positions (k,); ``cphi``, ``sphi``: axes ``(k, n_sensors)``.
    """
    tp = _vectors(p)[0]
    cphi, sphi = _c(cphi), _c(sphi)
    out = np.empty(cphi.shape)
    kernels.walls_rows(_c(sx), _c(sy), cphi, sphi, float(arena.size_m), tp[kernels.T_COS_H],
                       tp[kernels.T_SIN_H], out)
    return out


def disc_ranges(sx, sy, cphi, sphi, cx, cy, radius: float, p: ToFParams) -> np.ndarray:
    """Cone ranges (m) from sensors to discs: ``(m, n_sensors)`` for m sensor/disc pairs.

    ``sx, sy`` (m,): the sensing robot's sensor position; ``cphi, sphi`` (m, n_sensors): its
    axes; ``cx, cy`` (m,): the disc centre. inf when the cone misses the disc.
    """
    tp = _vectors(p)[0]
    cphi, sphi = _c(cphi), _c(sphi)
    out = np.empty(cphi.shape)
    kernels.discs_rows(_c(sx), _c(sy), cphi, sphi, _c(cx), _c(cy), float(radius),
                       tp[kernels.T_COS_H], tp[kernels.T_SIN_H], out)
    return out


def read_tof(x, y, heading, n_trials: int, n_robots: int, arena: ArenaParams,
             p: ToFParams, radius_m: float, pairs=None, cutoff_m=None, streams=None,
             out: np.ndarray | None = None, only: np.ndarray | None = None) -> np.ndarray:
    """ToF readings (mm) of every row: ``(n, n_sensors)``, inf when nothing is in range.

    Args:
        x, y, heading: poses of all rows (row = trial * n_robots + robot).
        pairs: candidate same-trial pairs ``(pi, pj)`` (flat rows) that can see each other;
            None = every same-trial pair.
        cutoff_m: None for full readings up to ``max_range_m``; else a scalar or per-row array:
            readings >= cutoff are inf and only rows with an obstacle inside it are computed.
        streams: per-row ``Streams`` for the noise (needed when ``noise_sd_mm > 0``).
        out: optional array to write into.
        only: optional bool mask of the rows whose readings are wanted (the others stay inf;
            with ``cutoff_m`` only).
    """
    x, y, heading = _c(x), _c(y), _c(heading)
    n = x.shape[0]
    ns = p.n_sensors
    if out is None:
        out = np.empty((n, ns))
    out.fill(np.inf)
    if n == 0:
        return out
    if pairs is None:
        iu, ju = np.triu_indices(n_robots, 1)
        base = (np.arange(n_trials, dtype=np.int64) * n_robots)[:, None]
        pi, pj = (base + iu).ravel(), (base + ju).ravel()
    else:
        pi, pj = pairs
    pi = arg(pi, np.int64)
    pj = arg(pj, np.int64)
    off = p.offset_m
    if cutoff_m is None:
        rows = np.arange(n)
        cut_rows = reach_rows = None
    else:
        # a row needs computing if a wall or a robot surface is within cutoff of its sensors
        cut = np.asarray(cutoff_m, dtype=float).reshape(-1)
        if cut.size != 1 and cut.size != n:
            raise ValueError(f'cutoff_m has {cut.size} values: expected 1 or {n}')
        reach = cut + off
        if not np.all(2.0 * reach < arena.size_m):
            raise ValueError(f'cutoff_m={cutoff_m} is out of range: must be below half the '
                             'arena minus the sensor offset')
        need = np.zeros(n, dtype=bool)
        near = np.zeros(pi.size, dtype=bool)
        use_only = only is not None
        only_arr = (arg(only, bool) if use_only
                    else np.zeros(1, dtype=bool))
        kernels.tof_need(x, y, pi, pj, reach, float(radius_m), bool(p.see_robots),
                         float(arena.size_m), only_arr, use_only, need, near)
        pi, pj = pi[near], pj[near]
        rows = np.flatnonzero(need)
        if rows.size == 0:
            return out
        cut_rows = cut if cut.size == 1 else cut[rows]
        reach_rows = reach if reach.size == 1 else reach[rows]
    out[rows] = read_tof_rows(x, y, heading, rows, pi, pj, arena, p, radius_m, cut_rows,
                              reach_rows, streams)
    return out


def read_tof_rows(x, y, heading, rows, pi, pj, arena: ArenaParams, p: ToFParams,
                  radius_m: float, cut_rows=None, reach_rows=None, streams=None) -> np.ndarray:
    """Readings (mm) ``(len(rows), n_sensors)`` of ``rows`` (sorted index array).

    ``pi, pj``: the same-trial pairs to look at (others are not seen). ``cut_rows`` None: full
    readings (all four walls); else the cutoff (scalar or per row of ``rows``) and
    ``reach_rows`` = cutoff + sensor offset: only walls nearer than that to the centre are
    looked at and readings >= cutoff are inf.
    """
    tp, ca, sa = _vectors(p)
    rows = arg(rows, np.int64)
    out = np.empty((rows.size, ca.size))
    if rows.size == 0:
        return out
    near_only = cut_rows is not None
    if near_only:
        cut = _c(cut_rows).reshape(-1)
        reach = _c(reach_rows).reshape(-1)
    else:
        cut = reach = np.full(1, np.inf)
    if p.noise_sd_mm > 0.0:
        if streams is None:
            raise ValueError('noise_sd_mm > 0 needs per-row streams for the noise')
        streams.top_up(ca.size, rows)
        buf, pos = streams.arrays()
    else:
        buf, pos = _NO_BUF, _NO_POS
    kernels.tof_rows(rows, _c(x), _c(y), _c(heading), arg(pi, np.int64), arg(pj, np.int64),
                     float(arena.size_m), tp, ca, sa,
                     float(radius_m), cut, reach, near_only, buf, pos, out, np.empty(rows.size),
                     np.empty(rows.size), np.empty(out.shape), np.empty(out.shape),
                     np.full(len(x), -1, dtype=np.int64))
    return out


_NO_BUF = np.zeros((1, 1))
_NO_POS = np.zeros(1, dtype=np.int64)
