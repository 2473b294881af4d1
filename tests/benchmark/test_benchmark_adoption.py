"""Validation's choice and tuning's convergence, against planted truths (no simulation)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import pytest
from sweep_helpers import SerialBackend

from elbowsat.benchmark import run_benchmark
from elbowsat.benchmark.adoption import CANDIDATES, validate
from elbowsat.benchmark.convergence import best_so_far, converged, last_improvement, spread
from elbowsat.benchmark.tuning import Study
from elbowsat.sweep import SweepSpec, load_sweep

# --- the not-converged rule ----------------------------------------------------------------------


def _curve(values: list[float]) -> list[float | None]:
    return best_so_far(values, [False] * len(values))


def test_best_so_far_is_the_running_minimum_of_the_complete_trials() -> None:
    values = [5.0, 7.0, 3.0, 1.0, 4.0, math.nan]
    pruned = [False, False, False, True, False, False]  # trial 3's 1.0 covers only the tasks it ran
    assert best_so_far(values, pruned) == [5.0, 5.0, 3.0, 3.0, 3.0, 3.0]
    assert best_so_far([2.0, 1.0], [True, False]) == [None, 1.0]


@pytest.mark.parametrize(
    ("last", "expected"),
    [
        (18.0, False),  # the last quarter lowered the best from 20 to 18, by 10 %: not converged
        (19.02, True),  # by 4.9 %
        (19.0, True),  # by exactly 5 %: converged (more than 5 % is not)
        (21.0, True),  # no improvement
    ],
)
def test_a_study_is_not_converged_when_its_last_quarter_improved_the_best_by_more_than_5_percent(
    last: float, expected: bool
) -> None:
    values = [40.0, 30.0, 25.0, 22.0, 20.0, 23.0, 20.0, 21.0, 26.0, 24.0, last, 22.0]  # 12 trials: the last 3 weigh
    best = _curve(values)
    assert last_improvement(best) == pytest.approx(max(0.0, 1 - last / 20.0))
    assert converged(best) is expected


def test_a_study_without_a_complete_trial_before_its_last_quarter_is_not_converged() -> None:
    assert not converged(_curve([1.0]))  # one trial: it is its own last quarter
    assert not converged(best_so_far([3.0, 2.0, 1.0, 1.0], [True, True, True, False]))
    assert converged(_curve([1.0, 1.0]))


def test_the_spread_across_seeds() -> None:
    assert spread([3.0, 1.0, 2.0]) == {"min": 1.0, "median": 2.0, "max": 3.0}
    assert spread([]) == {"min": None, "median": None, "max": None}


# --- validation ---------------------------------------------------------------------------------


def _study(seed: int, lambdas: list[float], training: list[float], pruned: list[bool] | None = None) -> Study:
    gains = [{"Lambda": lam} for lam in lambdas]
    return Study("pd-gravity", seed, [dict(g) for g in gains], gains, training, pruned or [False] * len(lambdas))


def _validation() -> SweepSpec:
    cases = {f"validation-{i:03d}": {"trajectory.td": 0.3 + 0.01 * i} for i in range(2)}
    return load_sweep({"controllers": ["pd-gravity"], "cases": cases})


def _planted(costs: dict[float | None, float]) -> Any:
    """A sweep runner: each validation task costs ``costs[Lambda]`` (None: the defaults); records the runs."""
    runs: list[tuple[str, float | None]] = []

    def sweep(spec: SweepSpec, folder: Path) -> list[dict[str, Any]]:
        rows = []
        for name in spec.controllers:
            lam = spec.gains.get(name, {}).get("Lambda")
            for case in spec.cases:
                runs.append((folder.name, lam))
                rows.append({"controller": name, "case": case, "status": "settled", "rms_tracking_error": costs[lam]})
        return rows

    sweep.runs = runs  # type: ignore[attr-defined]
    return sweep


def test_tuned_gains_that_lose_to_the_defaults_on_validation_are_not_adopted(tmp_path: Path) -> None:
    """The best training trial validates worse than the defaults: the tuned variant is the defaults, and says so."""
    study = _study(0, [5.0, 8.0, 9.0, 2.0, 3.0], [1.0, 0.1, 0.2, 0.3, 0.4])
    sweep = _planted({None: 1.0, 8.0: 2.0, 9.0: 3.0, 2.0: 1.5})
    choice = validate(_validation(), {"pd-gravity": [study]}, tmp_path, "planar_elbow", sweep)["pd-gravity"]
    # the defaults, then the 3 best complete trials after trial 0, by training objective (trial 4 is fourth)
    assert [c.trial for c in choice.candidates] == [None, 1, 2, 3]
    assert [c.validation for c in choice.candidates] == pytest.approx([1.0, 2.0, 3.0, 1.5])  # geometric means
    assert len(sweep.runs) == 2 * (1 + CANDIDATES)
    assert not choice.adopted and choice.chosen is choice.defaults and choice.picks[0].trial == 3
    file = choice.gains_file("planar_elbow", "tuned by a test")
    assert file.gains == {} and "not adopted: the defaults won on validation" in file.note
    assert choice.to_dict()["adopted"] is False and choice.to_dict()["candidates"][0]["label"] == "defaults"


def test_validation_prefers_the_seed_whose_pick_validates_best_and_adopts_it_over_worse_defaults(
    tmp_path: Path,
) -> None:
    """Two tuning seeds: each study's pick is its best on validation (not on training); the better pick is adopted."""
    first = _study(0, [5.0, 8.0, 9.0], [1.0, 0.1, 0.2])
    second = _study(1, [5.0, 4.0, 3.0, 6.0], [1.0, 0.3, 0.2, 0.05], pruned=[False, False, False, True])
    sweep = _planted({None: 1.0, 8.0: 0.9, 9.0: 0.8, 4.0: 0.5, 3.0: 0.7})
    choice = validate(_validation(), {"pd-gravity": [first, second]}, tmp_path, "planar_elbow", sweep)["pd-gravity"]
    assert {seed: pick.trial for seed, pick in choice.picks.items()} == {0: 2, 1: 1}  # trial 3 of seed 1 was pruned
    assert choice.adopted and choice.preferred == 1 and choice.chosen.gains == {"Lambda": 4.0}
    file = choice.gains_file("planar_elbow", "tuned by a test")
    assert file.gains == {"Lambda": 4.0} and "adopted on validation" in file.note
    assert sorted({folder for folder, _ in sweep.runs}) == ["defaults", "rank-1", "rank-2"]


