"""mpc, mpc-oracle and optimal (Crocoddyl): bad input, the box, tracking, warm start, failed solves, the optimum.

The closed-loop tests are marked ``mpc``: they need a Crocoddyl that matches the installed Pinocchio
(``import_crocoddyl`` checks it by comparing Crocoddyl's forward dynamics with ``pin.aba``), as the
mpc extra's Pinocchio 3 stack gives. Where it does not, conftest skips them with that one-line
reason, or fails them under ``ELBOWSAT_REQUIRE_MPC=1`` (CI's first stage). The bad-input tests run
everywhere, on the newest Pinocchio too.
"""

from __future__ import annotations

import json
import sys
import types

import numpy as np
import pinocchio as pin
import pytest

import elbowsat
from elbowsat.cli import main
from elbowsat.compare import add_optimum_ratios, default_controllers, parse_controllers
from elbowsat.controllers import CONTROLLERS, ocp
from elbowsat.controllers.mpc import MPCController, MPCOptions, MPCOracleController
from elbowsat.controllers.optimal import OptimalController, OptimalOptions
from elbowsat.exceptions import InvalidGainError, MissingExtraError, ScenarioError

LIMIT = np.array([13.0, 4.0])
#: Section 4's move in t_d = 0.5 s (the bounds bind), cut short.
BINDING = {"duration": 1.0, "trajectory": {"td": 0.5}}


@pytest.fixture
def no_crocoddyl(monkeypatch):
    """Crocoddyl made unimportable (``sys.modules['crocoddyl'] = None``) and the check forgotten."""
    monkeypatch.setitem(sys.modules, "crocoddyl", None)
    monkeypatch.setattr(ocp, "_CHECKED", [])


# --- bad input (no Crocoddyl needed) ---------------------------------------------------------


@pytest.mark.parametrize("name", ["mpc", "mpc-oracle", "optimal"])
def test_missing_crocoddyl_is_one_line_naming_the_extra(no_crocoddyl, name):
    scenario = elbowsat.Scenario.from_dict({"duration": 0.01}, controller=name)
    with pytest.raises(MissingExtraError) as info:
        scenario.run()
    message = str(info.value)
    assert "pip install 'elbowsat[mpc]'" in message and "\n" not in message
    assert isinstance(info.value, ImportError)


def test_missing_crocoddyl_from_the_cli_exits_2(no_crocoddyl, tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    code = main(["simulate", "--controller", "mpc", "--out", "run"])
    err = capfd.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert "pip install 'elbowsat[mpc]'" in lines[0]


def test_compare_leaves_them_out_of_its_default_list_without_crocoddyl(no_crocoddyl):
    names, left_out = default_controllers()
    assert {"mpc", "mpc-oracle", "optimal"} == set(left_out)
    assert "pip install 'elbowsat[mpc]'" in left_out["mpc"]
    assert parse_controllers(None) == names and "pid-antiwindup" in names
    assert parse_controllers("proposed,mpc") == ["proposed", "mpc"]  # named, it runs (and fails in its row)


def test_a_crocoddyl_for_another_pinocchio_is_refused_with_the_command_of_a_working_stack(monkeypatch):
    """A Crocoddyl whose dynamics disagree with pin.aba (as 3.2 with pin 4 does): one line, the mpc extra's install."""
    fake = types.ModuleType("crocoddyl")
    fake.__version__ = "3.2.1"  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "crocoddyl", fake)
    monkeypatch.setattr(ocp, "_CHECKED", [])
    monkeypatch.setattr(ocp, "_matches_pinocchio", lambda module: module is not fake)
    with pytest.raises(MissingExtraError) as info:
        ocp.import_crocoddyl()
    message = str(info.value)
    assert "Crocoddyl 3.2.1 was built for another Pinocchio" in message and "\n" not in message
    assert message.endswith("pip install 'elbowsat[mpc]'")


