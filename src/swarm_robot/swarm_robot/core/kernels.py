"""The robot's algorithm, compiled: walk, belief, decision rule, messages, receive queue.

This module *is* the robot core's arithmetic (docs/algorithm.md). Each function handles one row
(one robot) and is called, for the rows at hand, by

- the numpy-level API (``walk.walk_step``, ``brain.observe / integrate / make_message``,
  ``receive.RxQueue``), through the ``*_rows`` kernels below: a ROS node passes one row;
- the batch engine's trial loop (``swarm_sim.core.batch_kernel``), which calls the same
  per-row functions for trials x robots rows.

Parameters travel as one float64 vector per parameter set (``pack_config`` / ``pack_walk``;
the ``P_*`` indices below), so a batch can give every trial its own set. Random numbers come
from ``rng.Streams`` buffers ``(buf, pos)``: a draw is ``buf[i, pos[i]]`` then ``pos[i] += 1``;
callers refill the buffers beforehand (``Streams.top_up``) so a kernel never runs short, which
keeps every row's sequence that of its own Generator.

State arrays are grouped in tuples with the field order of the dataclasses:
walk ``(mode, time_left, run_left, turn_dir, tau_timer, resume_mode, resume_left, n_runs,
n_avoid, n_samples)`` and brain ``(alpha, beta, n_own, n_recv, n_own_pos, n_recv_pos, p, d_f,
decision_time, p_at_decision, n_changes, last_obs, prev_d_f, first_decision_time)``; the
belief table is ``(flat, base, n_built)`` of ``belief.IntegerBelief``.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .jit import betainc, kernel, register
from .params import RobotConfig, WalkParams

register(__file__)

# walk modes
FORWARD, TURN, AVOID, PAUSE = 0, 1, 2, 3
UNDECIDED = -1
EPS_S = 1e-9

# -- parameter vector ---------------------------------------------------------------------
(P_GAMMA0_S, P_GAMMA_S, P_TAU_S, P_THETA_C_MM, P_PAUSE_S, P_RUN_CLAMP, P_RUN_MIN_S,
 P_RUN_MAX_S, P_CA_IN_TAU, P_SPEED, P_TURN_RATE, P_TURN_IN_TAU, P_TAU_RESET,
 P_THETA_O, P_P_C, P_ALPHA0, P_BETA0, P_COUNTS_RECEIVED, P_OWN_SAMPLE_ONLY, P_CAN_REVISE,
 P_INTEGER_PRIOR, P_STRATEGY, P_ETA, P_K, P_POLICY, P_DEPTH, P_READ_PER,
 P_THETA_E, P_PAUSE_IN_TAU, P_TRACK_TAU, P_SCREEN_Z, P_SCREEN_MIN) = range(32)
N_PARAMS = 32
RUN_CLAMPS = ('clamp', 'abs', 'redraw')
STRATEGY_CODES = ('none', 'positive', 'soft')
POLICY_CODES = ('all', 'fifo3')
READ_PER_CODES = ('sample', 'step')


def _walk_into(v: np.ndarray, p: WalkParams) -> None:
    v[P_GAMMA0_S] = p.gamma0_s
    v[P_GAMMA_S] = p.gamma_s
    v[P_TAU_S] = p.tau_s
    v[P_THETA_C_MM] = p.theta_c_mm
    v[P_PAUSE_S] = p.pause_s
    v[P_RUN_CLAMP] = RUN_CLAMPS.index(p.run_clamp)
    v[P_RUN_MIN_S] = p.run_min_s
    v[P_RUN_MAX_S] = p.run_max_s
    v[P_CA_IN_TAU] = float(p.ca_in_tau)
    v[P_SPEED] = p.speed_mps
    v[P_TURN_RATE] = p.turn_rate_rad_s
    v[P_TURN_IN_TAU] = float(p.turn_in_tau)
    v[P_TAU_RESET] = float(p.tau_reset_on_turn)
    v[P_PAUSE_IN_TAU] = float(p.pause_in_tau)


@functools.lru_cache(maxsize=512)
def pack_walk(p: WalkParams) -> np.ndarray:
    """Parameter vector with the walk fields of ``p`` (others 0); cached: do not modify."""
    v = np.zeros(N_PARAMS)
    _walk_into(v, p)
    return v


@functools.lru_cache(maxsize=512)
def pack_config(cfg: RobotConfig) -> np.ndarray:
    """The full parameter vector of ``cfg`` (indices ``P_*``); cached: do not modify."""
    v = np.zeros(N_PARAMS)
    _walk_into(v, cfg.walk)
    d, s, r = cfg.decision, cfg.strategy, cfg.receive
    v[P_THETA_O] = d.theta_o
    v[P_P_C] = d.p_c
    v[P_ALPHA0] = d.alpha0
    v[P_BETA0] = d.beta0
    v[P_COUNTS_RECEIVED] = float(d.theta_o_counts_received)
    v[P_OWN_SAMPLE_ONLY] = float(d.decide_on_own_sample_only)
    tracking = d.track_tau_s > 0.0
    v[P_CAN_REVISE] = float((s.strategy == 'soft' and d.soft_revises) or tracking)
    v[P_INTEGER_PRIOR] = float(float(d.alpha0).is_integer() and float(d.beta0).is_integer()
                               and not tracking)
    v[P_STRATEGY] = STRATEGY_CODES.index(s.strategy)
    v[P_ETA] = s.eta
    v[P_K] = s.k
    v[P_POLICY] = POLICY_CODES.index(r.policy)
    v[P_DEPTH] = r.depth
    v[P_READ_PER] = READ_PER_CODES.index(r.read_per)
    v[P_THETA_E] = cfg.sensing.theta_e
    v[P_TRACK_TAU] = d.track_tau_s
    v[P_SCREEN_Z] = r.screen_z
    v[P_SCREEN_MIN] = r.screen_min
    return v


# -- random walk ----------------------------------------------------------------------------

@kernel(inline=True)
def run_duration(u, P):
    """Run duration (s) from one uniform: Cauchy(gamma0, gamma) made usable by run_clamp."""
    loc = P[P_GAMMA0_S]
    scale = P[P_GAMMA_S]
    lo = P[P_RUN_MIN_S]
    hi = P[P_RUN_MAX_S]
    clamp = P[P_RUN_CLAMP]
    if clamp == 2.0:                              # redraw: the truncated law's inverse CDF
        if scale == 0.0:
            return min(max(loc, lo), hi)
        f_lo = 0.5 + np.arctan((lo - loc) / scale) / np.pi
        f_hi = 0.5 + np.arctan((hi - loc) / scale) / np.pi
        x = np.tan(np.pi * (f_lo - 0.5 + u * (f_hi - f_lo)))
    else:
        x = np.tan(np.pi * (u - 0.5))
    x = x * scale
    x = x + loc
    if clamp == 1.0:
        return abs(x)
    x = max(x, lo)                               # clamp (for redraw: rounding at the ends)
    return min(x, hi)


@kernel(inline=True)
def _tau_rate(m, P):
    """1 if time in mode ``m`` counts towards tau."""
    if m == FORWARD:
        return 1.0
    if m == TURN:
        return P[P_TURN_IN_TAU]
    if m == AVOID:
        return P[P_CA_IN_TAU]
    return P[P_PAUSE_IN_TAU]


@kernel(inline=True)
def _draw(buf, pos, i):
    j = pos[i]
    if j >= buf.shape[1]:
        raise IndexError('random stream buffer ran short (call Streams.top_up first)')
    pos[i] = j + 1
    return buf[i, j]


@kernel(inline=True)
def walk_row(i, dt, tofmin, P, ws, buf, pos):
    """Advance walk row ``i`` by ``dt``; return ``(v, omega, sample_start, sample_done)``.

    ``tofmin``: the smallest ToF range (mm) of the row. Draws at most one uniform.
    """
    (mode, time_left, run_left, turn_dir, tau_timer, resume_mode, resume_left, n_runs,
     n_avoid, n_samples) = ws
    m0 = mode[i]
    tl0 = time_left[i]
    wrate = P[P_TURN_RATE]
    if m0 == FORWARD:
        v = P[P_SPEED]
        w = 0.0
    elif m0 == PAUSE:
        v = 0.0
        w = 0.0
    else:
        v = 0.0
        w = wrate * turn_dir[i]
    hit = m0 == FORWARD and tofmin < P[P_THETA_C_MM]
    due = m0 != PAUSE and tau_timer[i] > P[P_TAU_S] + EPS_S
    end = tl0 <= dt + EPS_S
    # time passes in the mode the step started in; event rows are corrected below
    time_left[i] = tl0 - dt
    tau_timer[i] += _tau_rate(m0, P) * dt
    start = False
    done = False
    if not (hit or due or end):
        return v, w, start, done
    pause_s = P[P_PAUSE_S]
    pause_short = False
    # 1. a sample is due: start a pause (or sample on the spot when pause_ms = 0)
    if due:
        start = True
        if pause_s > EPS_S:
            tau_timer[i] = P[P_PAUSE_IN_TAU] * dt     # the pause's first step (if it counts)
            resume_mode[i] = m0
            resume_left[i] = tl0
            mode[i] = PAUSE
            time_left[i] = pause_s - dt
            v = 0.0
            w = 0.0
            hit = False
            end = False
            if pause_s <= dt + EPS_S:
                pause_short = True
        else:
            # sampled at the start of the step: the step's motion counts
            tau_timer[i] = _tau_rate(m0, P) * dt
            done = True
            n_samples[i] += 1
    # 2. a wall ahead while driving: avoidance turn in this step; 3. a segment ends
    if hit:
        end = False
    u = 0.0
    if hit or (end and (m0 == FORWARD or m0 == TURN)):
        u = _draw(buf, pos, i)
    in_end = end
    frac = tl0
    turn_k = 2.0 * np.pi / wrate                  # |phi| / rate = |u - 1/2| * turn_k
    if hit:
        x = u - 0.5
        d = math.copysign(1.0, x)
        length = abs(x) * turn_k
        turn_dir[i] = d
        mode[i] = AVOID
        v = 0.0
        w = d * wrate
        run_left[i] = tl0
        time_left[i] = length - dt
        corr = (_tau_rate(AVOID, P) - 1.0) * dt
        if corr != 0.0:
            tau_timer[i] += corr
        n_avoid[i] += 1
        if length <= dt + EPS_S:
            in_end = True
            frac = length
    if pause_short:
        in_end = True
        frac = pause_s
    if not in_end:
        return v, w, start, done
    # the part of the step the ending segment still needs
    f = frac * (1.0 / dt)
    f = min(f, 1.0)
    f = max(f, 0.0)
    v *= f
    w *= f
    # transitions at the end of the step: the new segment starts in the next step
    mode_end = mode[i]
    if end and m0 == FORWARD:                     # run over: random-walk turn
        x = u - 0.5
        turn_dir[i] = math.copysign(1.0, x)
        mode[i] = TURN
        time_left[i] = abs(x) * turn_k
    elif mode_end == AVOID:                       # avoidance over: the run goes on
        time_left[i] = run_left[i]
        mode[i] = FORWARD
    elif end and m0 == TURN:                      # turn over: a new run
        time_left[i] = run_duration(u, P)
        n_runs[i] += 1
        if P[P_TAU_RESET] != 0.0:
            tau_timer[i] = 0.0
        mode[i] = FORWARD
    elif mode_end == PAUSE:                       # pause over: observe, resume
        done = True
        n_samples[i] += 1
        time_left[i] = resume_left[i]
        mode[i] = resume_mode[i]
    return v, w, start, done


@kernel
def walk_rows(dt, tof, P, ws, buf, pos, v_out, w_out, start_out, done_out):
    """``walk_row`` for every row; ``tof`` (n, k) mm."""
    n = v_out.shape[0]
    for i in range(n):
        tmin = np.inf
        for c in range(tof.shape[1]):
            t = tof[i, c]
            if t < tmin or t != t:
                tmin = t
        v, w, s, d = walk_row(i, dt, tmin, P, ws, buf, pos)
        v_out[i] = v
        w_out[i] = w
        start_out[i] = s
        done_out[i] = d


@kernel
def run_durations(u, P, out):
    """``run_duration`` of every uniform in ``u``."""
    for j in range(u.shape[0]):
        out[j] = run_duration(u[j], P)


# -- belief and decision --------------------------------------------------------------------

@kernel(inline=True)
def belief(a, b, P, tb):
    """p = I_0.5(a, b): from the integer table when it covers n = a + b - 1, else betainc."""
    flat, base, n_built = tb
    if P[P_INTEGER_PRIOR] != 0.0:
        k = np.int64(a)
        n = np.int64(b) + k - 1
        if n <= n_built:
            j = n + 1 - k
            if k >= j:
                return flat[base[n] + k]
            return 1.0 - flat[base[n] + j]
    return betainc(a, b, 0.5)


@kernel
def belief_rows(a, b, P, tb, out):
    """``belief`` of each (a, b)."""
    for j in range(a.shape[0]):
        out[j] = belief(a[j], b[j], P, tb)


@kernel(inline=True)
def decide_row(i, p, count, now, P, bs):
    """Algorithm 1's decision rule for row ``i``; True if d_f changed."""
    d_f = bs[7]
    cur = d_f[i]
    if P[P_CAN_REVISE] == 0.0 and cur != UNDECIDED:
        return False
    if not count > P[P_THETA_O]:
        return False
    p_c = P[P_P_C]
    to0 = p > p_c
    to1 = (1.0 - p) > p_c
    new = 0 if to0 else 1
    if not (to0 or to1) or new == cur:
        return False
    bs[12][i] = cur                               # prev_d_f
    d_f[i] = new
    bs[8][i] = now                                # decision_time
    bs[9][i] = p                                  # p_at_decision
    bs[10][i] += 1                                # n_changes
    if math.isnan(bs[13][i]):                     # first_decision_time
        bs[13][i] = now
    return True


