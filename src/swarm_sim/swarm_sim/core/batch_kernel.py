"""The batch engine's trial loop, compiled: glue around the robot and simulator kernels.

``run_trials`` advances every active trial of a batch, one trial at a time (trials never
interact), step after step. Each robot's step is ``swarm_robot.core.kernels.step_row``, the
one compiled step a live robot (``swarm_robot.core.robot.Robot``) runs too; the world around
it is ``swarm_sim.core.kernels`` (ToF cones, ``drive_row``, ``undo_contacts``, ``radio_send``,
the ideal, gamma and accelerometer sensors; ``gp`` is the sensor model's parameter vector,
``G_*`` or ``A_*``). Nothing of the algorithm is written here: only the world's part
of a step (docs/batch-engine.md) and the bookkeeping of a batch.

A trial pauses (and the call returns once every trial is paused or done) when

- one of its rows could run short of random numbers in the next step, or a log could fill
  up (status ``NEED_PY``: Python tops the buffers up and calls again; ``NEED_LOG`` when this
  happens to a trial about to resume: Python grows the logs and sets ``RESUME``), or
- one of its robots senses in this step and the sensor model is a Python one (``AWAIT``:
  Python computes the observations of the rows flagged in ``sdue`` at their current poses into
  ``obs_in``, and sets ``RESUME``), or
- it ran ``max_steps`` steps in this call (stays ``RUN``).

So every row draws exactly its own stream's sequence, whatever else is in the batch.
"""

from __future__ import annotations

import numpy as np

from swarm_robot.core import kernels as rk
from swarm_robot.core.jit import kernel, register
from swarm_sim.core import kernels as sk

register(__file__, rk.__file__, sk.__file__)

RUN, DONE, NEED_PY, AWAIT, RESUME, NEED_LOG = 0, 1, 2, 3, 4, 5
SENSOR_IDEAL, SENSOR_GAMMA, SENSOR_PYTHON, SENSOR_ACCEL = 0, 1, 2, 3
# the changing surface (``xp`` of ``ext``): time of the change, correct decision after it
X_T_CHANGE, X_CORRECT_AFTER = range(2)


@kernel(inline=True)
def _log_changes(t, r, r0, now, nch, chg, lc):
    ch_t, ch_r, ch_time, ch_old, ch_new, ch_n = lc
    for c in range(nch):
        j = ch_n[0]
        ch_t[j] = t
        ch_r[j] = r - r0
        ch_time[j] = now
        ch_old[j] = chg[c, 0]
        ch_new[j] = chg[c, 1]
        ch_n[0] = j + 1


@kernel(inline=True)
def _log_sample(t, r, r0, now, x, y, o, e, bs, ls):
    """One sample of row r: trial, robot, time, pose, observation, energy (NaN if the model
    has none) and the robot's alpha, beta, p, d_f after it integrated the observation."""
    s_t, s_r, s_time, s_x, s_y, s_obs, s_e, s_a, s_b, s_p, s_d, s_n = ls
    j = s_n[0]
    s_t[j] = t
    s_r[j] = r - r0
    s_time[j] = now
    s_x[j] = x
    s_y[j] = y
    s_obs[j] = o
    s_e[j] = e
    s_a[j] = bs[0][r]
    s_b[j] = bs[1][r]
    s_p[j] = bs[6][r]
    s_d[j] = bs[7][r]
    s_n[0] = j + 1


@kernel(inline=True)
def _logs_have_room(R, log_samples, lc, ls):
    """The change and sample logs (shared by every trial of the batch) can take one step."""
    if lc[0].shape[0] - lc[5][0] < 2 * R:
        return False
    if log_samples and ls[0].shape[0] - ls[11][0] < R:
        return False
    return True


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
    return _logs_have_room(R, log_samples, lc, ls)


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
def _tofs(r0, R, P, exact, noise_margin, size, radius, tp, ca, sa, ws, body, st, tofmin, cph,
          sph, tb):
    """ToF minimum of every row from the poses now (only rows driving forward read it)."""
    x, y, heading = body[0], body[1], body[2]
    mode = ws[0]
    cut = P[rk.P_THETA_C_MM] / 1000.0 + noise_margin
    for r in range(r0, r0 + R):
        if exact or mode[r] == rk.FORWARD:
            tofmin[r] = _tof_min(r, r0, R, exact, cut, x, y, heading, radius, size, tp, ca, sa,
                                 st, cph, sph, tb)
        else:
            tofmin[r] = np.inf


@kernel(inline=True)
def _drive(t, r0, R, dt, size, radius, pi, pj, npair, body, vcmd, wcmd, d2, bad):
    """The world's part of a step: every body driven for dt, then contacts undone."""
    x, y, heading, k_vv, k_vw, k_wv, k_ww, ox, oy, blocked = body
    for r in range(r0, r0 + R):
        ox[r] = x[r]
        oy[r] = y[r]
        blocked[r] = False
        sk.drive_row(r, vcmd[r], wcmd[r], dt, x, y, heading, k_vv, k_vw, k_wv, k_ww, x, y,
                     radius, size - radius)
    if npair:
        sk.undo_contacts(x, y, ox, oy, pi, pj, t * npair, (t + 1) * npair,
                         (2.0 * radius) ** 2, blocked, d2, bad)


