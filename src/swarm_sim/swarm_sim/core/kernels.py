"""The simulator's physics and sensors, compiled: drive, contact, ToF cones, radio, sensors.

One function per row (or per pair, per link); the numpy-level API (``kinematics.drive``,
``tof.read_tof``, ``radio.Radio.broadcast``, ``sensors.IdealSensor`` / ``GammaSensor``) runs
them over its rows, and the batch engine's trial loop (``batch_kernel``) calls the same
functions. The formulas are documented in those modules.

Parameter vectors: ToF ``tp`` (indices ``T_*``: cos/sin of the half field of view, range,
sensor offset, noise sd in m, whether robots are seen) with the sensor axes' cos/sin ``ca``,
``sa``; radio ``rp`` (indices ``R_*``, see ``swarm_robot.core.kernels.radio_vector``); gamma
sensor ``gp`` (``G_*``); accelerometer ``ap`` (``A_*``, ``sensors.accel_vector``).
"""

from __future__ import annotations

import math

import numpy as np

from swarm_robot.core import kernels as robot_kernels
from swarm_robot.core.jit import gammaincinv, kernel, ndtri, register
from swarm_robot.core.kernels import (  # the link model: the receive side's, used here too
    R_BURSTY,
    R_DUP,
    R_IDEAL,
    R_RANGE,
    radio_link,
)

register(__file__, robot_kernels.__file__)

_TWO_PI = 2.0 * math.pi
_INV_2PI = 1.0 / _TWO_PI
_TINY = 2.0 ** -54

T_COS_H, T_SIN_H, T_MAX_RANGE, T_OFFSET, T_NOISE_M, T_SEE_ROBOTS = range(6)
N_TOF = 6
(G_THETA_E, G_SHAPE_STILL, G_SCALE_STILL, G_LOC_STILL, G_SHAPE_VIB, G_SCALE_VIB,
 G_LOC_VIB) = range(7)
N_GAMMA = 7
(A_VIB_AMP, A_VIB_SIGMA, A_BG_AMP, A_BG_SIGMA, A_POS_SIGMA, A_NOISE, A_MOTOR_HZ, A_HORIZONTAL,
 A_HALF_L, A_HALF_W, A_GRAVITY, A_LSB, A_EDGE_MAX, A_RATE_HZ, A_HP1, A_HP2, A_HP3, A_WINDOW_N,
 A_THETA_E) = range(19)
N_ACCEL = 19
ACCEL_DRAWS = 6   # uniforms per window: z_vib, z_bg, pos x, pos y, phase, noise seed


