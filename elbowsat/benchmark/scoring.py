"""Scoring on the held-out tasks: each run's cost over the reference's RMS on the same task, then the statistics.

Each task's reference is the ``optimal`` controller's RMS ‖p‖ (the true-plant optimum, solved once
per task: its row in the defaults sweep is the cache, reused on every rerun). Where the optimum
cannot be solved (Crocoddyl missing, the spec asks for the oracle, the solve failed, or it returned
a run worse than the oracle's, which no optimum can be), the ``oracle``'s RMS is used instead, and
the task records which one it was and why. A task whose references both fail is
left out of the statistics, and counted.

The statistics, per robot, regime (``all``, ``binding``, ``free``), controller and variant
(``defaults``, ``tuned``): the geometric mean with its bootstrap interval, the median, p90 and
worst, the settle rate, the runs past a bound, the failed runs, and the controller's compute per
sample as a multiple of one ``rnea`` call on the robot, both timed in the same instants of the same
job (:mod:`~elbowsat.sweep.timing`; the median over the tasks); and, for each controller's best variant, its win
rate against every other's on the same tasks, with the paired Wilcoxon test.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from elbowsat.benchmark.objective import task_cost, usable
from elbowsat.benchmark.stats import compare_paired, geometric_mean_ci, quantiles
from elbowsat.benchmark.tasks import REGIMES, Task

__all__ = ["VARIANTS", "TaskScore", "score_tasks", "summarize_scores"]

#: How a controller ran on the test set: at its shipped defaults, or at the tuned gains.
VARIANTS = ("defaults", "tuned")


@dataclass(frozen=True)
class TaskScore:
    """One task's ratios to its reference.

    Attributes:
        task: The task's name.
        regime: ``binding`` or ``free``.
        reference: ``optimal`` or ``oracle``: whose RMS the ratios divide by; None if both failed.
        reference_rms: That RMS in rad, or None.
        ratios: ``"<variant>/<controller>"`` → cost / reference RMS.
        runs: ``"<variant>/<controller>"`` → ``{"status", "violations", "usable", "per_sample_s",
            "rnea_ratio"}`` (the controller's time per sample in s, and over one ``rnea``; None
            where the job was not timed).
        fallback: Why the oracle stands in for the optimum (``failed``: no usable run;
            ``worse than the oracle``: the solve is not an optimum), or None.
    """

    task: str
    regime: str
    reference: str | None
    reference_rms: float | None
    ratios: dict[str, float]
    runs: dict[str, dict[str, Any]]
    fallback: str | None = None


def _reference(
    index: Mapping[tuple[str, str, str], Mapping[str, Any]], task: str, reference: str
) -> tuple[str | None, float | None, str | None]:
    """The task's reference, its RMS ‖p‖ in rad, and why the oracle stands in for the optimum (or None).

    The optimum is taken where its run is usable and no worse than the oracle's: the oracle's run is
    a feasible input on the same true plant, so an "optimum" with a larger RMS is a failed solve.
    """

    def rms(name: str) -> float | None:
        row = index.get(("defaults", name, task))
        return float(row["rms_tracking_error"]) if row is not None and usable(row) else None

    oracle = rms("oracle")
    if reference != "optimal":
        return ("oracle" if oracle is not None else None), oracle, None
    optimal = rms("optimal")
    if optimal is not None and (oracle is None or optimal <= oracle):
        return "optimal", optimal, None
    why = "failed" if optimal is None else "worse than the oracle"
    return ("oracle" if oracle is not None else None), oracle, why


def _number(row: Mapping[str, Any], key: str) -> float | None:
    value = row.get(key)
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def score_tasks(
    tasks: Sequence[Task],
    rows: Mapping[str, Sequence[Mapping[str, Any]]],
    reference: str,
) -> list[TaskScore]:
    """Each test task's ratios.

    Args:
        tasks: The test tasks.
        rows: Variant → the rows of its sweep (``case`` is the task's name).
        reference: The spec's reference, ``optimal`` or ``oracle``.
    """
    index: dict[tuple[str, str, str], Mapping[str, Any]] = {}
    for variant, table in rows.items():
        for row in table:
            index[(variant, str(row.get("controller")), str(row.get("case")))] = row
    scores = []
    for task in tasks:
        ref_name, ref_rms, fallback = _reference(index, task.name, reference)
        ratios: dict[str, float] = {}
        runs: dict[str, dict[str, Any]] = {}
        for (variant, controller, case), row in index.items():
            if case != task.name:
                continue
            label = f"{variant}/{controller}"
            runs[label] = {
                "status": row.get("status"),
                "violations": int(row.get("limit_violations") or 0),
                "usable": usable(row),
                "per_sample_s": _number(row, "controller_s_per_sample"),
                "rnea_ratio": _number(row, "controller_rnea_ratio"),
            }
            if ref_rms is not None:
                ratios[label] = task_cost(row) / ref_rms
        scores.append(TaskScore(task.name, task.regime, ref_name, ref_rms, ratios, runs, fallback))
    return scores


def _group(scores: Sequence[TaskScore], label: str, seed: int) -> dict[str, Any] | None:
    values = [s.ratios[label] for s in scores if label in s.ratios]
    runs = [s.runs[label] for s in scores if label in s.runs and label in s.ratios]
    if not values:
        return None
    ratios = [r["rnea_ratio"] for r in runs if r.get("rnea_ratio") is not None]
    return {
        "geometric_mean": asdict(geometric_mean_ci(values, seed=seed)),
        **quantiles(values),
        "tasks": len(values),
        "settle_rate": sum(r["status"] == "settled" for r in runs) / len(runs),
        "violations": sum(r["violations"] > 0 for r in runs),
        "failed": sum(not r["usable"] for r in runs),
        "compute_per_sample_rnea": float(np.median(ratios)) if ratios else None,
    }


def summarize_scores(
    scores: Sequence[TaskScore],
    controllers: Sequence[str],
    tuned: Sequence[str],
    *,
    seed: int,
) -> dict[str, Any]:
    """The statistics of one robot, per regime (``all`` first).

    Args:
        scores: The robot's task scores.
        controllers: The benchmark's controllers (with the references it scores).
        tuned: Those that were tuned.
        seed: Seed of the bootstrap.

    Returns:
        Regime → ``{"tasks", "references", "controllers": {name: {variant: stats}}, "wins":
        {a: {b: comparison}}, "best": label}``.
    """
    out: dict[str, Any] = {}
    for regime in ("all", *REGIMES):
        chosen = [s for s in scores if regime == "all" or s.regime == regime]
        scored = [s for s in chosen if s.reference is not None]
        table: dict[str, dict[str, Any]] = {}
        for name in controllers:
            variants = VARIANTS if name in tuned else ("defaults",)
            stats = {v: _group(scored, f"{v}/{name}", seed) for v in variants}
            table[name] = {v: s for v, s in stats.items() if s is not None}
        best_label = {name: f"{'tuned' if name in tuned else 'defaults'}/{name}" for name in controllers}
        wins: dict[str, dict[str, Any]] = {}
        for a in controllers:
            wins[a] = {}
            for b in controllers:
                if a == b:
                    continue
                pairs = [s for s in scored if best_label[a] in s.ratios and best_label[b] in s.ratios]
                if pairs:
                    comparison = compare_paired(
                        [s.ratios[best_label[a]] for s in pairs], [s.ratios[best_label[b]] for s in pairs]
                    )
                    wins[a][b] = asdict(comparison)
        out[regime] = {
            "tasks": len(chosen),
            "unscored": len(chosen) - len(scored),
            "references": {r: sum(s.reference == r for s in scored) for r in ("optimal", "oracle")},
            "fallbacks": {
                why: sum(s.fallback == why for s in scored)
                for why in sorted({s.fallback for s in scored if s.fallback is not None})
            },
            "controllers": table,
            "wins": wins,
            "best_buildable": _best(table, best_label),
        }
    return out


def _best(table: Mapping[str, Mapping[str, Any]], labels: Mapping[str, str]) -> str | None:
    """The buildable controller (not a reference) with the lowest geometric mean of its best variant."""
    from elbowsat.controllers import CONTROLLERS

    best, value = None, math.inf
    for name, label in labels.items():
        variant = label.partition("/")[0]
        stats = table.get(name, {}).get(variant)
        if CONTROLLERS[name].is_reference or stats is None:
            continue
        if stats["geometric_mean"]["value"] < value:
            best, value = name, stats["geometric_mean"]["value"]
    return best
