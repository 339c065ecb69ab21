"""The compiled physics, ToF, radio and sensor models equal the numpy code they replaced.

The reference below is the numpy implementation of ``kinematics.drive``, ``tof.read_tof``,
``radio.Radio.broadcast`` and the ideal and gamma sensors as it was before the kernels (commit
594c2da), kept here only as the reference. Discrete outcomes (contacts, which readings are
finite, deliveries, observations) must be identical; positions, headings and ranges agree to
rounding: cos/sin/exp of numpy (SIMD code on this machine) and of the C library, which the
kernels call, may differ in the last bit.
"""

import math

import numpy as np
import pytest
from scipy.special import gammaincinv, ndtri

from swarm_robot.core.rng import spawn_generators, Streams
from swarm_sim.core.arena import ArenaParams
from swarm_sim.core.kinematics import Bodies, BodyParams, drive, PairCandidates
from swarm_sim.core.radio import Delivery, Radio, RadioParams
from swarm_sim.core.sensors import (
    _check_pose,
    _dims,
    _row_index,
    _TINY,
    _trials,
    GammaSensor,
    IdealSensor,
    observation,
    pattern_grid,
    tile_of,
)
from swarm_sim.core.tof import read_tof, ToFParams

# -- reference (numpy, before the kernels) ---------------------------------------------------

_TWO_PI = 2.0 * math.pi
_INV_2PI = 1.0 / _TWO_PI


def ref_drive(bodies: Bodies, v, omega, dt: float, arena: ArenaParams, body: BodyParams,
          pairs: PairCandidates | None = None) -> np.ndarray:
    b = bodies
    ve = b.k_vv * v
    ve += b.k_vw * omega
    turn = b.k_wv * v
    turn += b.k_ww * omega
    turn *= dt                       # heading change this step
    half = turn * 0.5
    h2 = half * half
    # chord = ve dt sinc(half), sinc = 1 - h2/6 + h2^2/120 (+ O(h2^3 / 5040))
    chord = h2 * (1.0 / 120.0)
    chord -= 1.0 / 6.0
    chord *= h2
    chord += 1.0
    chord *= ve
    chord *= dt
    half += b.heading                # mid-step heading
    ox, oy = b.x, b.y
    r = body.radius_m
    hi = arena.size_m - r
    nx = np.cos(half)
    nx *= chord
    nx += ox
    np.maximum(nx, r, out=nx)
    np.minimum(nx, hi, out=nx)
    ny = np.sin(half, out=half)
    ny *= chord
    ny += oy
    np.maximum(ny, r, out=ny)
    np.minimum(ny, hi, out=ny)
    h = b.heading
    h += turn
    # keep headings in [-pi, pi] (cos/sin are faster there); turn is scratch from here
    np.multiply(h, _INV_2PI, out=turn)
    np.rint(turn, out=turn)
    turn *= _TWO_PI
    h -= turn
    blocked = np.zeros(b.n, dtype=bool)
    if pairs is not None:
        pairs.d2 = _ref_undo_contacts(nx, ny, ox, oy, pairs.pi, pairs.pj, (2.0 * r) ** 2, blocked)
    b.x, b.y = nx, ny
    if pairs is not None:
        np.abs(chord, out=chord)
        pairs.moved(float(chord.max()) if chord.size else 0.0)
    return blocked


def _ref_undo_contacts(nx, ny, ox, oy, pi, pj, diam2, blocked):
    # Pairs whose robots are both already put back are skipped: their old poses are what they
    # are (never overlapping when the start poses were valid), so the loop always ends.
    # Returns the pairs' squared distances at the final poses.
    while True:
        dx = nx[pi] - nx[pj]
        dy = ny[pi] - ny[pj]
        d2 = dx * dx
        d2 += dy * dy
        bad = d2 < diam2
        if not bad.any():
            return d2
        bad &= ~(blocked[pi] & blocked[pj])
        if not bad.any():
            return d2
        rows = np.concatenate((pi[bad], pj[bad]))
        nx[rows] = ox[rows]
        ny[rows] = oy[rows]
        blocked[rows] = True



class _Geometry:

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


