"""Tests of texture.stats: Wilson score intervals and the grouped bootstrap interval.

Expected values come from formulas worked out by hand or from the score equation that defines
the interval; never from texture.stats itself.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from texture.errors import ParameterError
from texture.stats import grouped_bootstrap_interval, wilson_interval

Z95 = 1.959963984540054  # two-sided 95 % quantile of the standard normal, 1.959964
Z99 = 2.5758293035489


# --- wilson_interval ---------------------------------------------------------------------------


def test_wilson_interval_no_errors_in_ten():
    # p = 0: centre = half = (z^2 / 2n) / (1 + z^2 / n), so low = 0 and high = z^2 / (n + z^2).
    low, high = wilson_interval(0, 10)
    assert low == pytest.approx(0.0, abs=1e-15)
    assert high == pytest.approx(Z95**2 / (10 + Z95**2), rel=1e-6)
    assert high == pytest.approx(0.277532, abs=1e-6)


def test_wilson_interval_all_errors_in_ten():
    low, high = wilson_interval(10, 10)
    assert low == pytest.approx(10 / (10 + Z95**2), rel=1e-6)
    assert high == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize("n", [7, 10])
def test_wilson_interval_ends_are_exact_for_no_and_all_errors(n):
    # With no errors p_hat = 0 and the lower end is exactly 0 (likewise 1 for all errors):
    # the interval must hold the observed rate.
    assert wilson_interval(0, n)[0] == 0.0
    assert wilson_interval(n, n)[1] == 1.0


def test_wilson_interval_half_is_symmetric_around_one_half():
    # p = 1/2: centre 1/2, half = z sqrt(1/40 + z^2/400) / (1 + z^2/10) = 0.263406 by hand.
    low, high = wilson_interval(5, 10)
    assert low + high == pytest.approx(1.0, abs=1e-12)
    half = Z95 * math.sqrt(1 / 40 + Z95**2 / 400) / (1 + Z95**2 / 10)
    assert high - 0.5 == pytest.approx(half, rel=1e-6)
    assert (low, high) == pytest.approx((0.236594, 0.763406), abs=1e-6)


def test_wilson_interval_99_percent_is_wider():
    low95, high95 = wilson_interval(3, 20, 0.95)
    low99, high99 = wilson_interval(3, 20, 0.99)
    assert low99 < low95 < 3 / 20 < high95 < high99
    # The upper end solves n (p_hat - p)^2 = z^2 p (1 - p) with z = 2.5758293.
    assert 20 * (0.15 - high99) ** 2 == pytest.approx(Z99**2 * high99 * (1 - high99), rel=1e-6)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 2000).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))))
def test_wilson_interval_ends_solve_the_score_equation(k_n):
    k, n = k_n
    p_hat = k / n
    low, high = wilson_interval(k, n)
    # (the ends at p_hat = 0 or 1 are exact only to rounding, see the test above)
    assert 0.0 <= low <= p_hat + 1e-15
    assert p_hat - 1e-15 <= high <= 1.0
    # Wilson's interval is {p : n (p_hat - p)^2 <= z^2 p (1 - p)}; its ends are the roots.
    for end in (low, high):
        assert n * (p_hat - end) ** 2 == pytest.approx(Z95**2 * end * (1 - end), abs=1e-9)
    # Counting successes instead of errors mirrors the interval.
    low_m, high_m = wilson_interval(n - k, n)
    assert (low_m, high_m) == pytest.approx((1 - high, 1 - low), abs=1e-12)


@pytest.mark.parametrize("n", [0, -3])
def test_wilson_interval_rejects_no_trials(n):
    with pytest.raises(ValueError) as info:
        wilson_interval(0, n)
    assert str(n) in str(info.value), "the message should name the bad number of trials"


@pytest.mark.parametrize("k", [-1, 11])
def test_wilson_interval_rejects_k_outside_0_to_n(k):
    with pytest.raises(ParameterError, match=rf"k = {k} must lie between 0 and n = 10"):
        wilson_interval(k, 10)


@pytest.mark.parametrize("confidence", [0.0, 1.0, 1.5])
def test_wilson_interval_rejects_a_confidence_outside_0_to_1(confidence):
    with pytest.raises(ParameterError, match=rf"confidence = {confidence} must lie strictly"):
        wilson_interval(3, 10, confidence)


# --- grouped_bootstrap_interval ----------------------------------------------------------------


def test_grouped_bootstrap_of_groups_with_equal_rates_is_that_rate():
    # Every group has 1 wrong sample of 4: any resampling of whole groups gives 1/4 exactly.
    groups = np.repeat(np.arange(6), 4)
    y = (groups >= 3).astype(int)
    wrong = np.tile([True, False, False, False], 6)
    assert grouped_bootstrap_interval(wrong, y, groups, 0.95, 0) == (0.25, 0.25)


def test_grouped_bootstrap_resamples_whole_groups_within_each_class():
    # Class 0: groups of 2 with 0 and 2 wrong; class 1: two groups with none wrong. Each draw
    # takes 2 groups of class 0 (0, 1 or 2 wrong groups) and 2 of class 1, so the error over
    # 8 samples is 0, 2/8 or 4/8, and nothing in between.
    groups = np.repeat(np.arange(4), 2)
    y = np.array([0, 0, 0, 0, 1, 1, 1, 1])
    wrong = np.array([False, False, True, True, False, False, False, False])
    low, high = grouped_bootstrap_interval(wrong, y, groups, 0.95, 7)
    assert (low, high) == (0.0, 0.5)
    assert grouped_bootstrap_interval(wrong, y, groups, 0.95, 7) == (low, high)  # seeded
