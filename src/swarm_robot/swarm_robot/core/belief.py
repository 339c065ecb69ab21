"""The Beta model of the fill ratio: belief, variance, posterior-mean estimate.

Pure functions over numpy arrays (or scalars), broadcasting like ufuncs.
"""

from __future__ import annotations

import numpy as np
from scipy.special import betainc

from . import kernels
from .jit import arg


def belief_p(alpha, beta) -> np.ndarray:
    """Belief p = P(f < 1/2) for f ~ Beta(alpha, beta): the regularized I_0.5(alpha, beta).

    p near 1 means "most tiles do not vibrate" (decision 0), near 0 "most vibrate" (1).
    """
    return betainc(alpha, beta, 0.5)


def beta_variance(alpha, beta) -> np.ndarray:
    """Gamma = Var(Beta(alpha, beta)) = alpha beta / ((alpha + beta)^2 (alpha + beta + 1))."""
    a, b = np.broadcast_arrays(np.asarray(alpha, dtype=np.float64),
                               np.asarray(beta, dtype=np.float64))
    out = np.empty(a.shape)
    kernels.beta_var_rows(arg(a.reshape(-1)), arg(b.reshape(-1)), out.reshape(-1))
    return out


def fill_estimate(alpha, beta) -> np.ndarray:
    """Posterior-mean fill ratio alpha / (alpha + beta)."""
    alpha = np.asarray(alpha, dtype=np.float64)
    return alpha / (alpha + np.asarray(beta, dtype=np.float64))


class IntegerBelief:
    """I_0.5(a, b) for integer a, b >= 1 from a table: the brain's fast, exact belief.

    For integers, I_0.5(a, b) = P(Bin(n, 1/2) >= a) with n = a + b - 1. The tails
    T[n][k] = P(Bin(n, 1/2) >= k) follow the exact recurrence T[n][k] = (T[n-1][k] +
    T[n-1][k-1]) / 2, which only adds positive numbers and halves: run in extended precision
    (np.longdouble) its relative error stays below n * 1.1e-19, so the stored doubles are the
    correctly rounded tails to about an ulp (scipy's betainc is off by up to ~1e-13 here). Only
    the upper half (k > n/2: values <= 1/2, full relative precision) is stored; the lower half
    is 1 - T[n][n+1-k] by symmetry. The table grows on demand up to ``n_max``; larger n fall
    back to betainc. Memory: n^2 / 4 doubles (12.5 MB at n = 2500, about the counts of a
    5-robot, 1200 s trial; 33.5 MB at n_max = 4096). The lookup is the compiled
    ``kernels.belief``, the very function the brain and the batch engine use.
    """

    def __init__(self, n_max: int = 4096, n_start: int = 256):
        self.n_max = int(n_max)
        self._row = np.ones(1, dtype=np.longdouble)    # level 0: P(X >= 0) = 1
        self._n = 0                                     # levels 0 .. _n are stored
        self._flat = np.zeros(0)
        self._base = np.zeros(1, dtype=np.int64)        # _flat index of T[n][k] = base[n] + k
        self._grow(n_start)

    @property
    def n_built(self) -> int:
        """Largest n = a + b - 1 answered from the table so far."""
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

    def ensure(self, n: int) -> None:
        """Build the table up to ``min(n, n_max)`` (so every n up to there is looked up)."""
        if n > self._n:
            self._grow(int(n))

    def arrays(self) -> tuple:
        """``(flat, base, n_built)`` for the compiled belief (``kernels.belief``): T[n][k] is
        ``flat[base[n] + k]`` for k > n / 2. Fetch again after ``ensure``."""
        return self._flat, self._base, self._n

    def __call__(self, alpha, beta) -> np.ndarray:
        """I_0.5(alpha, beta) for arrays of integer-valued alpha, beta >= 1."""
        a = np.asarray(alpha, dtype=np.float64)
        b = np.asarray(beta, dtype=np.float64)
        a, b = np.broadcast_arrays(a, b)
        shape = a.shape
        a = arg(a.reshape(-1))
        b = arg(b.reshape(-1))
        if a.size:
            self.ensure(int((a + b).max()) - 1)
        out = np.empty(a.size)
        kernels.belief_rows(a, b, _INTEGER_P, self.arrays(), out)
        return out.reshape(shape)


_INTEGER_P = np.zeros(kernels.N_PARAMS)
_INTEGER_P[kernels.P_INTEGER_PRIOR] = 1.0
_INTEGER_BELIEF: IntegerBelief | None = None


def integer_table() -> IntegerBelief:
    """The process-wide table (built lazily; the brain and the batch engine share it)."""
    global _INTEGER_BELIEF
    if _INTEGER_BELIEF is None:
        _INTEGER_BELIEF = IntegerBelief()
    return _INTEGER_BELIEF


def integer_belief_p(alpha, beta) -> np.ndarray:
    """I_0.5(alpha, beta) for integer-valued alpha, beta >= 1, from the shared table."""
    return integer_table()(alpha, beta)
