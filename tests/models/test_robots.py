"""Robots: registered names, URDF errors, and a continuous-joint arm (nq ≠ nv) end to end."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import elbowsat
from elbowsat.exceptions import RobotError, UnknownRobotError

FLOATING_URDF = """<?xml version="1.0"?>
<robot name="floaty">
  <link name="world"/>
  <joint name="root" type="floating">
    <parent link="world"/>
    <child link="body"/>
  </joint>
  <link name="body">
    <inertial>
      <mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="body"/>
    <child link="arm"/>
    <axis xyz="0 0 1"/>
    <limit effort="5" lower="-1" upper="1" velocity="1"/>
  </joint>
  <link name="arm">
    <inertial>
      <origin xyz="0.1 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
</robot>
"""


@pytest.mark.parametrize(("name", "nv"), [("planar_elbow", 2), ("ur5", 6), ("panda", 7)])
def test_registered_robot_dimensions(robots, name, nv):
    robot = robots[name]
    assert robot.name == name
    assert robot.nv == nv
    assert robot.nq == nv  # all revolute joints
    assert robot.torque_limit.shape == (nv,)
    assert np.all(robot.torque_limit > 0)
    assert len(robot.joint_names) == nv


def test_panda_fingers_are_locked(robots):
    panda = robots["panda"]
    assert not any("finger" in joint for joint in panda.joint_names)
    assert set(panda.locked_joints) == {"panda_finger_joint1", "panda_finger_joint2"}


def test_elbow_torque_limits_are_table1(elbow):
    np.testing.assert_array_equal(elbow.torque_limit, [13.0, 4.0])
    assert not elbow.torque_limit.flags.writeable


def test_unknown_name_lists_registered_robots():
    with pytest.raises(UnknownRobotError, match=r"unknown robot 'nosuch'.*'panda', 'planar_elbow', 'ur5'"):
        elbowsat.load_robot("nosuch")


def test_unknown_name_is_a_key_error_with_unquoted_message():
    with pytest.raises(KeyError) as info:
        elbowsat.load_robot("nosuch")
    assert str(info.value).startswith("unknown robot")


def test_missing_urdf_file(tmp_path):
    missing = tmp_path / "absent.urdf"
    with pytest.raises(RobotError, match="URDF file not found"):
        elbowsat.load_robot(missing)


def test_floating_joint_is_rejected(tmp_path):
    path = tmp_path / "floaty.urdf"
    path.write_text(FLOATING_URDF)
    with pytest.raises(RobotError, match=r"floating.*'root'"):
        elbowsat.load_robot(path)


def test_unparsable_urdf(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(RobotError, match="cannot parse"):
        elbowsat.load_robot(path)


def test_continuous_joints_without_limit_are_named(continuous_elbow_urdf):
    with pytest.raises(RobotError, match=r"\['elbow', 'shoulder'\] have no effort limit.*torque_limit"):
        elbowsat.load_robot(continuous_elbow_urdf)


def test_torque_limit_override_fixes_missing_limits(continuous_elbow_urdf):
    robot = elbowsat.load_robot(continuous_elbow_urdf, torque_limit=[13.0, 4.0])
    assert (robot.nq, robot.nv) == (4, 2)
    np.testing.assert_array_equal(robot.torque_limit, [13.0, 4.0])
    scalar = elbowsat.load_robot(continuous_elbow_urdf, torque_limit=5.0)
    np.testing.assert_array_equal(scalar.torque_limit, [5.0, 5.0])


@pytest.mark.parametrize("limit", [[13.0, -4.0], [13.0, 4.0, 1.0]])
def test_bad_torque_limit_override(continuous_elbow_urdf, limit):
    with pytest.raises(elbowsat.ElbowsatError, match="torque_limit"):
        elbowsat.load_robot(continuous_elbow_urdf, torque_limit=limit)


def test_continuous_elbow_has_the_analytic_dynamics(continuous_elbow_urdf, analytic_elbow, rng):
    """The continuous-joint copy is the same arm: D and G at angle a equal eq. (53) at a."""
    robot = elbowsat.load_robot(continuous_elbow_urdf, torque_limit=[13.0, 4.0])
    model, data = robot.model, robot.model.createData()
    for _ in range(10):
        angles = rng.uniform(-np.pi, np.pi, 2)
        q = np.array([np.cos(angles[0]), np.sin(angles[0]), np.cos(angles[1]), np.sin(angles[1])])
        # the sign of the angle in (cos, sin) follows the joint axis (−y): check through G, which is odd in it
        D = pin.crba(model, data, q)
        D = np.triu(D) + np.triu(D, 1).T
        np.testing.assert_allclose(D, analytic_elbow.D(angles), atol=1e-12)
        G = pin.computeGeneralizedGravity(model, data, q)
        np.testing.assert_allclose(G, analytic_elbow.G(angles), atol=1e-12)


def test_continuous_elbow_closed_loop_converges(continuous_elbow_urdf):
    """nq ≠ nv handled everywhere: controller, plant, trajectory and simulator on a 4/2 model."""
    robot = elbowsat.load_robot(continuous_elbow_urdf, torque_limit=[13.0, 4.0])
    model = robot.model
    controller = elbowsat.AdaptiveSaturatedController(robot)
    plant = elbowsat.PinocchioPlant(robot, input_scaling=1.3, disturbance=0.01, rng=np.random.default_rng(0))
    q0 = pin.neutral(model)
    qf = pin.integrate(model, q0, np.array([1.0, 2.0]))
    trajectory = elbowsat.Cubic(model, q0, qf, 1.0)
    result = elbowsat.simulate(controller, plant, trajectory, 2.5)
    assert not result.diverged
    assert result.steps == 2500
    assert result.q.shape == (2500, 4)
    assert result.v.shape == (2500, 2)
    # the configurations stay on the unit circles of the continuous joints
    np.testing.assert_allclose(result.q[:, 0] ** 2 + result.q[:, 1] ** 2, 1.0, atol=1e-9)
    np.testing.assert_allclose(result.q[:, 2] ** 2 + result.q[:, 3] ** 2, 1.0, atol=1e-9)
    # the recorded error is the tangent-space difference, computed here independently
    last = result.steps - 1
    p_last = pin.difference(model, result.q_d[last], result.q[last])
    np.testing.assert_allclose(result.p[last], p_last, atol=1e-12)
    assert np.linalg.norm(result.p[-1]) <= 0.02
    assert result.metrics()["limit_violations"] == 0
    assert np.all(np.abs(result.u) <= robot.torque_limit)


def test_bad_tip_frame():
    with pytest.raises(RobotError, match="unknown tip frame 'nowhere'"):
        elbowsat.load_robot("planar_elbow", tip_frame="nowhere")


def test_lock_unknown_joint_lists_joints():
    with pytest.raises(RobotError, match=r"cannot lock unknown joints \['ghost'\].*'shoulder', 'elbow'"):
        elbowsat.load_robot("planar_elbow", locked_joints=["ghost"])


ERROR_CLASSES = [
    elbowsat.RobotError,
    elbowsat.UnknownRobotError,
    elbowsat.InvalidGainError,
    elbowsat.ShapeError,
    elbowsat.NonFiniteError,
    elbowsat.ScenarioError,
]


@pytest.mark.parametrize("cls", ERROR_CLASSES)
def test_errors_derive_from_the_root(cls):
    assert issubclass(cls, elbowsat.ElbowsatError)


@pytest.mark.parametrize(
    ("cls", "builtin"),
    [
        (elbowsat.RobotError, ValueError),
        (elbowsat.UnknownRobotError, KeyError),
        (elbowsat.InvalidGainError, ValueError),
        (elbowsat.ShapeError, ValueError),
        (elbowsat.NonFiniteError, FloatingPointError),
        (elbowsat.ScenarioError, ValueError),
    ],
)
def test_errors_refine_a_builtin(cls, builtin):
    assert issubclass(cls, builtin)


def _raise_each(tmp_path, continuous_urdf):
    """Trigger one error of each kind that the loaders and validators raise; yield them."""
    floating = tmp_path / "floaty.urdf"
    floating.write_text(FLOATING_URDF)
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'>")
    elbow = elbowsat.load_robot("planar_elbow")
    z = np.zeros(2)
    attempts = [
        lambda: elbowsat.load_robot("nosuch"),
        lambda: elbowsat.load_robot(tmp_path / "absent.urdf"),
        lambda: elbowsat.load_robot(floating),
        lambda: elbowsat.load_robot(broken),
        lambda: elbowsat.load_robot(continuous_urdf),
        lambda: elbowsat.AdaptiveSaturatedGains(K=-0.4, Psi0=1.0),
        lambda: elbowsat.AdaptiveSaturatedController(elbow, regressor="paper").update(np.zeros(3), z, z, z, z),
        lambda: elbowsat.AdaptiveSaturatedController(elbow, regressor="paper").update(
            np.array([np.nan, 0.0]), z, z, z, z
        ),
        lambda: elbowsat.Scenario.from_dict({"duraton": 1.0}),
    ]
    for attempt in attempts:
        with pytest.raises(elbowsat.ElbowsatError) as info:
            attempt()
        yield info.value


def test_error_messages_are_one_line(tmp_path, continuous_elbow_urdf):
    errors = list(_raise_each(tmp_path, continuous_elbow_urdf))
    assert len(errors) == 9
    for error in errors:
        text = str(error)
        assert text
        assert "\n" not in text, text


def _mimic_arm(tmp_path):
    """The elbow with a third link whose joint ``finger`` mimics ``elbow`` (as a gripper's second finger does)."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "robots" / "planar_elbow.urdf").read_text(encoding="utf-8")
    finger = """
  <joint name="finger" type="revolute">
    <parent link="link2"/><child link="finger_link"/><origin xyz="0.1 0 0"/><axis xyz="0 -1 0"/>
    <mimic joint="elbow" multiplier="1.0"/>
    <limit effort="1.0" lower="-1" upper="1" velocity="1"/>
  </joint>
  <link name="finger_link">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
  </link>
</robot>"""
    path = tmp_path / "mimic_arm.urdf"
    path.write_text(text.replace("</robot>", finger), encoding="utf-8")
    return path


def test_mimic_joints_are_locked_by_default_with_one_warning(tmp_path):
    with pytest.warns(elbowsat.ElbowsatWarning) as caught:
        robot = elbowsat.load_robot(_mimic_arm(tmp_path))
    messages = [str(w.message) for w in caught if "mimic" in str(w.message)]
    assert len(messages) == 1 and "\n" not in messages[0]
    assert "locked its mimic joints ['finger']" in messages[0] and 'mimic_joints = "refuse"' in messages[0]
    assert robot.joint_names == ("shoulder", "elbow") and robot.locked_joints == ("finger",)


def test_mimic_joints_can_be_refused(tmp_path):
    with pytest.raises(RobotError, match=r"mimic_arm.urdf has mimic joints \['finger'\]: .*locked_joints"):
        elbowsat.load_robot(_mimic_arm(tmp_path), mimic="refuse")
    with pytest.raises(RobotError, match=r"mimic must be one of 'lock', 'refuse', got 'keep'"):
        elbowsat.load_robot(_mimic_arm(tmp_path), mimic="keep")


def test_a_scenario_locks_or_refuses_mimic_joints(tmp_path, capfd):
    from elbowsat.cli import main

    urdf = _mimic_arm(tmp_path)
    ok = main(["simulate", "--robot", str(urdf), "--out", str(tmp_path / "locked"), "--no-figures"])
    _, err = capfd.readouterr()
    warned = [line for line in err.splitlines() if "mimic" in line]
    assert ok == 0 and len(warned) == 1 and warned[0].startswith("elbowsat: warning: mimic_arm.urdf: locked its")
    (tmp_path / "refuse.toml").write_text(f'robot = "{urdf}"\nmimic_joints = "refuse"\n', encoding="utf-8")
    refused = main(["simulate", str(tmp_path / "refuse.toml"), "--out", str(tmp_path / "run"), "--no-figures"])
    _, err = capfd.readouterr()
    assert refused == 2 and err.strip().startswith("elbowsat: error: mimic_arm.urdf has mimic joints ['finger']")
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    with pytest.raises(elbowsat.ScenarioError, match="'mimic_joints' must be one of 'lock', 'refuse'"):
        elbowsat.Scenario.from_dict({"mimic_joints": "ignore"})
