"""Statistics of stride groups: pure numpy/scipy functions, no I/O.

- `describe`: n, mean, sample standard deviation (ddof = 1) and the 95 % confidence
  interval of the mean (Student's t with n − 1 degrees of freedom);
- `welch`: the difference of two groups' means, b − a, its 95 % confidence interval and the
  two-sided p-value of Welch's unequal-variance t-test (Welch–Satterthwaite degrees of
  freedom), the numbers of ``scipy.stats.ttest_ind(b, a, equal_var=False)``;
- `linear_trend`: the least-squares line y = intercept + slope·x with the 95 % confidence
  interval of its slope (t with n − 2 degrees of freedom), the numbers of
  ``scipy.stats.linregress``.

Each has a column form (`describe_columns`, `welch_columns`, `trend_columns`) that works on a (value, field)
table at once: the columns are the fields, NaN marks a value a stride does not have (an
undefined efficiency) and is left out of its column only.  A figure the data cannot give is
None (NaN in the column forms), never an error: the SD and every interval of fewer than two
values, the p-value and interval of a difference whose standard error is zero, a slope of
fewer than two distinct x, the slope's interval below three points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import special as _special

__all__ = ["CONFIDENCE", "Description", "Difference", "Trend", "describe", "describe_columns", "linear_trend",
           "trend_columns", "welch", "welch_columns"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

CONFIDENCE = 0.95  #: level of every interval
_TAIL = 0.5 + CONFIDENCE / 2.0  #: the t quantile of a two-sided interval


def _t_quantile(dof: FloatArray) -> FloatArray:
    """t_{0.975}(dof), NaN where dof is not positive (or NaN).  `scipy.special.stdtrit` is what
    `scipy.stats.t.ppf` evaluates, without the distribution object's per-call overhead."""
    dof = np.asarray(dof, dtype=np.float64)
    safe = np.where(dof > 0, dof, 1.0)
    return np.where(dof > 0, _special.stdtrit(safe, _TAIL), np.nan)


def _two_sided_p(t: FloatArray, dof: FloatArray) -> FloatArray:
    """2·P(T_dof > |t|), with `scipy.special.stdtr` (what `scipy.stats.t.sf` evaluates)."""
    return 2.0 * _special.stdtr(dof, -np.abs(t))