def ref_sensor_axes(heading: np.ndarray, p: ToFParams):
    g = _geometry(p)
    c = np.cos(heading)[:, None]
    s = np.sin(heading)[:, None]
    return c * g.ca - s * g.sa, c * g.sa + s * g.ca


def _cone_wall(d, c, side, g: '_Geometry') -> np.ndarray:
    cd = c * g.cos_h
    cd += side * g.sin_h
    cd[c >= g.cos_h] = 1.0
    ok = cd > 1e-12
    np.maximum(cd, 1e-12, out=cd)
    t = d / cd
    t[~ok] = np.inf
    return t


def ref_wall_ranges(sx, sy, cphi, sphi, arena: ArenaParams, p: ToFParams) -> np.ndarray:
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


def ref_disc_ranges(sx, sy, cphi, sphi, cx, cy, radius: float, p: ToFParams) -> np.ndarray:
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


def ref_read_tof(x, y, heading, n_trials: int, n_robots: int, arena: ArenaParams,
             p: ToFParams, radius_m: float, pairs=None, cutoff_m=None, streams=None,
             out: np.ndarray | None = None, only: np.ndarray | None = None) -> np.ndarray:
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
    out[rows] = ref_read_tof_rows(x, y, heading, rows, pi, pj, arena, p, radius_m, cut_rows,
                              reach_rows, streams)
    return out


def ref_read_tof_rows(x, y, heading, rows, pi, pj, arena: ArenaParams, p: ToFParams,
                  radius_m: float, cut_rows=None, reach_rows=None, streams=None) -> np.ndarray:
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
        ranges = ref_wall_ranges(sx, sy, cphi, sphi, arena, p)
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
            t = ref_disc_ranges(sx[la], sy[la], cphi[la], sphi[la], x[b], y[b], radius_m, p)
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


class RefRadio(Radio):
    def __init__(self, params, n_trials, n_robots, streams=None):
        super().__init__(params, n_trials, n_robots, streams)
        self._slots = np.arange(max(n_robots - 1, 0))
        self._slot_robot = self._slots[None, :] + (
            self._slots[None, :] >= np.arange(n_robots)[:, None])

    def broadcast(self, *args):
        return ref_broadcast(self, *args)


def ref_broadcast(self, senders: np.ndarray, values: np.ndarray, now: float, x: np.ndarray,
              y: np.ndarray) -> Delivery:
    R = self.n_robots
    senders = np.asarray(senders, dtype=np.int64)
    values = np.asarray(values)
    m = senders.size
    self.sent[senders] += 1   # a row broadcasts at most once per call
    if m == 0 or R < 2:
        e = np.empty(0, dtype=np.int64)
        return Delivery(e, e, values[:0], np.empty(0, dtype=bool))
    ri = senders % R
    slot_robot = self._slot_robot[ri]                                 # (m, R-1)
    recv = (senders - ri)[:, None] + slot_robot
    p = self.params
    if p.ideal:
        # counters of an ideal radio follow from ``sent`` (see ``counts``)
        return Delivery(recv.ravel(), np.repeat(senders, R - 1),
                        np.repeat(values, R - 1), np.zeros(recv.size, dtype=bool))
    send = np.broadcast_to(senders[:, None], recv.shape)
    vals = np.broadcast_to(values[:, None], recv.shape)
    u = np.empty(recv.shape)
    for k in range(R - 1):
        u[:, k] = self.streams.uniform(senders)
    q = np.full(recv.shape, p.drop_prob)
    if p.bursty:
        lam = 1.0 / p.ge_mean_good_s
        mu = 1.0 / p.ge_mean_bad_s
        kappa = lam + mu
        pi_b = lam / kappa
        s_idx = senders[:, None]
        prev = self.link_bad[s_idx, slot_robot]
        decay = np.exp(-kappa * (now - self.link_time[s_idx, slot_robot]))
        p_b = np.where(prev, pi_b + (1.0 - pi_b) * decay, pi_b * (1.0 - decay))
        bad = u < p_b
        u = np.where(bad, _safe_div(u, p_b), _safe_div(u - p_b, 1.0 - p_b))
        self.link_bad[s_idx, slot_robot] = bad
        self.link_time[s_idx, slot_robot] = now
        q = np.where(bad, p.ge_loss_bad, q)
    ok = u >= q
    u = _safe_div(u - q, 1.0 - q)
    if p.range_m < math.inf:
        dx = x[recv] - x[send]
        dy = y[recv] - y[send]
        ok &= dx * dx + dy * dy <= p.range_m * p.range_m
    dup = ok & (u < p.dup_prob)
    n = self.sent.size
    self.lost[senders] += (R - 1) - ok.sum(axis=1)
    r_ok = recv[ok]
    self.received += np.bincount(r_ok, minlength=n)
    d = dup[ok]
    if d.any():
        self.duplicates += np.bincount(r_ok[d], minlength=n)
    return Delivery(r_ok, send[ok], vals[ok], d)



