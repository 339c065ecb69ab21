"""The batch engine's trial loop, compiled: glue around the robot and simulator kernels.

``run_trials`` advances every active trial of a batch, one trial at a time (trials never
interact), step after step, calling for its rows the same per-row functions the numpy-level
API runs: ``swarm_robot.core.kernels`` (``walk_row``, ``observe_row``, ``integrate_row``,
``message_row``, ``queue_push`` / ``queue_pop``) and ``swarm_sim.core.kernels`` (ToF cones,
``drive_row``, ``undo_contacts``, ``radio_send``, the ideal and gamma sensors). Nothing of the
algorithm is written here: only the order of one step (docs/batch-engine.md) and the
bookkeeping of a batch.

A trial pauses (and the call returns once every trial is paused or done) when

- one of its rows could run short of random numbers in the next step, or a log could fill
  up (status ``NEED_PY``: Python tops the buffers up and calls again), or
- its robots sample and the sensor model is a Python one (``AWAIT``: Python computes the
  observations of the rows flagged in ``sdone`` into ``obs_in`` and sets ``RESUME``), or
- it ran ``max_steps`` steps in this call (stays ``RUN``).

So every row draws exactly its own stream's sequence, whatever else is in the batch.
"""

from __future__ import annotations

import numpy as np

from swarm_robot.core import kernels as rk
from swarm_robot.core.jit import kernel, register
from swarm_sim.core import kernels as sk

register(__file__, rk.__file__, sk.__file__)

RUN, DONE, NEED_PY, AWAIT, RESUME = 0, 1, 2, 3, 4
SENSOR_IDEAL, SENSOR_GAMMA, SENSOR_PYTHON = 0, 1, 2


@kernel(inline=True)
def _log_change(t, r, r0, bs, lc):
    ch_t, ch_r, ch_time, ch_old, ch_new, ch_n = lc
    j = ch_n[0]
    ch_t[j] = t
    ch_r[j] = r - r0
    ch_time[j] = bs[8][r]
    ch_old[j] = bs[12][r]
    ch_new[j] = bs[7][r]
    ch_n[0] = j + 1


@kernel(inline=True)
def _has_room(r0, R, need_walk, need_radio, need_tof, need_sensor, log_samples, sw, sr, st,
              ss, lc, ls):
    for r in range(r0, r0 + R):
        if sw[0].shape[1] - sw[1][r] < need_walk:
            return False
        if need_radio and sr[0].shape[1] - sr[1][r] < need_radio:
            return False
        if need_tof and st[0].shape[1] - st[1][r] < need_tof:
            return False
        if need_sensor and ss[0].shape[1] - ss[1][r] < need_sensor:
            return False
    if lc[0].shape[0] - lc[5][0] < 3 * R:
        return False
    if log_samples and ls[0].shape[0] - ls[6][0] < R:
        return False
    return True


@kernel(inline=True)
def _tof_min(r, r0, R, exact, cut, x, y, heading, radius, size, tp, ca, sa, st, cph, sph, tb):
    """Smallest ToF reading (mm) of row r: full readings (exact) or, with the cutoff, only
    where a wall or a robot is within reach (else inf, nothing computed or drawn)."""
    cos_h = tp[sk.T_COS_H]
    sin_h = tp[sk.T_SIN_H]
    off = tp[sk.T_OFFSET]
    see = tp[sk.T_SEE_ROBOTS] != 0.0
    xr = x[r]
    yr = y[r]
    if exact:
        sx, sy = sk.sensor_pose(xr, yr, heading[r], off, ca, sa, cph, sph)
        sk.walls_full(sx, sy, cph, sph, size, cos_h, sin_h, tb)
        if see:
            for j in range(r0, r0 + R):
                if j != r:
                    sk.discs_into(sx, sy, cph, sph, x[j], y[j], radius, cos_h, sin_h, tb)
        sk.tof_finish(r, tb, tp[sk.T_NOISE_M], np.inf, tp[sk.T_MAX_RANGE], st[0], st[1])
    else:
        reach = cut + off
        near = xr < reach or xr > size - reach or yr < reach or yr > size - reach
        lim = (reach + radius) * (1.0 + 1e-9)
        lim2 = lim * lim
        if see and not near:
            for j in range(r0, r0 + R):
                if j != r:
                    dx = x[j] - xr
                    dy = y[j] - yr
                    if dx * dx + dy * dy < lim2:
                        near = True
                        break
        if not near:
            return np.inf
        sx, sy = sk.sensor_pose(xr, yr, heading[r], off, ca, sa, cph, sph)
        sk.walls_near(xr, yr, sx, sy, cph, sph, reach, size, cos_h, sin_h, tb)
        if see:
            for j in range(r0, r0 + R):
                if j != r:
                    dx = x[j] - xr
                    dy = y[j] - yr
                    if dx * dx + dy * dy < lim2:
                        sk.discs_into(sx, sy, cph, sph, x[j], y[j], radius, cos_h, sin_h, tb)
        sk.tof_finish(r, tb, tp[sk.T_NOISE_M], cut, tp[sk.T_MAX_RANGE], st[0], st[1])
    m = np.inf
    for k in range(tb.shape[0]):
        if tb[k] < m:
            m = tb[k]
    return m


