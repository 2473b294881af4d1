"""The benchmark checks itself (issue 28, item 4): an A/A comparison names no winner, a planted gap names the right one.

Both are real benchmark runs (:func:`elbowsat.benchmark.run_benchmark`) of a tiny spec on the planar
elbow: short moves, 8 held-out tasks, the oracle as the reference (no Crocoddyl), and a real tuning
of 6 trials (the defaults, three random draws, two of TPE) on 2 training tasks, chosen on 2
validation tasks. The tuner draws the same trials for every controller (common random numbers,
:func:`elbowsat.benchmark.tuning._seed`), so a renamed copy is tuned to the same gains and the
verdict is the controllers', not the tuner's draw. The second controller of each pair is a
test-only subclass of ``pd-gravity`` registered in ``CONTROLLERS`` for the test's duration. A
process pool's workers would not know it (they import a fresh ``elbowsat.controllers``), so these
runs use ``sweep_helpers.SerialBackend``, which runs each job in this process; the pool itself is
tested in tests/sweep/.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray
from sweep_helpers import SerialBackend

from elbowsat.benchmark import run_benchmark
from elbowsat.benchmark.report import verdict
from elbowsat.controllers import CONTROLLERS
from elbowsat.controllers.pd_gravity import PDGravityController

#: The handicapped copy delivers this share of its torque: a weaker actuator it does not know about.
TORQUE_SCALE = 0.8
#: Tasks per cell: 2/2⁸ ≈ 0.008, so one comparison can be shown at α = 0.05.
TEST_TASKS = 8


class RenamedCopy(PDGravityController):
    """``pd-gravity`` under another name: tuned and scored as a controller of its own."""

    name = "pd-gravity-copy"


class Handicapped(PDGravityController):
    """``pd-gravity`` whose torque reaches the arm scaled by :data:`TORQUE_SCALE`."""

    name = "pd-gravity-weak"

    def update(self, *inputs: NDArray[np.float64]) -> NDArray[np.float64]:
        """``pd-gravity``'s torque for (q, v, q_d, v_d, a_d), times :data:`TORQUE_SCALE`."""
        return TORQUE_SCALE * super().update(*inputs)


def _run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, other: type[PDGravityController]) -> dict[str, Any]:
    """The tiny benchmark of ``pd-gravity`` against ``other``, registered before the spec is read."""
    monkeypatch.setitem(CONTROLLERS, other.name, other)
    spec = {
        "seed": 11,
        "robots": ["planar_elbow"],
        "controllers": ["pd-gravity", other.name],
        "reference": "oracle",
        "trials": 6,
        "train": 2,
        "validation": 2,
        "test": TEST_TASKS,
        "settle_time": 0.2,
        "moves": {"max_step": 0.5, "td": {"uniform": [0.3, 0.5]}},
        "plants": {"plant.payload": {"uniform": [0.0, 0.3]}},
    }
    result = run_benchmark(spec, tmp_path / "out", backend=SerialBackend(), figures=False)
    return {"results": result.results, "report": result.report.read_text()}


def _tuned(scores: list[dict[str, Any]], name: str) -> np.ndarray:
    return np.array([s["ratios"][f"tuned/{name}"] for s in scores])


@pytest.mark.slow
def test_a_controller_against_a_renamed_copy_of_itself_is_level(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run = _run(tmp_path, monkeypatch, RenamedCopy)
    entry = run["results"]["robots"]["planar_elbow"]
    # the truth is "no difference": the same law, tuned on the same draws to the same gains, task by task
    tuning = entry["tuning"]
    assert tuning["pd-gravity"]["values"] == tuning[RenamedCopy.name]["values"]
    assert tuning["pd-gravity"]["gains"] == tuning[RenamedCopy.name]["gains"]
    assert np.array_equal(_tuned(entry["scores"], "pd-gravity"), _tuned(entry["scores"], RenamedCopy.name))
    for regime, summary in entry["summary"].items():
        if not summary["tasks"]:
            continue
        decision = summary["decision"]
        assert decision["winner"] is None, regime
        assert decision["level"] == ["pd-gravity", RenamedCopy.name], regime
        assert summary["pairs"]["pd-gravity"][RenamedCopy.name]["ratio"] == 1.0
    assert entry["summary"]["all"]["decision"]["tasks"] == TEST_TASKS
    assert "winner" not in " ".join(line for line in run["report"].splitlines() if line.startswith("| planar_elbow"))
    assert f"level: pd-gravity, {RenamedCopy.name}" in run["report"]


@pytest.mark.slow
def test_a_planted_gap_names_the_right_winner(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    run = _run(tmp_path, monkeypatch, Handicapped)
    entry = run["results"]["robots"]["planar_elbow"]
    # the handicap's cost, measured on the held-out tasks at the variant the report ranks
    weak, strong = _tuned(entry["scores"], Handicapped.name), _tuned(entry["scores"], "pd-gravity")
    assert math.exp(np.mean(np.log(weak / strong))) >= 1.5
    summary = entry["summary"]["all"]
    assert summary["decision"]["winner"] == "pd-gravity" and summary["decision"]["level"] == ["pd-gravity"]
    assert summary["pairs"][Handicapped.name]["pd-gravity"]["ratio_low"] > 1.0
    assert "winner: pd-gravity" in run["report"] and "**Winner: pd-gravity**" in run["report"]
    # a cell with fewer tasks than the exact test needs names no winner, however large the gap
    for summary in entry["summary"].values():
        floor = summary["caveats"]["smallest_p"]
        if summary["tasks"] and floor > summary["caveats"]["alpha"]:
            assert summary["decision"] is None or summary["decision"]["winner"] is None
            assert verdict(summary).startswith(("level", "–"))