def _safe_div(a, b):
    b = np.asarray(b, dtype=float)
    return np.divide(a, b, out=np.zeros(np.broadcast(a, b).shape), where=b > 0.0)


def ref_ideal_observe(self, xy, heading, patterns, trial_of_row, streams: Streams, rows):
    rows = _row_index(rows, streams)
    xy, heading = _check_pose(xy, heading, rows.size)
    _, n = _dims(self.arena)
    grid = pattern_grid(patterns, n)
    trial = _trials(trial_of_row, rows, streams.n, grid.shape[0])
    col, row = tile_of(xy[:, 0], xy[:, 1], self.arena)
    obs = (grid[trial, row, col] > 0).astype(np.int8)
    return obs, np.full(rows.size, np.nan)



def ref_gamma_observe(self, xy, heading, patterns, trial_of_row, streams: Streams, rows):
    rows = _row_index(rows, streams)
    xy, heading = _check_pose(xy, heading, rows.size)
    _, n = _dims(self.arena)
    grid = pattern_grid(patterns, n)
    trial = _trials(trial_of_row, rows, streams.n, grid.shape[0])
    col, row = tile_of(xy[:, 0], xy[:, 1], self.arena)
    vib = grid[trial, row, col] > 0
    u = np.clip(streams.uniform(rows), _TINY, 1.0 - _TINY)
    p = self.params
    shape = np.where(vib, p.shape_vib, p.shape_still)
    scale = np.where(vib, p.scale_vib, p.scale_still)
    loc = np.where(vib, p.loc_vib, p.loc_still)
    energy = loc + scale * gammaincinv(shape, u)
    return observation(energy, p.theta_e), energy




# -- tests -------------------------------------------------------------------------------------

ARENA = ArenaParams()
BODY = BodyParams()


def _scene(rng, n_trials, n_robots, spread=1.0):
    n = n_trials * n_robots
    r = BODY.radius_m
    x = rng.uniform(r, (ARENA.size_m - r) * spread, n)
    y = rng.uniform(r, (ARENA.size_m - r) * spread, n)
    h = rng.uniform(-math.pi, math.pi, n)
    return x, y, h


def test_drive_kernel_equals_numpy_reference():
    rng = np.random.default_rng(1)
    T, R = 30, 8
    x, y, h = _scene(rng, T, R, spread=0.3)        # crowded: many contacts
    r_v = rng.uniform(0.95, 1.05, T * R)
    r_a = rng.uniform(-0.125, 0.125, T * R)
    new = Bodies.new(T, R, x, y, h, r_v, r_a, BODY)
    ref = Bodies.new(T, R, x, y, h, r_v, r_a, BODY)
    pn = PairCandidates(T, R, 2 * BODY.radius_m)
    pr = PairCandidates(T, R, 2 * BODY.radius_m)
    blocked = 0
    for step in range(300):
        v = np.where(rng.random(T * R) < 0.7, 0.05, 0.0)
        w = np.where(v == 0, rng.choice([-4.0, 0.0, 4.0], T * R), 0.0) * rng.random(T * R)
        # start each step from the same poses, so rounding does not accumulate
        ref.x, ref.y, ref.heading = new.x.copy(), new.y.copy(), new.heading.copy()
        pn.update(new.x, new.y)
        pr.update(ref.x, ref.y)
        b_new = drive(new, v, w, 0.05, ARENA, BODY, pn)
        b_ref = ref_drive(ref, v, w, 0.05, ARENA, BODY, pr)
        np.testing.assert_array_equal(b_new, b_ref)
        for name in ('x', 'y', 'heading'):
            np.testing.assert_allclose(getattr(new, name), getattr(ref, name), rtol=0,
                                       atol=1e-15, err_msg=name)
        np.testing.assert_allclose(pn.d2, pr.d2, rtol=1e-12, atol=1e-18)
        blocked += int(b_ref.sum())
    assert blocked > 100


