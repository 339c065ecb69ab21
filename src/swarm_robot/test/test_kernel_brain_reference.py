"""The compiled belief, decision rule, messages and receive queue equal the numpy code they
replaced.

The reference below is the numpy implementation of ``brain``, ``belief.IntegerBelief`` and
``receive.RxQueue`` as it was before the kernels (commit 594c2da), kept here only as the
reference. Decisions, counts, messages, queues and the table's beliefs must be identical;
betainc is scipy's in both; exp may differ in the last bit (numpy's SIMD code vs the C
library's), hence ``allclose`` for the soft-feedback probabilities.
"""

import dataclasses

import numpy as np
import pytest
from scipy.special import betainc

from swarm_robot.core import brain
from swarm_robot.core.belief import IntegerBelief
from swarm_robot.core.brain import BrainState
from swarm_robot.core.params import DecisionParams, RobotConfig, StrategyParams
from swarm_robot.core.receive import RxQueue
from swarm_robot.core.rng import occurrence_rank, spawn_generators, Streams

# -- reference (numpy, before the kernels) ---------------------------------------------------


def beta_variance(alpha, beta):
    alpha = np.asarray(alpha, dtype=np.float64)
    beta = np.asarray(beta, dtype=np.float64)
    s = alpha + beta
    return alpha * beta / (s * s * (s + 1.0))