def tof_vector(p) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(tp, ca, sa)`` of a ``tof.ToFParams``."""
    a = np.radians(np.asarray(p.angles_deg, dtype=float))
    h = math.radians(p.fov_deg) / 2.0
    tp = np.zeros(N_TOF)
    tp[T_COS_H] = math.cos(h)
    tp[T_SIN_H] = math.sin(h)
    tp[T_MAX_RANGE] = p.max_range_m
    tp[T_OFFSET] = p.offset_m
    tp[T_NOISE_M] = p.noise_sd_mm / 1000.0
    tp[T_SEE_ROBOTS] = float(p.see_robots)
    return tp, np.ascontiguousarray(np.cos(a)), np.ascontiguousarray(np.sin(a))


def gamma_vector(p) -> np.ndarray:
    """``gp`` of a ``sensors.GammaSensorParams``."""
    return np.array([p.theta_e, p.shape_still, p.scale_still, p.loc_still, p.shape_vib,
                     p.scale_vib, p.loc_vib], dtype=np.float64)


# -- drive and contact ----------------------------------------------------------------------

@kernel(inline=True)
def drive_row(i, v, w, dt, x_in, y_in, heading, k_vv, k_vw, k_wv, k_ww, x_out, y_out, r, hi):
    """Move row ``i`` for ``dt`` under (v, w): motor offsets, exact arc, walls (centre clamped
    to [r, hi]), heading kept in [-pi, pi]. Returns |chord| (the distance moved)."""
    ve = k_vv[i] * v + k_vw[i] * w
    turn = (k_wv[i] * v + k_ww[i] * w) * dt       # heading change this step
    half = turn * 0.5
    h2 = half * half
    # chord = ve dt sinc(half), sinc = 1 - h2/6 + h2^2/120 (+ O(h2^3 / 5040))
    chord = ((h2 * (1.0 / 120.0) - 1.0 / 6.0) * h2 + 1.0) * ve * dt
    h0 = heading[i]
    if chord != 0.0:
        hm = half + h0                            # mid-step heading
        nx = math.cos(hm) * chord + x_in[i]
        ny = math.sin(hm) * chord + y_in[i]
        x_out[i] = min(max(nx, r), hi)
        y_out[i] = min(max(ny, r), hi)
    else:
        x_out[i] = min(max(x_in[i], r), hi)
        y_out[i] = min(max(y_in[i], r), hi)
    h = h0 + turn
    heading[i] = h - np.rint(h * _INV_2PI) * _TWO_PI
    return abs(chord)


@kernel
def drive_rows(v, w, dt, x_in, y_in, heading, k_vv, k_vw, k_wv, k_ww, x_out, y_out, r, hi):
    """``drive_row`` for every row; returns the largest distance moved."""
    m = 0.0
    for i in range(v.shape[0]):
        c = drive_row(i, v[i], w[i], dt, x_in, y_in, heading, k_vv, k_vw, k_wv, k_ww, x_out,
                      y_out, r, hi)
        if c > m:
            m = c
    return m


@kernel(inline=True)
def undo_contacts(nx, ny, ox, oy, pi, pj, lo, hi, diam2, blocked, d2, scratch):
    """Put back both robots of every pair ``pi[q], pj[q]`` (q in [lo, hi)) closer than the
    diameter, to ``(ox, oy)``, round after round until no pair overlaps (pairs whose robots
    are both already put back are skipped). ``d2``: the pairs' final squared distances."""
    while True:
        nb = 0
        for q in range(lo, hi):
            a = pi[q]
            b = pj[q]
            dx = nx[a] - nx[b]
            dy = ny[a] - ny[b]
            dd = dx * dx + dy * dy
            d2[q] = dd
            if dd < diam2 and not (blocked[a] and blocked[b]):
                scratch[nb] = q
                nb += 1
        if nb == 0:
            return
        for s in range(nb):
            q = scratch[s]
            a = pi[q]
            b = pj[q]
            nx[a] = ox[a]
            ny[a] = oy[a]
            nx[b] = ox[b]
            ny[b] = oy[b]
            blocked[a] = True
            blocked[b] = True


# -- time-of-flight cones ----------------------------------------------------------------------

@kernel(inline=True)
def cone_wall(d, c, side, cos_h, sin_h):
    """Cone range to a wall at perpendicular distance ``d``; ``c`` cosine between the axis and
    the wall's outward normal, ``side`` the matching |sine|."""
    if c >= cos_h:
        cd = 1.0
    else:
        cd = c * cos_h + side * sin_h
    if not cd > 1e-12:
        return np.inf
    return d / cd


@kernel(inline=True)
def sensor_pose(x, y, h, off, ca, sa, cphi, sphi):
    """Sensor position ``(sx, sy)`` (returned) and axes (written to cphi, sphi)."""
    c = math.cos(h)
    s = math.sin(h)
    for k in range(ca.shape[0]):
        cphi[k] = c * ca[k] - s * sa[k]
        sphi[k] = c * sa[k] + s * ca[k]
    return x + off * c, y + off * s


@kernel(inline=True)
def walls_full(sx, sy, cphi, sphi, size, cos_h, sin_h, out):
    """Cone ranges to all four walls (minimum per sensor) into ``out``."""
    for k in range(cphi.shape[0]):
        ac = abs(cphi[k])
        asn = abs(sphi[k])
        t = cone_wall(sx, -cphi[k], asn, cos_h, sin_h)
        t = min(t, cone_wall(size - sx, cphi[k], asn, cos_h, sin_h))
        t = min(t, cone_wall(sy, -sphi[k], ac, cos_h, sin_h))
        t = min(t, cone_wall(size - sy, sphi[k], ac, cos_h, sin_h))
        out[k] = t