@kernel(inline=True)
def observe_row(i, obs, now, P, bs, tb):
    """Integrate own observation ``obs`` (0/1) of row ``i`` at ``now``; True if d_f changed."""
    alpha, beta, n_own, n_recv, n_own_pos = bs[0], bs[1], bs[2], bs[3], bs[4]
    a = alpha[i] + obs
    b = beta[i] + (1 - obs)
    alpha[i] = a
    beta[i] = b
    count = n_own[i] + 1
    n_own[i] = count
    n_own_pos[i] += obs
    bs[11][i] = obs                               # last_obs
    p = belief(a, b, P, tb)
    bs[6][i] = p
    if P[P_COUNTS_RECEIVED] != 0.0:
        count = count + n_recv[i]
    return decide_row(i, p, count, now, P, bs)


@kernel(inline=True)
def integrate_row(i, ones, total, now, P, bs, tb):
    """Integrate ``total`` received messages of which ``ones`` are 1; True if d_f changed."""
    alpha, beta, n_own, n_recv, n_recv_pos = bs[0], bs[1], bs[2], bs[3], bs[5]
    a = alpha[i] + ones
    b = beta[i] + (total - ones)
    alpha[i] = a
    beta[i] = b
    nr = n_recv[i] + total
    n_recv[i] = nr
    n_recv_pos[i] += ones
    if P[P_OWN_SAMPLE_ONLY] != 0.0:               # Algorithm 1: p waits for an own sample
        return False
    p = belief(a, b, P, tb)
    bs[6][i] = p
    count = n_own[i]
    if P[P_COUNTS_RECEIVED] != 0.0:
        count = count + nr
    return decide_row(i, p, count, now, P, bs)