@pytest.mark.mpc
def test_the_installed_pair_agrees_with_pin_aba_on_every_shipped_arm():
    """Crocoddyl's free forward dynamics against pin.aba at seeded states of the elbow, UR5 and Panda."""
    crocoddyl = ocp.import_crocoddyl()
    rng = np.random.default_rng(19)
    for name in ("planar_elbow", "ur5", "panda"):
        model = elbowsat.load_robot(name).model
        data = model.createData()
        state = crocoddyl.StateMultibody(model)
        actuation = crocoddyl.ActuationModelFull(state)
        dynamics = crocoddyl.DifferentialActionModelFreeFwdDynamics(
            state, actuation, crocoddyl.CostModelSum(state, model.nv)
        )
        computed = dynamics.createData()
        for _ in range(5):
            q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
            v, tau = rng.uniform(-1.0, 1.0, model.nv), rng.uniform(-5.0, 5.0, model.nv)
            dynamics.calc(computed, np.concatenate([q, v]), tau)
            expected = pin.aba(model, data, q, v, tau)
            # the same recursive algorithm in the same library: agreement to round-off of |a|
            np.testing.assert_allclose(computed.xout, expected, rtol=1e-9, atol=1e-9 * (1.0 + np.abs(expected).max()))


@pytest.mark.mpc
def test_compare_runs_mpc_and_mpc_oracle_by_default_where_the_stack_works():
    names, left_out = default_controllers()
    assert {"mpc", "mpc-oracle", "optimal"} <= set(names) and not left_out


@pytest.mark.parametrize(
    ("options", "fragment"),
    [
        ({"horizon": 0.0}, "horizon must be positive"),
        ({"horizon": -0.2}, "horizon must be positive"),
        ({"solve_rate": 300.0}, "must divide the control rate 1000 Hz"),
        ({"solve_rate": 2000.0}, "must divide the control rate"),
        ({"knot": 0.5, "horizon": 0.2}, "must not exceed horizon"),
        ({"max_iterations": 0}, "max_iterations must be a positive integer"),
        ({"integrator": "rk2"}, "'euler', 'rk4'"),
        ({"position": -1.0}, "position must be non-negative"),
        ({"Lambda": 1.0}, "'horizon'"),
    ],
)
@pytest.mark.parametrize("name", ["mpc", "mpc-oracle"])
def test_bad_mpc_options_are_one_line_errors(no_crocoddyl, name, options, fragment):
    scenario = elbowsat.Scenario.from_dict({"controller": name, "controller_options": options})
    with pytest.raises((InvalidGainError, ScenarioError)) as info:
        scenario.build()
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_bad_optimal_options(no_crocoddyl):
    for options, fragment in (({"knot": 0.0}, "knot must be positive"), ({"settle": -1.0}, "settle must be positive")):
        with pytest.raises(InvalidGainError, match=fragment):
            OptimalOptions(**options)


def test_the_references_need_the_plant(elbow):
    for cls in (MPCOracleController, OptimalController):
        with pytest.raises(ScenarioError, match="true plant"):
            cls.from_options(elbow, dt=0.001, torque_limit=LIMIT, options={})
        assert cls.is_reference
    assert not MPCController.is_reference
    assert {"mpc", "mpc-oracle", "optimal"} <= set(CONTROLLERS)


def test_optimum_ratios():
    rows = [
        {"controller": "proposed", "rms_tracking_error": 0.3, "diverged": False},
        {"controller": "optimal", "rms_tracking_error": 0.1, "diverged": False},
        {"controller": "mpc", "error": "failed"},
    ]
    assert add_optimum_ratios(rows) == pytest.approx(0.1)
    assert rows[0]["rms_ratio_to_optimal"] == pytest.approx(3.0)
    assert rows[1]["rms_ratio_to_optimal"] == pytest.approx(1.0)
    assert "rms_ratio_to_optimal" not in rows[2]
    assert add_optimum_ratios(rows[:1]) is None


# --- closed loop (a matching Crocoddyl) -----------------------------------------------------


@pytest.mark.mpc
def test_mpc_respects_the_box_and_tracks_on_the_elbow():
    """Binding elbow move for 1 s: |u| ≤ ū on every sample, the bound is used, no violation, no failed solve."""
    result = elbowsat.Scenario.from_dict(BINDING, controller="mpc").run()
    metrics = result.metrics()
    assert not result.diverged
    assert np.all(np.abs(result.u) <= LIMIT)
    assert metrics["limit_violations"] == 0 and metrics["saturated_time_s"] > 0.05
    stats = metrics["controller_statistics"]
    assert stats["solves"] == 100 and stats["failed_solves"] == 0  # 100 Hz for 1 s
    # it tracks: the error at the end of the motion's second half is well below the move (2.2 rad)
    assert metrics["final_tracking_error"] < 0.1, metrics["final_tracking_error"]


