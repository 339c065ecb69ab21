"""Belief p = I_0.5(alpha, beta), variance and fill estimate against closed forms."""

from fractions import Fraction
from math import comb

import numpy as np
import pytest
from scipy.special import betainc

from swarm_robot.core.belief import (
    belief_p,
    beta_variance,
    fill_estimate,
    integer_belief_p,
    IntegerBelief,
)


def binomial_tail(a: int, b: int) -> float:
    """I_0.5(a, b) for integers: sum_{j=a}^{a+b-1} C(a+b-1, j) / 2^(a+b-1), exactly."""
    n = a + b - 1
    c = comb(n, a)
    total = c
    for j in range(a, n):                  # C(n, j + 1) = C(n, j) (n - j) / (j + 1), exact
        c = c * (n - j) // (j + 1)
        total += c
    return float(Fraction(total, 2 ** n))


@pytest.mark.parametrize('a', [1, 2, 3, 5, 8, 13, 21, 40])
@pytest.mark.parametrize('b', [1, 2, 3, 4, 7, 11, 25, 40])
def test_p_equals_binomial_tail_small(a, b):
    assert belief_p(a, b) == pytest.approx(binomial_tail(a, b), rel=1e-12, abs=1e-300)


@pytest.mark.parametrize('a,b', [(86, 1), (1, 86), (300, 280), (280, 300), (1000, 1010),
                                 (47, 53), (120, 87), (2000, 1900)])
def test_p_equals_binomial_tail_large(a, b):
    # the counts a robot reaches in a 1200 s trial (own samples plus messages)
    assert belief_p(a, b) == pytest.approx(binomial_tail(a, b), rel=1e-10, abs=1e-300)


def test_p_vectorised_matches_elementwise():
    a = np.array([[1, 2, 3], [10, 20, 30]])
    b = np.array([[3, 2, 1], [30, 20, 10]])
    expected = np.array([[binomial_tail(x, y) for x, y in zip(ra, rb)] for ra, rb in zip(a, b)])
    np.testing.assert_allclose(belief_p(a, b), expected, rtol=1e-12)


@pytest.mark.parametrize('a', [1.0, 2.0, 7.5, 85.0, 100.25, 1000.0, 3001.0])
def test_p_symmetric_is_one_half(a):
    assert belief_p(a, a) == pytest.approx(0.5, abs=1e-12)


def test_p_closed_forms_for_alpha_or_beta_one():
    # Beta(1, b): P(f < 1/2) = 1 - (1/2)^b; Beta(a, 1): P(f < 1/2) = (1/2)^a
    for k in (1, 2, 5, 10, 30):
        assert belief_p(1, k) == pytest.approx(1 - 0.5 ** k, rel=1e-14)
        assert belief_p(k, 1) == pytest.approx(0.5 ** k, rel=1e-12)


def test_p_orientation_more_ones_means_low_p():
    # more vibrating observations (alpha) -> f likely above 1/2 -> p small
    assert belief_p(30, 10) < 0.05 < 0.95 < belief_p(10, 30)


def test_variance_closed_form():
    # Beta(2, 3): 2*3 / (5^2 * 6) = 0.04; Beta(1, 1): uniform, 1/12
    assert beta_variance(2, 3) == pytest.approx(0.04, rel=1e-15)
    assert beta_variance(1, 1) == pytest.approx(1 / 12, rel=1e-15)
    assert beta_variance(3, 1) == pytest.approx(3 / 80, rel=1e-15)
    np.testing.assert_allclose(beta_variance(np.array([2.0, 10.0]), np.array([3.0, 5.0])),
                               [0.04, 50 / (225 * 16)], rtol=1e-15)


def test_fill_estimate():
    assert fill_estimate(12, 14) == pytest.approx(12 / 26)
    np.testing.assert_allclose(fill_estimate([1, 3], [1, 1]), [0.5, 0.75])


def test_integer_table_equals_binomial_tail():
    """The brain's table of binomial tails: every n up to a growth step, then random (a, b)."""
    table = IntegerBelief(n_max=3000, n_start=16)
    for n in range(1, 40):                      # crosses several growth steps
        for a in range(1, n + 1):
            b = n + 1 - a
            assert table(np.array([a]), np.array([b]))[0] == pytest.approx(
                binomial_tail(a, b), rel=1e-15, abs=1e-300), (a, b)
    rng = np.random.default_rng(3)
    n = rng.integers(1, 2900, 200)
    a = rng.integers(1, n + 1)
    b = n + 1 - a
    got = table(a.astype(float), b.astype(float))
    exact = np.array([binomial_tail(int(x), int(y)) for x, y in zip(a, b)])
    np.testing.assert_allclose(got, exact, rtol=1e-15, atol=1e-300)
    # and close to scipy's betainc (which is itself only good to ~1e-13 here)
    np.testing.assert_allclose(got, betainc(a, b, 0.5), rtol=1e-11, atol=1e-300)
    # the table matches element by element whatever else is in the call
    np.testing.assert_array_equal(got[:5], table(a[:5], b[:5]))


def test_integer_table_falls_back_beyond_n_max():
    table = IntegerBelief(n_max=50, n_start=10)
    a = np.array([3, 40, 60, 200])
    b = np.array([5, 11, 70, 180])
    exact = [binomial_tail(int(x), int(y)) for x, y in zip(a, b)]
    np.testing.assert_allclose(table(a, b), exact, rtol=1e-12)
    assert table.n_built == 50
    assert integer_belief_p(np.array([7.0]), np.array([7.0]))[0] == pytest.approx(0.5)