@kernel(inline=True)
def beta_var(a, b):
    """Gamma = Var(Beta(a, b)) = a b / ((a + b)^2 (a + b + 1))."""
    s = a + b
    return a * b / (s * s * (s + 1.0))


@kernel(inline=True)
def soft_delta_of(p, var, eta, k):
    """delta = exp(-eta var) |1/2 - p|^k (eq. 6b)."""
    dist = abs(0.5 - p)
    shrink = math.exp(-eta * var)
    if k == 2.0:
        return shrink * (dist * dist)
    return shrink * dist ** k


@kernel(inline=True)
def soft_probability_of(p, var, obs, eta, k):
    """P(m = 1) = delta (1 - p) + (1 - delta) O (eq. 6a)."""
    delta = soft_delta_of(p, var, eta, k)
    return delta * (1.0 - p) + (1.0 - delta) * obs


@kernel
def beta_var_rows(a, b, out):
    """``beta_var`` elementwise."""
    for j in range(a.shape[0]):
        out[j] = beta_var(a[j], b[j])


@kernel
def soft_rows(p, var, obs, eta, k, delta_out, prob_out):
    """``soft_delta_of`` and ``soft_probability_of`` elementwise."""
    for j in range(p.shape[0]):
        delta_out[j] = soft_delta_of(p[j], var[j], eta[j], k[j])
        prob_out[j] = soft_probability_of(p[j], var[j], obs[j], eta[j], k[j])


