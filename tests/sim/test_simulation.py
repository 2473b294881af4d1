"""The sampled-data loop: what it records, how it counts violations, and how it stops a diverging run."""

from __future__ import annotations

import json

import numpy as np
import pytest

import elbowsat
from elbowsat.controllers.base import Controller, ControllerState


class ConstantTorque(Controller):
    """A controller that commands the same torque on every sample, unclipped (to exercise the plant)."""

    name = "constant"

    def __init__(self, model, torque, **kwargs):
        super().__init__(model, **kwargs)
        self.torque = np.asarray(torque, dtype=float)
        self.updates = 0
        self.resets = 0

    def update(self, q, v, q_d, v_d, a_d):
        self.updates += 1
        return self.torque.copy()

    def reset(self):
        self.resets += 1

    @property
    def state(self):
        zero = np.zeros(self.nv)
        return ControllerState(self.torque, self.torque, zero, zero, np.zeros(0), 0.0, 0.0)


@pytest.fixture(scope="module")
def diverging_result():
    """The literal law on the elbow with t_d = 0.4 s: the bounds bind at once and it blows up (ERRATA 9)."""
    return elbowsat.Scenario.from_dict({"controller": "literal", "duration": 1.0, "trajectory": {"td": 0.4}}).run()


def test_diverging_run_is_marked_and_stops(diverging_result):
    result = diverging_result
    assert result.diverged
    assert 0 < result.steps < 100  # within tens of milliseconds, far short of the 1000 samples asked
    reason = result.info.divergence_reason
    assert isinstance(reason, str) and reason
    assert "\n" not in reason


def test_diverging_run_keeps_its_samples(diverging_result):
    result = diverging_result
    for name, array in result.arrays().items():
        assert array.shape[0] == result.steps, name
    np.testing.assert_allclose(result.t, np.arange(result.steps) * 0.001)
    # what the plant saw stays finite and bounded: the controller's blow-up never reached the arm
    assert np.all(np.isfinite(result.q)) and np.all(np.isfinite(result.v))
    assert np.all(np.abs(result.u) <= np.array([13.0, 4.0]))
    assert result.metrics()["limit_violations"] == 0
    # and the bound did bind before the blow-up
    assert np.any(result.delta != 0.0)


def test_diverging_run_saves(diverging_result, tmp_path):
    run, metrics = diverging_result.save(tmp_path / "diverged")
    assert run.name == "run.npz" and run.is_file()
    assert metrics.name == "metrics.json" and metrics.is_file()
    content = json.loads(metrics.read_text())
    assert content["diverged"] is True
    assert content["steps"] == diverging_result.steps
    loaded = elbowsat.load_result(tmp_path / "diverged")
    assert loaded.diverged
    np.testing.assert_array_equal(loaded.q, diverging_result.q)


def test_closed_loop_records_consistent_series(elbow):
    controller = elbowsat.AdaptiveSaturatedController(elbow)
    plant = elbowsat.PinocchioPlant(elbow, input_scaling=1.3, disturbance=0.01, rng=np.random.default_rng(0))
    trajectory = elbowsat.Cubic(elbow.model, [0.0, 0.0], [1.0, 2.0], 1.0)
    result = elbowsat.simulate(controller, plant, trajectory, 0.3)
    assert result.steps == 300
    assert not result.diverged
    t = np.arange(300) * 0.001
    np.testing.assert_allclose(result.t, t)
    for k in (0, 150, 299):
        ref = trajectory(t[k])
        np.testing.assert_allclose(result.q_d[k], ref.q)
        np.testing.assert_allclose(result.v_d[k], ref.v)
        np.testing.assert_allclose(result.a_d[k], ref.a)
    np.testing.assert_allclose(result.p, result.q - result.q_d, atol=1e-15)
    np.testing.assert_allclose(result.r, (result.v - result.v_d) + controller.Lambda * result.p, atol=1e-15)
    np.testing.assert_allclose(result.delta, result.u - result.v_cmd, atol=1e-12)
    assert np.all(np.abs(result.w) <= 0.01)
    np.testing.assert_array_equal(result.q[0], [0.0, 0.0])
    np.testing.assert_array_equal(result.v[0], [0.0, 0.0])
    # each sample is the plant stepped from the previous one (re-run the plant with the logged torques)
    replay = elbowsat.PinocchioPlant(elbow, input_scaling=1.3, disturbance=0.01, rng=np.random.default_rng(0))
    q, v = result.q[0], result.v[0]
    for k in range(20):
        step = replay.step(q, v, result.u[k], 0.001)
        q, v = step.q, step.v
        np.testing.assert_array_equal(q, result.q[k + 1])
        np.testing.assert_array_equal(v, result.v[k + 1])