@kernel(inline=True)
def _screen_inbox(r, r0, n_in, P, bs, vals, srcs, fs):
    """The defence (``step_row``'s input): drop the inbox messages ``screen_row`` refuses,
    keeping the others in order; returns how many are left."""
    kept = 0
    for j in range(n_in):
        v = vals[j]
        if rk.screen_row(r, srcs[j], np.int64(v), P, bs, fs):
            vals[kept] = v
            kept += 1
    return kept


@kernel
def _act(t, k, r0, R, P, dt, sensor_kind, log_samples, tile_m, k_tiles, grid, gp, rp, ws, bs,
         tbl, body, rad, q, pend_val, pend_n, sw, sr, ss, sdue, obs_in, scratch, lc, ls, ext):
    """Every robot of trial t acts at now = k dt (``step_row``), in robot order; what each
    broadcasts goes through the radio into the receivers' inboxes for step k + 1.

    ``ext = (fault, n_from, ones_from, pend_src, grids_after, xp)``: each row's fault kind,
    the defence's per-sender counts, the senders of the inboxes, the surface after the change
    and its time (``xp``; no change when ``grids_after`` is empty)."""
    fault, n_from, ones_from, pend_src = ext[0], ext[1], ext[2], ext[3]
    screen = P[rk.P_SCREEN_Z] > 0.0
    tofmin, vcmd, wcmd = scratch[0], scratch[1], scratch[2]
    recv, dupb, chg = scratch[8], scratch[9], scratch[10]
    x, y = body[0], body[1]
    link_bad, link_time, sent, lost, received, duplicates = rad
    now = k * dt
    cur = k % 2
    nxt = 1 - cur
    for r in range(r0, r0 + R):
        sensed = sdue[r]
        o = np.int64(0)
        e = np.nan
        if sensed:
            if sensor_kind == SENSOR_IDEAL:
                o = np.int64(sk.ideal_obs(x[r], y[r], grid, tile_m, k_tiles))
            elif sensor_kind == SENSOR_GAMMA:
                vib = sk.ideal_obs(x[r], y[r], grid, tile_m, k_tiles) == 1
                e = sk.gamma_energy(vib, rk._draw(ss[0], ss[1], r), gp)
                o = np.int64(1 if e > P[rk.P_THETA_E] else 0)
            elif sensor_kind == SENSOR_ACCEL:
                e = sk.accel_energy_row(x[r], y[r], body[2][r], grid, gp, tile_m, k_tiles,
                                        ss[0], ss[1], r, scratch[11])
                o = np.int64(1 if e > P[rk.P_THETA_E] else 0)
            else:
                o = np.int64(obs_in[r])
            if fault[r] != rk.HONEST:
                o = np.int64(rk.faulty_obs(fault[r], o))
        n_in = pend_n[cur, r]
        pend_n[cur, r] = 0
        if screen and n_in:
            n_in = _screen_inbox(r, r0, n_in, P, bs, pend_val[cur, r], pend_src[cur, r],
                                 (n_from, ones_from))
        v, w, _, done, msg, nch = rk.step_row(r, now, dt, tofmin[r], sensed, o,
                                              pend_val[cur, r], n_in, P, ws, bs, tbl, q,
                                              sw[0], sw[1], chg)
        if sensed and log_samples:
            _log_sample(t, r, r0, now, x[r], y[r], o, e, bs, ls)
        if fault[r] != rk.HONEST:
            msg = rk.faulty_message(fault[r], msg, o)
        sdue[r] = done
        vcmd[r] = v
        wcmd[r] = w
        if nch:
            _log_changes(t, r, r0, now, nch, chg, lc)
        if msg >= 0:
            sent[r] += 1
            nd = sk.radio_send(r, r0, R, now, rp, x, y, link_bad, link_time, lost, received,
                               duplicates, sr[0], sr[1], recv, dupb)
            for j in range(nd):  # a duplicated copy arrives once (the filter drops the copy)
                rr = recv[j]
                pend_val[nxt, rr, pend_n[nxt, rr]] = msg
                if screen:
                    pend_src[nxt, rr, pend_n[nxt, rr]] = r - r0
                pend_n[nxt, rr] += 1


@kernel(inline=True)
def _trace(k, r0, R, bs, body, trace):
    for r in range(r0, r0 + R):
        trace[k, r, 0] = bs[0][r]
        trace[k, r, 1] = bs[1][r]
        trace[k, r, 2] = bs[7][r]
        trace[k, r, 3] = bs[8][r]
        trace[k, r, 4] = body[0][r]
        trace[k, r, 5] = body[1][r]
        trace[k, r, 6] = body[2][r]


