"""The statistics of `regenlab_core.stats` are scipy's, to 1e-9, on random data; the figures
one value cannot give are None, not errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as scipy_stats

from regenlab_core.stats import describe, describe_columns, linear_trend, welch, welch_columns

REL = 1e-9
CASES = 300


def close(ours: float | None, theirs: float) -> bool:
    assert ours is not None
    return math.isclose(ours, float(theirs), rel_tol=REL, abs_tol=1e-300)


def _sample(rng: np.random.Generator, smallest: int = 2) -> np.ndarray:
    """Values of a random group: random size, location and spread."""
    return rng.normal(rng.normal(0.0, 5.0), rng.uniform(0.01, 4.0), int(rng.integers(smallest, 60)))


def test_describe_is_numpys_mean_and_sd_and_scipys_t_interval() -> None:
    rng = np.random.default_rng(20261217)
    for _ in range(CASES):
        values = _sample(rng)
        ours = describe(values)
        interval = scipy_stats.ttest_1samp(values, 0.0).confidence_interval(0.95)
        assert ours.n == values.size
        assert close(ours.mean, np.mean(values)) and close(ours.sd, np.std(values, ddof=1))
        assert ours.ci95 is not None
        assert close(ours.ci95[0], interval.low) and close(ours.ci95[1], interval.high)


def test_welch_is_scipys_ttest_ind_with_unequal_variances() -> None:
    rng = np.random.default_rng(17)
    for _ in range(CASES):
        a, b = _sample(rng), _sample(rng)
        ours = welch(a, b)
        theirs = scipy_stats.ttest_ind(b, a, equal_var=False)
        interval = theirs.confidence_interval(0.95)
        assert (ours.n_a, ours.n_b) == (a.size, b.size)
        assert close(ours.mean_a, np.mean(a)) and close(ours.mean_b, np.mean(b))
        assert close(ours.mean_diff, np.mean(b) - np.mean(a))
        assert close(ours.p, theirs.pvalue) and close(ours.dof, theirs.df)
        assert ours.ci95 is not None
        assert close(ours.ci95[0], interval.low) and close(ours.ci95[1], interval.high)


def test_a_small_p_value_keeps_its_relative_precision() -> None:
    a = np.linspace(0.0, 1.0, 40)
    b = a + 3.0
    ours, theirs = welch(a, b), scipy_stats.ttest_ind(b, a, equal_var=False)
    assert theirs.pvalue < 1e-30 and close(ours.p, theirs.pvalue)


def test_the_column_forms_equal_the_one_group_forms_column_by_column() -> None:
    rng = np.random.default_rng(5)
    table_a, table_b = rng.normal(size=(30, 6)), rng.normal(1.0, 2.0, size=(25, 6))
    table_a[rng.random(table_a.shape) < 0.2] = np.nan  # undefined values (efficiencies) are left out per column
    table_b[:, 5] = np.nan
    described, tested = describe_columns(table_a), welch_columns(table_a, table_b)
    for j in range(6):
        column = table_a[:, j][np.isfinite(table_a[:, j])]
        assert described.n[j] == column.size and close(float(described.mean[j]), column.mean())
        assert close(float(described.sd[j]), column.std(ddof=1))
        one = welch(table_a[:, j], table_b[:, j])
        assert (tested.n_a[j], tested.n_b[j]) == (one.n_a, one.n_b)
        if j < 5:
            theirs = scipy_stats.ttest_ind(table_b[:, j], column, equal_var=False)
            assert close(float(tested.p[j]), theirs.pvalue) and one.p == float(tested.p[j])
    assert tested.n_b[5] == 0 and math.isnan(tested.p[5]) and math.isnan(tested.mean_diff[5])


def test_one_value_gives_n_1_and_no_sd_or_interval() -> None:
    one = describe([2.5])
    assert (one.n, one.mean, one.sd, one.ci95) == (1, 2.5, None, None)
    assert describe([]) == describe([math.nan]) == type(one)(n=0, mean=None, sd=None, ci95=None)
    difference = welch([2.5], [1.0, 2.0, 4.0])
    assert (difference.n_a, difference.n_b, difference.mean_a, difference.mean_diff) == (1, 3, 2.5, pytest.approx(-0.1666666666666667))
    assert (difference.ci95, difference.p, difference.dof) == (None, None, None)
    assert welch([], [1.0]).mean_diff is None


def test_groups_without_spread_have_no_test() -> None:
    flat = welch([1.0, 1.0, 1.0], [2.0, 2.0])
    assert (flat.mean_diff, flat.p, flat.ci95) == (1.0, None, None)
    assert describe([3.0, 3.0]).ci95 == (3.0, 3.0)


def test_linear_trend_is_scipys_linregress_with_a_t_interval_of_the_slope() -> None:
    rng = np.random.default_rng(99)
    for _ in range(CASES):
        n = int(rng.integers(3, 80))
        x = rng.uniform(0.6, 1.6, n)
        y = rng.normal(-2.0, 1.0) * x + rng.normal(0.0, 3.0) + rng.normal(0.0, rng.uniform(0.01, 1.0), n)
        ours, theirs = linear_trend(x, y), scipy_stats.linregress(x, y)
        half = scipy_stats.t.ppf(0.975, n - 2) * theirs.stderr
        assert ours.n == n and close(ours.slope, theirs.slope) and close(ours.intercept, theirs.intercept)
        assert close(ours.slope_se, theirs.stderr)
        assert ours.slope_ci95 is not None
        assert close(ours.slope_ci95[0], theirs.slope - half) and close(ours.slope_ci95[1], theirs.slope + half)


def test_linear_trend_leaves_out_missing_points_and_degenerate_lines() -> None:
    x, y = np.array([0.8, 1.0, np.nan, 1.2]), np.array([1.0, np.nan, 5.0, 2.0])
    two = linear_trend(x, y)
    assert (two.n, two.slope, two.slope_ci95) == (2, pytest.approx(2.5), None)
    assert linear_trend([1.0, 1.0, 1.0], [1.0, 2.0, 3.0]).slope is None  # one speed: no line
    assert linear_trend([1.0], [1.0]).slope is None
    exact = linear_trend([0.0, 1.0, 2.0], [1.0, 3.0, 5.0])
    assert (exact.slope, exact.intercept, exact.slope_ci95) == (pytest.approx(2.0), pytest.approx(1.0),
                                                                (pytest.approx(2.0), pytest.approx(2.0)))
