"""Scoring on the held-out tasks: the reference of each task, the ratios, the statistics and the report."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from elbowsat.benchmark import run_benchmark
from elbowsat.benchmark.objective import NOT_SETTLED_FACTOR, PENALTY
from elbowsat.benchmark.report import headline
from elbowsat.benchmark.scoring import score_tasks, summarize_scores
from elbowsat.benchmark.tasks import Task


def _task(name: str, regime: str = "binding") -> Task:
    return Task(name, "test", regime, 1.5 if regime == "binding" else 0.5, {})


def _row(controller: str, case: str, rms: float, status: str = "settled", **extra: Any) -> dict[str, Any]:
    return {
        "controller": controller,
        "case": case,
        "rms_tracking_error": rms,
        "status": status,
        "limit_violations": 0,
        "wall_time_s": 1.0,
        "duration": 1.0,
        "controller_s_per_sample": 1e-4,
        "controller_rnea_ratio": 50.0,
        **extra,
    }


def test_the_optimum_is_the_reference_unless_it_failed_or_is_worse_than_the_oracle() -> None:
    tasks = [_task("a"), _task("b"), _task("c", "free"), _task("d", "free")]
    rows = {
        "defaults": [
            _row("optimal", "a", 0.01),
            _row("oracle", "a", 0.02),
            _row("optimal", "b", 0.05, status="diverged"),
            _row("oracle", "b", 0.04),
            _row("optimal", "c", 3.0),  # a failed solve that still ran: worse than the oracle
            _row("oracle", "c", 0.001),
            _row("optimal", "d", 0.1, status="error"),
            _row("oracle", "d", 0.2, status="crashed"),
            *(_row("proposed", case, 0.04) for case in "abcd"),
        ],
        "tuned": [
            _row("proposed", "a", 0.02, status="not_settled", controller_rnea_ratio=40.0),
            _row("proposed", "b", 0.1, limit_violations=3, controller_rnea_ratio=80.0),
        ],
    }
    scores = {s.task: s for s in score_tasks(tasks, rows, "optimal")}
    assert (scores["a"].reference, scores["a"].fallback) == ("optimal", None)
    assert (scores["b"].reference, scores["b"].fallback) == ("oracle", "failed")
    assert (scores["c"].reference, scores["c"].fallback) == ("oracle", "worse than the oracle")
    assert scores["d"].reference is None and scores["d"].ratios == {}
    assert scores["a"].ratios["defaults/proposed"] == pytest.approx(4.0)
    assert scores["a"].ratios["tuned/proposed"] == pytest.approx(2.0 * NOT_SETTLED_FACTOR)
    assert scores["b"].ratios["tuned/proposed"] == pytest.approx(PENALTY / 0.04)  # past a bound
    assert scores["c"].ratios["defaults/proposed"] == pytest.approx(40.0)
    assert scores["a"].runs["defaults/proposed"]["per_sample_s"] == pytest.approx(1e-4)
    assert scores["a"].runs["tuned/proposed"]["rnea_ratio"] == pytest.approx(40.0)

    summary = summarize_scores(list(scores.values()), ["proposed", "optimal", "oracle"], ["proposed"], seed=0)
    binding, free = summary["binding"], summary["free"]
    assert binding["references"] == {"optimal": 1, "oracle": 1} and binding["fallbacks"] == {"failed": 1}
    assert free["unscored"] == 1 and free["fallbacks"] == {"worse than the oracle": 1}
    stats = binding["controllers"]["proposed"]["tuned"]
    assert stats["tasks"] == 2 and stats["violations"] == 1 and stats["failed"] == 1 and stats["settle_rate"] == 0.5
    assert stats["compute_per_sample_rnea"] == pytest.approx(60.0)  # the median of the tasks' own ratios
    assert binding["best_buildable"] == "proposed"
    assert binding["wins"]["proposed"]["oracle"]["n"] == 2


@pytest.mark.slow
@pytest.mark.mpc
def test_the_optimum_is_solved_once_per_task_and_read_back_on_a_rerun(tmp_path: Path) -> None:
    """A real optimum (Crocoddyl) as the reference; the second run computes nothing, the optimum included."""
    from elbowsat.controllers import CONTROLLERS

    if (reason := CONTROLLERS["optimal"].missing_extra()) is not None:
        pytest.skip(reason)
    spec = {
        "seed": 5,
        "controllers": ["pd-gravity"],
        "trials": 1,
        "train": 1,
        "test": 2,
        "settle_time": 0.2,
        "moves": {"max_step": 0.5, "td": {"uniform": [0.2, 0.3]}},
    }
    first = run_benchmark(spec, tmp_path, workers=2, figures=False)
    scores = first.results["robots"]["planar_elbow"]["scores"]
    assert {s["reference"] for s in scores} <= {"optimal", "oracle"}
    assert first.results["robots"]["planar_elbow"]["summary"]["all"]["references"]["optimal"] >= 1
    for score in scores:
        if score["reference"] == "optimal":
            assert score["ratios"]["defaults/optimal"] == pytest.approx(1.0)
            assert score["ratios"]["defaults/oracle"] >= 1.0
    again = run_benchmark(spec, tmp_path, workers=2, figures=False)
    assert again.computed == 0 and again.reused == first.computed
    assert again.results["robots"]["planar_elbow"]["scores"] == scores
    rows = headline(again.results)[2:]
    assert rows and all(row.startswith("| planar_elbow | ") for row in rows)