@kernel(inline=True)
def walls_near(x, y, sx, sy, cphi, sphi, reach, size, cos_h, sin_h, out):
    """Like ``walls_full`` for the walls whose distance to the centre is below ``reach`` (exact
    for readings below reach - offset; a row is near one x wall and one y wall at most)."""
    for k in range(cphi.shape[0]):
        out[k] = np.inf
    if x < reach or x > size - reach:
        if x < size / 2.0:
            d = sx
            sign = -1.0
        else:
            d = size - sx
            sign = 1.0
        for k in range(cphi.shape[0]):
            out[k] = cone_wall(d, cphi[k] * sign, abs(sphi[k]), cos_h, sin_h)
    if y < reach or y > size - reach:
        if y < size / 2.0:
            d = sy
            sign = -1.0
        else:
            d = size - sy
            sign = 1.0
        for k in range(cphi.shape[0]):
            out[k] = min(out[k], cone_wall(d, sphi[k] * sign, abs(cphi[k]), cos_h, sin_h))


@kernel(inline=True)
def cone_disc(sx, sy, cphi, sphi, cx, cy, radius, cos_h, sin_h):
    """Cone range from a sensor (position, axis) to a disc at (cx, cy); inf if missed."""
    dx = cx - sx
    dy = cy - sy
    dist = math.sqrt(dx * dx + dy * dy)
    if dist <= radius:
        return 0.0
    along = cphi * dx + sphi * dy                 # D cos(beta)
    across = abs(cphi * dy - sphi * dx)           # D |sin(beta)|
    if along >= dist * cos_h:
        dcos = dist
        dsin = 0.0
    else:
        dcos = along * cos_h + across * sin_h     # D cos(delta)
        dsin = across * cos_h - along * sin_h     # D sin(delta)
    disc = radius * radius - dsin * dsin
    if disc < 0.0 or dcos <= 0.0:
        return np.inf
    return dcos - math.sqrt(disc)


@kernel(inline=True)
def discs_into(sx, sy, cphi, sphi, cx, cy, radius, cos_h, sin_h, out):
    """``out[k] = min(out[k], cone_disc(...))`` for every sensor k."""
    for k in range(cphi.shape[0]):
        out[k] = min(out[k], cone_disc(sx, sy, cphi[k], sphi[k], cx, cy, radius, cos_h,
                                       sin_h))


@kernel(inline=True)
def tof_finish(i, out, noise_m, cut, limit, buf, pos):
    """Noise (one uniform per sensor from row ``i``'s stream when ``noise_m > 0``), range
    limit and cutoff (readings >= cut or > limit are inf), then m -> mm."""
    for k in range(out.shape[0]):
        if noise_m > 0.0:
            j = pos[i]
            if j >= buf.shape[1]:
                raise IndexError('ToF noise stream ran short (call Streams.top_up first)')
            pos[i] = j + 1
            z = ndtri(max(buf[i, j], 1e-300))
            z = min(max(z, -3.0), 3.0)
            if math.isfinite(out[k]):
                out[k] = max(out[k] + z * noise_m, 0.0)
        t = out[k]
        if t > limit or t >= cut:
            t = np.inf
        out[k] = t * 1000.0


