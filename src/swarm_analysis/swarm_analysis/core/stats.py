"""Summaries and bootstrap confidence intervals of experiment outcomes.

- ``describe(x)``: mean, median, std (ddof = 1), p90 (linear interpolation), n.
- ``bootstrap_ci(x, stat, rng)``: percentile bootstrap interval of ``stat`` over resamples of
  ``x`` (rows resampled with replacement; ``x`` may be (n,) or (n, k) for paired columns).
- ``pct_change_ci(a, b, rng)``: 100 (mean(b) - mean(a)) / mean(a) with a *paired* bootstrap
  (the same resampled trial indices for a and b, because both ran on the same seeds), and the
  difference mean(b) - mean(a) with its interval.

The resampling is vectorised (one index matrix of ``n_boot x n`` from the Generator handed in),
so a seed reproduces the interval exactly. Percentile intervals: for a mean over n >= 30 the
coverage of a nominal 95 % interval is close to 95 % (test_stats.py measures it on normal and
exponential samples).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

DEFAULT_N_BOOT = 10000


def describe(x) -> dict:
    """mean, median, std (sample, ddof 1), p90 and n of the finite values of ``x``."""
    v = np.asarray(x, dtype=float)
    v = v[np.isfinite(v)]
    n = int(v.size)
    if n == 0:
        return {'mean': math.nan, 'median': math.nan, 'std': math.nan, 'p90': math.nan, 'n': 0}
    return {'mean': float(v.mean()), 'median': float(np.median(v)),
            'std': float(v.std(ddof=1)) if n > 1 else 0.0,
            'p90': float(np.percentile(v, 90.0)), 'n': n}


def _check_level(level: float) -> None:
    if not (0.0 < level < 1.0):
        raise ValueError(f'level={level} is out of range: must be in (0, 1)')


def _indices(n: int, n_boot: int, rng: np.random.Generator) -> np.ndarray:
    if n_boot < 10:
        raise ValueError(f'n_boot={n_boot} is out of range: must be >= 10')
    return rng.integers(0, n, size=(n_boot, n))


def bootstrap_ci(x, rng: np.random.Generator, stat: Callable | None = None,
                 n_boot: int = DEFAULT_N_BOOT, level: float = 0.95) -> tuple:
    """Percentile bootstrap interval ``(lo, hi)`` of ``stat`` (default: the mean).

    ``stat(sample, axis)`` must reduce over ``axis``: it gets the resamples as an array
    ``(n_boot, n, ...)`` and axis=1. NaN if ``x`` has fewer than 2 rows.
    """
    _check_level(level)
    v = np.asarray(x, dtype=float)
    if v.shape[0] < 2:
        return (math.nan, math.nan)
    stat = np.mean if stat is None else stat
    idx = _indices(v.shape[0], n_boot, rng)
    boots = stat(v[idx], axis=1)
    a = (1.0 - level) / 2.0
    lo, hi = np.quantile(boots, [a, 1.0 - a], axis=0)
    return (float(lo), float(hi)) if np.ndim(lo) == 0 else (lo, hi)


def pct_change_ci(a, b, rng: np.random.Generator, n_boot: int = DEFAULT_N_BOOT,
                  level: float = 0.95) -> dict:
    """Relative and absolute change of the mean from ``a`` to ``b`` (paired samples).

    Returns ``pct`` = 100 (mean(b) - mean(a)) / mean(a) with ``pct_ci``, and ``diff`` =
    mean(b) - mean(a) with ``diff_ci`` (percentile intervals of one paired bootstrap), and n.
    """
    _check_level(level)
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(f'a and b must be paired 1-D samples of one length, got {a.shape} '
                         f'and {b.shape}')
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    n = int(a.size)
    ma, mb = (float(a.mean()), float(b.mean())) if n else (math.nan, math.nan)
    pct = 100.0 * (mb - ma) / ma if n and ma != 0.0 else math.nan
    out = {'pct': pct, 'pct_ci': [math.nan, math.nan], 'diff': mb - ma,
           'diff_ci': [math.nan, math.nan], 'mean_a': ma, 'mean_b': mb, 'n': n,
           'level': level}
    if n < 2:
        return out
    idx = _indices(n, n_boot, rng)
    ba = a[idx].mean(axis=1)
    bb = b[idx].mean(axis=1)
    q = [(1.0 - level) / 2.0, 1.0 - (1.0 - level) / 2.0]
    with np.errstate(divide='ignore', invalid='ignore'):
        rel = 100.0 * (bb - ba) / ba
    if np.all(np.isfinite(rel)):
        out['pct_ci'] = [float(v) for v in np.quantile(rel, q)]
    out['diff_ci'] = [float(v) for v in np.quantile(bb - ba, q)]
    return out


def stat_rng(seed: int, *tags: int) -> np.random.Generator:
    """The Generator of a bootstrap: ``SeedSequence(seed, spawn_key=(1000, *tags))``.

    Kept apart from the simulation's child seeds (whose first path component is the trial).
    """
    return np.random.default_rng(np.random.SeedSequence(int(seed),
                                                        spawn_key=(10**9, *map(int, tags))))
