"""End stops at the URDF's joint ranges (plants/end_stop.py), in the Pinocchio and the MuJoCo plant."""

from __future__ import annotations

import numpy as np
import pytest

import elbowsat
from elbowsat.exceptions import InvalidGainError
from elbowsat.plants import PinocchioPlant
from elbowsat.plants.end_stop import STOP_FREQUENCY, EndStops, check_end_stops


def test_the_stop_resists_only_past_the_range(elbow):
    stops = EndStops(elbow.model, np.array([0.25, 0.05]))
    assert not stops.torque(np.array([3.0, -3.0]), np.array([5.0, 5.0])).any()  # inside [−π, π]
    past = stops.torque(np.array([0.0, np.pi + 0.01]), np.array([0.0, 2.0]))
    k, c = 0.05 * STOP_FREQUENCY**2, 2 * 0.05 * STOP_FREQUENCY
    np.testing.assert_allclose(past, [0.0, k * 0.01 + c * 2.0])  # resists, as friction does: subtracted from τ
    below = stops.torque(np.array([-np.pi - 0.02, 0.0]), np.array([-1.0, 0.0]))
    assert below[0] == pytest.approx(0.25 * STOP_FREQUENCY**2 * -0.02 - 2 * 0.25 * STOP_FREQUENCY)


def test_continuous_joints_have_no_stop(continuous_elbow_urdf):
    robot = elbowsat.load_robot(continuous_elbow_urdf, torque_limit=[13.0, 4.0])
    stops = EndStops(robot.model, np.ones(2))
    assert stops.q_index.size == 0 and not stops.torque(np.array([1.0, 0.0, 1.0, 0.0]), np.ones(2)).any()


def _drop(robot, joint_limits, kernel="numpy", steps=400):
    """The forearm thrown at its upper limit at 5 rad/s, no torque: the largest elbow angle reached."""
    plant = PinocchioPlant(robot, joint_limits=joint_limits, kernel=kernel)
    q, v, top = np.array([0.0, 0.9]), np.array([0.0, 5.0]), -np.inf
    for _ in range(steps):
        step = plant.step(q, v, np.zeros(2), 0.001)
        q, v = step.q, step.v
        top = max(top, q[1])
    return top, q, v


@pytest.mark.parametrize("kernel", ["numpy", "numba"])
def test_the_pinocchio_stop_holds_the_joint_near_its_limit(tight_elbow_urdf, kernel):
    if kernel == "numba":
        pytest.importorskip("numba")
    robot = elbowsat.load_robot(tight_elbow_urdf)
    free_top, _, _ = _drop(robot, "free", kernel)
    top, q, v = _drop(robot, "stop", kernel)
    assert free_top > 1.5  # without a stop it swings far past 1 rad
    assert 1.0 < top < 1.02 and np.all(np.isfinite(q)) and abs(v[1]) < 1.0  # the stop caught it within 20 mrad


def test_a_run_inside_the_ranges_is_the_same_bit_for_bit(tight_elbow_urdf):
    def run(joint_limits):
        return elbowsat.Scenario.from_dict(
            {"robot": str(tight_elbow_urdf), "duration": 1.0, "plant": {"joint_limits": joint_limits}}
        ).run()

    free, stop = run("free"), run("stop")
    assert free.metrics()["outside_range_time_s"] == 0.0
    for name in ("q", "v", "u"):
        assert np.array_equal(getattr(free, name), getattr(stop, name)), name
    assert stop.info.plant["joint_limits"] == "stop"
    # the controllers are told nothing of the stops
    assert free.info.controller_settings == stop.info.controller_settings


def test_the_mujoco_stop_is_its_own_limit_constraint(tight_elbow_urdf):
    pytest.importorskip("mujoco")
    from elbowsat.plants import MujocoPlant

    robot = elbowsat.load_robot(tight_elbow_urdf)
    tops = {}
    for joint_limits in ("free", "stop"):
        plant = MujocoPlant(robot, joint_limits=joint_limits)
        assert bool(plant.mj_model.jnt_limited[1]) is (joint_limits == "stop")
        q, v, top = np.array([0.0, 0.9]), np.array([0.0, 5.0]), -np.inf
        for _ in range(400):
            step = plant.step(q, v, np.zeros(2), 0.001)
            q, v, top = step.q, step.v, max(top, step.q[1])
        tops[joint_limits] = top
    assert tops["free"] > 1.5 and 1.0 < tops["stop"] < 1.1


def test_a_period_too_long_for_the_stop_is_refused_in_one_line():
    check_end_stops("stop", 0.003, 1)
    with pytest.raises(InvalidGainError, match=r"at dt = 0.01 s give plant.substeps = 4 or more"):
        check_end_stops("stop", 0.01, 1)
    check_end_stops("stop", 0.01, 4)
    check_end_stops("free", 1.0, 1)
    with pytest.raises(elbowsat.ScenarioError, match=r"plant.joint_limits must be 'free' or 'stop', got 'hard'"):
        elbowsat.Scenario.from_dict({"plant": {"joint_limits": "hard"}}).build()
    with pytest.raises(elbowsat.ScenarioError, match=r"substeps = 4 or more"):
        elbowsat.Scenario.from_dict({"dt": 0.01, "plant": {"joint_limits": "stop"}}).build()