@kernel(inline=True)
def _motion(t, r0, R, P, dt, exact, noise_margin, size, radius, pi, pj, npair, tp, ca, sa, ws,
            body, sw, st, sdone, scratch):
    """Steps 1-2 of a step of trial t: ToF, walk, drive and contact.

    Returns the number of rows whose sample is due (flagged in ``sdone``)."""
    x, y, heading, k_vv, k_vw, k_wv, k_ww, ox, oy, blocked = body
    tofmin, vcmd, wcmd, d2, bad, cph, sph, tb = (scratch[0], scratch[1], scratch[2], scratch[3],
                                                 scratch[4], scratch[5], scratch[6], scratch[7])
    mode = ws[0]
    cut = P[rk.P_THETA_C_MM] / 1000.0 + noise_margin
    for r in range(r0, r0 + R):
        if exact or mode[r] == rk.FORWARD:
            tofmin[r] = _tof_min(r, r0, R, exact, cut, x, y, heading, radius, size, tp, ca, sa,
                                 st, cph, sph, tb)
        else:
            tofmin[r] = np.inf
    n_due = 0
    for r in range(r0, r0 + R):
        v, w, _, done = rk.walk_row(r, dt, tofmin[r], P, ws, sw[0], sw[1])
        vcmd[r] = v
        wcmd[r] = w
        sdone[r] = done
        if done:
            n_due += 1
    for r in range(r0, r0 + R):
        ox[r] = x[r]
        oy[r] = y[r]
        blocked[r] = False
        sk.drive_row(r, vcmd[r], wcmd[r], dt, x, y, heading, k_vv, k_vw, k_wv, k_ww, x, y,
                     radius, size - radius)
    if npair:
        sk.undo_contacts(x, y, ox, oy, pi, pj, t * npair, (t + 1) * npair,
                         (2.0 * radius) ** 2, blocked, d2, bad)
    return n_due


@kernel
def _deliver(t, r0, R, P, now, bs, tbl, q, pend, lc):
    """Step 3: messages broadcast in the previous step arrive now (one-step latency)."""
    pend_val, pend_n = pend
    fifo = P[rk.P_POLICY] != 0.0
    depth = np.int64(P[rk.P_DEPTH])
    for r in range(r0, r0 + R):
        c = pend_n[r]
        if c == 0:
            continue
        pend_n[r] = 0
        if fifo:
            for j in range(c):
                rk.queue_push(r, pend_val[r, j], depth, q)
        else:
            ones = 0
            for j in range(c):
                ones += pend_val[r, j]
            if rk.integrate_row(r, ones, c, now, P, bs, tbl):
                _log_change(t, r, r0, bs, lc)


