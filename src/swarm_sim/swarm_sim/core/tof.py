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
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from scipy.special import ndtri

from swarm_sim.core.arena import ArenaParams


@dataclass(frozen=True)
class ToFParams:
    """Three ToF sensors."""

    angles_deg: tuple = (0.0, 25.0, -25.0)
    fov_deg: float = 27.0
    max_range_m: float = 1.0
    offset_m: float = 0.0165
    noise_sd_mm: float = 0.0
    see_robots: bool = True

    def __post_init__(self):
        if len(self.angles_deg) < 1:
            raise ValueError(f'angles_deg={self.angles_deg} is out of range: need >= 1 sensor')
        for a in self.angles_deg:
            if not (-180.0 <= a <= 180.0):
                raise ValueError(f'angles_deg={self.angles_deg} is out of range: each must '
                                 'be in [-180, 180]')
        if not (0.0 <= self.fov_deg < 180.0):
            raise ValueError(f'fov_deg={self.fov_deg} is out of range: must be in [0, 180)')
        if not (0.0 < self.max_range_m <= 100.0):
            raise ValueError(f'max_range_m={self.max_range_m} is out of range: must be in '
                             '(0, 100]')
        if not (0.0 <= self.offset_m <= 1.0):
            raise ValueError(f'offset_m={self.offset_m} is out of range: must be in [0, 1]')
        if not (0.0 <= self.noise_sd_mm <= 1000.0):
            raise ValueError(f'noise_sd_mm={self.noise_sd_mm} is out of range: must be in '
                             '[0, 1000]')

    @property
    def n_sensors(self) -> int:
        """Number of sensors."""
        return len(self.angles_deg)

    @property
    def noise_margin_m(self) -> float:
        """Largest amount the noise can lower a reading (3 sd), in m."""
        return 3.0 * self.noise_sd_mm / 1000.0


class _Geometry:
    """Per-parameter-set constants (cached)."""

    def __init__(self, p: ToFParams):
        a = np.radians(np.asarray(p.angles_deg, dtype=float))
        self.ca = np.cos(a)
        self.sa = np.sin(a)
        h = math.radians(p.fov_deg) / 2.0
        self.cos_h = math.cos(h)
        self.sin_h = math.sin(h)


_GEOM: dict = {}


def _geometry(p: ToFParams) -> _Geometry:
    g = _GEOM.get(p)
    if g is None:
        g = _GEOM[p] = _Geometry(p)
    return g


def sensor_axes(heading: np.ndarray, p: ToFParams):
    """``(cos, sin)`` of every sensor axis: two arrays ``(k, n_sensors)``."""
    g = _geometry(p)
    c = np.cos(heading)[:, None]
    s = np.sin(heading)[:, None]
    return c * g.ca - s * g.sa, c * g.sa + s * g.ca


def _cone_wall(d, c, side, g: '_Geometry') -> np.ndarray:
    """Cone range to one wall per row: ``d`` (m, 1) perpendicular distances, ``c`` (m, ns)
    cosine between each sensor axis and the wall's outward normal, ``side`` (m, ns) the
    matching |sine|."""
    cd = c * g.cos_h
    cd += side * g.sin_h
    cd[c >= g.cos_h] = 1.0
    ok = cd > 1e-12
    np.maximum(cd, 1e-12, out=cd)
    t = d / cd
    t[~ok] = np.inf
    return t


def wall_ranges(sx, sy, cphi, sphi, arena: ArenaParams, p: ToFParams) -> np.ndarray:
    """Cone ranges (m) to the arena walls: ``(k, n_sensors)``; inf when no wall is hit.

    ``sx``, ``sy``: sensor positions (k,); ``cphi``, ``sphi``: axes ``(k, n_sensors)``.
    """
    g = _geometry(p)
    abs_s = np.abs(sphi)
    abs_c = np.abs(cphi)
    size = arena.size_m
    sx = sx[:, None]
    sy = sy[:, None]
    out = _cone_wall(sx, -cphi, abs_s, g)
    np.minimum(out, _cone_wall(size - sx, cphi, abs_s, g), out=out)
    np.minimum(out, _cone_wall(sy, -sphi, abs_c, g), out=out)
    np.minimum(out, _cone_wall(size - sy, sphi, abs_c, g), out=out)
    return out


def _near_wall_ranges(x, y, sx, sy, cphi, sphi, reach, arena: ArenaParams,
                      p: ToFParams) -> np.ndarray:
    """``wall_ranges`` restricted to walls whose centre distance is below ``reach`` (k,).

    Exact for every reading below ``reach - offset``; needs ``size_m > 2 reach``.
    """
    g = _geometry(p)
    size = arena.size_m
    out = np.full(cphi.shape, np.inf)
    ix = np.flatnonzero((x < reach) | (x > size - reach))   # a row is near one x wall at most
    iy = np.flatnonzero((y < reach) | (y > size - reach))
    mx = ix.size
    if mx + iy.size == 0:
        return out
    sxi, syi = sx[ix], sy[iy]
    lo_x, lo_y = x[ix] < size / 2.0, y[iy] < size / 2.0
    d = np.concatenate((np.where(lo_x, sxi, size - sxi), np.where(lo_y, syi, size - syi)))
    sign = np.concatenate((np.where(lo_x, -1.0, 1.0), np.where(lo_y, -1.0, 1.0)))
    c = np.concatenate((cphi[ix], sphi[iy]))
    c *= sign[:, None]
    side = np.concatenate((sphi[ix], cphi[iy]))
    np.abs(side, out=side)
    t = _cone_wall(d[:, None], c, side, g)
    out[ix] = t[:mx]
    out[iy] = np.minimum(out[iy], t[mx:])
    return out


