"""The URDF's text is checked before Pinocchio parses it (``elbowsat/models/urdf_check.py``, issue 21).

Pinocchio's parser segfaults on a kinematic cycle and replaces an unreadable ``<inertial>`` by a
massless one; each case here is refused in one line that names the joint or the link.
"""

from __future__ import annotations

import subprocess
import sys

import pytest
from conftest import child_env

import elbowsat
from elbowsat.exceptions import RobotError
from elbowsat.models.robots import robots_dir

ELBOW = (robots_dir() / "planar_elbow.urdf").read_text(encoding="utf-8")
LOOP = (
    '<joint name="loop" type="revolute"><parent link="link2"/><child link="base_link"/><axis xyz="0 0 1"/>'
    '<limit effort="1" lower="-1" upper="1" velocity="1"/></joint></robot>'
)

CASES = {
    "cycle": (ELBOW.replace("</robot>", LOOP), "joint 'loop' closes a kinematic cycle"),
    "inner_cycle": (
        ELBOW.replace(
            "</robot>",
            '<link name="a"/><link name="b"/><joint name="ab" type="fixed"><parent link="a"/>'
            '<child link="b"/></joint><joint name="ba" type="fixed"><parent link="b"/><child link="a"/>'
            "</joint></robot>",
        ),
        "closes a kinematic cycle",
    ),
    "two_roots": (ELBOW.replace("</robot>", '<link name="stray"/></robot>'), "have no parent joint"),
    "two_parents": (
        ELBOW.replace(
            "</robot>",
            '<link name="x"/><joint name="j2" type="fixed"><parent link="x"/><child link="link2"/></joint></robot>',
        ),
        "link 'link2' is the child of two joints, 'elbow' and 'j2'",
    ),
    "missing_parent": (ELBOW.replace('<parent link="link1"/>', '<parent link="ghost"/>'), "parent link 'ghost'"),
    "missing_child": (ELBOW.replace('<child link="link2"/>', '<child link="ghost"/>'), "child link 'ghost'"),
    "duplicate_link": (ELBOW.replace("</robot>", '<link name="link1"/></robot>'), "two links are named 'link1'"),
    "nan_inertial_origin": (
        ELBOW.replace('<origin xyz="0.3 0 0"', '<origin xyz="nan 0 0"', 1),
        "link 'link1' has the non-finite value 'nan'",
    ),
    "inf_mass": (ELBOW.replace('<mass value="1.0"/>', '<mass value="inf"/>', 1), "link 'link1' has the non-finite"),
    "overflowing_inertia": (ELBOW.replace('iyy="0.05"', 'iyy="1e400"', 1), "non-finite value '1e400'"),
    "nan_joint_axis": (ELBOW.replace('<axis xyz="0 -1 0"/>', '<axis xyz="0 nan 0"/>', 1), "joint 'shoulder'"),
    "nan_effort": (ELBOW.replace('effort="4.0"', 'effort="nan"'), "joint 'elbow' has the non-finite"),
    "unreadable_inertial": (
        ELBOW.replace('<origin xyz="0.3 0 0"', '<origin xyz="0.3 0 abc"', 1),
        "link 'link1' weighs 1 kg in the URDF but 0 kg as parsed",
    ),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_broken_urdf_is_refused_naming_the_culprit(name, tmp_path):
    text, expected = CASES[name]
    path = tmp_path / f"{name}.urdf"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(RobotError, match=None) as info:
        elbowsat.load_robot(str(path))
    message = str(info.value)
    assert expected in message, message
    assert "\n" not in message


def test_a_cycle_is_one_line_and_exit_2_in_a_real_process(tmp_path):
    """Pinocchio alone segfaults (exit 139) on this file; the CLI answers before it parses."""
    path = tmp_path / "cycle.urdf"
    path.write_text(CASES["cycle"][0], encoding="utf-8")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "elbowsat",
            "simulate",
            "--robot",
            str(path),
            "--no-figures",
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        env=child_env(),
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines() == [
        f"elbowsat: error: {path.name}: {CASES['cycle'][1]} (every link has"
        " a parent); a URDF is a tree, remove the joint"
    ]


def test_a_link_fixed_to_its_parent_adds_its_mass_to_the_parent_body(tmp_path):
    """Pinocchio merges fixed links into their parent's body: the mass check sums them."""
    text = ELBOW.replace(
        "</robot>",
        '<link name="lump"><inertial><mass value="0.5"/><inertia ixx="0.001" ixy="0"'
        ' ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link><joint name="weld" type="fixed">'
        '<parent link="link2"/><child link="lump"/></joint></robot>',
    )
    path = tmp_path / "lump.urdf"
    path.write_text(text, encoding="utf-8")
    robot = elbowsat.load_robot(str(path))
    assert robot.model.inertias[2].mass == pytest.approx(1.5)


def test_locked_joints_named_twice_are_refused(robots):
    with pytest.raises(RobotError, match=r"locked_joints names \['elbow'\] more than once"):
        elbowsat.load_robot("planar_elbow", locked_joints=["elbow", "elbow"])


@pytest.mark.parametrize("name", ["planar_elbow", "ur5", "panda"])
def test_the_registered_robots_pass_the_checks(name):
    assert elbowsat.load_robot(name).nv > 0