class RefIntegerBelief:

    def __init__(self, n_max: int = 4096, n_start: int = 256):
        self.n_max = int(n_max)
        self._row = np.ones(1, dtype=np.longdouble)    # level 0: P(X >= 0) = 1
        self._n = 0                                     # levels 0 .. _n are stored
        self._flat = np.zeros(0)
        self._base = np.zeros(1, dtype=np.int64)        # _flat index of T[n][k] = base[n] + k
        self._grow(n_start)

    @property
    def n_built(self) -> int:
        return self._n

    def _grow(self, n_to: int) -> None:
        n_to = min(max(n_to, self._n + self._n // 4), self.n_max)
        if n_to <= self._n:
            return
        row = self._row
        parts = [self._flat]
        bases = [self._base]
        pos = self._flat.size
        for n in range(self._n + 1, n_to + 1):
            nxt = np.empty(n + 1, dtype=np.longdouble)
            nxt[0] = 1.0
            nxt[1:n] = (row[1:n] + row[:n - 1]) * 0.5
            nxt[n] = row[n - 1] * 0.5
            row = nxt
            lo = n // 2 + 1                              # stored: k = lo .. n
            parts.append(row[lo:].astype(np.float64))
            bases.append(np.array([pos - lo], dtype=np.int64))
            pos += n + 1 - lo
        self._row = row
        self._flat = np.concatenate(parts)
        self._base = np.concatenate(bases)
        self._n = n_to

    def __call__(self, alpha, beta) -> np.ndarray:
        k = np.asarray(alpha).astype(np.int64)
        n = np.asarray(beta).astype(np.int64)
        n += k
        n -= 1
        if n.size and n.max() > self._n:
            self._grow(int(n.max()))
            if n.max() > self._n:
                return self._with_fallback(k, n)
        return self._lookup(k, n)

    def _lookup(self, k: np.ndarray, n: np.ndarray) -> np.ndarray:
        j = n + 1 - k                                    # the mirrored index
        upper = k >= j                                   # k > n / 2
        np.maximum(k, j, out=j)
        val = self._flat[self._base[n] + j]
        return np.where(upper, val, 1.0 - val)

    def _with_fallback(self, k, n) -> np.ndarray:
        out = np.empty(k.shape)
        small = n <= self._n
        out[small] = self._lookup(k[small], n[small])
        big = ~small
        kb = k[big].astype(np.float64)
        out[big] = betainc(kb, n[big] + 1.0 - kb, 0.5)
        return out




_REF_TABLE = RefIntegerBelief()


def integer_belief_p(alpha, beta):
    return _REF_TABLE(alpha, beta)


UNDECIDED = -1
NO_OBSERVATION = -1
_EMPTY = np.zeros(0, dtype=np.int64)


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


def ref_decide(state: BrainState, rows, now, cfg: RobotConfig) -> np.ndarray:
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


def ref_observe(state: BrainState, rows, obs, now, cfg: RobotConfig) -> np.ndarray:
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


def ref_integrate(state: BrainState, rows, ones, total, now, cfg: RobotConfig) -> np.ndarray:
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


def ref_soft_delta(alpha, beta, eta, k=2.0) -> np.ndarray:
    p = betainc(alpha, beta, 0.5)
    return _delta(p, beta_variance(alpha, beta), eta, k)


def ref_soft_probability(alpha, beta, obs, eta, k=2.0) -> np.ndarray:
    p = betainc(alpha, beta, 0.5)
    delta = _delta(p, beta_variance(alpha, beta), eta, k)
    return delta * (1.0 - p) + (1.0 - delta) * np.asarray(obs, dtype=np.float64)


def _delta(p, var, eta, k) -> np.ndarray:
    dist = np.abs(0.5 - p)
    shrink = np.exp(-eta * var)
    if k == 2.0:
        return shrink * (dist * dist)
    return shrink * dist ** k


def ref_make_message(state: BrainState, rows, obs, cfg: RobotConfig,
                     streams: Streams) -> np.ndarray:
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


def _idx(a, name: str) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype == bool:
        raise ValueError(f'{name} must be an index array, not a mask')
    return a.astype(np.int64, copy=False).reshape(-1)


def _is_unique(a: np.ndarray) -> bool:
    return a.size < 2 or np.unique(a).size == a.size



class RefRxQueue:

    def __init__(self, n: int, depth: int = 3):
        if depth < 1:
            raise ValueError(f'depth={depth} is out of range: must be >= 1')
        self.n = int(n)
        self.depth = int(depth)
        self._buf = np.zeros((self.n, self.depth), dtype=np.int8)
        self._head = np.zeros(self.n, dtype=np.int64)
        self.count = np.zeros(self.n, dtype=np.int64)
        self.n_pushed = np.zeros(self.n, dtype=np.int64)
        self.n_dropped = np.zeros(self.n, dtype=np.int64)
        self.n_popped = np.zeros(self.n, dtype=np.int64)

    def push(self, rows, values) -> np.ndarray:
        rows = _idx(rows, 'rows')
        values = np.asarray(values, dtype=np.int8).reshape(-1)
        if values.shape != rows.shape:
            raise ValueError(f'values has shape {values.shape}, rows {rows.shape}')
        if rows.size == 0:
            return np.zeros(0, dtype=bool)
        rank = np.zeros(rows.size, dtype=np.int64) if _is_unique(rows) else occurrence_rank(rows)
        slot = self.count[rows] + rank
        ok = slot < self.depth
        ro = rows[ok]
        self._buf[ro, (self._head[ro] + slot[ok]) % self.depth] = values[ok]
        np.add.at(self.count, ro, 1)
        np.add.at(self.n_pushed, rows, 1)
        dropped = ~ok
        if dropped.any():
            np.add.at(self.n_dropped, rows[dropped], 1)
        return dropped

    def pop(self, rows):
        rows = _idx(rows, 'rows')
        if not _is_unique(rows):
            raise ValueError('pop reads one message per row and cycle: rows must not repeat')
        got = self.count[rows] > 0
        values = np.zeros(rows.size, dtype=np.int8)
        r = rows[got]
        h = self._head[r]
        values[got] = self._buf[r, h]
        self._head[r] = (h + 1) % self.depth
        self.count[r] -= 1
        self.n_popped[r] += 1
        return got, values

    def clear(self, rows=None) -> None:
        rows = np.arange(self.n) if rows is None else _idx(rows, 'rows')
        self.count[rows] = 0
        self._head[rows] = 0


# -- tests -------------------------------------------------------------------------------------

def _cfg(strategy, theta_o=4, eta=1000.0, k=2.0, **decision):
    return RobotConfig(decision=DecisionParams(theta_o=theta_o, **decision),
                       strategy=StrategyParams(strategy=strategy, eta=eta, k=k))


CONFIGS = [
    _cfg('none'), _cfg('positive'), _cfg('soft'), _cfg('soft', eta=50.0, k=1.5),
    _cfg('soft', soft_revises=False), _cfg('positive', theta_o_counts_received=True),
    _cfg('soft', decide_on_own_sample_only=True, theta_o_counts_received=True),
    _cfg('none', alpha0=0.5, beta0=2.5), _cfg('soft', p_c=0.7, theta_o=2),
]


def _same_state(a: BrainState, b: BrainState):
    for f in dataclasses.fields(BrainState):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), err_msg=f.name)


