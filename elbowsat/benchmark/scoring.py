"""Scoring on the held-out tasks: each run's cost over the reference's RMS on the same task, then the statistics.

Each task's reference is the ``optimal`` controller's RMS ‖p‖ (the true-plant optimum, solved once
per task: its row in the defaults sweep is the cache, reused on every rerun). Where the optimum
cannot be solved (Crocoddyl missing, the spec asks for the oracle, the solve failed, or it returned
a run worse than the oracle's, which no optimum can be), the ``oracle``'s RMS is used instead, and
the task records which one it was and why. A task whose references both fail is
left out of the statistics, and counted. The reference's own ratio is its RMS over itself, exactly
1, whether its run settled or not (the not-settled factor is on the other runs' costs only); the
tasks where it did not settle are counted. Each run's cost is also divided by the oracle's RMS on
the same task (where the oracle's run is usable), beside the ratio to the reference.

The statistics (:mod:`~elbowsat.benchmark.stats`), per robot, regime (``all``, ``binding``,
``free``), controller and variant (``defaults``, ``tuned``): the geometric mean and the IQM with
their bootstrap intervals, the geometric mean over the oracle, the median, p90 and worst, the
settle rate, the runs past a bound, the failed runs, and the controller's compute per sample as a
multiple of one ``rnea`` call on the robot, both timed in the same instants of the same job
(:mod:`~elbowsat.sweep.timing`; the median over the tasks). For each pair of buildable
controllers at their best variant (``tuned`` where tuned): the paired ratio, the probability of
improvement and the Wilcoxon p; and the cell's verdict (:mod:`~elbowsat.benchmark.decision`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from elbowsat.benchmark.decision import ALPHA, decide
from elbowsat.benchmark.objective import task_cost, usable
from elbowsat.benchmark.stats import (
    CONFIDENCE,
    RESAMPLES,
    compare_paired,
    geometric_mean_ci,
    iqm_ci,
    quantiles,
    smallest_p,
)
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
        ratios: ``"<variant>/<controller>"`` → cost / reference RMS (the reference's own: exactly 1).
        runs: ``"<variant>/<controller>"`` → ``{"status", "violations", "usable", "per_sample_s",
            "rnea_ratio"}`` (the controller's time per sample in s, and over one ``rnea``; None
            where the job was not timed).
        fallback: Why the oracle stands in for the optimum (``failed``: no usable run;
            ``worse than the oracle``: the solve is not an optimum), or None.
        reference_settled: Whether the reference's run settled (None without a reference).
        oracle_ratios: ``"<variant>/<controller>"`` → cost / the oracle's RMS (the oracle's own:
            exactly 1); empty where the oracle's run is not usable.
    """

    task: str
    regime: str
    reference: str | None
    reference_rms: float | None
    ratios: dict[str, float]
    runs: dict[str, dict[str, Any]]
    fallback: str | None = None
    reference_settled: bool | None = None
    oracle_ratios: dict[str, float] = field(default_factory=dict)


def _rms(index: Mapping[tuple[str, str, str], Mapping[str, Any]], task: str, name: str) -> float | None:
    """The RMS ‖p‖ in rad of ``name``'s usable defaults run on ``task``, or None."""
    row = index.get(("defaults", name, task))
    return float(row["rms_tracking_error"]) if row is not None and usable(row) else None


def _reference(
    index: Mapping[tuple[str, str, str], Mapping[str, Any]], task: str, reference: str
) -> tuple[str | None, float | None, str | None]:
    """The task's reference, its RMS ‖p‖ in rad, and why the oracle stands in for the optimum (or None).

    The optimum is taken where its run is usable and no worse than the oracle's: the oracle's run is
    a feasible input on the same true plant, so an "optimum" with a larger RMS is a failed solve.
    """
    oracle = _rms(index, task, "oracle")
    if reference != "optimal":
        return ("oracle" if oracle is not None else None), oracle, None
    optimal = _rms(index, task, "optimal")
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
        oracle_rms = _rms(index, task.name, "oracle")
        ratios: dict[str, float] = {}
        oracle_ratios: dict[str, float] = {}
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
            own = variant == "defaults"
            if ref_rms is not None:
                ratios[label] = 1.0 if own and controller == ref_name else task_cost(row) / ref_rms
            if oracle_rms is not None:
                oracle_ratios[label] = 1.0 if own and controller == "oracle" else task_cost(row) / oracle_rms
        settled = None if ref_name is None else index[("defaults", ref_name, task.name)].get("status") == "settled"
        scores.append(
            TaskScore(task.name, task.regime, ref_name, ref_rms, ratios, runs, fallback, settled, oracle_ratios)
        )
    return scores


