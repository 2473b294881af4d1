r"""The cost of one task's run, shared by tuning and scoring: its RMS ‖p‖, or a penalty.

A run that produced no row (``error``, ``timeout``, ``crashed``), diverged, was interrupted,
commanded a torque past a bound, or whose RMS is not finite costs :data:`PENALTY` rad. A run that
did not settle costs :data:`NOT_SETTLED_FACTOR` × its RMS. The tuning objective is the geometric
mean of the costs over the training tasks,

.. math::
    J = \exp\Big(\frac{1}{N}\sum_{k=1}^{N} \ln c_k\Big),

so that a controller is not rewarded for a few easy tasks, and a factor on one task counts the
same whatever the task's scale.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

__all__ = ["NOT_SETTLED_FACTOR", "PENALTY", "USABLE_STATUSES", "geometric_mean", "task_cost", "usable"]

#: Cost in rad of a run that diverged, failed, violated a bound or is not finite.
PENALTY = 1000.0
#: Factor on the RMS of a run that did not settle within the scenario's settle tolerance.
NOT_SETTLED_FACTOR = 2.0
#: Statuses of a complete run.
USABLE_STATUSES = ("settled", "not_settled")


def usable(row: Mapping[str, Any]) -> bool:
    """Whether a row is a complete run within the bounds with a finite, positive RMS."""
    rms = row.get("rms_tracking_error")
    violations = row.get("limit_violations") or 0
    return (
        row.get("status") in USABLE_STATUSES
        and isinstance(rms, (int, float))
        and math.isfinite(rms)
        and rms > 0
        and not violations
    )


def task_cost(row: Mapping[str, Any]) -> float:
    """The cost in rad of one row of a sweep: RMS ‖p‖, × the not-settled factor, or the penalty."""
    if not usable(row):
        return PENALTY
    rms = float(row["rms_tracking_error"])
    return rms * NOT_SETTLED_FACTOR if row["status"] == "not_settled" else rms


def geometric_mean(values: Iterable[float]) -> float:
    """Exp of the mean of the logs (NaN for none)."""
    logs = [math.log(v) for v in values]
    return math.exp(sum(logs) / len(logs)) if logs else float("nan")
