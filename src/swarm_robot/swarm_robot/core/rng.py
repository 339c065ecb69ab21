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

# The seed layout of a trial, the project's only one: ``child_seed(seed, trial, KIND)`` for the
# trial-wide draws and ``child_seed(seed, trial, KIND, robot)`` for robot ``robot`` (0-based).
# The batch engine, the sim node and the robot nodes all use it, so a live robot replays a
# batch robot. Trial-wide: PATTERN (the vibrating tiles), POSES (start poses), MOTORS (motor
# offsets), CAMERA (the sim camera's noise). Per robot: WALK (the walk and the messages'
# draws), SENSOR (the sensor model's draws), RADIO (the broadcast's link model, one uniform
# per offered copy), TOF (ToF noise). Slot 4 is free (kept so the other slots, and so every
# seed's streams, stay as they are). PATTERN_AFTER (trial-wide): the tiles a changing surface
# switches on or off at its change time.
PATTERN, POSES, MOTORS, WALK, _FREE, SENSOR, RADIO, TOF, CAMERA = range(9)
PATTERN_AFTER = 9


def spawn_generators(seed: int | np.random.SeedSequence, n: int) -> list[np.random.Generator]:
    """Return ``n`` independent Generators, child ``i`` of ``SeedSequence(seed)``.

    A pure function of its arguments: a SeedSequence passed in is not advanced (its own
    ``spawn`` would be, so that a second call would give different children), so child ``i``
    is always the one with spawn key ``seed.spawn_key + (i,)``.
    """
    if isinstance(seed, np.random.SeedSequence):
        ss = np.random.SeedSequence(seed.entropy, spawn_key=seed.spawn_key,
                                    pool_size=seed.pool_size)
    else:
        ss = np.random.SeedSequence(seed)
    return [np.random.default_rng(child) for child in ss.spawn(n)]