@kernel(inline=True)
def _all_decided(r0, R, d_f, fault):
    """Every honest robot of the trial has decided."""
    for r in range(r0, r0 + R):
        if d_f[r] == rk.UNDECIDED and fault[r] == rk.HONEST:
            return False
    return True


@kernel(inline=True)
def _all_hold(r0, R, d_f, fault, want):
    """Every honest robot of the trial holds decision ``want``."""
    for r in range(r0, r0 + R):
        if d_f[r] != want and fault[r] == rk.HONEST:
            return False
    return True


@kernel(inline=True)
def _any_due(r0, R, sdue):
    for r in range(r0, r0 + R):
        if sdue[r]:
            return True
    return False


@kernel
def run_trials(max_steps, dt, n_steps, R, size, radius, noise_margin, exact, log_samples,
               sensor_kind, tile_m, k_tiles, prm, pset, grids, pi, pj, tp, ca, sa, rp, gp,
               ws, bs, tbl, body, rad, q, pend_val, pend_n, sw, sr, st, ss, trial_k, status,
               t_stop, lc, ls, sdue, obs_in, scratch, trace, ext):
    """Advance the trials (see the module docstring); returns how many are not done.

    ``trace`` (steps + 1, rows, 7), or shape (0, 0, 7) for none: after the robots act at step
    k, row r's (alpha, beta, d_f, decision_time, x, y, heading) at ``trace[k, r]``.

    Step k of a trial (``trial_k`` counts the steps taken): its robots act at now = k dt on
    the poses at now (``_act``: sense, observe, decide, broadcast, receive, walk); a trial
    whose honest robots have all decided (on a changing surface: all hold the decision that
    is correct after the change, from the change on), or that reached k = n_steps, stops at
    now; otherwise the bodies are driven to (k + 1) dt. ``ext``: see ``_act``.
    """
    n_trials = pset.shape[0]
    npair = R * (R - 1) // 2
    need_radio = 0 if rp[sk.R_IDEAL] != 0.0 else R - 1
    need_tof = ca.shape[0] if tp[sk.T_NOISE_M] > 0.0 else 0
    need_sensor = (1 if sensor_kind == SENSOR_GAMMA else
                   sk.ACCEL_DRAWS if sensor_kind == SENSOR_ACCEL else 0)
    tofmin, vcmd, wcmd, d2, bad, cph, sph, tb = (scratch[0], scratch[1], scratch[2], scratch[3],
                                                 scratch[4], scratch[5], scratch[6], scratch[7])
    fault = ext[0]
    grids_after = ext[4]
    changing = grids_after.shape[0] > 0
    t_change = ext[5][X_T_CHANGE]
    want = np.int64(ext[5][X_CORRECT_AFTER])
    left = 0
    for t in range(n_trials):
        s0 = status[t]
        if s0 == DONE:
            continue
        if s0 == NEED_PY or s0 == AWAIT or s0 == NEED_LOG:
            left += 1
            continue
        P = prm[pset[t]]
        grid = grids[t]
        r0 = t * R
        steps = 0
        over = False
        resume = s0 == RESUME
        while True:
            k = trial_k[t]
            if not resume:
                if steps >= max_steps:
                    break
                if not _has_room(r0, R, 2, need_radio, need_tof, need_sensor, log_samples,
                                 sw, sr, st, ss, lc, ls):
                    status[t] = NEED_PY
                    break
                if sensor_kind == SENSOR_PYTHON and _any_due(r0, R, sdue):
                    status[t] = AWAIT
                    break
            else:
                # the logs are shared: trials run since this one paused may have filled them
                if not _logs_have_room(R, log_samples, lc, ls):
                    status[t] = NEED_LOG
                    break
                resume = False
                status[t] = RUN
            _tofs(r0, R, P, exact, noise_margin, size, radius, tp, ca, sa, ws, body, st,
                  tofmin, cph, sph, tb)
            after = changing and k * dt >= t_change - 1e-9
            if after:
                grid = grids_after[t]
            _act(t, k, r0, R, P, dt, sensor_kind, log_samples, tile_m, k_tiles, grid, gp, rp,
                 ws, bs, tbl, body, rad, q, pend_val, pend_n, sw, sr, ss, sdue, obs_in,
                 scratch, lc, ls, ext)
            if trace.shape[0] > k:
                _trace(k, r0, R, bs, body, trace)
            steps += 1
            if changing:
                stop = after and _all_hold(r0, R, bs[7], fault, want)
            else:
                stop = _all_decided(r0, R, bs[7], fault)
            if k >= n_steps or stop:
                over = True
                t_stop[t] = k * dt
                trial_k[t] = k
                break
            _drive(t, r0, R, dt, size, radius, pi, pj, npair, body, vcmd, wcmd, d2, bad)
            trial_k[t] = k + 1
        if over:
            status[t] = DONE
        else:
            left += 1
    return left