@pytest.mark.parametrize('noise', [0.0, 4.0])
def test_tof_kernel_equals_numpy_reference(noise):
    rng = np.random.default_rng(2)
    p = ToFParams(noise_sd_mm=noise)
    T, R = 60, 5
    finite = 0
    for rep in range(20):
        x, y, h = _scene(rng, T, R, spread=0.5 + 0.5 * (rep % 2))
        s_new = Streams(spawn_generators(rep, T * R), buffer=4)
        s_ref = Streams(spawn_generators(rep, T * R), buffer=4)
        for cut in (None, 0.06, rng.uniform(0.05, 0.2, T * R)):
            a = read_tof(x, y, h, T, R, ARENA, p, BODY.radius_m, cutoff_m=cut, streams=s_new)
            b = ref_read_tof(x, y, h, T, R, ARENA, p, BODY.radius_m, cutoff_m=cut,
                             streams=s_ref)
            np.testing.assert_array_equal(np.isfinite(a), np.isfinite(b))
            ok = np.isfinite(b)
            np.testing.assert_allclose(a[ok], b[ok], rtol=1e-12, atol=1e-9)
            finite += int(ok.sum())
        np.testing.assert_array_equal(s_new.uniform(), s_ref.uniform())
    assert finite > 5000


@pytest.mark.parametrize('params', [
    RadioParams(drop_prob=0.2, dup_prob=0.1, range_m=0.5),
    RadioParams(drop_prob=0.05, ge_mean_good_s=5.0, ge_mean_bad_s=2.0, ge_loss_bad=0.8,
                dup_prob=0.05),
    RadioParams()])
def test_radio_kernel_equals_numpy_reference(params):
    rng = np.random.default_rng(4)
    T, R = 40, 5
    x, y, _ = _scene(rng, T, R)
    streams = (lambda: None) if params.ideal else (
        lambda: Streams(spawn_generators(9, T * R), buffer=8))
    new = Radio(params, T, R, streams())
    ref = RefRadio(params, T, R, streams())
    delivered = 0
    for k in range(300):
        senders = np.flatnonzero(rng.random(T * R) < 0.2)
        vals = rng.integers(0, 2, senders.size).astype(np.int8)
        a = new.broadcast(senders, vals, k * 0.3, x, y)
        b = ref.broadcast(senders, vals, k * 0.3, x, y)
        for name in ('receivers', 'senders', 'values', 'duplicated'):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        delivered += b.receivers.size
    for name in ('sent', 'lost', 'received', 'duplicates', 'link_bad', 'link_time'):
        np.testing.assert_array_equal(getattr(new, name), getattr(ref, name), err_msg=name)
    assert delivered > 1000


def test_sensor_kernels_equal_numpy_reference():
    rng = np.random.default_rng(6)
    T, k = 7, 2000
    patterns = rng.random((T, 5, 5)) < 0.5
    xy = rng.uniform(-0.01, 1.01, (k, 2))
    xy[:50, 0] = np.round(xy[:50, 0] * 5) / 5            # exactly on tile edges
    xy[50:100, 1] = np.round(xy[50:100, 1] * 5) / 5
    heading = np.zeros(k)
    trial = rng.integers(0, T, k)
    rows = np.arange(k)
    for sensor, ref in ((IdealSensor(), ref_ideal_observe), (GammaSensor(), ref_gamma_observe)):
        s_new = Streams(spawn_generators(3, k), buffer=4)
        s_ref = Streams(spawn_generators(3, k), buffer=4)
        for _ in range(3):
            o1, e1 = sensor.observe(xy, heading, patterns, trial, s_new, rows)
            o2, e2 = ref(sensor, xy, heading, patterns, trial, s_ref, rows)
            np.testing.assert_array_equal(o1, o2)
            np.testing.assert_array_equal(e1, e2)
        assert 0.3 < o2.mean() < 0.7