def disc_ranges(sx, sy, cphi, sphi, cx, cy, radius: float, p: ToFParams) -> np.ndarray:
    """Cone ranges (m) from sensors to discs: ``(m, n_sensors)`` for m sensor/disc pairs.

    ``sx, sy`` (m,): the sensing robot's sensor position; ``cphi, sphi`` (m, n_sensors): its
    axes; ``cx, cy`` (m,): the disc centre. inf when the cone misses the disc.
    """
    g = _geometry(p)
    dx = (cx - sx)[:, None]
    dy = (cy - sy)[:, None]
    dist = np.sqrt(dx * dx + dy * dy)
    along = cphi * dx + sphi * dy          # D cos(beta)
    across = np.abs(cphi * dy - sphi * dx)  # D |sin(beta)|
    inside = along >= dist * g.cos_h
    dcos = along * g.cos_h + across * g.sin_h   # D cos(delta)
    dsin = across * g.cos_h - along * g.sin_h   # D sin(delta)
    dcos = np.where(inside, dist, dcos)
    dsin[inside] = 0.0
    disc = radius * radius - dsin * dsin
    miss = (disc < 0.0) | (dcos <= 0.0)
    np.maximum(disc, 0.0, out=disc)
    t = dcos - np.sqrt(disc)
    t[miss] = np.inf
    t[dist[:, 0] <= radius] = 0.0
    return t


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
    off = p.offset_m
    if cutoff_m is None:
        rows = np.arange(n)
        cut_rows = reach_rows = None
    else:
        # a row needs computing if a wall or a robot surface is within cutoff of its sensors
        if np.ndim(cutoff_m) == 0:
            cut = float(cutoff_m)
            reach = cut + off
        else:
            cut = np.asarray(cutoff_m, dtype=float).reshape(n)
            reach = cut + off
        if not np.all(2.0 * reach < arena.size_m):
            raise ValueError(f'cutoff_m={cutoff_m} is out of range: must be below half the '
                             'arena minus the sensor offset')
        half = arena.size_m / 2.0
        wall_gap = np.abs(x - half)
        np.maximum(wall_gap, np.abs(y - half), out=wall_gap)
        need = wall_gap > half - reach
        if p.see_robots and pi.size:
            dx = x[pi] - x[pj]
            dy = y[pi] - y[pj]
            dd = np.sqrt(dx * dx + dy * dy) - radius_m
            if np.ndim(reach) == 0:
                near = dd < reach
            else:
                near = (dd < reach[pi]) | (dd < reach[pj])
            if only is not None:
                near &= only[pi] | only[pj]
            if near.any():
                pi, pj = pi[near], pj[near]
                need[pi] = True
                need[pj] = True
            else:
                pi = pj = pi[:0]
        if only is not None:
            need &= only
        rows = np.flatnonzero(need)
        if rows.size == 0:
            return out
        cut_rows = cut if np.ndim(cut) == 0 else cut[rows]
        reach_rows = reach if np.ndim(reach) == 0 else reach[rows]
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
    n = x.shape[0]
    ns = p.n_sensors
    off = p.offset_m
    limit = p.max_range_m
    h = heading[rows]
    c = np.cos(h)
    s = np.sin(h)
    xr = x[rows]
    yr = y[rows]
    sx = xr + off * c
    sy = yr + off * s
    g = _geometry(p)
    c = c[:, None]
    s = s[:, None]
    cphi = c * g.ca - s * g.sa
    sphi = c * g.sa + s * g.ca
    if cut_rows is None:
        ranges = wall_ranges(sx, sy, cphi, sphi, arena, p)
    else:
        ranges = _near_wall_ranges(xr, yr, sx, sy, cphi, sphi, reach_rows, arena, p)
    if p.see_robots and pi.size:
        # local index of each row inside ``rows``
        pos = np.full(n, -1, dtype=np.int64)
        pos[rows] = np.arange(rows.size)
        a = np.concatenate((pi, pj))
        b = np.concatenate((pj, pi))
        la = pos[a]
        keep = la >= 0
        a, b, la = a[keep], b[keep], la[keep]
        if a.size:
            t = disc_ranges(sx[la], sy[la], cphi[la], sphi[la], x[b], y[b], radius_m, p)
            np.minimum.at(ranges, la, t)
    if p.noise_sd_mm > 0.0:
        if streams is None:
            raise ValueError('noise_sd_mm > 0 needs per-row streams for the noise')
        for k in range(ns):
            u = streams.uniform(rows)
            z = np.clip(ndtri(np.clip(u, 1e-300, None)), -3.0, 3.0)
            col = ranges[:, k]
            finite = np.isfinite(col)
            col[finite] = np.maximum(col[finite] + z[finite] * (p.noise_sd_mm / 1000.0), 0.0)
            ranges[:, k] = col
    if cut_rows is None:
        ranges[ranges > limit] = np.inf
    elif np.ndim(cut_rows) == 0:
        ranges[ranges >= min(cut_rows, np.nextafter(limit, np.inf))] = np.inf
    else:
        ranges[(ranges > limit) | (ranges >= np.asarray(cut_rows)[:, None])] = np.inf
    ranges *= 1000.0
    return ranges