@kernel
def tof_rows(rows, x, y, heading, pi, pj, size, tp, ca, sa, radius, cut_rows, reach_rows,
             near_only, buf, pos, out, sxs, sys, cph, sph, loc):
    """Readings (mm) of ``rows`` into ``out`` (len(rows), n_sensors): walls (all four, or
    with ``near_only`` those within the row's reach), the discs of the pairs (pi, pj) that
    involve a row, then noise and limits. ``cut_rows`` / ``reach_rows``: one value or one per
    row (inf: no cutoff). Scratch: ``sxs, sys`` (m,), ``cph, sph`` (m, n_sensors), ``loc``
    (n,) filled with -1."""
    m = rows.shape[0]
    cos_h = tp[T_COS_H]
    sin_h = tp[T_SIN_H]
    off = tp[T_OFFSET]
    for j in range(m):
        i = rows[j]
        loc[i] = j
        sx, sy = sensor_pose(x[i], y[i], heading[i], off, ca, sa, cph[j], sph[j])
        sxs[j] = sx
        sys[j] = sy
        if near_only:
            reach = reach_rows[j] if reach_rows.shape[0] > 1 else reach_rows[0]
            walls_near(x[i], y[i], sx, sy, cph[j], sph[j], reach, size, cos_h, sin_h, out[j])
        else:
            walls_full(sx, sy, cph[j], sph[j], size, cos_h, sin_h, out[j])
    if tp[T_SEE_ROBOTS] != 0.0:
        for q in range(pi.shape[0]):
            a = pi[q]
            b = pj[q]
            la = loc[a]
            if la >= 0:
                discs_into(sxs[la], sys[la], cph[la], sph[la], x[b], y[b], radius, cos_h, sin_h,
                           out[la])
            lb = loc[b]
            if lb >= 0:
                discs_into(sxs[lb], sys[lb], cph[lb], sph[lb], x[a], y[a], radius, cos_h, sin_h,
                           out[lb])
    for j in range(m):
        cut = cut_rows[j] if cut_rows.shape[0] > 1 else cut_rows[0]
        tof_finish(rows[j], out[j], tp[T_NOISE_M], cut, tp[T_MAX_RANGE], buf, pos)


@kernel
def tof_need(x, y, pi, pj, reach, radius, see_robots, size, only, use_only, need, near_pair):
    """Rows with a wall or a robot surface within ``reach`` of the centre (cutoff mode):
    ``need`` (per row) and ``near_pair`` (per pair) flags."""
    half = size / 2.0
    for i in range(x.shape[0]):
        r = reach[i] if reach.shape[0] > 1 else reach[0]
        g = max(abs(x[i] - half), abs(y[i] - half))
        need[i] = g > half - r and (only[i] or not use_only)
    if see_robots:
        for q in range(pi.shape[0]):
            a = pi[q]
            b = pj[q]
            dx = x[a] - x[b]
            dy = y[a] - y[b]
            dd = math.sqrt(dx * dx + dy * dy) - radius
            ra = reach[a] if reach.shape[0] > 1 else reach[0]
            rb = reach[b] if reach.shape[0] > 1 else reach[0]
            near = dd < ra or dd < rb
            if use_only:
                near = near and (only[a] or only[b])
            near_pair[q] = near
            if near:
                need[a] = need[a] or not use_only or only[a]
                need[b] = need[b] or not use_only or only[b]


# -- radio ------------------------------------------------------------------------------------

@kernel(inline=True)
def radio_send(s, r0, R, now, rp, x, y, link_bad, link_time, lost, received, duplicates,
               buf, pos, recv_out, dup_out):
    """Offer the broadcast of row ``s`` (robot s - r0 of the trial at rows r0..r0+R-1) to the
    trial's other robots, in robot order, one uniform per link from ``(buf, pos)`` row s
    unless the radio is ideal. Writes the receivers that get it (and whether that copy is
    duplicated) to ``recv_out`` / ``dup_out``; returns their number."""
    ideal = rp[R_IDEAL] != 0.0
    rng2 = rp[R_RANGE] * rp[R_RANGE]
    limited = rp[R_RANGE] < np.inf
    me = s - r0
    nd = 0
    nlost = 0
    for rr in range(R):
        if rr == me:
            continue
        r = r0 + rr
        if ideal:
            recv_out[nd] = r
            dup_out[nd] = False
            nd += 1
            continue
        j = pos[s]
        if j >= buf.shape[1]:
            raise IndexError('radio stream ran short (call Streams.top_up first)')
        pos[s] = j + 1
        ok, u, bad = radio_link(buf[s, j], link_bad[s, rr], link_time[s, rr], now, rp)
        if rp[R_BURSTY] != 0.0:
            link_bad[s, rr] = bad
            link_time[s, rr] = now
        if limited:
            dx = x[r] - x[s]
            dy = y[r] - y[s]
            ok = ok and dx * dx + dy * dy <= rng2
        if ok:
            dup = u < rp[R_DUP]
            recv_out[nd] = r
            dup_out[nd] = dup
            nd += 1
            received[r] += 1
            if dup:
                duplicates[r] += 1
        else:
            nlost += 1
    lost[s] += nlost
    return nd