def test_series_are_read_only(elbow):
    controller = elbowsat.AdaptiveSaturatedController(elbow)
    plant = elbowsat.PinocchioPlant(elbow)
    result = elbowsat.simulate(controller, plant, elbowsat.Cubic(elbow.model, [0.0, 0.0], [1.0, 2.0], 1.0), 0.02)
    for name, array in result.arrays().items():
        assert not array.flags.writeable, name


def test_controller_is_reset_before_the_run(elbow):
    controller = elbowsat.AdaptiveSaturatedController(elbow)
    trajectory = elbowsat.Cubic(elbow.model, [0.0, 0.0], [1.0, 2.0], 1.0)
    first = elbowsat.simulate(controller, elbowsat.PinocchioPlant(elbow), trajectory, 0.1)
    second = elbowsat.simulate(controller, elbowsat.PinocchioPlant(elbow), trajectory, 0.1)
    np.testing.assert_array_equal(first.u, second.u)
    np.testing.assert_array_equal(first.theta_hat, second.theta_hat)


def test_violations_are_counted(elbow):
    controller = ConstantTorque(elbow, [20.0, 1.0])  # joint 1 over its 13 N·m bound
    plant = elbowsat.PinocchioPlant(elbow)
    trajectory = elbowsat.Cubic(elbow.model, [0.0, 0.0], [0.0, 0.0], 1.0)
    result = elbowsat.simulate(controller, plant, trajectory, 0.05)
    assert controller.resets == 1
    assert result.steps == 50 and controller.updates == 50
    assert result.metrics()["limit_violations"] == 50
    np.testing.assert_array_equal(result.u, np.tile([13.0, 1.0], (50, 1)))  # what the actuators applied


def test_no_violation_at_the_bound(elbow):
    controller = ConstantTorque(elbow, [13.0, -4.0])
    result = elbowsat.simulate(
        controller, elbowsat.PinocchioPlant(elbow), elbowsat.Cubic(elbow.model, [0.0, 0.0], [0.0, 0.0], 1.0), 0.02
    )
    assert result.metrics()["limit_violations"] == 0
    np.testing.assert_array_equal(result.metrics()["saturated_fraction"], [1.0, 1.0])


def test_runaway_velocity_stops_the_run(elbow):
    """With a huge bound and torque the arm spins past 1000 rad/s within a few samples."""
    robot = elbowsat.load_robot("planar_elbow", torque_limit=[1e6, 1e6])
    controller = ConstantTorque(robot, [1e6, 1e6])
    plant = elbowsat.PinocchioPlant(robot)
    result = elbowsat.simulate(controller, plant, elbowsat.Cubic(robot.model, [0.0, 0.0], [0.0, 0.0], 1.0), 1.0)
    assert result.diverged
    assert "runaway" in result.info.divergence_reason
    assert result.steps < 10
    assert np.all(np.isfinite(result.v))


def test_initial_configuration_override(elbow):
    controller = ConstantTorque(elbow, [0.0, 0.0])
    trajectory = elbowsat.Cubic(elbow.model, [0.0, 0.0], [1.0, 2.0], 1.0)
    result = elbowsat.simulate(controller, elbowsat.PinocchioPlant(elbow), trajectory, 0.01, q0=np.array([0.5, -0.5]))
    np.testing.assert_array_equal(result.q[0], [0.5, -0.5])
    np.testing.assert_allclose(result.p[0], [0.5, -0.5])


def test_wrong_length_initial_configuration(elbow):
    controller = ConstantTorque(elbow, [0.0, 0.0])
    trajectory = elbowsat.Cubic(elbow.model, [0.0, 0.0], [1.0, 2.0], 1.0)
    with pytest.raises(elbowsat.ShapeError, match="q0 must have length 2"):
        elbowsat.simulate(controller, elbowsat.PinocchioPlant(elbow), trajectory, 0.01, q0=np.zeros(3))


def test_progress_is_reported(elbow):
    calls = []
    controller = ConstantTorque(elbow, [0.0, 0.0])
    trajectory = elbowsat.Cubic(elbow.model, [0.0, 0.0], [0.0, 0.0], 1.0)
    elbowsat.simulate(
        controller, elbowsat.PinocchioPlant(elbow), trajectory, 0.2, progress=lambda k, n: calls.append((k, n))
    )
    assert calls[-1] == (200, 200)
    assert all(n == 200 for _, n in calls)
    assert [k for k, _ in calls] == sorted(k for k, _ in calls)


def test_info_is_recorded(elbow):
    controller = ConstantTorque(elbow, [0.0, 0.0])
    trajectory = elbowsat.Cubic(elbow.model, [0.0, 0.0], [0.0, 0.0], 1.0)
    result = elbowsat.simulate(controller, elbowsat.PinocchioPlant(elbow), trajectory, 0.01, meta={"note": "hello"})
    assert result.info.extra == {"note": "hello"}
    assert result.info.robot == "planar_elbow"
    assert result.info.controller == "constant"
    assert result.info.dt == 0.001
    assert result.info.torque_limit.tolist() == [13.0, 4.0]
    assert result.info.diverged is False
