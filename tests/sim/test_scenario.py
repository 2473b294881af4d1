"""Scenarios: the Section 4 defaults, key-by-key validation, TOML files and determinism."""

from __future__ import annotations

import numpy as np
import pytest

import elbowsat
from elbowsat import Scenario, ScenarioError


def _write(tmp_path, text, name="scenario.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


# --- defaults --------------------------------------------------------------------------------


def test_default_is_section4():
    s = elbowsat.load_scenario()
    assert s.robot == "planar_elbow"
    assert s.controller == "proposed"
    assert s.dt == 0.001
    traj, plant = s.data["trajectory"], s.data["plant"]
    assert traj["kind"] == "cubic"
    assert traj["q0"] == [0.0, 0.0] and traj["qf"] == [1.0, 2.0] and traj["td"] == 1.0
    assert plant["torque_limit"] == [13.0, 4.0]
    assert plant["input_scaling"] == [1.3, 1.3]
    assert plant["disturbance"] == 0.01


def test_default_build_matches_table1():
    setup = elbowsat.load_scenario().build()
    np.testing.assert_array_equal(setup.plant.torque_limit, [13.0, 4.0])
    np.testing.assert_array_equal(setup.plant.input_scaling, [1.3, 1.3])
    np.testing.assert_array_equal(setup.controller.torque_limit, [13.0, 4.0])
    np.testing.assert_array_equal(setup.controller.K, [15.0, 3.0])
    np.testing.assert_allclose(setup.trajectory(0.5).q, [0.5, 1.0])  # eq. (55) at t_d / 2


@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_arm_defaults(robot):
    s = elbowsat.load_scenario(robot=robot)
    assert s.robot == robot
    setup = s.build()
    assert setup.robot.nv == len(s.data["plant"]["input_scaling"])
    assert setup.plant.payload == 2.0


# --- validation ------------------------------------------------------------------------------


def test_typo_names_the_key_and_suggests_the_fix():
    with pytest.raises(ScenarioError, match=r"unknown scenario key 'duraton' \(did you mean 'duration'\?\)"):
        Scenario.from_dict({"duraton": 5.0})


def test_typo_in_a_toml_file(tmp_path):
    path = _write(tmp_path, "duraton = 5.0\n")
    with pytest.raises(ScenarioError, match=r"'duraton'.*'duration'"):
        elbowsat.load_scenario(path)


@pytest.mark.parametrize(
    ("values", "pattern"),
    [
        ({"trajectory": {"tdd": 1.0}}, r"trajectory\.'tdd'.*did you mean trajectory\.'td'"),
        ({"plant": {"payloda": 1.0}}, r"plant\.'payloda'.*did you mean plant\.'payload'"),
        ({"zzz": 1}, "unknown scenario key 'zzz'"),
    ],
)
def test_typos_in_tables(values, pattern):
    with pytest.raises(ScenarioError, match=pattern):
        Scenario.from_dict(values)


def test_unknown_controller_option_names_the_key():
    with pytest.raises(ScenarioError, match=r"controller\.'kk'.*'K'"):
        Scenario.from_dict({"controller": {"kk": 1.0}}).build()


@pytest.mark.parametrize("key", ["q0", "qf"])
def test_wrong_length_end_point_names_the_key(key):
    with pytest.raises(ScenarioError, match=rf"trajectory\.{key} must have 2 entries"):
        Scenario.from_dict({"trajectory": {key: [0.0, 0.0, 0.0]}}).build()


def test_wrong_length_input_scaling_names_the_key():
    with pytest.raises(elbowsat.ActuatorError, match=r"^plant\.input_scaling must have 2 entries"):
        Scenario.from_dict({"plant": {"input_scaling": [1.0, 1.0, 1.0]}}).build()


def test_wrong_length_torque_limit_names_the_key():
    with pytest.raises(elbowsat.ActuatorError, match=r"^plant\.torque_limit must have 2 entries"):
        Scenario.from_dict({"plant": {"torque_limit": [13.0, 4.0, 1.0]}}).build()


def test_unknown_controller_lists_the_valid_ones():
    with pytest.raises(ScenarioError, match=r"unknown controller 'pid': choose one of .*'proposed'"):
        Scenario.from_dict({"controller": "pid"})
    with pytest.raises(ScenarioError, match="unknown controller 'pid'"):
        elbowsat.load_scenario(controller="pid")


def test_unknown_trajectory_kind_lists_the_valid_ones():
    valid = "'cubic', 'file', 'quintic', 'waypoints'"
    with pytest.raises(ScenarioError, match=rf"unknown trajectory\.kind 'linear': choose one of {valid}"):
        Scenario.from_dict({"trajectory": {"kind": "linear"}})


@pytest.mark.parametrize(
    ("values", "pattern"),
    [
        ({"duration": "10"}, "'duration' must be a number"),
        ({"duration": True}, "'duration' must be a number"),
        ({"seed": 1.5}, "'seed' must be an integer"),
        ({"robot": 3}, "'robot' must be a string"),
        ({"controller": 3}, "'controller' must be a string"),
        ({"trajectory": 3}, "'trajectory' must be a table"),
        ({"trajectory": {"td": "1"}}, r"'trajectory\.td' must be a number"),
        ({"trajectory": {"q0": ["a", "b"]}}, r"'trajectory\.q0' must be a list of numbers"),
        ({"trajectory": {"q0": 1.0}}, r"'trajectory\.q0' must be a list of numbers"),
        ({"plant": {"substeps": 2.5}}, r"'plant\.substeps' must be an integer"),
    ],
)
def test_wrong_types(values, pattern):
    with pytest.raises(ScenarioError, match=pattern):
        Scenario.from_dict(values)


@pytest.mark.parametrize(("key", "value"), [("K", "big"), ("b", "2"), ("K", True)])
def test_wrong_type_in_the_controller_table_names_the_key(key, value):
    with pytest.raises(elbowsat.ElbowsatError, match=rf"\b{key}\b"):
        Scenario.from_dict({"controller": {key: value}}).build()


@pytest.mark.parametrize(
    ("values", "pattern"),
    [
        ({"duration": 0.0}, "'duration' must be positive"),
        ({"dt": -0.001}, "'dt' must be positive"),
        ({"duration": 0.0005}, "dt .* must not exceed duration"),
    ],
)
def test_bad_values(values, pattern):
    with pytest.raises(ScenarioError, match=pattern):
        Scenario.from_dict(values)


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="scenario file not found"):
        elbowsat.load_scenario(tmp_path / "absent.toml")


