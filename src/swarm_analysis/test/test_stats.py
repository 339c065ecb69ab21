"""Tests of swarm_analysis.core.stats: summaries and bootstrap intervals."""

import math

import numpy as np
import pytest

from swarm_analysis.core import stats


def test_describe_hand_computed():
    d = stats.describe([1.0, 2.0, 3.0, 4.0, 10.0, np.nan])
    assert d['n'] == 5
    assert d['mean'] == pytest.approx(4.0)
    assert d['median'] == pytest.approx(3.0)
    # sample std: sqrt((9 + 4 + 1 + 0 + 36) / 4)
    assert d['std'] == pytest.approx(math.sqrt(12.5))
    # linear p90: position 0.9 * 4 = 3.6 between 4 and 10
    assert d['p90'] == pytest.approx(4.0 + 0.6 * 6.0)
    assert math.isnan(stats.describe([])['mean'])


def _coverage(sampler, true_value, reps, n, seed):
    rng = np.random.default_rng(seed)
    hits = 0
    for _ in range(reps):
        lo, hi = stats.bootstrap_ci(sampler(rng, n), rng, n_boot=1000)
        hits += lo <= true_value <= hi
    return hits / reps


def test_bootstrap_ci_coverage_normal():
    # nominal 95 %; 400 replications give a binomial SE of 1.1 %: accept [0.91, 0.98]
    cov = _coverage(lambda r, n: r.normal(5.0, 2.0, n), 5.0, reps=400, n=40, seed=11)
    assert 0.91 <= cov <= 0.98, cov


def test_bootstrap_ci_coverage_exponential():
    # skewed law: percentile intervals under-cover a little at n = 60; accept [0.89, 0.975]
    cov = _coverage(lambda r, n: r.exponential(3.0, n), 3.0, reps=400, n=60, seed=12)
    assert 0.89 <= cov <= 0.975, cov


def test_pct_change_exact_and_paired():
    rng = np.random.default_rng(0)
    a = rng.uniform(100, 400, 50)
    ch = stats.pct_change_ci(a, 0.8 * a, stats.stat_rng(1))
    assert ch['pct'] == pytest.approx(-20.0)
    # b is exactly 0.8 a in every resample: the paired interval is a point
    assert ch['pct_ci'] == pytest.approx([-20.0, -20.0])
    assert ch['diff'] == pytest.approx(-0.2 * a.mean())
    assert ch['n'] == 50


def test_pct_change_ci_coverage():
    # b = 0.8 a + noise; true relative change of the means -20 %; nominal 95 %
    rng = np.random.default_rng(5)
    hits, reps = 0, 300
    for _ in range(reps):
        a = rng.normal(100.0, 10.0, 50)
        b = 0.8 * a + rng.normal(0.0, 5.0, 50)
        true = 100.0 * (0.8 * 100.0 - 100.0) / 100.0
        # the population value of the ratio of means is -20; sampling noise of mean(a) too
        lo, hi = stats.pct_change_ci(a, b, rng, n_boot=1000)['pct_ci']
        hits += lo <= true <= hi
    assert 0.90 <= hits / reps <= 0.985, hits / reps


def test_same_seed_same_interval_and_validation():
    x = np.arange(30.0)
    ci = stats.bootstrap_ci(x, stats.stat_rng(3, 1))
    assert ci == stats.bootstrap_ci(x, stats.stat_rng(3, 1))
    assert ci != stats.bootstrap_ci(x, stats.stat_rng(3, 2))
    with pytest.raises(ValueError, match='level=1.5 is out of range'):
        stats.bootstrap_ci(x, stats.stat_rng(0), level=1.5)
    with pytest.raises(ValueError, match='paired'):
        stats.pct_change_ci([1, 2], [1, 2, 3], stats.stat_rng(0))
    assert all(math.isnan(v) for v in stats.bootstrap_ci([1.0], stats.stat_rng(0)))