@kernel(inline=True)
def message_row(i, obs, u, P, bs):
    """The message (0/1) row ``i`` broadcasts after its own observation ``obs``; ``u`` its
    uniform (drawn whatever the strategy)."""
    strategy = P[P_STRATEGY]
    if strategy == 0.0:
        return obs
    if strategy == 1.0:
        d = bs[7][i]
        return d if d != UNDECIDED else obs
    var = beta_var(bs[0][i], bs[1][i])
    prob = soft_probability_of(bs[6][i], var, obs, P[P_ETA], P[P_K])
    return 1 if u < prob else 0


@kernel
def observe_rows(rows, obs, now, P, bs, tb, changed):
    """``observe_row`` for each row (now: one value, or one per row); returns #changed."""
    nc = 0
    for j in range(rows.shape[0]):
        t = now[j] if now.shape[0] > 1 else now[0]
        if observe_row(rows[j], np.int64(obs[j]), t, P, bs, tb):
            changed[nc] = rows[j]
            nc += 1
    return nc


@kernel
def integrate_rows(rows, ones, total, now, P, bs, tb, changed):
    """``integrate_row`` for each row; returns the number of changed rows."""
    nc = 0
    for j in range(rows.shape[0]):
        t = now[j] if now.shape[0] > 1 else now[0]
        if integrate_row(rows[j], ones[j], total[j], t, P, bs, tb):
            changed[nc] = rows[j]
            nc += 1
    return nc


