"""The statistics of the report: geometric means with bootstrap intervals, quantiles, paired win rates.

All of them are on per-task ratios to the reference (> 0). The geometric mean's 95 % interval is
scipy.stats.bootstrap's BCa interval of the mean of the logs, exponentiated, with a generator
seeded from the benchmark's seed, so the report is reproducible. A win rate compares two
controllers on the same tasks (a tie counts half), with the two-sided Wilcoxon signed-rank test of
the paired log ratios (scipy.stats.wilcoxon).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["CONFIDENCE", "GeometricMean", "PairedComparison", "compare_paired", "geometric_mean_ci", "quantiles"]

#: The confidence level of every interval.
CONFIDENCE = 0.95
#: Bootstrap resamples.
RESAMPLES = 2000


@dataclass(frozen=True)
class GeometricMean:
    """A geometric mean and its bootstrap interval.

    Attributes:
        value: exp(mean(ln x)).
        low: Lower end of the 95 % interval, or None with fewer than 3 values or no spread.
        high: Upper end, or None likewise.
        n: Number of values.
    """

    value: float
    low: float | None
    high: float | None
    n: int


@dataclass(frozen=True)
class PairedComparison:
    """Controller a against controller b on the same tasks.

    Attributes:
        win_rate: Share of tasks where a's ratio is lower (ties count half).
        p_value: Two-sided Wilcoxon signed-rank p of the paired log ratios, or None when every
            pair is tied or there are fewer than 2 pairs.
        n: Number of pairs.
    """

    win_rate: float
    p_value: float | None
    n: int


def _check(values: ArrayLike) -> np.ndarray:
    x = np.asarray(values, dtype=float)
    if x.ndim != 1 or not np.all(np.isfinite(x) & (x > 0)):
        raise ValueError("the ratios must be finite and positive")
    return x


def geometric_mean_ci(values: ArrayLike, *, seed: int = 0, confidence: float = CONFIDENCE) -> GeometricMean:
    """The geometric mean of ``values`` (> 0) with its BCa bootstrap interval.

    Args:
        values: Positive numbers, shape (n,).
        seed: Seed of the bootstrap's generator.
        confidence: Confidence level of the interval.
    """
    from scipy import stats

    x = _check(values)
    if x.size == 0:
        return GeometricMean(float("nan"), None, None, 0)
    logs = np.log(x)
    value = float(np.exp(logs.mean()))
    if x.size < 3 or np.ptp(logs) == 0:
        return GeometricMean(value, None, None, int(x.size))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a degenerate resample warns; its interval is then NaN
        result = stats.bootstrap(
            (logs,),
            np.mean,
            n_resamples=RESAMPLES,
            confidence_level=confidence,
            method="BCa",
            rng=np.random.default_rng(seed),
        )
    low, high = result.confidence_interval
    if not (math.isfinite(low) and math.isfinite(high)):
        return GeometricMean(value, None, None, int(x.size))
    return GeometricMean(value, float(np.exp(low)), float(np.exp(high)), int(x.size))


def quantiles(values: ArrayLike) -> dict[str, float]:
    """The median, p90 and worst (largest) of ``values``."""
    x = _check(values)
    return {"median": float(np.median(x)), "p90": float(np.quantile(x, 0.9)), "worst": float(x.max())}


def compare_paired(a: ArrayLike, b: ArrayLike) -> PairedComparison:
    """How often a beats b on the same tasks (lower is better), with the paired Wilcoxon test."""
    from scipy import stats

    x, y = _check(a), _check(b)
    if x.shape != y.shape:
        raise ValueError("paired comparison needs the same tasks on both sides")
    n = int(x.size)
    if n == 0:
        return PairedComparison(float("nan"), None, 0)
    win = float(np.mean(x < y) + 0.5 * np.mean(x == y))
    diff = np.log(x) - np.log(y)
    p: float | None = None
    if n >= 2 and np.any(diff != 0):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # small samples: scipy notes the exact distribution's limits
            p = float(stats.wilcoxon(diff).pvalue)
    return PairedComparison(win, p, n)


def as_dict(value: Any) -> dict[str, Any]:
    """A statistic as plain values."""
    return dict(value.__dict__)
