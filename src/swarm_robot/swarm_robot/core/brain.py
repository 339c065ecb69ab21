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

The belief p = I_0.5(alpha, beta) is recomputed after every own observation, and with
``decide_on_own_sample_only`` false also after every received message (the decision is then
checked there too); with it true (Algorithm 1, the default) a message only adds to alpha and
beta, and p and the decision wait for the robot's next own sample. With an integer prior (the
paper's Beta(1, 1)) alpha and beta stay integers and p comes from the table of binomial tails
of ``belief.IntegerBelief`` (exact to double rounding); otherwise from scipy's betainc. The pure
helpers (``soft_probability``, ``soft_delta``) and ``belief.belief_p`` always use betainc.

The arithmetic is the compiled core (``kernels.observe_row``, ``integrate_row``,
``decide_row``, ``message_row``), which the batch engine calls per row as well; the functions
here check their inputs and run those kernels over ``rows``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from scipy.special import betainc

from . import kernels
from .belief import beta_variance, integer_table
from .jit import arg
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

    def arrays(self) -> tuple:
        """The state arrays in field order, as the compiled kernels take them."""
        return (self.alpha, self.beta, self.n_own, self.n_recv, self.n_own_pos, self.n_recv_pos,
                self.p, self.d_f, self.decision_time, self.p_at_decision, self.n_changes,
                self.last_obs, self.prev_d_f, self.first_decision_time)

    def variance(self, rows=None) -> np.ndarray:
        """Gamma = Var(Beta(alpha, beta)) of ``rows`` (None = all)."""
        if rows is None:
            return beta_variance(self.alpha, self.beta)
        rows = _rows(rows)
        return beta_variance(self.alpha[rows], self.beta[rows])


def _rows(rows) -> np.ndarray:
    if (type(rows) is np.ndarray and rows.dtype == np.int64 and rows.ndim == 1
            and rows.flags.c_contiguous and rows.flags.writeable):
        return rows
    rows = np.asarray(rows)
    if rows.dtype == bool:
        return np.flatnonzero(rows)
    return arg(rows.reshape(-1), np.int64)


def _check(rows: np.ndarray, n: int) -> None:
    if rows.size and (rows.min() < 0 or rows.max() >= n):
        raise IndexError(f'rows out of range [0, {n - 1}]')


def _binary(obs, k: int, name: str = 'obs') -> np.ndarray:
    obs = np.asarray(obs, dtype=np.int8)
    if obs.ndim == 0:
        obs = np.full(k, obs, dtype=np.int8)
    elif obs.shape != (k,):
        raise ValueError(f'{name} has shape {obs.shape}, rows need ({k},)')
    obs = arg(obs)
    if k and obs.view(np.uint8).max() > 1:
        raise ValueError(f'{name} must hold only 0 and 1, got {np.unique(obs).tolist()}')
    return obs


def _now(now, k: int) -> np.ndarray:
    t = arg(np.asarray(now, dtype=np.float64).reshape(-1))
    if t.size != 1 and t.size != k:
        raise ValueError(f'now has {t.size} values, rows need 1 or {k}')
    return t


def _table(cfg: RobotConfig, need_n: float) -> tuple:
    """The belief table's arrays, grown to cover n = ``need_n`` (integer priors only)."""
    table = integer_table()
    if cfg.decision.alpha0 == int(cfg.decision.alpha0) and \
            cfg.decision.beta0 == int(cfg.decision.beta0):
        table.ensure(int(need_n))
    return table.arrays()


def decide(state: BrainState, rows, now, cfg: RobotConfig) -> np.ndarray:
    """Run the decision rule on ``rows`` at time ``now`` (scalar or per row); return changes."""
    rows = _rows(rows)
    if rows.size == 0:
        return _EMPTY
    _check(rows, state.n)
    changed = np.empty(rows.size, dtype=np.int64)
    nc = kernels.decide_rows(rows, _now(now, rows.size), kernels.pack_config(cfg),
                             state.arrays(), changed)
    return changed[:nc]


def observe(state: BrainState, rows, obs, now, cfg: RobotConfig) -> np.ndarray:
    """Integrate own observations ``obs`` (0/1, one per row) at ``now``; return changed rows.

    Updates alpha/beta, n_own, n_own_pos, last_obs and p, then runs the decision rule.
    ``rows`` must not repeat (one observation per robot per call).
    """
    rows = _rows(rows)
    if rows.size == 0:
        return _EMPTY
    obs = _binary(obs, rows.size)
    _check(rows, state.n)
    tb = _table(cfg, (state.alpha[rows] + state.beta[rows]).max())
    changed = np.empty(rows.size, dtype=np.int64)
    nc = kernels.observe_rows(rows, obs, _now(now, rows.size), kernels.pack_config(cfg),
                              state.arrays(), tb, changed)
    return changed[:nc]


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
    ones = arg(ones)
    total = arg(total)
    zeros = total - ones
    if np.bitwise_or(ones, zeros).min() < 0:
        raise ValueError('integrate needs 0 <= ones <= total for every row')
    _check(rows, state.n)
    tb = _table(cfg, (state.alpha[rows] + state.beta[rows] + total).max() - 1)
    changed = np.empty(k, dtype=np.int64)
    nc = kernels.integrate_rows(rows, ones, total, _now(now, k), kernels.pack_config(cfg),
                                state.arrays(), tb, changed)
    return changed[:nc]


def _soft(alpha, beta, obs, eta, k):
    a, b, o, e, kk = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64)
                                           for x in (alpha, beta, obs, eta, k)))
    shape = a.shape
    a, b, o, e, kk = (arg(x.reshape(-1)) for x in (a, b, o, e, kk))
    p = arg(betainc(a, b, 0.5), np.float64)
    delta = np.empty(a.size)
    prob = np.empty(a.size)
    kernels.soft_rows(p, beta_variance(a, b), o, e, kk, delta, prob)
    return delta.reshape(shape), prob.reshape(shape)


def soft_delta(alpha, beta, eta, k=2.0) -> np.ndarray:
    """delta = exp(-eta Var(Beta)) |1/2 - p|^k (in [0, 2^-k]; [0, 0.25] for k = 2)."""
    return _soft(alpha, beta, 0.0, eta, k)[0]


def soft_probability(alpha, beta, obs, eta, k=2.0) -> np.ndarray:
    """P(m = 1) under soft feedback: delta (1 - p) + (1 - delta) O."""
    return _soft(alpha, beta, obs, eta, k)[1]


def make_message(state: BrainState, rows, obs, cfg: RobotConfig, streams: Streams) -> np.ndarray:
    """Outgoing message (int8, one per row) after the own observation ``obs``.

    none: O. positive: d_f once decided, else O. soft: Bernoulli(delta (1 - p) + (1 - delta) O)
    with the rows' current p and Var. One uniform per row is drawn from ``streams`` whatever
    the strategy, so streams stay aligned across strategies.
    """
    rows = _rows(rows)
    obs = _binary(obs, rows.size)
    out = np.empty(rows.size, dtype=np.int8)
    if rows.size == 0:
        return out
    _check(rows, min(state.n, streams.n))
    rows = streams.top_up_for(rows)
    buf, pos = streams.arrays()
    kernels.message_rows(rows, obs, kernels.pack_config(cfg), state.arrays(), buf, pos, out)
    return out