@kernel
def decide_rows(rows, now, P, bs, changed):
    """The decision rule on each row at its current belief; returns the number changed."""
    nc = 0
    for j in range(rows.shape[0]):
        i = rows[j]
        t = now[j] if now.shape[0] > 1 else now[0]
        count = bs[2][i]
        if P[P_COUNTS_RECEIVED] != 0.0:
            count = count + bs[3][i]
        if decide_row(i, bs[6][i], count, t, P, bs):
            changed[nc] = i
            nc += 1
    return nc


@kernel
def message_rows(rows, obs, P, bs, buf, pos, out):
    """``message_row`` for each row, one uniform per row from ``(buf, pos)``."""
    for j in range(rows.shape[0]):
        i = rows[j]
        u = _draw(buf, pos, i)
        out[j] = message_row(i, np.int64(obs[j]), u, P, bs)


# -- receive queue (policy fifo3) -------------------------------------------------------------

@kernel(inline=True)
def queue_push(r, value, depth, q):
    """Append ``value`` to row ``r``'s queue ``q = (buf, head, count, pushed, dropped,
    popped)``; True if it was full (the message is dropped)."""
    qbuf, head, count, pushed, dropped = q[0], q[1], q[2], q[3], q[4]
    pushed[r] += 1
    c = count[r]
    if c < depth:
        qbuf[r, (head[r] + c) % depth] = value
        count[r] = c + 1
        return False
    dropped[r] += 1
    return True


@kernel(inline=True)
def queue_pop(r, depth, q):
    """Take the oldest message of row ``r``: ``(got, value)``."""
    qbuf, head, count, popped = q[0], q[1], q[2], q[5]
    if count[r] == 0:
        return False, 0
    h = head[r]
    value = qbuf[r, h]
    head[r] = (h + 1) % depth
    count[r] -= 1
    popped[r] += 1
    return True, value


@kernel
def queue_push_rows(rows, values, depth, q, dropped_out):
    """``queue_push`` for each (row, value) in order."""
    for j in range(rows.shape[0]):
        dropped_out[j] = queue_push(rows[j], values[j], depth, q)


@kernel
def queue_pop_rows(rows, depth, q, got_out, values_out):
    """``queue_pop`` for each row."""
    for j in range(rows.shape[0]):
        g, v = queue_pop(rows[j], depth, q)
        got_out[j] = g
        values_out[j] = v


# -- the broadcast's link model -------------------------------------------------------------
# One uniform per offered copy decides a directed link's fate (swarm_sim.core.radio documents
# the model). The batch engine draws it from the sender's radio stream when the message is
# sent; a live robot draws the same uniform from the same stream (which it rebuilds from the
# seed) when the copy reaches it: ``LinkReplay`` in ``robot.py``.

(R_DROP, R_RANGE, R_BURSTY, R_PI_B, R_KAPPA, R_LOSS_BAD, R_DUP, R_IDEAL) = range(8)
N_RADIO = 8