def _group(scores: Sequence[TaskScore], label: str, seed: int) -> dict[str, Any] | None:
    values = [s.ratios[label] for s in scores if label in s.ratios]
    runs = [s.runs[label] for s in scores if label in s.runs and label in s.ratios]
    if not values:
        return None
    ratios = [r["rnea_ratio"] for r in runs if r.get("rnea_ratio") is not None]
    to_oracle = [s.oracle_ratios[label] for s in scores if label in s.oracle_ratios]
    return {
        "geometric_mean": asdict(geometric_mean_ci(values, seed=seed)),
        "iqm": asdict(iqm_ci(values, seed=seed)),
        "oracle_geometric_mean": asdict(geometric_mean_ci(to_oracle, seed=seed)) if to_oracle else None,
        **quantiles(values),
        "tasks": len(values),
        "settle_rate": sum(r["status"] == "settled" for r in runs) / len(runs),
        "violations": sum(r["violations"] > 0 for r in runs),
        "failed": sum(not r["usable"] for r in runs),
        "compute_per_sample_rnea": float(np.median(ratios)) if ratios else None,
    }


def _pairs(
    scored: Sequence[TaskScore], labels: Mapping[str, str], seed: int
) -> tuple[dict[str, dict[str, Any]], dict[str, Any] | None]:
    """Every ordered pair of the buildable controllers at their ``labels``, and the cell's decision.

    Only the tasks on which every one of them has a ratio are used, so that the pairs and the
    decision are on the same tasks.
    """
    tasks = [s for s in scored if all(label in s.ratios for label in labels.values())]
    ratios = {name: [s.ratios[label] for s in tasks] for name, label in labels.items()}
    pairs: dict[str, dict[str, Any]] = {a: {} for a in labels}
    for a in labels:
        for b in labels:
            if a != b and tasks:
                pairs[a][b] = asdict(compare_paired(ratios[a], ratios[b], seed=seed))
    decision = decide(ratios, seed=seed) if tasks else None
    return pairs, None if decision is None else decision.to_dict()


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
        Regime → ``{"tasks", "unscored", "references", "fallbacks", "reference_not_settled",
        "controllers": {name: {variant: stats}}, "pairs": {a: {b: comparison}}, "decision",
        "caveats"}``; the pairs and the decision are among the buildable controllers (not the
        references), each at its best variant, ``tuned`` where it was tuned.
    """
    from elbowsat.controllers import CONTROLLERS

    buildable = {
        name: f"{'tuned' if name in tuned else 'defaults'}/{name}"
        for name in controllers
        if not CONTROLLERS[name].is_reference
    }
    out: dict[str, Any] = {}
    for regime in ("all", *REGIMES):
        chosen = [s for s in scores if regime == "all" or s.regime == regime]
        scored = [s for s in chosen if s.reference is not None]
        table: dict[str, dict[str, Any]] = {}
        for name in controllers:
            variants = VARIANTS if name in tuned else ("defaults",)
            stats = {v: _group(scored, f"{v}/{name}", seed) for v in variants}
            table[name] = {v: s for v, s in stats.items() if s is not None}
        pairs, decision = _pairs(scored, buildable, seed)
        paired = decision["tasks"] if decision is not None else 0
        out[regime] = {
            "tasks": len(chosen),
            "unscored": len(chosen) - len(scored),
            "references": {r: sum(s.reference == r for s in scored) for r in ("optimal", "oracle")},
            "fallbacks": {
                why: sum(s.fallback == why for s in scored)
                for why in sorted({s.fallback for s in scored if s.fallback is not None})
            },
            "reference_not_settled": sum(s.reference_settled is False for s in scored),
            "controllers": table,
            "pairs": pairs,
            "decision": decision,
            "caveats": {
                "paired_tasks": paired,
                "smallest_p": smallest_p(paired),
                "comparisons": max(len(buildable) - 1, 0),
                "alpha": ALPHA,
                "confidence": CONFIDENCE,
                "resamples": RESAMPLES,
            },
        }
    return out