def _none(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def _interval(low: float, high: float) -> tuple[float, float] | None:
    return (float(low), float(high)) if np.isfinite(low) and np.isfinite(high) else None


# --- one group --------------------------------------------------------------------------


@dataclass(frozen=True)
class DescriptionColumns:
    """`describe_columns` of a table: one entry per column."""

    n: IntArray  #: finite values per column
    mean: FloatArray  #: NaN without values
    sd: FloatArray  #: sample SD (ddof = 1); NaN below two values
    ci_low: FloatArray  #: 95 % interval of the mean; NaN below two values
    ci_high: FloatArray


def describe_columns(table: npt.ArrayLike) -> DescriptionColumns:
    """n, mean, SD (ddof = 1) and the 95 % t-interval of the mean of every column of a
    (value, column) table, NaN values left out of their column."""
    values = np.asarray(table, dtype=np.float64)
    if values.ndim != 2:
        raise ValueError(f"describe_columns needs a (value, column) table, got shape {values.shape}")
    finite = np.isfinite(values)
    n = finite.sum(axis=0).astype(np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(finite, values, 0.0).sum(axis=0) / n
        squares = (np.where(finite, values - mean, 0.0) ** 2).sum(axis=0)
        sd = np.where(n > 1, np.sqrt(squares / np.maximum(n - 1, 1)), np.nan)
        half = _t_quantile(n - 1.0) * sd / np.sqrt(n)
    mean = np.where(n > 0, mean, np.nan)
    return DescriptionColumns(n=n, mean=mean, sd=sd, ci_low=mean - half, ci_high=mean + half)


@dataclass(frozen=True)
class Description:
    """One group of values: n, mean, sample SD and the 95 % interval of the mean."""

    n: int
    mean: float | None
    sd: float | None  #: None below two values
    ci95: tuple[float, float] | None  #: None below two values


def describe(values: npt.ArrayLike) -> Description:
    """`describe_columns` of one column of values (NaN values left out)."""
    column = describe_columns(np.asarray(values, dtype=np.float64).reshape(-1, 1))
    return Description(n=int(column.n[0]), mean=_none(column.mean[0]), sd=_none(column.sd[0]),
                       ci95=_interval(column.ci_low[0], column.ci_high[0]))


# --- two groups -------------------------------------------------------------------------


@dataclass(frozen=True)
class DifferenceColumns:
    """`welch_columns` of two tables with the same columns: one entry per column."""

    n_a: IntArray
    n_b: IntArray
    mean_a: FloatArray
    mean_b: FloatArray
    mean_diff: FloatArray  #: mean_b − mean_a; NaN where a group has no value
    ci_low: FloatArray  #: 95 % interval of mean_diff; NaN where the test is undefined
    ci_high: FloatArray
    p: FloatArray  #: two-sided Welch p-value; NaN where the test is undefined
    dof: FloatArray  #: Welch–Satterthwaite degrees of freedom


def welch_columns(table_a: npt.ArrayLike, table_b: npt.ArrayLike) -> DifferenceColumns:
    """Welch's t-test of every column of table b against the same column of table a.

    With s² the sample variances and v = s²/n: se = √(v_a + v_b), t = (mean_b − mean_a)/se,
    dof = (v_a + v_b)² / (v_a²/(n_a − 1) + v_b²/(n_b − 1)), p = 2·P(T_dof > |t|) and the
    interval mean_diff ± t_0.975(dof)·se.  Defined where both groups have two values or more
    and se > 0."""
    a, b = describe_columns(table_a), describe_columns(table_b)
    if a.n.shape != b.n.shape:
        raise ValueError(f"the tables have {a.n.shape[0]} and {b.n.shape[0]} columns")
    with np.errstate(invalid="ignore", divide="ignore"):
        v_a, v_b = a.sd**2 / a.n, b.sd**2 / b.n
        se = np.sqrt(v_a + v_b)
        defined = (a.n > 1) & (b.n > 1) & (se > 0)
        dof = np.where(defined, (v_a + v_b) ** 2 / (v_a**2 / (a.n - 1) + v_b**2 / (b.n - 1)), np.nan)
        diff = b.mean - a.mean
        t = np.where(defined, diff / se, np.nan)
        safe_dof = np.where(defined, dof, 1.0)
        p = np.where(defined, _two_sided_p(np.where(defined, t, 0.0), safe_dof), np.nan)
        half = np.where(defined, _t_quantile(dof) * se, np.nan)
    return DifferenceColumns(n_a=a.n, n_b=b.n, mean_a=a.mean, mean_b=b.mean, mean_diff=diff, ci_low=diff - half,
                             ci_high=diff + half, p=np.minimum(p, 1.0), dof=dof)


@dataclass(frozen=True)
class Difference:
    """Group b against group a: the means, mean_b − mean_a with its 95 % interval, and the
    two-sided p-value of Welch's t-test (None where the test is undefined)."""

    n_a: int
    n_b: int
    mean_a: float | None
    mean_b: float | None
    mean_diff: float | None
    ci95: tuple[float, float] | None
    p: float | None
    dof: float | None


def welch(a: npt.ArrayLike, b: npt.ArrayLike) -> Difference:
    """`welch_columns` of one column of values per group (NaN values left out)."""
    column = welch_columns(np.asarray(a, dtype=np.float64).reshape(-1, 1),
                           np.asarray(b, dtype=np.float64).reshape(-1, 1))
    return Difference(n_a=int(column.n_a[0]), n_b=int(column.n_b[0]), mean_a=_none(column.mean_a[0]),
                      mean_b=_none(column.mean_b[0]), mean_diff=_none(column.mean_diff[0]),
                      ci95=_interval(column.ci_low[0], column.ci_high[0]), p=_none(column.p[0]),
                      dof=_none(column.dof[0]))


# --- trend lines ------------------------------------------------------------------------


@dataclass(frozen=True)
class TrendColumns:
    """`trend_columns` of a table: one line per column (NaN where undefined)."""

    n: IntArray
    slope: FloatArray  #: NaN below two distinct x
    intercept: FloatArray
    slope_se: FloatArray  #: NaN below three points
    slope_ci_low: FloatArray
    slope_ci_high: FloatArray


def trend_columns(x: npt.ArrayLike, table: npt.ArrayLike) -> TrendColumns:
    """The least-squares line of every column of a (point, column) table against x, each over
    the points where both x and the column are finite.

    slope = Sxy/Sxx, intercept = ȳ − slope·x̄ with Sxx = Σ(x − x̄)², Sxy = Σ(x − x̄)(y − ȳ);
    se(slope) = √(RSS/(n − 2)/Sxx) with RSS the residual sum of squares, and the interval
    slope ± t_0.975(n − 2)·se(slope)."""
    xs = np.asarray(x, dtype=np.float64).ravel()
    ys = np.asarray(table, dtype=np.float64)
    if ys.ndim != 2 or ys.shape[0] != xs.shape[0]:
        raise ValueError(f"x has {xs.shape[0]} values, the table shape {ys.shape}")
    keep = np.isfinite(ys) & np.isfinite(xs)[:, None]
    n = keep.sum(axis=0).astype(np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        x_mean = np.where(keep, xs[:, None], 0.0).sum(axis=0) / n
        y_mean = np.where(keep, ys, 0.0).sum(axis=0) / n
        dx = np.where(keep, xs[:, None] - x_mean, 0.0)
        dy = np.where(keep, ys - y_mean, 0.0)
        sxx = (dx * dx).sum(axis=0)
        defined = (n > 1) & (sxx > 0)
        slope = np.where(defined, (dx * dy).sum(axis=0) / sxx, np.nan)
        intercept = y_mean - slope * x_mean
        residuals = np.where(keep, ys - (intercept + slope * xs[:, None]), 0.0)
        rss = (residuals * residuals).sum(axis=0)
        se = np.where(defined & (n > 2), np.sqrt(rss / np.maximum(n - 2, 1) / sxx), np.nan)
        half = _t_quantile(n - 2.0) * se
    return TrendColumns(n=n, slope=slope, intercept=np.where(defined, intercept, np.nan), slope_se=se,
                        slope_ci_low=slope - half, slope_ci_high=slope + half)


@dataclass(frozen=True)
class Trend:
    """Least-squares line y = intercept + slope·x over n points, with the slope's standard
    error and 95 % interval (units: y's per x's, y's)."""

    n: int
    slope: float | None  #: None below two distinct x
    intercept: float | None
    slope_se: float | None  #: None below three points
    slope_ci95: tuple[float, float] | None


def linear_trend(x: npt.ArrayLike, y: npt.ArrayLike) -> Trend:
    """`trend_columns` of one column of points (where both x and y are finite)."""
    xs, ys = np.asarray(x, dtype=np.float64).ravel(), np.asarray(y, dtype=np.float64).ravel()
    if xs.shape != ys.shape:
        raise ValueError(f"x has {xs.shape[0]} values, y {ys.shape[0]}")
    line = trend_columns(xs, ys.reshape(-1, 1))
    return Trend(n=int(line.n[0]), slope=_none(line.slope[0]), intercept=_none(line.intercept[0]),
                 slope_se=_none(line.slope_se[0]), slope_ci95=_interval(line.slope_ci_low[0], line.slope_ci_high[0]))