def test_invalid_toml(tmp_path):
    path = _write(tmp_path, "duration = = 3\n")
    with pytest.raises(ScenarioError, match="is not valid TOML"):
        elbowsat.load_scenario(path)


def test_controller_given_twice_is_rejected():
    with pytest.raises(ScenarioError, match="controller is given twice"):
        Scenario.from_dict({"controller": "proposed", "controller_options": {"name": "slotine-li"}})


# --- TOML files ------------------------------------------------------------------------------


def test_controller_table_with_a_name(tmp_path):
    """TOML cannot hold both `controller = "..."` and a [controller] table: the name goes in the table."""
    path = _write(tmp_path, '[controller]\nname = "proposed"\nK = [20.0, 4.0]\n')
    scenario = elbowsat.load_scenario(path)
    assert scenario.controller == "proposed"
    assert "name" not in scenario.data["controller_options"]
    controller = scenario.build().controller
    assert isinstance(controller, elbowsat.AdaptiveSaturatedController)
    np.testing.assert_array_equal(controller.K, [20.0, 4.0])


def test_gain_override_from_a_file_is_applied(tmp_path):
    text = """
duration = 0.05
seed = 3

[trajectory]
td = 1.5

[controller]
K = [20.0, 4.0]
Gamma = 0.5
regressor = "paper"
"""
    scenario = elbowsat.load_scenario(_write(tmp_path, text))
    assert scenario.duration == 0.05 and scenario.seed == 3
    setup = scenario.build()
    np.testing.assert_array_equal(setup.controller.K, [20.0, 4.0])
    np.testing.assert_array_equal(setup.controller.Gamma, np.full(5, 0.5))
    assert setup.controller.regressor.count == 5
    assert setup.trajectory.td == 1.5
    # the plant keeps Section 4's values; the gains not given take the generic defaults (Λ from the move: the
    # cubic to (1, 2) rad in 1.5 s asks for less than ū, so the rule's 30 s⁻¹)
    np.testing.assert_array_equal(setup.controller.Lambda, [30.0, 30.0])
    np.testing.assert_array_equal(setup.plant.input_scaling, [1.3, 1.3])
    result = scenario.run()
    assert result.steps == 50 and not result.diverged
    assert result.info.controller_settings["gains"]["K"] == [20.0, 4.0]


def test_override_arguments_win_over_the_file(tmp_path):
    path = _write(tmp_path, 'robot = "planar_elbow"\nduration = 0.1\n')
    scenario = elbowsat.load_scenario(path, robot="ur5")
    assert scenario.robot == "ur5"
    assert scenario.build().robot.nv == 6


def test_urdf_path_scenario_with_continuous_joints(continuous_elbow_urdf):
    """Any URDF loads from its path; its missing effort limits come from plant.torque_limit."""
    scenario = Scenario.from_dict(
        {"robot": str(continuous_elbow_urdf), "duration": 0.05, "plant": {"torque_limit": [13.0, 4.0]}}
    )
    setup = scenario.build()
    assert (setup.robot.nq, setup.robot.nv) == (4, 2)
    result = scenario.run()
    assert result.steps == 50 and not result.diverged


def test_scenario_round_trips_through_to_dict():
    original = Scenario.from_dict({"duration": 2.0, "controller": {"K": [20.0, 4.0]}})
    again = Scenario.from_dict(original.to_dict())
    assert again.data == original.data


def test_to_dict_is_a_copy():
    scenario = elbowsat.load_scenario()
    data = scenario.to_dict()
    data["trajectory"]["td"] = 99.0
    assert scenario.data["trajectory"]["td"] == 1.0
    assert elbowsat.load_scenario().data["trajectory"]["td"] == 1.0


# --- determinism -----------------------------------------------------------------------------


def test_same_seed_same_run():
    first = Scenario.from_dict({"duration": 0.3, "seed": 11}).run()
    second = Scenario.from_dict({"duration": 0.3, "seed": 11}).run()
    for name, array in first.arrays().items():
        np.testing.assert_array_equal(array, getattr(second, name), err_msg=name)


def test_different_seed_different_disturbance():
    first = Scenario.from_dict({"duration": 0.05, "seed": 1}).run()
    second = Scenario.from_dict({"duration": 0.05, "seed": 2}).run()
    assert not np.array_equal(first.w, second.w)
    np.testing.assert_array_equal(first.q_d, second.q_d)


def test_seed_is_recorded():
    result = Scenario.from_dict({"duration": 0.01, "seed": 5}).run()
    assert result.info.seed == 5
    assert result.info.scenario["seed"] == 5
