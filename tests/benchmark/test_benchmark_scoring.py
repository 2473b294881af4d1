"""Scoring on the held-out tasks: the reference of each task, the ratios, the statistics and the report."""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from elbowsat.benchmark import run_benchmark
from elbowsat.benchmark.objective import NOT_SETTLED_FACTOR, PENALTY
from elbowsat.benchmark.report import OPTIMUM_KNOWS, headline, render_report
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
            _row("optimal", "a", 0.01, status="not_settled"),  # still the reference, at its RMS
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
    assert scores["a"].ratios["defaults/optimal"] == 1.0  # the reference over itself: no not-settled factor
    assert scores["a"].reference_settled is False and scores["b"].reference_settled is True
    assert scores["b"].ratios["defaults/oracle"] == 1.0 and scores["a"].oracle_ratios["defaults/oracle"] == 1.0
    assert scores["a"].oracle_ratios["defaults/proposed"] == pytest.approx(2.0)  # 0.04 / the oracle's 0.02
    assert scores["a"].oracle_ratios["defaults/optimal"] == pytest.approx(0.5 * NOT_SETTLED_FACTOR)
    assert scores["a"].ratios["defaults/proposed"] == pytest.approx(4.0)
    assert scores["a"].ratios["tuned/proposed"] == pytest.approx(2.0 * NOT_SETTLED_FACTOR)
    assert scores["b"].ratios["tuned/proposed"] == pytest.approx(PENALTY / 0.04)  # past a bound
    assert scores["c"].ratios["defaults/proposed"] == pytest.approx(40.0)
    assert scores["a"].runs["defaults/proposed"]["per_sample_s"] == pytest.approx(1e-4)
    assert scores["a"].runs["tuned/proposed"]["rnea_ratio"] == pytest.approx(40.0)

    summary = summarize_scores(list(scores.values()), ["proposed", "optimal", "oracle"], ["proposed"], seed=0)
    binding, free = summary["binding"], summary["free"]
    assert binding["references"] == {"optimal": 1, "oracle": 1} and binding["fallbacks"] == {"failed": 1}
    assert binding["reference_not_settled"] == 1 and free["reference_not_settled"] == 0
    assert free["unscored"] == 1 and free["fallbacks"] == {"worse than the oracle": 1}
    stats = binding["controllers"]["proposed"]["tuned"]
    assert stats["tasks"] == 2 and stats["violations"] == 1 and stats["failed"] == 1 and stats["settle_rate"] == 0.5
    assert stats["compute_per_sample_rnea"] == pytest.approx(60.0)  # the median of the tasks' own ratios
    assert stats["oracle_geometric_mean"]["n"] == 2
    # one buildable controller: nothing to compare, no winner, and no pairs with the references
    assert binding["decision"]["winner"] is None and binding["decision"]["level"] == ["proposed"]
    assert binding["pairs"] == {"proposed": {}}
    assert binding["caveats"]["paired_tasks"] == 2 and binding["caveats"]["smallest_p"] == 0.5


def test_the_report_says_its_caveats_its_decisions_and_what_the_optimum_knows() -> None:
    """16 tasks, half binding: proposed at half pd-gravity's RMS on each, the optimum the reference on all."""
    tasks = [_task(f"t{k:02d}", "binding" if k < 8 else "free") for k in range(16)]
    rows = []
    for k, task in enumerate(tasks):
        scale = 1.0 + 0.1 * k
        rows += [
            _row("optimal", task.name, 0.001 * scale),
            _row("oracle", task.name, 0.01 * scale),
            _row("proposed", task.name, 0.02 * scale * (1.0 + 0.01 * k)),
            _row("pd-gravity", task.name, 0.04 * scale),
        ]
    scores = score_tasks(tasks, {"defaults": rows}, "optimal")
    names = ["proposed", "pd-gravity", "optimal", "oracle"]
    summary = summarize_scores(scores, names, [], seed=4)
    assert {regime: summary[regime]["decision"]["winner"] for regime in summary} == dict.fromkeys(summary, "proposed")
    pair = summary["free"]["pairs"]["proposed"]["pd-gravity"]
    assert pair["ratio"] < 0.6 and pair["improvement"] == 1.0 and pair["p_value"] == pytest.approx(2 / 2**8)
    to_oracle = summary["free"]["controllers"]["proposed"]["defaults"]["oracle_geometric_mean"]["value"]
    assert to_oracle == pytest.approx(math.exp(np.mean([math.log(2.0 * (1.0 + 0.01 * k)) for k in range(8, 16)])))
    results = {
        "spec": {"robots": ["planar_elbow"], "trials": 3, "train": 2, "test": 16, "seed": 4},
        "fingerprint": "0" * 16,
        "tuned": [],
        "scored_controllers": names,
        "references": ["optimal", "oracle"],
        "needs_future": ["optimal"],
        "notes": [],
        "robots": {
            "planar_elbow": {
                "key": "planar_elbow",
                "summary": summary,
                "tuning": {},
                "scores": [asdict(s) for s in scores],
            }
        },
    }
    report = render_report(results)
    assert "## What these statistics can show" in report
    assert "planar_elbow: all 16, binding 8, free 8" in report
    assert f"{2 / 2**8:.3g} at n = 8, {2 / 2**16:.3g} at n = 16" in report
    assert "one run of 3 trials seeded from the seed 4" in report and "Level does not mean equal" in report
    assert report.count(OPTIMUM_KNOWS) == 1 and report.count("geometric mean × oracle") == 1  # the free cell
    assert "| planar_elbow | free: 8 | **" in report and report.count("winner: proposed |") == 3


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


def test_the_tuning_spread_caveat_says_how_many_times_each_robot_was_tuned():
    from elbowsat.benchmark.report import _spread_caveat

    spec = {"robots": ["planar_elbow", "ur5"], "trials": 48, "seed": 7, "tuning_seeds": {"planar_elbow": 3, "ur5": 1}}
    text = _spread_caveat(spec)
    assert "once on ur5 (one run of 48 trials seeded from the seed 7)" in text
    assert "on planar_elbow 3 times, with as many tuning seeds" in text
    assert "tuned once on" not in _spread_caveat({**spec, "tuning_seeds": {"planar_elbow": 3, "ur5": 3}})
