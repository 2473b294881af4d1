"""Time outside the URDF's joint ranges (sim/ranges.py): a metric of every run, and one warning line."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import elbowsat
from elbowsat.cli import main
from elbowsat.sim.ranges import outside_range, range_warning

#: A forearm too weak to hold itself (ū = 0.2 N·m against about 1.7 N·m of gravity): it falls through 1 rad.
FALLING = {"duration": 2.0, "plant": {"torque_limit": [13.0, 0.2]}, "trajectory": {"q0": [0.0, 0.5], "qf": [0.0, 0.9]}}


def test_outside_range_counts_samples_and_the_furthest_excursion(elbow):
    q = np.array([[0.0, 0.0], [0.0, 3.2], [-3.5, 3.0], [0.0, 0.0]])
    report = outside_range(elbow.model, q)
    assert report["outside_range_samples"] == 2
    assert set(report["range_excess"]) == {"shoulder", "elbow"}
    assert report["range_excess"]["elbow"]["past_by"] == pytest.approx(3.2 - np.pi)
    assert report["range_excess"]["shoulder"]["past_by"] == pytest.approx(3.5 - np.pi)
    assert outside_range(elbow.model, q[[0, 3]]) == {"outside_range_samples": 0, "range_excess": {}}
    assert range_warning({"range_excess": {}}, 0.0) is None


def test_a_run_that_leaves_a_range_reports_it_and_warns_once(tight_elbow_urdf):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = elbowsat.Scenario.from_dict({"robot": str(tight_elbow_urdf), **FALLING}).run()
    said = [str(w.message) for w in caught if "URDF range" in str(w.message)]
    assert len(said) == 1 and "\n" not in said[0]
    past = np.maximum(result.q[:, 1] - 1.0, -1.0 - result.q[:, 1])  # [rad], the forearm falls below −1 rad
    assert said[0].startswith("joints left their URDF range for")
    assert f"'elbow' ({past.max():.3g} past [-1, 1])" in said[0]
    assert 'joint_limits = "stop"' in said[0]
    metrics = result.metrics()
    assert metrics["outside_range_time_s"] == pytest.approx((past > 1e-9).sum() * 0.001)
    assert metrics["outside_range_time_s"] > 0.5
    assert metrics["range_excess"]["elbow"]["past_by"] == pytest.approx(past.max())


def test_with_end_stops_the_run_stays_near_the_range_and_does_not_warn(tight_elbow_urdf):
    stop = {**FALLING, "plant": {**FALLING["plant"], "joint_limits": "stop"}}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = elbowsat.Scenario.from_dict({"robot": str(tight_elbow_urdf), **stop}).run()
    assert not [w for w in caught if "URDF range" in str(w.message)]
    assert result.metrics()["range_excess"]["elbow"]["past_by"] < 0.02  # the stop's compliance, not 2 rad


def test_the_cli_says_it_once_and_metrics_json_holds_it(tight_elbow_urdf, tmp_path, capfd):
    scenario = tmp_path / "falling.toml"
    scenario.write_text(
        f'robot = "{tight_elbow_urdf}"\nduration = 2.0\n[plant]\ntorque_limit = [13.0, 0.2]\n'
        "[trajectory]\nq0 = [0.0, 0.5]\nqf = [0.0, 0.9]\n",
        encoding="utf-8",
    )
    main(["simulate", str(scenario), "--out", str(tmp_path / "run"), "--no-figures"])
    _, err = capfd.readouterr()
    lines = [line for line in err.splitlines() if "URDF range" in line]
    assert len(lines) == 1 and lines[0].startswith("elbowsat: warning: joints left their URDF range")
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["outside_range_time_s"] > 0.5 and "elbow" in metrics["range_excess"]