def test_an_equal_score_keeps_the_defaults(tmp_path: Path) -> None:
    study = _study(0, [5.0, 8.0], [1.0, 0.1])
    choice = validate(_validation(), {"pd-gravity": [study]}, tmp_path, "x", _planted({None: 1.0, 8.0: 1.0}))
    assert not choice["pd-gravity"].adopted  # adopting needs a strictly better validation objective
    assert dataclasses.asdict(choice["pd-gravity"].defaults)["trial"] is None


@pytest.mark.slow
def test_several_tuning_seeds_are_each_scored_and_the_tuned_variant_is_the_preferred_seeds(tmp_path: Path) -> None:
    """Two tuning seeds of two controllers, in this process: both studies run, both picks are scored on the test set."""
    spec = {
        "seed": 4,
        "controllers": ["pd-gravity", "computed-torque"],
        "reference": "oracle",
        "trials": 3,
        "train": 1,
        "validation": 1,
        "test": 2,
        "tuning_seeds": 2,
        "settle_time": 0.1,
        "moves": {"max_step": 0.3, "td": {"uniform": [0.1, 0.15]}},
    }
    backend = SerialBackend()
    result = run_benchmark(spec, tmp_path, backend=backend, figures=False)
    # per tuned controller: 2 seeds × 3 trials × 1 task, 1 × (defaults + 2 seeds × 2), 2 test tasks × (1 + 2)
    assert backend.ran == {"pd-gravity": 17, "computed-torque": 17, "oracle": 2} and result.computed == 36
    entry = result.results["robots"]["planar_elbow"]
    scores = {s["task"]: s["ratios"] for s in entry["scores"]}
    for name, tuning in entry["tuning"].items():
        first, second = tuning["studies"]
        assert first["params"][0] == second["params"][0] and first["params"][1] != second["params"][1]
        assert set(tuning["test_by_seed"]) == {"0", "1"}
        values = sorted(tuning["test_by_seed"].values())
        assert tuning["spread"] == {"min": values[0], "median": pytest.approx(sum(values) / 2), "max": values[1]}
        picks = tuning["validation"]["picks"]
        preferred = min(
            (
                c
                for c in tuning["validation"]["candidates"]
                if c["seed"] is not None and c["trial"] == picks[str(c["seed"])]
            ),
            key=lambda c: c["validation"],
        )
        assert tuning["seed"] == preferred["seed"]
        variant = [scores[task][f"tuned/{name}"] for task in sorted(scores)]
        if tuning["adopted"]:  # the tuned variant's test rows are the preferred seed's pick's
            assert math.exp(sum(math.log(v) for v in variant) / 2) == pytest.approx(
                tuning["test_by_seed"][str(preferred["seed"])]
            )
        else:
            assert variant == [scores[task][f"defaults/{name}"] for task in sorted(scores)]