@kernel
def _events(t, k, r0, R, P, dt, sensor_kind, log_samples, tile_m, k_tiles, grid, gp, rp, bs,
            tbl, body, rad, q, pend, sw, sr, ss, sdone, obs_in, scratch, lc, ls):
    """Step 4 of step k of trial t: the due rows observe, broadcast, read their queue."""
    pend_val, pend_n = pend
    recv, dupb = scratch[8], scratch[9]
    x, y = body[0], body[1]
    link_bad, link_time, sent, lost, received, duplicates = rad
    now = k * dt
    fifo = P[rk.P_POLICY] != 0.0
    depth = np.int64(P[rk.P_DEPTH])
    per_sample = P[rk.P_READ_PER] == 0.0
    for r in range(r0, r0 + R):
        if not sdone[r]:
            continue
        sdone[r] = False
        if sensor_kind == SENSOR_IDEAL:
            o = sk.ideal_obs(x[r], y[r], grid, tile_m, k_tiles)
        elif sensor_kind == SENSOR_GAMMA:
            vib = sk.ideal_obs(x[r], y[r], grid, tile_m, k_tiles) == 1
            e = sk.gamma_energy(vib, rk._draw(ss[0], ss[1], r), gp)
            o = 1 if e > gp[sk.G_THETA_E] else 0
        else:
            o = np.int64(obs_in[r])
        if rk.observe_row(r, o, now, P, bs, tbl):
            _log_change(t, r, r0, bs, lc)
        if log_samples:
            s_t, s_r, s_time, s_x, s_y, s_obs, s_n = ls
            j = s_n[0]
            s_t[j] = t
            s_r[j] = r - r0
            s_time[j] = now
            s_x[j] = x[r]
            s_y[j] = y[r]
            s_obs[j] = o
            s_n[0] = j + 1
        m = rk.message_row(r, o, rk._draw(sw[0], sw[1], r), P, bs)
        sent[r] += 1
        nd = sk.radio_send(r, r0, R, now, rp, x, y, link_bad, link_time, lost, received,
                           duplicates, sr[0], sr[1], recv, dupb)
        for j in range(nd):
            if not dupb[j]:
                rr = recv[j]
                pend_val[rr, pend_n[rr]] = m
                pend_n[rr] += 1
        if fifo and per_sample:
            got, val = rk.queue_pop(r, depth, q)
            if got and rk.integrate_row(r, np.int64(val), 1, now, P, bs, tbl):
                _log_change(t, r, r0, bs, lc)
    if fifo and not per_sample:
        for r in range(r0, r0 + R):
            if q[2][r] > 0:
                got, val = rk.queue_pop(r, depth, q)
                if rk.integrate_row(r, np.int64(val), 1, now, P, bs, tbl):
                    _log_change(t, r, r0, bs, lc)


@kernel(inline=True)
def _all_decided(r0, R, d_f):
    for r in range(r0, r0 + R):
        if d_f[r] == rk.UNDECIDED:
            return False
    return True


@kernel
def run_trials(max_steps, dt, n_steps, R, size, radius, noise_margin, exact, log_samples,
               sensor_kind, tile_m, k_tiles, prm, pset, grids, pi, pj, tp, ca, sa, rp, gp,
               ws, bs, tbl, body, rad, q, pend_val, pend_n, sw, sr, st, ss, trial_k, status,
               t_stop, lc, ls, sdone, obs_in, scratch):
    """Advance the trials (see the module docstring); returns how many are not done."""
    n_trials = pset.shape[0]
    npair = R * (R - 1) // 2
    need_radio = 0 if rp[sk.R_IDEAL] != 0.0 else R - 1
    need_tof = ca.shape[0] if tp[sk.T_NOISE_M] > 0.0 else 0
    need_sensor = 1 if sensor_kind == SENSOR_GAMMA else 0
    pend = (pend_val, pend_n)
    left = 0
    for t in range(n_trials):
        s0 = status[t]
        if s0 == DONE:
            continue
        if s0 == NEED_PY or s0 == AWAIT:
            left += 1
            continue
        P = prm[pset[t]]
        grid = grids[t]
        r0 = t * R
        steps = 0
        over = False
        per_step_reads = P[rk.P_POLICY] != 0.0 and P[rk.P_READ_PER] != 0.0
        resume = s0 == RESUME
        while True:
            k = trial_k[t] + 1
            if not resume:
                if steps >= max_steps:
                    break
                if not _has_room(r0, R, 2, need_radio, need_tof, need_sensor, log_samples,
                                 sw, sr, st, ss, lc, ls):
                    status[t] = NEED_PY
                    break
                n_due = _motion(t, r0, R, P, dt, exact, noise_margin, size, radius, pi, pj,
                                npair, tp, ca, sa, ws, body, sw, st, sdone, scratch)
                waiting = False
                for r in range(r0, r0 + R):
                    if pend_n[r]:
                        waiting = True
                        break
                if waiting:
                    _deliver(t, r0, R, P, k * dt, bs, tbl, q, pend, lc)
                if n_due and sensor_kind == SENSOR_PYTHON:
                    status[t] = AWAIT
                    break
            else:
                n_due = 1
                resume = False
                status[t] = RUN
            if n_due or per_step_reads:
                _events(t, k, r0, R, P, dt, sensor_kind, log_samples, tile_m, k_tiles, grid, gp,
                        rp, bs, tbl, body, rad, q, pend, sw, sr, ss, sdone, obs_in, scratch, lc,
                        ls)
            trial_k[t] = k
            steps += 1
            if k >= n_steps or _all_decided(r0, R, bs[7]):
                over = True
                break
        if over:
            status[t] = DONE
            t_stop[t] = trial_k[t] * dt
        else:
            left += 1
    return left