def occurrence_rank(rows: np.ndarray) -> np.ndarray:
    """For each entry of ``rows``, how many equal entries come before it (0 for the first).

    ``occurrence_rank([4, 2, 4, 4])`` is ``[0, 0, 1, 2]``. Used to give repeated rows
    successive values in their order of appearance.
    """
    rows = np.asarray(rows).reshape(-1)
    if rows.size == 0:
        return np.zeros(0, dtype=np.int64)
    order = np.argsort(rows, kind='stable')
    srt = rows[order]
    pos = np.arange(rows.size)
    first = np.empty(rows.size, dtype=bool)
    first[0] = True
    np.not_equal(srt[1:], srt[:-1], out=first[1:])
    start = np.maximum.accumulate(np.where(first, pos, 0))
    rank = np.empty(rows.size, dtype=np.int64)
    rank[order] = pos - start
    return rank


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
        # scratch for the repeated-row check of ``uniform`` (see there)
        self._mark = np.zeros(self._n, dtype=np.int64)
        self._arange = np.arange(0)

    @classmethod
    def from_seed(cls, seed: int | np.random.SeedSequence, n: int,
                  buffer: int = DEFAULT_BUFFER) -> 'Streams':
        """Make ``n`` rows from ``spawn_generators(seed, n)``."""
        return cls(spawn_generators(seed, n), buffer)

    @property
    def n(self) -> int:
        """Number of rows."""
        return self._n

    def take(self, rows) -> 'Streams':
        """A Streams of only ``rows`` (in that order), continuing exactly where they were.

        The new object holds the same Generator objects for those rows and copies their
        buffered values and positions, so row i of the result hands out what row rows[i] of
        this one would have. Use one or the other afterwards, not both (they share Generators).
        """
        idx = self._index(rows)
        if idx.size > 1 and not self._unique(idx):
            raise ValueError('take: rows must not repeat')
        new = Streams.__new__(Streams)
        new._gens = [self._gens[i] for i in idx.tolist()]
        new._n = len(new._gens)
        new._size = self._size
        new._buf = self._buf[idx]
        new._pos = self._pos[idx]
        new._mark = np.zeros(new._n, dtype=np.int64)
        new._arange = np.arange(0)
        return new

    def _refill(self, rows: np.ndarray) -> None:
        # Rows whose buffer is spent get the next block of their own Generator. Values not
        # yet handed out are kept, so the sequence of a row never depends on when it refills.
        buf, pos, size, gens = self._buf, self._pos, self._size, self._gens
        for i in rows.tolist():
            k = int(pos[i])
            if k:
                left = size - k
                buf[i, :left] = buf[i, k:]
                gens[i].random(out=buf[i, left:])
                pos[i] = 0

    @property
    def buffer_size(self) -> int:
        """Uniforms buffered per row."""
        return self._size

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(buf, pos)`` for compiled kernels: row i's next value is ``buf[i, pos[i]]``.

        A kernel that takes a value advances ``pos[i]``; it must not run past the buffer, so
        call ``top_up`` first. The arrays are replaced when the buffer grows: fetch them
        again after ``top_up``.
        """
        return self._buf, self._pos

    def top_up(self, need: int, rows=None) -> None:
        """Make every row in ``rows`` (None = all) hold at least ``need`` unused values.

        Rows with fewer get their buffer refilled (unused values kept, so sequences do not
        change); the buffer grows when ``need`` exceeds its size.
        """
        need = int(need)
        if need > self._size:
            self._resize(max(need, 2 * self._size))
        if self._n == 0:
            return
        limit = self._size - need
        if rows is None:
            if int(self._pos.max()) <= limit:
                return
            short = np.flatnonzero(self._pos > limit)
        else:
            idx = self._index(rows)
            short = idx[self._pos[idx] > limit]
        if short.size:
            self._refill(short)

    def top_up_for(self, rows) -> np.ndarray:
        """``top_up`` so that each row can take one value per time it is listed in ``rows``.

        Returns ``rows`` as an int64 index array (what kernels take).
        """
        idx = self._index(rows)
        if not (idx.flags.c_contiguous and idx.flags.writeable):
            idx = np.array(idx, dtype=np.int64)
        if idx.size == 0:
            return idx
        need = 1 if idx.size == 1 or self._unique(idx) else int(np.bincount(idx).max())
        self.top_up(need, idx)
        return idx

    def _resize(self, size: int) -> None:
        old, pos = self._buf, self._pos
        new = np.empty((self._n, size))
        for i in range(self._n):
            left = self._size - int(pos[i])
            new[i, :left] = old[i, pos[i]:]
            self._gens[i].random(out=new[i, left:])
        self._buf = new
        self._size = size
        self._pos = np.zeros(self._n, dtype=np.int64)

    def uniform(self, rows: np.ndarray | None = None, assume_unique: bool = False) -> np.ndarray:
        """Next U[0, 1) of each row in ``rows`` (a bool mask or index array; None = all).

        Returns an array with one value per selected row, in the order of ``rows``. A row
        listed several times gets its next values in order of appearance (as that many
        calls would). ``assume_unique=True`` skips the check for repeated rows (the caller
        guarantees there are none; a repeat would then get the same value twice).
        """
        idx = self._index(rows)
        if idx.size == 0:
            return np.empty(0)
        if not assume_unique and idx.size > 1 and not self._unique(idx):
            return self._uniform_repeated(idx)
        pos = self._pos[idx]
        if pos.max() >= self._size:
            self._refill(idx[pos >= self._size])
            pos = self._pos[idx]
        out = self._buf[idx, pos]
        self._pos[idx] = pos + 1
        return out

    def _unique(self, idx: np.ndarray) -> bool:
        # Each row keeps the position of its last appearance in ``idx``; all rows are unique
        # exactly when every entry reads back its own position. O(len(idx)), no sort.
        k = idx.size
        if self._arange.size < k:
            self._arange = np.arange(max(k, 2 * self._arange.size))
        ar = self._arange[:k]
        self._mark[idx] = ar
        return bool((self._mark[idx] == ar).all())

    def _uniform_repeated(self, idx: np.ndarray) -> np.ndarray:
        rank = occurrence_rank(idx)
        out = np.empty(idx.size)
        for r in range(int(rank.max()) + 1):
            sel = rank == r
            out[sel] = self.uniform(idx[sel])
        return out

    def _index(self, rows: np.ndarray | None) -> np.ndarray:
        if rows is None:
            return np.arange(self._n)
        rows = np.asarray(rows)
        if rows.dtype == bool:
            if rows.shape != (self._n,):
                raise ValueError(f'mask of shape {rows.shape} does not fit {self._n} rows')
            return np.flatnonzero(rows)
        return rows.astype(np.int64, copy=False).reshape(-1)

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