@pytest.mark.mpc
def test_mpc_oracle_uses_the_true_plant():
    setup = elbowsat.Scenario.from_dict({"plant": {"payload": 0.3}}, controller="mpc-oracle").build()
    controller = setup.controller
    assert controller.dynamics is setup.plant.model
    np.testing.assert_allclose(controller.ocp.bound, setup.plant.input_scaling * LIMIT)


@pytest.mark.mpc
def test_the_warm_start_is_the_shifted_plan_and_saves_iterations(elbow):
    options = MPCOptions(horizon=0.1, knot=0.01, solve_rate=100.0, max_iterations=50)
    controller = MPCController(elbow, dt=0.001, torque_limit=LIMIT, options=options)
    q0, zero = np.zeros(2), np.zeros(2)
    q_d = np.array([0.3, 0.6])
    controller.update(q0, zero, q_d, zero, zero)  # cold solve at t = 0
    plan, cold = controller.plan, controller.ocp.solver.iter
    xs, us = controller.ocp.shifted(plan, 0.0)
    np.testing.assert_allclose(xs, plan.xs, rtol=0, atol=1e-12)
    np.testing.assert_allclose(us, plan.us, rtol=0, atol=1e-12)
    xs, us = controller.ocp.shifted(plan, 0.02)  # two knots later, the last held
    np.testing.assert_allclose(xs[:-2], plan.xs[2:], rtol=0, atol=1e-12)
    np.testing.assert_allclose(us[:-2], plan.us[2:], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(us[-1], plan.us[-1])
    # at the next solve, the shifted plan from the predicted state needs fewer iterations than a cold start
    x_next = controller.ocp.interpolate(plan, 0.01)[1]
    for _ in range(9):
        controller.update(x_next[:2], x_next[2:], q_d, zero, zero)
    controller.update(x_next[:2], x_next[2:], q_d, zero, zero)
    warm = controller.ocp.solver.iter
    assert controller.solves == 2
    assert warm <= cold


@pytest.mark.mpc
def test_a_failed_solve_keeps_the_last_plan_and_is_counted(elbow, monkeypatch, tmp_path):
    scenario = elbowsat.Scenario.from_dict({**BINDING, "duration": 0.2}, controller="mpc")
    setup = scenario.build()
    solve = setup.controller.ocp.solve
    calls = {"n": 0}

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] % 2 == 0:
            raise FloatingPointError("non-finite solution")
        return solve(*args, **kwargs)

    monkeypatch.setattr(setup.controller.ocp, "solve", flaky)
    result = scenario.run(setup=setup)
    assert not result.diverged and result.steps == 200
    assert np.all(np.abs(result.u) <= LIMIT)
    result.save(tmp_path)
    stats = json.loads((tmp_path / "metrics.json").read_text())["controller_statistics"]
    assert stats["solves"] == 20 and stats["failed_solves"] == 10


@pytest.mark.slow
@pytest.mark.mpc
def test_the_optimum_beats_proposed_on_a_short_binding_move():
    """The offline optimum (5 ms knots, RK4, the motion and 0.5 s after it) has an RMS ≤ proposed's."""
    values = {**BINDING, "controller_options": {"knot": 0.005, "integrator": "rk4", "settle": 0.5}}
    optimum = elbowsat.Scenario.from_dict(values, controller="optimal").run().metrics()
    proposed = elbowsat.Scenario.from_dict(BINDING, controller="proposed").run().metrics()
    assert optimum["limit_violations"] == 0
    assert optimum["rms_tracking_error"] <= proposed["rms_tracking_error"]
    assert optimum["controller_statistics"]["knots"] == 200


@pytest.mark.mpc
def test_the_optimum_needs_the_trajectory(elbow):
    controller = OptimalController(elbow, torque_limit=LIMIT)
    with pytest.raises(ScenarioError, match="trajectory and the duration"):
        controller.update(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2))
