"""Belief, decision rule and outgoing messages of Algorithm 1, vectorised over rows.

One row per robot: a ROS node uses one row, the batch engine trials x robots. ``observe``,
``integrate`` and ``make_message`` act on a subset ``rows`` (an index array without repeats,
or a bool mask); only those rows are read or written, so they cost O(len(rows)).

Own observations and received messages are counted apart (``n_own``, ``n_recv`` and their
ones ``n_own_pos``, ``n_recv_pos``), while ``alpha``/``beta`` hold the combined posterior:
``alpha = alpha0 + n_own_pos + n_recv_pos``, ``beta = beta0 + (n_own - n_own_pos) +
(n_recv - n_recv_pos)``.

Decision rule (Algorithm 1): if (strategy is soft OR d_f == -1) AND count > theta_o (strict):
d_f = 0 if p > p_c, else d_f = 1 if 1 - p > p_c, else d_f stays. ``count`` is the number of
own observations (or own + received with ``theta_o_counts_received``). Under none/positive a
decision is final; under soft it may be revised (unless ``soft_revises`` is false). Every change
updates ``decision_time`` (time of the latest change), ``p_at_decision``, ``prev_d_f`` and
``n_changes``, and the changed rows are returned so a caller can log (row, time, old, new) as
``(rows, state.decision_time[rows], state.prev_d_f[rows], state.d_f[rows])``.

The belief p = I_0.5(alpha, beta) is kept current for every row. With an integer prior (the
paper's Beta(1, 1)) alpha and beta stay integers and p comes from ``belief.integer_belief_p``,
a table of binomial tails (exact to double rounding, a few array operations per call);
otherwise from scipy's betainc. The pure helpers (``soft_probability``, ``soft_delta``) and
``belief.belief_p`` always use betainc.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from scipy.special import betainc

from .belief import beta_variance, integer_belief_p
from .params import DecisionParams, RobotConfig
from .rng import Streams

UNDECIDED = -1
NO_OBSERVATION = -1
_EMPTY = np.zeros(0, dtype=np.int64)


@dataclass
class BrainState:
    """Per-row belief and decision state (arrays of shape (n,)); mutated in place."""

    alpha: np.ndarray            # float64, posterior alpha
    beta: np.ndarray             # float64, posterior beta
    n_own: np.ndarray            # int64, own observations
    n_recv: np.ndarray           # int64, received messages integrated
    n_own_pos: np.ndarray        # int64, own observations equal to 1
    n_recv_pos: np.ndarray       # int64, received messages equal to 1
    p: np.ndarray                # float64, belief I_0.5(alpha, beta), kept current
    d_f: np.ndarray              # int8, decision: -1 undecided, 0 or 1
    decision_time: np.ndarray    # float64, time of the latest decision change (nan: none)
    p_at_decision: np.ndarray    # float64, p at the latest decision change (nan: none)
    n_changes: np.ndarray        # int64, number of decision changes
    last_obs: np.ndarray         # int8, latest own observation (-1: none yet)
    prev_d_f: np.ndarray         # int8, d_f before the latest change (-1 for the first)
    first_decision_time: np.ndarray  # float64, time of the first decision (nan: none)

    @classmethod
    def new(cls, n: int, decision: DecisionParams) -> 'BrainState':
        """``n`` rows at the prior Beta(alpha0, beta0), undecided."""
        n = int(n)
        if n < 0:
            raise ValueError(f'n={n} is out of range: must be >= 0')
        alpha = np.full(n, float(decision.alpha0))
        beta = np.full(n, float(decision.beta0))
        zeros = np.zeros(n, dtype=np.int64)
        return cls(alpha=alpha, beta=beta, n_own=zeros.copy(), n_recv=zeros.copy(),
                   n_own_pos=zeros.copy(), n_recv_pos=zeros.copy(),
                   p=np.asarray(betainc(alpha, beta, 0.5), dtype=np.float64),
                   d_f=np.full(n, UNDECIDED, dtype=np.int8),
                   decision_time=np.full(n, np.nan), p_at_decision=np.full(n, np.nan),
                   n_changes=zeros.copy(), last_obs=np.full(n, NO_OBSERVATION, dtype=np.int8),
                   prev_d_f=np.full(n, UNDECIDED, dtype=np.int8),
                   first_decision_time=np.full(n, np.nan))

    @property
    def n(self) -> int:
        """Number of rows."""
        return self.alpha.shape[0]

    def take(self, rows) -> 'BrainState':
        """A BrainState of only ``rows`` (index array or mask, in that order), copied."""
        rows = _rows(rows)
        return BrainState(**{f.name: getattr(self, f.name)[rows] for f in fields(self)})

    def variance(self, rows=None) -> np.ndarray:
        """Gamma = Var(Beta(alpha, beta)) of ``rows`` (None = all)."""
        if rows is None:
            return beta_variance(self.alpha, self.beta)
        rows = _rows(rows)
        return beta_variance(self.alpha[rows], self.beta[rows])


def _rows(rows) -> np.ndarray:
    if type(rows) is np.ndarray and rows.dtype == np.int64 and rows.ndim == 1:
        return rows
    rows = np.asarray(rows)
    if rows.dtype == bool:
        return np.flatnonzero(rows)
    return rows.astype(np.int64, copy=False).reshape(-1)


def _binary(obs, k: int, name: str = 'obs') -> np.ndarray:
    obs = np.asarray(obs, dtype=np.int8)
    if obs.ndim == 0:
        obs = np.full(k, obs, dtype=np.int8)
    elif obs.shape != (k,):
        raise ValueError(f'{name} has shape {obs.shape}, rows need ({k},)')
    if k and obs.view(np.uint8).max() > 1:
        raise ValueError(f'{name} must hold only 0 and 1, got {np.unique(obs).tolist()}')
    return obs


def _belief(a: np.ndarray, b: np.ndarray, decision: DecisionParams) -> np.ndarray:
    if float(decision.alpha0).is_integer() and float(decision.beta0).is_integer():
        return integer_belief_p(a, b)
    return betainc(a, b, 0.5)


def _times(now, sel: np.ndarray) -> np.ndarray | float:
    now = np.asarray(now, dtype=np.float64)
    return float(now) if now.ndim == 0 else now[sel]


def _can_revise(cfg: RobotConfig) -> bool:
    return cfg.strategy.strategy == 'soft' and cfg.decision.soft_revises


def decide(state: BrainState, rows, now, cfg: RobotConfig) -> np.ndarray:
    """Run the decision rule on ``rows`` at time ``now`` (scalar or per row); return changes."""
    rows = _rows(rows)
    if rows.size == 0:
        return _EMPTY
    count = state.n_own[rows]
    if cfg.decision.theta_o_counts_received:
        count = count + state.n_recv[rows]
    return _decide(state, rows, state.p[rows], count, now, cfg)


def _decide(state, rows, p, count, now, cfg) -> np.ndarray:
    d = cfg.decision
    elig = count > d.theta_o
    cur = state.d_f[rows]
    if not _can_revise(cfg):
        elig &= cur == UNDECIDED
    if not np.count_nonzero(elig):
        return _EMPTY
    to0 = p > d.p_c
    to1 = (1.0 - p) > d.p_c
    new = (~to0).view(np.int8)                # 0 where p > p_c, else 1 (used where to1)
    ch = elig & (to0 | to1) & (new != cur)
    if not np.count_nonzero(ch):
        return _EMPTY
    r = rows[ch]
    t = _times(now, ch)
    state.prev_d_f[r] = cur[ch]
    state.d_f[r] = new[ch]
    state.decision_time[r] = t
    state.p_at_decision[r] = p[ch]
    state.n_changes[r] += 1
    first = np.isnan(state.first_decision_time[r])
    if np.count_nonzero(first):
        state.first_decision_time[r[first]] = t if np.ndim(t) == 0 else t[first]
    return r


def observe(state: BrainState, rows, obs, now, cfg: RobotConfig) -> np.ndarray:
    """Integrate own observations ``obs`` (0/1, one per row) at ``now``; return changed rows.

    Updates alpha/beta, n_own, n_own_pos, last_obs and p, then runs the decision rule.
    ``rows`` must not repeat (one observation per robot per call).
    """
    rows = _rows(rows)
    if rows.size == 0:
        return _EMPTY
    obs = _binary(obs, rows.size)
    a = state.alpha[rows] + obs
    b = state.beta[rows] + (1 - obs)
    state.alpha[rows] = a
    state.beta[rows] = b
    count = state.n_own[rows] + 1
    state.n_own[rows] = count
    state.n_own_pos[rows] += obs
    state.last_obs[rows] = obs
    p = _belief(a, b, cfg.decision)
    state.p[rows] = p
    if cfg.decision.theta_o_counts_received:
        count = count + state.n_recv[rows]
    return _decide(state, rows, p, count, now, cfg)


def integrate(state: BrainState, rows, ones, total, now, cfg: RobotConfig) -> np.ndarray:
    """Integrate received messages: per row, ``ones`` of ``total`` messages were 1.

    Counts let a batch step deliver several messages to a row at once (rows must not repeat:
    sum them first, e.g. with ``receive.count_messages``). Runs the decision rule unless
    ``decide_on_own_sample_only``. Returns the rows whose decision changed.
    """
    rows = _rows(rows)
    k = rows.size
    if k == 0:
        return _EMPTY
    ones = np.asarray(ones, dtype=np.int64)
    total = np.asarray(total, dtype=np.int64)
    if ones.shape != (k,):
        ones = np.broadcast_to(ones, (k,))
    if total.shape != (k,):
        total = np.broadcast_to(total, (k,))
    zeros = total - ones
    if np.bitwise_or(ones, zeros).min() < 0:
        raise ValueError('integrate needs 0 <= ones <= total for every row')
    a = state.alpha[rows] + ones
    b = state.beta[rows] + zeros
    state.alpha[rows] = a
    state.beta[rows] = b
    n_recv = state.n_recv[rows] + total
    state.n_recv[rows] = n_recv
    state.n_recv_pos[rows] += ones
    p = _belief(a, b, cfg.decision)
    state.p[rows] = p
    d = cfg.decision
    if d.decide_on_own_sample_only:
        return _EMPTY
    count = state.n_own[rows]
    if d.theta_o_counts_received:
        count = count + n_recv
    return _decide(state, rows, p, count, now, cfg)


def soft_delta(alpha, beta, eta, k=2.0) -> np.ndarray:
    """delta = exp(-eta Var(Beta)) |1/2 - p|^k (in [0, 2^-k]; [0, 0.25] for k = 2)."""
    p = betainc(alpha, beta, 0.5)
    return _delta(p, beta_variance(alpha, beta), eta, k)


def soft_probability(alpha, beta, obs, eta, k=2.0) -> np.ndarray:
    """P(m = 1) under soft feedback: delta (1 - p) + (1 - delta) O."""
    p = betainc(alpha, beta, 0.5)
    delta = _delta(p, beta_variance(alpha, beta), eta, k)
    return delta * (1.0 - p) + (1.0 - delta) * np.asarray(obs, dtype=np.float64)


def _delta(p, var, eta, k) -> np.ndarray:
    dist = np.abs(0.5 - p)
    shrink = np.exp(-eta * var)
    if k == 2.0:
        return shrink * (dist * dist)
    return shrink * dist ** k


def make_message(state: BrainState, rows, obs, cfg: RobotConfig, streams: Streams) -> np.ndarray:
    """Outgoing message (int8, one per row) after the own observation ``obs``.

    none: O. positive: d_f once decided, else O. soft: Bernoulli(delta (1 - p) + (1 - delta) O)
    with the rows' current p and Var. One uniform per row is drawn from ``streams`` whatever
    the strategy, so streams stay aligned across strategies.
    """
    rows = _rows(rows)
    obs = _binary(obs, rows.size)
    u = streams.uniform(rows)
    strategy = cfg.strategy.strategy
    if strategy == 'none' or rows.size == 0:
        return obs.copy()
    if strategy == 'positive':
        d = state.d_f[rows]
        return np.where(d != UNDECIDED, d, obs).astype(np.int8)
    s = cfg.strategy
    a = state.alpha[rows]
    b = state.beta[rows]
    p = state.p[rows]
    delta = _delta(p, beta_variance(a, b), s.eta, s.k)
    prob = delta * (1.0 - p) + (1.0 - delta) * obs
    return (u < prob).astype(np.int8)
