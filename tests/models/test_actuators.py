"""The actuators' record owns ū and Ψ: one validation, one error type, the clip, the at-bound test, ψ ū.

The scenario path is followed from the TOML's ``[plant] torque_limit`` to the clip: ū is checked
once, and the robot, the plant and the controller hold the same read-only array.
"""

from __future__ import annotations

import numpy as np
import pytest

import elbowsat
from elbowsat.models import actuators as actuators_module
from elbowsat.models.actuators import AT_BOUND, Actuators, at_bound, saturate


def test_a_scalar_is_broadcast_and_the_arrays_are_read_only_copies():
    limit = np.array([13.0, 4.0])
    record = Actuators.of(2, limit, 1.3)
    limit[0] = -1.0  # the record keeps its own copy
    np.testing.assert_array_equal(record.limit, [13.0, 4.0])
    np.testing.assert_array_equal(record.scaling, [1.3, 1.3])
    for array in (record.limit, record.scaling):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0
    with pytest.raises(AttributeError):
        record.limit = np.ones(2)  # type: ignore[misc]


@pytest.mark.parametrize(
    ("limit", "scaling", "message"),
    [
        ([13.0], 1.0, r"^plant\.torque_limit must have 2 entries, one per joint \(nv = 2\), got 1$"),
        ([13.0, 0.0], 1.0, r"^plant\.torque_limit must be positive finite numbers"),
        ([13.0, np.inf], 1.0, r"^plant\.torque_limit must be positive finite numbers"),
        ([13.0, np.nan], 1.0, r"^plant\.torque_limit must be positive finite numbers"),
        (-1.0, 1.0, r"^plant\.torque_limit must be positive finite numbers"),
        ("many", 1.0, r"^plant\.torque_limit must be a number or 2 numbers"),
        (13.0, [1.0, 1.0, 1.0], r"^plant\.input_scaling must have 2 entries"),
        (13.0, [1.0, 0.0], r"^plant\.input_scaling must be positive finite numbers \(Ψ of Assumption 1\)"),
    ],
)
def test_bad_numbers_are_one_line_actuator_errors_naming_the_key(limit, scaling, message):
    with pytest.raises(elbowsat.ActuatorError, match=message) as info:
        Actuators.of(2, limit, scaling, where="plant.")
    assert "\n" not in str(info.value)
    assert isinstance(info.value, elbowsat.ElbowsatError) and isinstance(info.value, ValueError)


def test_the_record_cannot_be_built_around_its_checks():
    with pytest.raises(elbowsat.ActuatorError, match="torque_limit must be positive"):
        Actuators(np.array([1.0, -1.0]), np.ones(2))
    with pytest.raises(elbowsat.ActuatorError, match="one length"):
        Actuators(np.ones(2), np.ones(3))


def test_clip_at_bound_and_capacity():
    record = Actuators.of(3, [13.0, 4.0, 1.0], [1.3, 0.9, 1.0])
    v = np.array([20.0, -4.0, 0.5])
    np.testing.assert_array_equal(record.clip(v), saturate(v, record.limit))
    np.testing.assert_array_equal(record.clip(v), [13.0, -4.0, 0.5])
    np.testing.assert_allclose(record.capacity, [16.9, 3.6, 1.0], rtol=1e-15)
    # at the bound to the last few bits of ū, and not below
    u = np.array([13.0 * (1 - 1e-10), -4.0, 1.0 * (1 - 1e-8)])
    np.testing.assert_array_equal(record.at_bound(u), [True, True, False])
    np.testing.assert_array_equal(at_bound(u, record.limit), record.at_bound(u))
    rows = np.vstack([u, np.zeros(3)])  # a run's torques, row by row
    np.testing.assert_array_equal(record.at_bound(rows), [[True, True, False], [False, False, False]])
    assert AT_BOUND == 1.0 - 1e-9


def test_with_scaling_shares_the_bound_and_checks_only_the_scaling():
    record = Actuators.of(2, [13.0, 4.0])
    scaled = record.with_scaling([1.3, 0.8])
    assert scaled.limit is record.limit
    np.testing.assert_array_equal(scaled.scaling, [1.3, 0.8])
    with pytest.raises(elbowsat.ActuatorError, match=r"^plant\.input_scaling must be positive"):
        record.with_scaling(0.0, where="plant.")


def test_from_the_toml_to_the_clip_the_bound_passes_one_check_and_has_one_owner(monkeypatch):
    """``[plant] torque_limit`` is checked once; robot, plant and controller hold the same array."""
    checked = []
    original = actuators_module._checked_limit

    def counting(limit):
        checked.append(limit.copy())
        return original(limit)

    monkeypatch.setattr(actuators_module, "_checked_limit", counting)
    scenario = elbowsat.Scenario.from_dict(
        {"plant": {"torque_limit": [13.0, 4.0], "input_scaling": [1.3, 1.3]}, "duration": 0.01}
    )
    setup = scenario.build()
    assert len(checked) == 1
    np.testing.assert_array_equal(checked[0], [13.0, 4.0])
    robot, plant, controller = setup.robot, setup.plant, setup.controller
    assert controller.actuators is robot.actuators
    assert plant.actuators.limit is robot.actuators.limit
    np.testing.assert_array_equal(plant.input_scaling, [1.3, 1.3])
    np.testing.assert_array_equal(robot.actuators.scaling, [1.0, 1.0])  # the true Ψ is the plant's alone
    # the controller clips to it, the plant clips to it, and the run records it
    result = scenario.run()
    assert np.all(np.abs(result.u) <= robot.torque_limit)
    np.testing.assert_array_equal(result.torque_limit, robot.torque_limit)


def test_every_controller_and_reference_clips_to_the_bound_it_is_given(elbow):
    record = Actuators.of(elbow.nv, [2.0, 1.0])
    plant = elbowsat.PinocchioPlant(elbow, torque_limit=record.limit, input_scaling=1.3)
    q, v = np.zeros(2), np.zeros(2)
    q_d, v_d, a_d = np.array([1.0, 2.0]), np.zeros(2), np.zeros(2)
    built = [
        cls(elbow, torque_limit=record)
        for cls in elbowsat.CONTROLLERS.values()
        if not (cls.is_reference or cls.needs_future)  # the MPC needs the future of q_d (tests/controllers/test_mpc.py)
    ]
    built.append(elbowsat.CONTROLLERS["oracle"].for_plant(plant))
    for controller in built:
        assert np.array_equal(controller.torque_limit, [2.0, 1.0]), controller.name
        u = controller.update(q, v, q_d, v_d, a_d)
        assert np.all(np.abs(u) <= record.limit), controller.name
