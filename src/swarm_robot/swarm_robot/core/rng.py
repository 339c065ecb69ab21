"""Per-robot random streams that vectorise.

Every random draw in the project comes from a ``numpy.random.Generator``. A batch of
``trials x robots`` cannot call one Generator per robot per step and stay fast, and one shared
Generator would make a robot's draws depend on which other robots share its batch. ``Streams``
keeps one Generator per row (a robot, or a trial's world), pre-draws a buffer of U[0, 1) doubles
from it, and hands out the next value(s) of any subset of rows with array indexing. Row ``i``
therefore sees exactly the sequence ``Generator_i.random()`` would give, whatever else is in the
batch: a single robot in a node (one row) and the same robot inside a batch of thousands draw the
same numbers.

All non-uniform variates are made from these uniforms by inverse transform, so they too are
per-row reproducible.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

DEFAULT_BUFFER = 256


def spawn_generators(seed: int | np.random.SeedSequence, n: int) -> list[np.random.Generator]:
    """Return ``n`` independent Generators, child ``i`` of ``SeedSequence(seed)``."""
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return [np.random.default_rng(child) for child in ss.spawn(n)]


def child_seed(seed: int, *path: int) -> np.random.SeedSequence:
    """Return the SeedSequence at ``path`` below ``seed``, independent of any batch layout.

    ``child_seed(s, j)`` equals ``SeedSequence(s).spawn(j + 1)[j]``; deeper paths nest. Trial
    ``j`` of seed ``s`` is ``child_seed(s, j)`` wherever it runs.
    """
    return np.random.SeedSequence(seed, spawn_key=tuple(int(p) for p in path))


class Streams:
    """Buffered per-row uniform streams.

    Args:
        generators: one Generator per row; the object keeps and advances them.
        buffer: how many uniforms to pre-draw per row at a time.
    """

    def __init__(self, generators: Sequence[np.random.Generator], buffer: int = DEFAULT_BUFFER):
        if buffer < 1:
            raise ValueError(f'buffer={buffer} is not allowed: it must be >= 1')
        self._gens = list(generators)
        self._n = len(self._gens)
        self._size = int(buffer)
        self._buf = np.empty((self._n, self._size))
        for i, g in enumerate(self._gens):
            self._buf[i] = g.random(self._size)
        self._pos = np.zeros(self._n, dtype=np.int64)

    @classmethod
    def from_seed(cls, seed: int | np.random.SeedSequence, n: int,
                  buffer: int = DEFAULT_BUFFER) -> 'Streams':
        """Make ``n`` rows from ``spawn_generators(seed, n)``."""
        return cls(spawn_generators(seed, n), buffer)

    @property
    def n(self) -> int:
        """Number of rows."""
        return self._n

    def _refill(self, rows: np.ndarray) -> None:
        # Rows whose buffer is spent get the next block of their own Generator. Values not
        # yet handed out are kept, so the sequence of a row never depends on when it refills.
        for i in rows:
            left = self._buf[i, self._pos[i]:].copy()
            fresh = self._gens[i].random(self._size - left.size)
            self._buf[i, :left.size] = left
            self._buf[i, left.size:] = fresh
            self._pos[i] = 0

    def uniform(self, rows: np.ndarray | None = None) -> np.ndarray:
        """Next U[0, 1) of each row in ``rows`` (a bool mask or index array; None = all).

        Returns an array with one value per selected row, in row order.
        """
        idx = self._index(rows)
        if idx.size == 0:
            return np.empty(0)
        spent = idx[self._pos[idx] >= self._size]
        if spent.size:
            self._refill(spent)
        out = self._buf[idx, self._pos[idx]]
        self._pos[idx] += 1
        return out

    def _index(self, rows: np.ndarray | None) -> np.ndarray:
        if rows is None:
            return np.arange(self._n)
        rows = np.asarray(rows)
        if rows.dtype == bool:
            if rows.shape != (self._n,):
                raise ValueError(f'mask of shape {rows.shape} does not fit {self._n} rows')
            return np.flatnonzero(rows)
        return rows.astype(np.int64, copy=False)

    # Derived variates, all by inverse transform of ``uniform``.

    def uniform_range(self, low, high, rows=None) -> np.ndarray:
        """U[low, high) per selected row; low/high broadcast against the selection."""
        return low + (np.asarray(high) - low) * self.uniform(rows)

    def bernoulli(self, prob, rows=None) -> np.ndarray:
        """1 with probability ``prob`` (per selected row), else 0, as int8."""
        return (self.uniform(rows) < prob).astype(np.int8)

    def cauchy(self, loc, scale, rows=None) -> np.ndarray:
        """Cauchy(loc, scale) per selected row."""
        return loc + scale * np.tan(np.pi * (self.uniform(rows) - 0.5))
