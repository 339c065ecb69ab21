"""Vibration detector: accelerometer magnitude, first-order high-pass, RMS, threshold.

Per sample window (0.5 s at 350 Hz = 175 samples): a_i = |(a_x, a_y, a_z)|;
a^_i = alpha_1 a^_{i-1} + alpha_2 a_i + alpha_3 a_{i-1} with a^_{-1} = 0 and a_{-1} = a_0 (each
window starts afresh, so a constant input gives exactly 0 when alpha_2 = -alpha_3);
E = sqrt(mean(a^_i^2)); O = 1 if E > theta_E else 0.

The filter runs through ``scipy.signal.lfilter`` with its state carried between chunks, and the
sum of squares is accumulated strictly left to right, so ``StreamingDetector`` fed with chunks
of any size returns bit for bit what ``rms_energy`` returns for the whole window.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.signal import lfilter

from .params import SensingParams


def magnitude(ax, ay, az) -> np.ndarray:
    """a = sqrt(ax^2 + ay^2 + az^2), elementwise."""
    ax = np.asarray(ax, dtype=np.float64)
    ay = np.asarray(ay, dtype=np.float64)
    az = np.asarray(az, dtype=np.float64)
    return np.sqrt(ax * ax + ay * ay + az * az)


def _ba(a1: float, a2: float, a3: float):
    return np.array([a2, a3]), np.array([1.0, -a1])


def _filter(x: np.ndarray, b, a, zi: np.ndarray):
    """lfilter over the last axis of 2-D ``x`` from state ``zi`` (shape (rows, 1))."""
    return lfilter(b, a, x, axis=-1, zi=zi)


def highpass(a, a1: float = 0.20, a2: float = 0.60, a3: float = -0.60) -> np.ndarray:
    """a^_i = a1 a^_{i-1} + a2 a_i + a3 a_{i-1} over the last axis; a^_{-1} = 0, a_{-1} = a_0."""
    x = np.asarray(a, dtype=np.float64)
    if x.shape[-1] == 0:
        return x.copy()
    shape = x.shape
    x2 = x.reshape(-1, shape[-1])
    b, den = _ba(a1, a2, a3)
    # Direct form II transposed: y_0 = b0 x_0 + z_0 with z_0 = b1 x_{-1} - den1 y_{-1} = a3 x_0
    y, _ = _filter(x2, b, den, a3 * x2[:, :1])
    return y.reshape(shape)


def _sumsq_sequential(y: np.ndarray, start: np.ndarray | None = None) -> np.ndarray:
    """sum of y^2 over the last axis, added strictly left to right (after ``start``)."""
    sq = y * y
    if start is not None:
        sq[:, 0] += start
    return np.add.accumulate(sq, axis=-1)[:, -1]


def rms_energy(a_mag, sensing: SensingParams | None = None) -> np.ndarray:
    """E = RMS of the high-passed window, over the last axis (the whole axis is one window)."""
    s = SensingParams() if sensing is None else sensing
    x = np.asarray(a_mag, dtype=np.float64)
    shape = x.shape
    if shape[-1] == 0:
        raise ValueError('rms_energy needs at least one sample')
    x2 = x.reshape(-1, shape[-1])
    y = highpass(x2, s.hp_a1, s.hp_a2, s.hp_a3)
    return np.sqrt(_sumsq_sequential(y) / shape[-1]).reshape(shape[:-1])


def observation(energy, theta_e: float) -> np.ndarray:
    """O = 1 if E > theta_E else 0 (int8)."""
    return (np.asarray(energy) > theta_e).astype(np.int8)


class WindowResult(NamedTuple):
    """Windows completed by one ``feed``: row and energy of each, in completion order."""

    rows: np.ndarray
    energy: np.ndarray


class StreamingDetector:
    """Windows of ``sensing.window_n`` samples per row, fed in chunks of any size.

    Each row fills one window after another; ``reset(rows)`` drops a partial window (e.g. to
    align the window with the start of a sampling pause). ``feed`` returns the windows that
    completed; ``last_energy``/``n_windows`` keep the latest per row.
    """

    def __init__(self, n: int, sensing: SensingParams | None = None):
        self.sensing = SensingParams() if sensing is None else sensing
        self.n = int(n)
        self.window_n = self.sensing.window_n
        self._b, self._a = _ba(self.sensing.hp_a1, self.sensing.hp_a2, self.sensing.hp_a3)
        self.count = np.zeros(self.n, dtype=np.int64)      # samples in the current window
        self._zi = np.zeros((self.n, 1))                   # lfilter state
        self._sumsq = np.zeros(self.n)                     # left-to-right sum of a^2
        self.last_energy = np.full(self.n, np.nan)
        self.n_windows = np.zeros(self.n, dtype=np.int64)

    def reset(self, rows=None) -> None:
        """Discard the partial windows of ``rows`` (None = all)."""
        rows = slice(None) if rows is None else np.asarray(rows)
        self.count[rows] = 0
        self._sumsq[rows] = 0.0
        self._zi[rows] = 0.0

    def feed(self, rows, samples) -> WindowResult:
        """Add ``samples`` (shape (len(rows), m): magnitudes a_i, oldest first) to ``rows``."""
        rows = np.asarray(rows)
        rows = np.flatnonzero(rows) if rows.dtype == bool else rows.astype(np.int64).reshape(-1)
        x = np.asarray(samples, dtype=np.float64)
        if x.ndim == 1 and rows.size == 1:
            x = x[None, :]
        if x.ndim != 2 or x.shape[0] != rows.size:
            raise ValueError(f'samples has shape {x.shape}, expected ({rows.size}, m)')
        if rows.size > 1 and np.unique(rows).size != rows.size:
            raise ValueError('feed: rows must not repeat (concatenate their samples)')
        done_rows: list[np.ndarray] = []
        done_e: list[np.ndarray] = []
        done_at: list[np.ndarray] = []
        # Rows at the same position in their window split the chunk at the same offsets:
        # process each such group vectorised.
        counts = self.count[rows]
        for c in np.unique(counts):
            sel = counts == c
            self._feed_group(rows[sel], x[sel], int(c), done_rows, done_e, done_at)
        if not done_rows:
            e = np.zeros(0)
            return WindowResult(np.zeros(0, dtype=np.int64), e)
        r = np.concatenate(done_rows)
        en = np.concatenate(done_e)
        order = np.lexsort((r, np.concatenate(done_at)))
        return WindowResult(r[order], en[order])

    def _feed_group(self, rows, x, c, done_rows, done_e, done_at) -> None:
        w = self.window_n
        m = x.shape[1]
        pos = 0
        while pos < m:
            take = min(w - c, m - pos)
            seg = x[:, pos:pos + take]
            if c == 0:
                zi = self._sumsq_reset(rows, seg)
            else:
                zi = self._zi[rows]
            y, zf = lfilter(self._b, self._a, seg, axis=-1, zi=zi)
            self._sumsq[rows] = _sumsq_sequential(y, self._sumsq[rows])
            self._zi[rows] = zf
            c += take
            pos += take
            if c == w:
                e = np.sqrt(self._sumsq[rows] / w)
                self.last_energy[rows] = e
                self.n_windows[rows] += 1
                done_rows.append(rows.copy())
                done_e.append(e)
                done_at.append(np.full(rows.size, pos))
                self._sumsq[rows] = 0.0
                c = 0
        self.count[rows] = c

    def _sumsq_reset(self, rows, seg) -> np.ndarray:
        # A new window: a^_{-1} = 0, a_{-1} = a_0, i.e. lfilter state a3 * a_0.
        self._sumsq[rows] = 0.0
        return self.sensing.hp_a3 * seg[:, :1]
