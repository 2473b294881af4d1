r"""A cell's verdict: a winner only where the paired statistics say so, else the controllers that are level.

The candidate is the buildable controller with the lowest geometric mean of its ratios (on the
cell's tasks, the paired ratio of two controllers is the quotient of their geometric means, so no
other controller can have every paired ratio below 1). It is compared with each of the m other
buildable controllers b on the same tasks, by the two-sided Wilcoxon signed-rank p of the paired
log ratios, and the comparisons are taken in Holm's step-down order [Holm79]: the k-th smallest p
is tested at

.. math::
    \alpha_k = \frac{\alpha}{m - k + 1}, \qquad \alpha = 1 - 0.95,

and b is **shown worse** than the candidate where, for it and for every comparison before it,
p ≤ α_k **and** the paired percentile bootstrap interval of the ratio (candidate over b) at the
level 1 − α_k lies below 1. The first comparison that fails stops the steps: it and every
comparison after it are not shown. The Wilcoxon part is Holm's procedure on its own, so the chance
of showing any b worse when none is stays below α; the interval part adds that the gap is a ratio
below 1 of the geometric means, not only a shift of ranks, and the exact test's floor 2/2ⁿ keeps
the bootstrap from claiming on a few tasks of the same sign (whose every resample has that sign).
The Holm-adjusted p, max over j ≤ k of min(1, (m − j + 1) p_(j)), is kept beside each step.

The cell names a **winner** where every other buildable controller is shown worse; otherwise it
is **level**: the candidate and every controller not shown worse than it by the same test.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from elbowsat.benchmark.stats import CONFIDENCE, paired_log_ratios, paired_ratio_interval, wilcoxon_p
from elbowsat.exceptions import BenchmarkError

__all__ = ["ALPHA", "Decision", "Step", "decide", "holm_adjusted"]

#: The family-wise error rate of each cell's decision, 1 − the intervals' confidence (0.05).
ALPHA = round(1.0 - CONFIDENCE, 12)


@dataclass(frozen=True)
class Step:
    """One of the candidate's comparisons, in Holm's order.

    Attributes:
        against: The other controller b.
        ratio: Paired geometric-mean ratio, candidate over b (below 1: the candidate is better).
        p_value: Two-sided Wilcoxon p, or None (every pair tied, or fewer than 2): taken as 1.
        holm_p: Holm-adjusted p.
        level: α_k, the level this step is tested at.
        low: Lower end of the ratio's bootstrap interval at 1 − α_k, or None (fewer than 3 tasks).
        high: Upper end, or None.
        shown_worse: Whether b is shown worse than the candidate.
    """

    against: str
    ratio: float
    p_value: float | None
    holm_p: float
    level: float
    low: float | None
    high: float | None
    shown_worse: bool


@dataclass(frozen=True)
class Decision:
    """A cell's verdict.

    Attributes:
        best: The candidate: the lowest geometric mean.
        winner: The candidate where every other controller is shown worse, else None.
        level: The candidate and the controllers not shown worse, in the order given.
        steps: The comparisons in Holm's order.
        alpha: The family-wise error rate.
        tasks: Number of tasks.
    """

    best: str
    winner: str | None
    level: tuple[str, ...]
    steps: tuple[Step, ...]
    alpha: float
    tasks: int

    def to_dict(self) -> dict[str, Any]:
        """The decision as plain values (for ``results.json``)."""
        return {**asdict(self), "level": list(self.level), "steps": [asdict(s) for s in self.steps]}


def holm_adjusted(p_values: ArrayLike) -> np.ndarray:
    """Holm's adjusted p-values of m p-values (in their given order), shape (m,).

    The k-th smallest becomes max over j ≤ k of min(1, (m − j + 1) p_(j)).
    """
    p = np.asarray(p_values, dtype=float)
    order = np.argsort(p, kind="stable")
    scaled = np.minimum(1.0, (p.size - np.arange(p.size)) * p[order])
    out = np.empty_like(p)
    out[order] = np.maximum.accumulate(scaled)
    return out


def decide(ratios: Mapping[str, ArrayLike], *, seed: int, alpha: float = ALPHA) -> Decision | None:
    """The verdict among the buildable controllers of one cell.

    Args:
        ratios: Controller → its ratios to the reference on the cell's tasks, each shape (n,),
            the same tasks in the same order (ties between equal geometric means go to the first).
        seed: Seed of the bootstraps (the benchmark's seed).
        alpha: Family-wise error rate, in (0, 1).

    Returns:
        The decision, or None without controllers or tasks.

    Raises:
        BenchmarkError: On ratios that are not finite and positive, or not on the same tasks.
    """
    if not 0.0 < alpha < 1.0:
        raise BenchmarkError(f"alpha must be between 0 and 1, got {alpha!r}")
    names = list(ratios)
    if not names or np.asarray(ratios[names[0]]).size == 0:
        return None
    first = names[0]
    logs = {name: paired_log_ratios(ratios[name], ratios[first]) for name in names}  # ln x − ln x_first
    best = min(names, key=lambda name: float(logs[name].mean()))  # the lowest geometric mean
    others = [name for name in names if name != best]
    diffs = {name: paired_log_ratios(ratios[best], ratios[name]) for name in others}  # ln best − ln other
    p_values = {name: wilcoxon_p(diffs[name]) for name in others}
    p = np.array([1.0 if p_values[name] is None else p_values[name] for name in others])
    adjusted = holm_adjusted(p)
    order = np.argsort(p, kind="stable")
    steps, going = [], True
    for k, index in enumerate(order):
        name = others[index]
        level = alpha / (len(others) - k)
        interval = paired_ratio_interval(ratios[best], ratios[name], seed=seed, confidence=1.0 - level)
        going = going and bool(p[index] <= level) and interval is not None and interval[1] < 1.0
        low, high = interval if interval is not None else (None, None)
        ratio = float(np.exp(diffs[name].mean()))
        steps.append(Step(name, ratio, p_values[name], float(adjusted[index]), level, low, high, going))
    worse = {step.against for step in steps if step.shown_worse}
    level_set = tuple(name for name in names if name not in worse)
    winner = best if others and not set(others) - worse else None
    tasks = int(np.asarray(ratios[best]).size)
    return Decision(best, winner, level_set, tuple(steps), alpha, tasks)