@pytest.mark.parametrize('c', range(len(CONFIGS)))
def test_brain_kernels_equal_numpy_reference(c):
    cfg = CONFIGS[c]
    n = 300
    rng = np.random.default_rng(c)
    new, ref = BrainState.new(n, cfg.decision), BrainState.new(n, cfg.decision)
    s_new = Streams(spawn_generators(c, n), buffer=8)
    s_ref = Streams(spawn_generators(c, n), buffer=8)
    bias = rng.random(n)             # rows lean towards 0 or 1, so decisions and changes happen
    changes = 0
    for step in range(120):
        now = step * 0.5
        rows = np.flatnonzero(rng.random(n) < 0.3)
        obs = (rng.random(rows.size) < bias[rows]).astype(np.int8)
        a = brain.observe(new, rows, obs, now, cfg)
        b = ref_observe(ref, rows, obs, now, cfg)
        np.testing.assert_array_equal(a, b)
        changes += b.size
        m_new = brain.make_message(new, rows, obs, cfg, s_new)
        m_ref = ref_make_message(ref, rows, obs, cfg, s_ref)
        np.testing.assert_array_equal(m_new, m_ref)
        recv = np.flatnonzero(rng.random(n) < 0.5)
        total = rng.integers(0, 4, recv.size)
        ones = rng.binomial(total, bias[recv])
        times = now + rng.random(recv.size)
        a = brain.integrate(new, recv, ones, total, times, cfg)
        b = ref_integrate(ref, recv, ones, total, times, cfg)
        np.testing.assert_array_equal(a, b)
        changes += b.size
        _same_state(new, ref)
    rows = np.arange(n)
    np.testing.assert_array_equal(brain.decide(new, rows, 99.0, cfg),
                                  ref_decide(ref, rows, 99.0, cfg))
    _same_state(new, ref)
    assert changes > 20 and (ref.d_f >= 0).sum() > n // 4


def test_soft_helpers_equal_numpy_reference():
    rng = np.random.default_rng(5)
    a = rng.integers(1, 300, 2000).astype(float) + rng.random(2000)
    b = rng.integers(1, 300, 2000).astype(float)
    obs = rng.integers(0, 2, 2000)
    for eta, k in ((1000.0, 2.0), (3.0, 0.5), (0.0, 7.0)):
        np.testing.assert_allclose(brain.soft_delta(a, b, eta, k), ref_soft_delta(a, b, eta, k),
                                   rtol=1e-14, atol=1e-300)
        np.testing.assert_allclose(brain.soft_probability(a, b, obs, eta, k),
                                   ref_soft_probability(a, b, obs, eta, k), rtol=1e-14,
                                   atol=1e-300)


def test_belief_table_equals_numpy_reference():
    rng = np.random.default_rng(8)
    n = rng.integers(1, 300, 3000)
    a = rng.integers(1, n + 1)
    b = n + 1 - a
    new, old = IntegerBelief(n_max=200, n_start=8), RefIntegerBelief(n_max=200, n_start=8)
    # beyond n_max both fall back to betainc
    np.testing.assert_array_equal(new(a.astype(float), b.astype(float)),
                                  old(a.astype(float), b.astype(float)))
    assert new.n_built == old.n_built == 200


def test_rx_queue_kernels_equal_numpy_reference():
    rng = np.random.default_rng(3)
    n, depth = 40, 3
    new, old = RxQueue(n, depth), RefRxQueue(n, depth)
    for _ in range(300):
        rows = rng.integers(0, n, rng.integers(0, 30))
        vals = rng.integers(0, 2, rows.size)
        np.testing.assert_array_equal(new.push(rows, vals), old.push(rows, vals))
        pop = np.flatnonzero(rng.random(n) < 0.4)
        g1, v1 = new.pop(pop)
        g2, v2 = old.pop(pop)
        np.testing.assert_array_equal(g1, g2)
        np.testing.assert_array_equal(v1, v2)
    for name in ('count', 'n_pushed', 'n_dropped', 'n_popped', '_head', '_buf'):
        np.testing.assert_array_equal(getattr(new, name), getattr(old, name), err_msg=name)
    assert old.n_dropped.sum() > 0 and old.n_popped.sum() > 100