@kernel
def broadcast_rows(senders, values, now, R, rp, x, y, link_bad, link_time, sent, lost,
                   received, duplicates, buf, pos, recv, send, vals, dup, rbuf, dbuf):
    """``radio_send`` for each sender row (trial-major rows, R robots per trial); returns the
    number of deliveries written to recv/send/vals/dup (``rbuf``, ``dbuf``: scratch of R)."""
    nd = 0
    for j in range(senders.shape[0]):
        s = senders[j]
        sent[s] += 1
        if R < 2:
            continue
        k = radio_send(s, s - s % R, R, now, rp, x, y, link_bad, link_time, lost, received,
                       duplicates, buf, pos, rbuf, dbuf)
        for q in range(k):
            recv[nd] = rbuf[q]
            send[nd] = s
            vals[nd] = values[j]
            dup[nd] = dbuf[q]
            nd += 1
    return nd


# -- sensor models ------------------------------------------------------------------------------

@kernel(inline=True)
def tile_of(x, y, tile_m, k):
    """``(col, row)`` of the tile under (x, y): col = floor(x / tile), row = k - 1 -
    floor(y / tile), both clipped to the grid (``arena.tile_index``)."""
    c = min(max(np.floor(x / tile_m), 0.0), k - 1.0)
    r = min(max(np.floor(y / tile_m), 0.0), k - 1.0)
    return np.int64(c), (k - 1) - np.int64(r)


@kernel(inline=True)
def ideal_obs(x, y, grid, tile_m, k):
    """1 if the tile under (x, y) of ``grid`` (k, k) [row, col] vibrates (value > 0)."""
    col, row = tile_of(x, y, tile_m, k)
    return 1 if grid[row, col] > 0.0 else 0


@kernel(inline=True)
def gamma_energy(vibrating, u, gp):
    """E = loc + scale * gammaincinv(shape, u) of the tile type (u clipped away from 0, 1)."""
    u = min(max(u, _TINY), 1.0 - _TINY)
    if vibrating:
        return gp[G_LOC_VIB] + gp[G_SCALE_VIB] * gammaincinv(gp[G_SHAPE_VIB], u)
    return gp[G_LOC_STILL] + gp[G_SCALE_STILL] * gammaincinv(gp[G_SHAPE_STILL], u)


@kernel
def ideal_rows(xs, ys, grids, trial, tile_m, k, obs_out):
    """``ideal_obs`` per point (grid ``grids[trial[j]]``)."""
    for j in range(xs.shape[0]):
        obs_out[j] = ideal_obs(xs[j], ys[j], grids[trial[j]], tile_m, k)


@kernel
def gamma_rows(xs, ys, grids, trial, tile_m, k, gp, rows, buf, pos, obs_out, e_out):
    """Gamma energies and observations per point, one uniform of stream row ``rows[j]``."""
    for j in range(xs.shape[0]):
        vib = ideal_obs(xs[j], ys[j], grids[trial[j]], tile_m, k) == 1
        i = rows[j]
        q = pos[i]
        if q >= buf.shape[1]:
            raise IndexError('sensor stream ran short (call Streams.top_up first)')
        pos[i] = q + 1
        e = gamma_energy(vib, buf[i, q], gp)
        e_out[j] = e
        obs_out[j] = 1 if e > gp[G_THETA_E] else 0  # the Python API's default threshold