def radio_vector(p) -> np.ndarray:
    """``rp`` of a radio parameter set (``swarm_sim.core.radio.RadioParams`` or any object
    with its fields: drop_prob, range_m, bursty, ge_mean_good_s, ge_mean_bad_s, ge_loss_bad,
    dup_prob, ideal)."""
    rp = np.zeros(N_RADIO)
    rp[R_DROP] = p.drop_prob
    rp[R_RANGE] = p.range_m
    if p.bursty:
        lam = 1.0 / p.ge_mean_good_s
        mu = 1.0 / p.ge_mean_bad_s
        kappa = lam + mu
        rp[R_BURSTY] = 1.0
        rp[R_PI_B] = lam / kappa
        rp[R_KAPPA] = kappa
    rp[R_LOSS_BAD] = p.ge_loss_bad
    rp[R_DUP] = p.dup_prob
    rp[R_IDEAL] = float(p.ideal)
    return rp


@kernel(inline=True)
def _safe_div(a, b):
    return a / b if b > 0.0 else 0.0


@kernel(inline=True)
def radio_link(u, prev_bad, t_prev, now, rp):
    """One offered copy on a link, from one uniform: ``(arrived, u_left, bad)``; ``u_left`` is
    the uniform rescaled for the duplicate draw (arrived copies only). Range is the caller's."""
    q = rp[R_DROP]
    bad = False
    if rp[R_BURSTY] != 0.0:
        pi_b = rp[R_PI_B]
        decay = math.exp(-rp[R_KAPPA] * (now - t_prev))
        if prev_bad:
            p_b = pi_b + (1.0 - pi_b) * decay
        else:
            p_b = pi_b * (1.0 - decay)
        bad = u < p_b
        if bad:
            u = _safe_div(u, p_b)
            q = rp[R_LOSS_BAD]
        else:
            u = _safe_div(u - p_b, 1.0 - p_b)
    ok = u >= q
    return ok, _safe_div(u - q, 1.0 - q), bad


@kernel
def link_rows(u, prev_bad, t_prev, now, rp, ok_out, dup_out, bad_out):
    """``radio_link`` for each copy (arrays of equal length); ``dup_out``: the arrived copy is
    also duplicated."""
    for j in range(u.shape[0]):
        ok, u2, bad = radio_link(u[j], prev_bad[j], t_prev[j], now[j], rp)
        ok_out[j] = ok
        dup_out[j] = ok and u2 < rp[R_DUP]
        bad_out[j] = bad


# -- beyond the paper: tracking mode and the sender screen ------------------------------------

@kernel(inline=True)
def forget_row(i, dt, P, bs):
    """Tracking mode: the evidence of row ``i`` decays by exp(-dt / track_tau_s) towards the
    prior (alpha0, beta0); the belief p is recomputed at the next own sample."""
    g = math.exp(-dt / P[P_TRACK_TAU])
    a0 = P[P_ALPHA0]
    b0 = P[P_BETA0]
    bs[0][i] = a0 + (bs[0][i] - a0) * g
    bs[1][i] = b0 + (bs[1][i] - b0) * g


@kernel(inline=True)
def screen_row(i, sender, value, P, bs, fs):
    """The defence: True if row ``i`` uses a message ``value`` from robot ``sender``.

    ``fs = (n_from, ones_from)`` (rows x senders) count every message heard from each sender.
    Once the sender has sent ``screen_min`` messages and the robot has made ``screen_min`` own
    observations, the message is dropped when |r_s - o| > screen_z * se with r_s the sender's
    share of ones, o = (own ones + 1) / (own + 2) and se = sqrt(o (1 - o) (1/n_s + 1/n_own)):
    a sender that disagrees with what the robot sees itself stops counting.
    """
    n_from, ones_from = fs
    ns = n_from[i, sender] + 1
    n_from[i, sender] = ns
    ones_from[i, sender] += value
    m = P[P_SCREEN_MIN]
    no = bs[2][i]
    if ns < m or no < m:
        return True
    o = (bs[4][i] + 1.0) / (no + 2.0)
    r = ones_from[i, sender] / ns
    se = math.sqrt(o * (1.0 - o) * (1.0 / ns + 1.0 / no))
    return abs(r - o) <= P[P_SCREEN_Z] * se


# faulty robots: 0 = honest, then params.FAULTS in order
HONEST, STUCK0, STUCK1, SILENT, LIAR, FIXED0, FIXED1 = range(7)


@kernel(inline=True)
def faulty_obs(kind, o):
    """The observation a robot with fault ``kind`` takes instead of ``o``."""
    if kind == STUCK0:
        return 0
    if kind == STUCK1:
        return 1
    return o


