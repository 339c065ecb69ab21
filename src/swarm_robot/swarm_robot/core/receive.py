"""Receiving messages: duplicate filter by per-sender sequence number, bounded FIFO, counting.

- ``SeqFilter``: a message whose (sender, sequence number) a receiver has already accepted is a
  duplicate: counted, not used. Out-of-order delivery inside a sliding window is accepted;
  a message older than the window is rejected as stale (it cannot be told from a duplicate).
  With ``max_ahead``, a message further ahead of the newest accepted one than that is rejected
  as a jump (one forged number, say 2^32 - 1, would otherwise make every later real message
  stale; sequence numbers start at 1, so a sender's first message is judged against 0);
  ``resync_after`` such messages in a row, each at most ``window`` after the one
  before, re-anchor the sender there (it really went on while nothing of it arrived). Nothing
  re-anchors a sender backwards, so replayed old messages stay stale.
- ``RxQueue``: receive policy ``fifo3``: a bounded queue per row (the nRF24 RX FIFO holds 3
  packets); a message arriving at a full queue is dropped and counted; the robot reads one
  message per cycle with ``pop``.
- ``count_messages``: the per-row (ones, total) that ``brain.integrate`` takes.
"""

from __future__ import annotations

import numpy as np

from . import kernels
from .jit import arg
from .rng import occurrence_rank


def _idx(a, name: str) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype == bool:
        raise ValueError(f'{name} must be an index array, not a mask')
    return a.astype(np.int64, copy=False).reshape(-1)


def _is_unique(a: np.ndarray) -> bool:
    return a.size < 2 or np.unique(a).size == a.size


def count_messages(rows, values, n: int | None = None):
    """Sum messages per receiving row: returns (unique rows, ones, total), rows sorted."""
    rows = _idx(rows, 'rows')
    values = np.asarray(values, dtype=np.int64).reshape(-1)
    if values.shape != rows.shape:
        raise ValueError(f'values has shape {values.shape}, rows {rows.shape}')
    if rows.size == 0:
        e = np.zeros(0, dtype=np.int64)
        return e, e.copy(), e.copy()
    uniq, inv = np.unique(rows, return_inverse=True)
    total = np.bincount(inv, minlength=uniq.size)
    ones = np.bincount(inv, weights=values, minlength=uniq.size).astype(np.int64)
    if n is not None and uniq[-1] >= n:
        raise ValueError(f'row {uniq[-1]} is out of range for {n} rows')
    return uniq, ones, total