@kernel
def axes_rows(heading, ca, sa, cphi, sphi):
    """Sensor axes (cos, sin) of every heading into cphi, sphi (k, n_sensors)."""
    for j in range(heading.shape[0]):
        sensor_pose(0.0, 0.0, heading[j], 0.0, ca, sa, cphi[j], sphi[j])


@kernel
def walls_rows(sx, sy, cphi, sphi, size, cos_h, sin_h, out):
    """``walls_full`` per row."""
    for j in range(sx.shape[0]):
        walls_full(sx[j], sy[j], cphi[j], sphi[j], size, cos_h, sin_h, out[j])


@kernel
def discs_rows(sx, sy, cphi, sphi, cx, cy, radius, cos_h, sin_h, out):
    """``cone_disc`` per (sensor row, disc) pair and sensor into ``out`` (m, n_sensors)."""
    for j in range(sx.shape[0]):
        for k in range(cphi.shape[1]):
            out[j, k] = cone_disc(sx[j], sy[j], cphi[j, k], sphi[j, k], cx[j], cy[j], radius,
                                  cos_h, sin_h)


# -- the accelerometer window model (sensors.AccelerometerSensor; docs/sensor-model.md) --------

_U53 = 1.0 / 9007199254740992.0       # 2^-53
_SQRT12 = math.sqrt(12.0)


@kernel(inline=True)
def _splitmix(state):
    """splitmix64: (next state, 64 output bits) of a uint64 state."""
    state = state + np.uint64(0x9E3779B97F4A7C15)
    z = state
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return state, z ^ (z >> np.uint64(31))


@kernel(inline=True)
def _noise(state, sd):
    """(next state, a white-noise value): uniform with standard deviation ``sd``, zero mean."""
    state, z = _splitmix(state)
    u = np.float64(z >> np.uint64(11)) * _U53
    return state, sd * _SQRT12 * (u - 0.5)


@kernel(inline=True)
def accel_weight(x, y, heading, zx, zy, grid, ap, tile_m, k):
    """Tile vibration felt at pose (x, y, heading): the footprint's four corner contacts, the
    pose shifted by ``pos_sigma_m * (zx, zy)``; (1 - e) * mean + e * max of the contacts' tile
    values, e = ``edge_max_weight``."""
    ox = x + ap[A_POS_SIGMA] * zx
    oy = y + ap[A_POS_SIGMA] * zy
    c = math.cos(heading)
    s = math.sin(heading)
    hl = ap[A_HALF_L]
    hw = ap[A_HALF_W]
    tot = 0.0
    top = 0.0
    for q in range(4):
        bx = hl if q < 2 else -hl
        by = hw if q % 2 == 0 else -hw
        col, row = tile_of(ox + c * bx - s * by, oy + s * bx + c * by, tile_m, k)
        v = grid[row, col]
        tot += v
        if v > top:
            top = v
    e = ap[A_EDGE_MAX]
    return (1.0 - e) * (tot * 0.25) + e * top


