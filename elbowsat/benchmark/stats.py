"""The statistics of the report: geometric means and IQMs with bootstrap intervals, quantiles, paired comparisons.

All of them are on per-task ratios to the reference (> 0), and every bootstrap draws its resamples
from ``numpy.random.default_rng(seed)`` with the benchmark's seed, so the report is reproducible.

- The geometric mean's 95 % interval is scipy.stats.bootstrap's BCa interval of the mean of the
  logs, exponentiated.
- The IQM (interquartile mean, scipy.stats.trim_mean(x, 0.25), as rliable [ASC21] uses it)
  has scipy's percentile interval.
- A paired comparison of a against b on the same tasks k gives the paired geometric-mean ratio
  exp(mean_k(ln a_k − ln b_k)) with the percentile interval of the paired log differences (so the
  interval of b against a is exactly its inverse), the probability of improvement P(a_k < b_k)
  (a tie counts half; rliable's definition for one run per task) with its percentile interval, and
  the two-sided Wilcoxon signed-rank p of the paired log differences (scipy.stats.wilcoxon: exact
  without ties up to 50 tasks, a full permutation test with ties up to 13, else the normal
  approximation). That test cannot give a p below :func:`smallest_p` = 2/2ⁿ with n tasks.

An interval needs 3 values at least, and is a point where every value is the same.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from elbowsat.exceptions import BenchmarkError

__all__ = [
    "CONFIDENCE",
    "RESAMPLES",
    "Estimate",
    "PairedComparison",
    "compare_paired",
    "geometric_mean_ci",
    "iqm_ci",
    "paired_log_ratios",
    "paired_ratio_interval",
    "quantiles",
    "smallest_p",
    "wilcoxon_p",
]

#: The confidence level of every interval.
CONFIDENCE = 0.95
#: Bootstrap resamples: a tail probability is resolved to 1/RESAMPLES at best.
RESAMPLES = 2000
#: Fewest values that get an interval.
MIN_VALUES = 3


@dataclass(frozen=True)
class Estimate:
    """A statistic of n values and its bootstrap interval.

    Attributes:
        value: The statistic (a geometric mean or an IQM of ratios, dimensionless).
        low: Lower end of the 95 % interval, or None with fewer than 3 values.
        high: Upper end, or None likewise.
        n: Number of values.
    """

    value: float
    low: float | None
    high: float | None
    n: int


@dataclass(frozen=True)
class PairedComparison:
    """Controller a against controller b on the same n tasks (lower ratios are better).

    Attributes:
        ratio: Paired geometric-mean ratio exp(mean(ln a_k − ln b_k)); below 1 where a is better.
        ratio_low: Lower end of its 95 % percentile bootstrap interval over the tasks, or None.
        ratio_high: Upper end, or None.
        improvement: Probability of improvement P(a_k < b_k), ties counting half.
        improvement_low: Lower end of its 95 % percentile bootstrap interval, or None.
        improvement_high: Upper end, or None.
        p_value: Two-sided Wilcoxon signed-rank p of the paired log ratios, or None when every
            pair is tied or there are fewer than 2 pairs.
        n: Number of pairs.
    """

    ratio: float
    ratio_low: float | None
    ratio_high: float | None
    improvement: float
    improvement_low: float | None
    improvement_high: float | None
    p_value: float | None
    n: int


def _check(values: ArrayLike) -> np.ndarray:
    x = np.asarray(values, dtype=float)
    if x.ndim != 1 or not np.all(np.isfinite(x) & (x > 0)):
        raise BenchmarkError("the ratios must be finite and positive, shape (n,)")
    return x


def smallest_p(n: int) -> float:
    """The smallest two-sided p of the exact Wilcoxon signed-rank test on n pairs: 2/2ⁿ (1 for n < 1)."""
    return min(1.0, 2.0 / 2.0**n) if n >= 1 else 1.0


def _bootstrap(
    values: np.ndarray,
    statistic: Callable[..., np.ndarray],
    *,
    seed: int,
    confidence: float,
    method: str = "percentile",
) -> tuple[float, float] | None:
    """scipy.stats.bootstrap's interval of ``statistic`` over ``values``, shape (n,); None if undefined.

    Fewer than 3 values have no interval; values that are all the same have the point interval.
    """
    from scipy import stats

    if values.size < MIN_VALUES:
        return None
    if np.ptp(values) == 0:
        point = float(statistic(values, axis=-1))
        return point, point
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a degenerate resample warns; its interval is then NaN
        result = stats.bootstrap(
            (values,),
            statistic,
            n_resamples=RESAMPLES,
            confidence_level=confidence,
            method=method,
            rng=np.random.default_rng(seed),
        )
    low, high = (float(end) for end in result.confidence_interval)
    return (low, high) if math.isfinite(low) and math.isfinite(high) else None


def _iqm(x: np.ndarray, axis: int = -1) -> np.ndarray:
    from scipy import stats

    return np.asarray(stats.trim_mean(x, 0.25, axis=axis))


def _estimate(
    values: ArrayLike, statistic: Callable[..., np.ndarray], *, logs: bool, method: str, seed: int, confidence: float
) -> Estimate:
    """``statistic`` of the ratios (of their logs, exponentiated back, with ``logs``) and its interval.

    Values without spread have no interval (not a point), as fewer than 3 values.
    """
    x = _check(values)
    if x.size == 0:
        return Estimate(float("nan"), None, None, 0)
    data = np.log(x) if logs else x
    back = math.exp if logs else float
    value = back(float(statistic(data, axis=-1)))
    interval = (
        None if np.ptp(data) == 0 else _bootstrap(data, statistic, seed=seed, confidence=confidence, method=method)
    )
    if interval is None:
        return Estimate(value, None, None, int(x.size))
    return Estimate(value, back(interval[0]), back(interval[1]), int(x.size))


def geometric_mean_ci(values: ArrayLike, *, seed: int = 0, confidence: float = CONFIDENCE) -> Estimate:
    """The geometric mean exp(mean(ln x)) of ``values`` (> 0, shape (n,)) with its BCa bootstrap interval.

    Args:
        values: Positive ratios, shape (n,).
        seed: Seed of the bootstrap's generator (the benchmark's seed).
        confidence: Confidence level of the interval.
    """
    return _estimate(values, np.mean, logs=True, method="BCa", seed=seed, confidence=confidence)


def iqm_ci(values: ArrayLike, *, seed: int = 0, confidence: float = CONFIDENCE) -> Estimate:
    """The interquartile mean (the mean of the middle half, trim_mean(x, 0.25)) with its percentile interval.

    Args:
        values: Positive ratios, shape (n,).
        seed: Seed of the bootstrap's generator (the benchmark's seed).
        confidence: Confidence level of the interval.
    """
    return _estimate(values, _iqm, logs=False, method="percentile", seed=seed, confidence=confidence)


def quantiles(values: ArrayLike) -> dict[str, float]:
    """The median, p90 and worst (largest) of ``values`` (> 0, shape (n,))."""
    x = _check(values)
    return {"median": float(np.median(x)), "p90": float(np.quantile(x, 0.9)), "worst": float(x.max())}


def paired_log_ratios(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """The paired log ratios ln a_k − ln b_k per task, shape (n,).

    Args:
        a: Ratios of a per task, shape (n,).
        b: Ratios of b on the same tasks, shape (n,).

    Raises:
        BenchmarkError: On ratios that are not finite and positive, or not of the same shape.
    """
    x, y = _check(a), _check(b)
    if x.shape != y.shape:
        raise BenchmarkError("a paired comparison needs the same tasks on both sides")
    return np.log(x) - np.log(y)


def paired_ratio_interval(
    a: ArrayLike, b: ArrayLike, *, seed: int = 0, confidence: float = CONFIDENCE
) -> tuple[float, float] | None:
    """The percentile bootstrap interval of the paired geometric-mean ratio of a over b, or None.

    Args:
        a: Ratios of a per task, shape (n,).
        b: Ratios of b on the same tasks, shape (n,).
        seed: Seed of the bootstrap's generator: the same seed resamples the same tasks at every level.
        confidence: Confidence level, e.g. 1 − α/m for a Holm step.
    """
    interval = _bootstrap(paired_log_ratios(a, b), np.mean, seed=seed, confidence=confidence)
    return None if interval is None else (math.exp(interval[0]), math.exp(interval[1]))


def wilcoxon_p(diff: np.ndarray) -> float | None:
    """The two-sided Wilcoxon signed-rank p of paired log ratios, shape (n,); None if all are 0 or n < 2."""
    from scipy import stats

    if diff.size < 2 or not np.any(diff != 0):
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # small samples: scipy notes the exact distribution's limits
        return float(stats.wilcoxon(diff).pvalue)


def compare_paired(a: ArrayLike, b: ArrayLike, *, seed: int = 0) -> PairedComparison:
    """Controller a against b on the same tasks (lower is better): ratio, probability of improvement, Wilcoxon p.

    Args:
        a: Ratios of a per task, shape (n,).
        b: Ratios of b on the same tasks, shape (n,).
        seed: Seed of the bootstraps' generator (the benchmark's seed).
    """
    diff = paired_log_ratios(a, b)
    n = int(diff.size)
    if n == 0:
        return PairedComparison(float("nan"), None, None, float("nan"), None, None, None, 0)
    ratio = paired_ratio_interval(a, b, seed=seed)
    wins = (diff < 0) + 0.5 * (diff == 0)  # per task: 1, ½ or 0
    improvement = _bootstrap(wins, np.mean, seed=seed, confidence=CONFIDENCE)
    return PairedComparison(
        ratio=float(np.exp(diff.mean())),
        ratio_low=None if ratio is None else ratio[0],
        ratio_high=None if ratio is None else ratio[1],
        improvement=float(wins.mean()),
        improvement_low=None if improvement is None else improvement[0],
        improvement_high=None if improvement is None else improvement[1],
        p_value=wilcoxon_p(diff),
        n=n,
    )