class SeqFilter:
    """Per-(receiver, sender) duplicate filter on sequence numbers.

    Args:
        n_receivers: rows that receive.
        n_senders: sender ids are 0 .. n_senders - 1.
        window: how far back (in sequence numbers) out-of-order messages are still accepted,
            1..64.
        modulus: if the protocol's sequence number wraps (e.g. 256 for one byte), its modulus;
            distances are then taken modulo it (serial-number arithmetic). ``window`` must be
            at most modulus / 2. None: sequence numbers are unbounded integers.
        max_ahead: the furthest a message may be ahead of a sender's newest accepted one
            (>= 1); None: any distance.
        resync_after: how many consecutive jumps (see above) re-anchor a sender, >= 2.

    Attributes ``n_accepted``, ``n_duplicates``, ``n_stale``, ``n_jumps`` and ``n_resyncs``
    count per receiver.
    """

    def __init__(self, n_receivers: int, n_senders: int, window: int = 64,
                 modulus: int | None = None, max_ahead: int | None = None,
                 resync_after: int = 3):
        if n_receivers < 0 or n_senders < 1:
            raise ValueError(f'n_receivers={n_receivers}, n_senders={n_senders}: must be '
                             '>= 0 and >= 1')
        if not 1 <= window <= 64:
            raise ValueError(f'window={window} is out of range: must be in [1, 64]')
        if modulus is not None and not (modulus >= 2 and window <= modulus // 2):
            raise ValueError(f'modulus={modulus} is out of range: must be >= 2 * window '
                             f'(window={window})')
        if max_ahead is not None and not (max_ahead >= 1 and (
                modulus is None or max_ahead < modulus // 2)):
            raise ValueError(f'max_ahead={max_ahead} is out of range: must be >= 1 (and below '
                             f'modulus / 2 = {None if modulus is None else modulus // 2})')
        if resync_after < 2:
            raise ValueError(f'resync_after={resync_after} is out of range: must be >= 2')
        self.max_ahead = None if max_ahead is None else int(max_ahead)
        self.resync_after = int(resync_after)
        self.n_receivers = int(n_receivers)
        self.n_senders = int(n_senders)
        self.window = int(window)
        self.modulus = None if modulus is None else int(modulus)
        self._last = np.zeros((n_receivers, n_senders), dtype=np.int64)
        self._bits = np.zeros((n_receivers, n_senders), dtype=np.uint64)
        self._seen = np.zeros((n_receivers, n_senders), dtype=bool)
        self.n_accepted = np.zeros(n_receivers, dtype=np.int64)
        self.n_duplicates = np.zeros(n_receivers, dtype=np.int64)
        self.n_stale = np.zeros(n_receivers, dtype=np.int64)
        self.n_jumps = np.zeros(n_receivers, dtype=np.int64)
        self.n_resyncs = np.zeros(n_receivers, dtype=np.int64)
        self._cand = np.zeros((n_receivers, n_senders), dtype=np.int64)    # last jump's seq
        self._cand_n = np.zeros((n_receivers, n_senders), dtype=np.int64)  # jumps in a row

    def newest(self, receiver: int, sender: int) -> int | None:
        """The newest sequence number accepted from ``sender`` at ``receiver`` (None: none)."""
        return int(self._last[receiver, sender]) if self._seen[receiver, sender] else None

    def accept(self, receiver_rows, sender_ids, seqs) -> np.ndarray:
        """True for each message to use; duplicates and stale messages give False.

        Messages are taken in the order given; the same (receiver, sender) may appear several
        times in one call (a second copy of a sequence number in the same call is a duplicate).
        """
        r = _idx(receiver_rows, 'receiver_rows')
        s = _idx(sender_ids, 'sender_ids')
        q = _idx(seqs, 'seqs')
        if not (r.shape == s.shape == q.shape):
            raise ValueError('receiver_rows, sender_ids and seqs must have the same length')
        if r.size == 0:
            return np.zeros(0, dtype=bool)
        if s.min() < 0 or s.max() >= self.n_senders:
            raise ValueError(f'sender id out of range [0, {self.n_senders - 1}]')
        if r.min() < 0 or r.max() >= self.n_receivers:
            raise ValueError(f'receiver row out of range [0, {self.n_receivers - 1}]')
        if self.modulus is not None:
            q = q % self.modulus
        key = r * self.n_senders + s
        if _is_unique(key):
            return self._accept_unique(r, s, q)
        rank = occurrence_rank(key)
        out = np.empty(r.size, dtype=bool)
        for level in range(int(rank.max()) + 1):
            sel = rank == level
            out[sel] = self._accept_unique(r[sel], s[sel], q[sel])
        return out

    def _accept_unique(self, r, s, q) -> np.ndarray:
        seen = self._seen[r, s]
        last = self._last[r, s]
        bits = self._bits[r, s]
        d = q - last                       # > 0: newer than any accepted so far
        if self.modulus is not None:
            m = self.modulus
            d = (d + m // 2) % m - m // 2
        newer = ~seen | (d > 0)
        if self.max_ahead is not None:
            # unbounded seqs start at 1: a sender's first message is judged against 0
            ahead = d if self.modulus is not None else np.where(seen, d, q)
            far = (seen | (self.modulus is None)) & (ahead > self.max_ahead)
            cand, cand_n = self._cand[r, s], self._cand_n[r, s]
            dc = q - cand
            if self.modulus is not None:
                dc = (dc + m // 2) % m - m // 2
            run = far & (cand_n > 0) & (dc > 0) & (dc <= self.window)
            cand_n = np.where(far, np.where(run, cand_n + 1, 1), 0)
            resync = far & (cand_n >= self.resync_after)
            jump = far & ~resync
            self._cand[r, s] = np.where(far, q, cand)
            self._cand_n[r, s] = np.where(resync, 0, cand_n)
            seen = seen & ~resync            # a resync starts the sender afresh at q
            newer = (newer & ~jump) | resync
        else:
            jump = resync = np.zeros(r.size, dtype=bool)
        back = np.where(newer | jump, 0, -d)   # how far behind the newest accepted
        in_window = back < self.window
        bit = np.left_shift(np.uint64(1), np.minimum(back, 63).astype(np.uint64))
        old_seen = (bits & bit) != 0
        dup = ~newer & ~jump & in_window & old_seen
        stale = ~newer & ~in_window & ~jump
        ok = ~dup & ~stale & ~jump
        # update the newest and the bitmap of the rows that accepted something
        shift = np.where(seen, d, 64)
        big = shift >= 64
        shifted = np.left_shift(bits, np.minimum(np.maximum(shift, 0), 63).astype(np.uint64))
        new_bits = np.where(newer, np.where(big, np.uint64(1), shifted | np.uint64(1)),
                            bits | np.where(ok, bit, np.uint64(0)))
        keep = ~jump                       # a jump leaves the sender's state as it was
        self._bits[r, s] = np.where(keep, new_bits, bits)
        self._last[r, s] = np.where(newer, q, last)
        self._seen[r, s] = self._seen[r, s] | keep
        np.add.at(self.n_accepted, r[ok], 1)
        if dup.any():
            np.add.at(self.n_duplicates, r[dup], 1)
        if stale.any():
            np.add.at(self.n_stale, r[stale], 1)
        if jump.any():
            np.add.at(self.n_jumps, r[jump], 1)
        if resync.any():
            np.add.at(self.n_resyncs, r[resync], 1)
        return ok


class RxQueue:
    """Bounded FIFO of received message values per row (receive policy fifo3).

    ``push`` appends in order and drops what does not fit (counted in ``n_dropped``); ``pop``
    takes the oldest message of each given row. Both run the compiled ``kernels.queue_push`` /
    ``queue_pop``, which the batch engine calls per row too.
    """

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

    def arrays(self) -> tuple:
        """``(buf, head, count, n_pushed, n_dropped, n_popped)`` for the compiled kernels."""
        return self._buf, self._head, self.count, self.n_pushed, self.n_dropped, self.n_popped

    def _check(self, rows: np.ndarray) -> None:
        if rows.size and (rows.min() < 0 or rows.max() >= self.n):
            raise IndexError(f'rows out of range [0, {self.n - 1}]')

    def push(self, rows, values) -> np.ndarray:
        """Append ``values[i]`` to the queue of ``rows[i]`` in order; return the dropped mask.

        A row may appear several times: its messages queue in order of appearance.
        """
        rows = arg(_idx(rows, 'rows'))
        values = arg(np.asarray(values, dtype=np.int8).reshape(-1))
        if values.shape != rows.shape:
            raise ValueError(f'values has shape {values.shape}, rows {rows.shape}')
        dropped = np.zeros(rows.size, dtype=bool)
        if rows.size == 0:
            return dropped
        self._check(rows)
        kernels.queue_push_rows(rows, values, self.depth, self.arrays(), dropped)
        return dropped

    def pop(self, rows):
        """Take the oldest message of each row (rows must not repeat).

        Returns ``(got, values)``: ``got`` (bool) is False for an empty queue, where ``values``
        holds 0.
        """
        rows = arg(_idx(rows, 'rows'))
        if not _is_unique(rows):
            raise ValueError('pop reads one message per row and cycle: rows must not repeat')
        self._check(rows)
        got = np.zeros(rows.size, dtype=bool)
        values = np.zeros(rows.size, dtype=np.int8)
        kernels.queue_pop_rows(rows, self.depth, self.arrays(), got, values)
        return got, values

    def clear(self, rows=None) -> None:
        """Empty the queues of ``rows`` (None = all)."""
        rows = np.arange(self.n) if rows is None else _idx(rows, 'rows')
        self.count[rows] = 0
        self._head[rows] = 0