@kernel(inline=True)
def faulty_message(kind, msg, o):
    """What a robot with fault ``kind`` broadcasts instead of ``msg`` (-1: nothing) after
    observing ``o``."""
    if msg < 0 or kind == HONEST or kind == STUCK0 or kind == STUCK1:
        return msg
    if kind == SILENT:
        return -1
    if kind == LIAR:
        return 1 - o
    return 0 if kind == FIXED0 else 1


@kernel
def screen_rows(rows, senders, values, P, bs, fs, keep_out):
    """``screen_row`` for each (row, sender, value) in order."""
    for j in range(rows.shape[0]):
        keep_out[j] = screen_row(rows[j], senders[j], values[j], P, bs, fs)


# -- one robot step (Algorithm 1's order) ---------------------------------------------------

@kernel(inline=True)
def step_row(i, now, dt, tofmin, sensed, obs, inbox, n_in, P, ws, bs, tb, q, buf, pos, chg):
    """One control step of row ``i`` at time ``now``: the robot's whole algorithm, once.

    The order is Algorithm 1's (docs/algorithm.md, "One step"):

    1. sense: ``sensed`` says a sample window ended and ``obs`` (0/1) is its observation;
    2. observe: Beta update, belief p, O_count (``observe_row``); decide (the rule);
    3. broadcast: the message of the strategy (one uniform from the walk stream, drawn
       whatever the strategy): returned, or -1 when nothing is sent;
    4. receive: the ``n_in`` messages ``inbox[:n_in]`` that reached the robot since its last
       step, in sender order: policy ``all`` integrates them all, ``fifo3`` queues them and
       reads one (per own sample or per step, ``read_per``); with
       ``decide_on_own_sample_only`` false the belief and decision follow at once;
    5. walk: ``walk_row`` on the smallest ToF range ``tofmin`` (mm) -> the command held until
       the next step (at most one uniform).

    Decision changes are written to ``chg`` (rows old, new; at most 2 a step); returns
    ``(v, omega, sample_start, window_done, msg, n_changes)``. ``window_done``: the pause of a
    sample ends with this step, so its window is complete at the next step (which senses).
    """
    nch = 0
    d_f = bs[7]
    msg = -1
    if P[P_TRACK_TAU] > 0.0:
        forget_row(i, dt, P, bs)
    if sensed:
        old = d_f[i]
        if observe_row(i, obs, now, P, bs, tb):
            chg[nch, 0] = old
            chg[nch, 1] = d_f[i]
            nch += 1
        msg = message_row(i, obs, _draw(buf, pos, i), P, bs)
    if P[P_POLICY] != 0.0:
        depth = np.int64(P[P_DEPTH])
        for j in range(n_in):
            queue_push(i, inbox[j], depth, q)
        if (sensed and P[P_READ_PER] == 0.0) or P[P_READ_PER] != 0.0:
            got, val = queue_pop(i, depth, q)
            if got:
                old = d_f[i]
                if integrate_row(i, np.int64(val), 1, now, P, bs, tb):
                    chg[nch, 0] = old
                    chg[nch, 1] = d_f[i]
                    nch += 1
    elif n_in > 0:
        ones = 0
        for j in range(n_in):
            ones += inbox[j]
        old = d_f[i]
        if integrate_row(i, ones, n_in, now, P, bs, tb):
            chg[nch, 0] = old
            chg[nch, 1] = d_f[i]
            nch += 1
    v, w, start, done = walk_row(i, dt, tofmin, P, ws, buf, pos)
    return v, w, start, done, msg, nch


@kernel
def step_rows(rows, now, dt, tofmin, sensed, obs, inbox, n_in, P, ws, bs, tb, q, buf, pos,
              out_f, out_i, chg):
    """``step_row`` for each row of ``rows`` (one robot in a node; the batch's trial loop calls
    ``step_row`` itself). Per row j: ``out_f[j] = (v, omega)``, ``out_i[j] = (sample_start,
    window_done, msg, n_changes)``, changes in ``chg[j]``; ``inbox[j, :n_in[j]]``."""
    for j in range(rows.shape[0]):
        v, w, s, d, m, nc = step_row(rows[j], now, dt, tofmin[j], sensed[j], np.int64(obs[j]),
                                     inbox[j], n_in[j], P, ws, bs, tb, q, buf, pos, chg[j])
        out_f[j, 0] = v
        out_f[j, 1] = w
        out_i[j, 0] = s
        out_i[j, 1] = d
        out_i[j, 2] = m
        out_i[j, 3] = nc
