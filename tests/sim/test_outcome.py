"""A run's outcome before and after: feasibility said before the run, and the status word after it.

The feasibility margins are checked against the elbow's analytic G of eq. (53); the CLI cases run
``elbowsat.cli.main`` in-process and read what it prints.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import AnalyticElbow

import elbowsat
from elbowsat.cli import main

BASE = Path(__file__).resolve().parents[2] / "robots" / "planar_elbow.urdf"


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_hold_and_path_demands_match_the_analytic_elbow(analytic_elbow: AnalyticElbow):
    """hold = |G(q_f)| + w̄ and path = max |D q̈_d + C q̇_d + G| + w̄, against ψ ū, from eq. (53)."""
    scenario = elbowsat.load_scenario("planar_elbow_binding")
    setup = scenario.build()
    report = scenario.feasibility(setup)
    psi, limit, w = 1.3, np.array([13.0, 4.0]), 0.01
    np.testing.assert_allclose(report.capacity, psi * limit)
    np.testing.assert_allclose(report.hold, np.abs(analytic_elbow.G(np.array([1.0, 2.0]))) + w, rtol=1e-9)
    peak = np.zeros(2)
    for t in np.arange(0.0, 0.5 + 1e-9, 1e-3):
        ref = setup.trajectory(float(t))
        tau = analytic_elbow.D(ref.q) @ ref.a + analytic_elbow.C(ref.q, ref.v) @ ref.v + analytic_elbow.G(ref.q)
        peak = np.maximum(peak, np.abs(tau))
    np.testing.assert_allclose(report.path, peak + w, rtol=1e-6)
    assert report.hold_feasible
    assert not report.path_feasible  # the bounds bind along this move: the scenario is built for it
    np.testing.assert_allclose(report.hold_margin, report.capacity - report.hold)


def test_the_path_demand_counts_the_plants_friction_and_armature(analytic_elbow: AnalyticElbow):
    """path = max |(D + J_a) q̈_d + C q̇_d + G + b q̇_d + f_c tanh(q̇_d / v_s)| + w̄, from eq. (53)."""
    b, fc, width, ja = np.array([0.5, 0.2]), np.array([0.3, 0.1]), 0.02, np.array([0.01, 0.02])
    plant = {"viscous_friction": b.tolist(), "coulomb_friction": fc.tolist(), "coulomb_width": width}
    scenario = elbowsat.Scenario.from_dict(
        {**elbowsat.load_scenario("planar_elbow_binding").to_dict(), "plant": {**plant, "armature": ja.tolist()}}
    )
    setup = scenario.build()
    report = scenario.feasibility(setup)
    peak = np.zeros(2)
    for t in np.arange(0.0, 0.5 + 1e-9, 1e-3):
        ref = setup.trajectory(float(t))
        tau = analytic_elbow.D(ref.q) @ ref.a + analytic_elbow.C(ref.q, ref.v) @ ref.v + analytic_elbow.G(ref.q)
        tau = tau + ja * ref.a + b * ref.v + fc * np.tanh(ref.v / width)
        peak = np.maximum(peak, np.abs(tau))
    np.testing.assert_allclose(report.path, peak + 0.01, rtol=1e-6)
    bare = elbowsat.load_scenario("planar_elbow_binding")
    assert np.all(report.path > bare.feasibility(bare.build()).path)  # friction and armature cost torque
    np.testing.assert_allclose(report.hold, np.abs(analytic_elbow.G(np.array([1.0, 2.0]))) + 0.01, rtol=1e-9)


def test_an_infeasible_hold_is_warned_before_the_run_and_the_run_still_runs():
    data = {"duration": 0.2, "plant": {"torque_limit": [13.0, 0.5]}}  # the forearm alone needs ~0.4 N·m
    with pytest.warns(elbowsat.FeasibilityWarning, match=r"holding q_f needs .* on joint 'elbow'.*no controller"):
        result = elbowsat.Scenario.from_dict(data).run()
    assert result.steps == 200
    feasibility = result.metrics()["feasibility"]
    assert feasibility["hold_feasible"] is False and feasibility["hold_margin"][1] < 0


def test_status_is_settled_or_not_settled_against_the_tolerance():
    weak = {"duration": 1.0, "plant": {"torque_limit": [13.0, 0.5]}}  # the forearm cannot be held at q_f
    short = elbowsat.Scenario.from_dict(weak).run()
    final = short.metrics()["final_tracking_error"]
    assert short.metrics()["status"] == "not_settled" and final > 0.01
    loose = elbowsat.Scenario.from_dict({**weak, "settle_tolerance": 2 * final}).run()
    assert loose.metrics()["status"] == "settled" and loose.metrics()["settle_tolerance"] == 2 * final


def test_diverged_is_its_own_status():
    result = elbowsat.Scenario.from_dict({"controller": "literal", "duration": 0.3, "trajectory": {"td": 0.4}}).run()
    assert result.metrics()["status"] == "diverged"


def test_cli_not_settled_warns_in_one_line_and_exits_0(tmp_path, capfd):
    scenario = _write(tmp_path / "short.toml", "duration = 0.3\nsettle_tolerance = 1e-9\n")
    code = main(["simulate", str(scenario), "--out", str(tmp_path / "run"), "--no-figures"])
    out, err = capfd.readouterr()
    assert code == 0
    assert "not_settled" in out
    warnings = [line for line in err.splitlines() if line.strip()]
    assert len(warnings) == 1 and warnings[0].startswith("elbowsat: warning: not settled: final ‖p‖")
    assert "largest saturated fraction" in warnings[0] and "hold margin" in warnings[0]
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["status"] == "not_settled" and "feasibility" in metrics


def test_cli_feasibility_warning_is_one_line_before_the_summary(tmp_path, capfd):
    scenario = _write(tmp_path / "weak.toml", "duration = 0.2\n[plant]\ntorque_limit = [13.0, 0.5]\n")
    code = main(["simulate", str(scenario), "--out", str(tmp_path / "run"), "--no-figures"])
    _, err = capfd.readouterr()
    assert code == 0
    lines = [line for line in err.splitlines() if line.strip()]
    assert "Traceback" not in err
    assert lines[0].startswith("elbowsat: warning: the arm cannot hold its start pose q0")
    assert lines[1].startswith("elbowsat: warning: holding q_f needs")
    assert all(line.startswith("elbowsat: warning: ") for line in lines)


def test_a_start_pose_the_bounds_cannot_hold_is_said_so(analytic_elbow: AnalyticElbow):
    """start = |G(q0)| + w̄ (eq. 53); above ψ ū the warning says the arm cannot hold its start (issue 22)."""
    data = {"duration": 0.1, "plant": {"torque_limit": [13.0, 0.5]}}
    scenario = elbowsat.Scenario.from_dict(data)
    setup = scenario.build()
    report = scenario.feasibility(setup)
    q0 = setup.trajectory(0.0).q
    np.testing.assert_allclose(report.start, np.abs(analytic_elbow.G(q0)) + 0.01, rtol=1e-9)
    assert not report.start_feasible and report.start_margin[1] < 0 <= report.start_margin[0]
    first = report.warnings(["shoulder", "elbow"])[0]
    assert first.startswith("the arm cannot hold its start pose q0") and "joint 'elbow'" in first
    assert "no controller can settle it" in first
    scenario = elbowsat.load_scenario("planar_elbow")
    assert scenario.feasibility(scenario.build()).start_feasible


def test_cli_accepts_a_gain_below_the_printed_lemma1_condition(tmp_path, capfd):
    """ERRATA 14: K = 0.2 on the elbow (2 λmin(K) = 0.4 < λmax(Ψ0) = 1) runs."""
    scenario = _write(tmp_path / "k.toml", "duration = 0.05\n[controller]\nK = 0.2\n")
    code = main(["simulate", str(scenario), "--out", str(tmp_path / "run"), "--no-figures"])
    capfd.readouterr()
    assert code == 0
    settings = json.loads((tmp_path / "run" / "scenario.json").read_text())
    assert settings["controller_options"] == {"K": 0.2}


URDF_CASES = {
    "negative mass": (
        lambda t: t.replace('<mass value="1.0"/>', '<mass value="-1.0"/>', 1),
        ("link 'link1'", "mass -1"),
    ),
    "negative inertia": (
        lambda t: t.replace('iyy="0.05"', 'iyy="-0.05"', 1),
        ("link 'link1'", "positive semi-definite"),
    ),
    "crossed limits": (
        lambda t: t.replace('lower="-3.14159265359" upper="3.14159265359"', 'lower="1.0" upper="-1.0"', 1),
        ("joint 'shoulder'", "lower limit 1 above upper limit -1"),
    ),
    "massless links": (
        lambda t: (
            t.replace('<mass value="1.0"/>', '<mass value="0.0"/>')
            .replace('iyy="0.08" iyz="0" izz="0.08"', 'iyy="0" iyz="0" izz="0"')
            .replace('ixx="0.001"', 'ixx="0"')
            .replace('iyy="0.05" iyz="0" izz="0.05"', 'iyy="0" iyz="0" izz="0"')
        ),
        ("D(q) is singular for joint",),
    ),
}


@pytest.mark.parametrize("case", sorted(URDF_CASES))
def test_bad_urdf_is_one_line_and_exit_2(case, tmp_path, capfd):
    change, fragments = URDF_CASES[case]
    urdf = _write(tmp_path / "arm.urdf", change(BASE.read_text(encoding="utf-8")))
    code = main(["simulate", "--robot", str(urdf), "--out", str(tmp_path / "run"), "--no-figures"])
    _, err = capfd.readouterr()
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and "Traceback" not in err
    assert len(lines) == 1 and lines[0].startswith("elbowsat: error: "), lines
    for fragment in fragments:
        assert fragment in lines[0]
    assert not (tmp_path / "run").exists()