@kernel(inline=True)
def accel_window(x, y, heading, grid, ap, tile_m, k, u, u0, ax, ay, az, store):
    """One sample window at a pose from the uniforms ``u[u0:u0 + ACCEL_DRAWS]``; returns the
    robot detector's E of it (high-pass + RMS of the float32 samples' magnitude, the same
    arithmetic as ``vibration.rms_energy``). ``store``: also write the float32 samples into
    ``ax, ay, az`` (each of ``window_n`` entries)."""
    z_vib = ndtri(min(max(u[u0], _TINY), 1.0 - _TINY))
    z_bg = ndtri(min(max(u[u0 + 1], _TINY), 1.0 - _TINY))
    zx = ndtri(min(max(u[u0 + 2], _TINY), 1.0 - _TINY))
    zy = ndtri(min(max(u[u0 + 3], _TINY), 1.0 - _TINY))
    phase = _TWO_PI * u[u0 + 4]
    state = np.uint64(u[u0 + 5] * 9007199254740992.0)
    w = accel_weight(x, y, heading, zx, zy, grid, ap, tile_m, k)
    amp = (ap[A_VIB_AMP] * math.exp(ap[A_VIB_SIGMA] * z_vib) * w
           + ap[A_BG_AMP] * math.exp(ap[A_BG_SIGMA] * z_bg))
    hx = ap[A_HORIZONTAL] * amp
    sd = ap[A_NOISE]
    g = ap[A_GRAVITY]
    q = ap[A_LSB]
    m = np.int64(ap[A_WINDOW_N])
    d = _TWO_PI * ap[A_MOTOR_HZ] / ap[A_RATE_HZ]
    cd = math.cos(d)
    sdl = math.sin(d)
    cw = math.cos(phase)
    sw = math.sin(phase)
    b0 = ap[A_HP2]
    b1 = ap[A_HP3]
    den1 = -ap[A_HP1]
    zf = 0.0
    acc = 0.0
    for j in range(m):
        state, nx = _noise(state, sd)
        state, ny = _noise(state, sd)
        state, nz = _noise(state, sd)
        vx = hx * cw + nx
        vy = ny
        vz = g + amp * sw + nz
        if q > 0.0:
            vx = np.rint(vx / q) * q
            vy = np.rint(vy / q) * q
            vz = np.rint(vz / q) * q
        fx = np.float32(vx)
        fy = np.float32(vy)
        fz = np.float32(vz)
        if store:
            ax[j] = fx
            ay[j] = fy
            az[j] = fz
        gx = np.float64(fx)
        gy = np.float64(fy)
        gz = np.float64(fz)
        a = math.sqrt(gx * gx + gy * gy + gz * gz)
        if j == 0:
            zf = b1 * a                       # a_{-1} = a_0, a^_{-1} = 0
        yv = zf + b0 * a                      # direct form II transposed (scipy's lfilter)
        zf = b1 * a - den1 * yv
        acc = acc + yv * yv
        cw, sw = cw * cd - sw * sdl, sw * cd + cw * sdl
    return math.sqrt(acc / m)


@kernel(inline=True)
def accel_energy_row(x, y, heading, grid, ap, tile_m, k, buf, pos, i, scratch):
    """E of one window of stream row ``i`` (takes ``ACCEL_DRAWS`` of its uniforms)."""
    q = pos[i]
    if q + ACCEL_DRAWS > buf.shape[1]:
        raise IndexError('sensor stream ran short (call Streams.top_up first)')
    pos[i] = q + ACCEL_DRAWS
    return accel_window(x, y, heading, grid, ap, tile_m, k, buf[i], q, scratch, scratch,
                        scratch, False)


@kernel
def accel_rows(xs, ys, hs, grids, trial, tile_m, k, ap, rows, buf, pos, ax, ay, az, e_out,
               store):
    """Accelerometer windows per point (grid ``grids[trial[j]]``, stream row ``rows[j]``):
    energies into ``e_out``, and with ``store`` the float32 samples into ``ax, ay, az``
    (k, window_n)."""
    for j in range(xs.shape[0]):
        i = rows[j]
        q = pos[i]
        if q + ACCEL_DRAWS > buf.shape[1]:
            raise IndexError('sensor stream ran short (call Streams.top_up first)')
        pos[i] = q + ACCEL_DRAWS
        e_out[j] = accel_window(xs[j], ys[j], hs[j], grids[trial[j]], ap, tile_m, k, buf[i],
                                q, ax[j], ay[j], az[j], store)


@kernel
def accel_weights(xs, ys, hs, zx, zy, grids, trial, tile_m, k, ap, out):
    """``accel_weight`` per point."""
    for j in range(xs.shape[0]):
        out[j] = accel_weight(xs[j], ys[j], hs[j], zx[j], zy[j], grids[trial[j]], ap, tile_m,
                              k)
