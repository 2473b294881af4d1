r"""``summary.json``: counts, versions, and each controller's RMS ratio to the better baseline.

For every scenario and seed of the sweep (one grid point × draw × seed) where ``slotine-li``
and ``sadegh-horowitz`` both ran, the ratio of a controller is

.. math::

    \rho = \frac{\mathrm{RMS}\,\lVert p \rVert_{\text{controller}}}
               {\min(\mathrm{RMS}\,\lVert p \rVert_{\text{slotine-li}},
                      \mathrm{RMS}\,\lVert p \rVert_{\text{sadegh-horowitz}})}

over the baselines that did not diverge. A controller that diverged has ρ = ∞ (a loss); a
failed job (``error``, ``timeout``) has no ρ. The summary gives, per controller, the median,
the 90th percentile and the worst ρ, and the win rate: the fraction of compared scenarios with
ρ < 1. Non-finite figures are written as null, with the count of diverged runs beside them.
"""

from __future__ import annotations

import math
import os
from collections import defaultdict
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from elbowsat.sweep.jobs import FAILED_STATUSES
from elbowsat.sweep.table import finite_or_none, parse_cell, read_rows

__all__ = ["BASELINES", "Ratio", "rms_ratios", "summarize"]

#: The baselines of the ratio.
BASELINES = ("slotine-li", "sadegh-horowitz")


class Ratio(NamedTuple):
    """One controller's ratio on one scenario and seed."""

    controller: str
    seed: int
    swept: dict[str, Any]
    value: float


def rms_ratios(directory: str | os.PathLike[str], swept: Sequence[str]) -> list[Ratio]:
    """Every controller's ρ on every scenario and seed where both baselines ran (see the module)."""
    points: dict[tuple[str, ...], dict[str, tuple[float, str]]] = defaultdict(dict)
    for row in read_rows(directory):
        if row["status"] in FAILED_STATUSES:
            continue
        key = (row["seed"], *(row[k] for k in swept))
        rms = float(row["rms_tracking_error"]) if row["rms_tracking_error"] else math.nan
        points[key][row["controller"]] = (rms, row["status"])
    ratios = []
    for key, runs in points.items():
        if not all(name in runs for name in BASELINES):
            continue
        alive = [runs[name][0] for name in BASELINES if runs[name][1] != "diverged"]
        if not alive:
            continue
        best = min(alive)
        values = dict(zip(swept, (parse_cell(k, text) for k, text in zip(swept, key[1:], strict=True)), strict=True))
        for name, (rms, status) in runs.items():
            value = math.inf if status == "diverged" else rms / best if best > 0 else math.nan
            ratios.append(Ratio(name, int(key[0]), values, value))
    return ratios


def _stats(values: list[float]) -> dict[str, Any]:
    array = np.asarray(values, dtype=float)
    with np.errstate(invalid="ignore"):
        median, p90 = np.quantile(array, [0.5, 0.9])  # ∞ - ∞ in the interpolation gives NaN: it is ∞
    median = math.inf if math.isnan(median) and np.isinf(array).any() else float(median)
    p90 = math.inf if math.isnan(p90) and np.isinf(array).any() else float(p90)
    return {
        "compared": len(values),
        "median": finite_or_none(median),
        "p90": finite_or_none(p90),
        "worst": finite_or_none(float(array.max())),
        "win_rate": float(np.mean(array < 1.0)),
        "diverged": int(np.isinf(array).sum()),
    }


def summarize(
    directory: str | os.PathLike[str],
    swept: Sequence[str],
    *,
    jobs: int,
    reused: int,
    extra: dict[str, Any],
    controllers: Sequence[str] = (),
) -> dict[str, Any]:
    """The content of ``summary.json``, read from the table in ``directory``.

    Args:
        directory: The sweep's folder.
        swept: The swept dotted keys.
        jobs: Number of jobs of the sweep.
        reused: Jobs found done in the table when this run started.
        extra: Added as they are (versions, backend, this run's timing).
        controllers: The order of the controllers in the summary (the sweep's).
    """
    statuses: dict[str, int] = defaultdict(int)
    for row in read_rows(directory):
        statuses[row["status"]] += 1
    failed = sum(n for status, n in statuses.items() if status in FAILED_STATUSES)
    done = sum(statuses.values()) - failed
    by_controller: dict[str, list[float]] = defaultdict(list)
    for ratio in rms_ratios(directory, swept):
        by_controller[ratio.controller].append(ratio.value)
    return {
        "jobs": jobs,
        "done": done,
        "failed": failed,
        "reused": reused,
        "missing": jobs - done - failed,
        "statuses": dict(sorted(statuses.items())),
        **extra,
        "ratio": "RMS ‖p‖ / min(RMS ‖p‖ of slotine-li, sadegh-horowitz) on the same scenario and seed",
        "controllers": {
            name: _stats(by_controller[name]) for name in [*controllers, *by_controller] if name in by_controller
        },
    }
