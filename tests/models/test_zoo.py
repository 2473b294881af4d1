"""Foreign URDFs on the default settings: example-robot-data's arms and random serial chains.

Each runs its default scenario (the generic move) with ``proposed`` and the sampling-aware default
gains at dt = 1 ms, shortened to 3 s (the move takes 2 s), and must settle within the default
0.01 rad with |u_i| ≤ ū_i. docs/make_robots.py runs every URDF of example-robot-data the same
way, for 6 s, into docs/robots.md.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import elbowsat
from elbowsat.models.robots import example_robot_data_dir

DURATION = 3.0  # [s]: the 2-s default move and 1 s to settle

#: A representative subset of docs/robots.md: light arms that diverged under the earlier gain floor
#: (kinova, ur10, xarm7, z1, so100, finger_edu) and a multi-legged robot loaded as a fixed tree.
ZOO = {
    "kinova": "kinova_description/robots/kinova.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
    "z1": "z1_description/urdf/z1.urdf",
    "so100": "so_arm_description/urdf/so100.urdf",
    "finger_edu": "finger_edu_description/robots/finger_edu.urdf",
    "solo12": "solo_description/robots/solo12.urdf",
}


def _erd(path: str) -> str:
    return str(example_robot_data_dir() / "example-robot-data" / "robots" / path)


def _settles(data: dict) -> elbowsat.SimulationResult:
    with warnings.catch_warnings():
        warnings.simplefilter("error", elbowsat.SamplingMarginWarning)  # the defaults keep their own margins
        result = elbowsat.Scenario.from_dict({"duration": DURATION, **data}).run()
    metrics = result.metrics()
    assert not result.diverged, metrics["divergence_reason"]
    assert metrics["limit_violations"] == 0
    assert np.all(np.abs(result.u) <= result.torque_limit + 1e-12)
    assert metrics["status"] == "settled", metrics["final_tracking_error"]
    assert metrics["feasibility"]["hold_feasible"]
    return result


@pytest.mark.parametrize("name", sorted(ZOO))
def test_example_robot_data_arm_settles_on_the_defaults(name):
    _settles({"robot": _erd(ZOO[name])})


def test_double_pendulum_with_a_given_bound_settles():
    """Its URDF has no effort limits: plant.torque_limit gives them."""
    _settles({"robot": _erd("double_pendulum_description/urdf/double_pendulum.urdf"), "plant": {"torque_limit": 5.0}})


def _write(path: Path, text: str) -> str:
    path.write_text(text, encoding="utf-8")
    return str(path)


def _link(name: str, mass: float, length: float, axis: str) -> str:
    """A rod along z of ``length``, centre of mass at its middle, with a rod's inertia."""
    radial = mass * length**2 / 12 + mass * 0.02**2 / 4
    axial = mass * 0.02**2 / 2
    return (
        f'<link name="{name}"><inertial><origin xyz="0 0 {length / 2}"/><mass value="{mass}"/>'
        f'<inertia ixx="{radial}" ixy="0" ixz="0" iyy="{radial}" iyz="0" izz="{axial}"/></inertial></link>'
    )


def _chain_urdf(masses, lengths, axes, *, continuous: bool = False, effort: float = 1000.0) -> str:
    parts = ['<robot name="chain">', '<link name="base"/>']
    parent, offset = "base", 0.0
    for i, (mass, length, axis) in enumerate(zip(masses, lengths, axes, strict=True)):
        kind = "continuous" if continuous else "revolute"
        limit = (
            f'<limit effort="{effort}" velocity="10"/>'
            if continuous
            else (f'<limit effort="{effort}" lower="-2.8" upper="2.8" velocity="10"/>')
        )
        parts.append(
            f'<joint name="j{i}" type="{kind}"><parent link="{parent}"/><child link="l{i}"/>'
            f'<origin xyz="0 0 {offset}"/><axis xyz="{axis}"/>{limit}</joint>'
        )
        parts.append(_link(f"l{i}", mass, length, axis))
        parent, offset = f"l{i}", length
    parts.append("</robot>")
    return "\n".join(parts)


def _gravity_bound(urdf: str) -> np.ndarray:
    """Largest |G_i| over random configurations of the chain, in N·m."""
    model = pin.buildModelFromUrdf(urdf)
    data = model.createData()
    rng = np.random.default_rng(1)
    worst = np.zeros(model.nv)
    for _ in range(200):
        q = (
            pin.randomConfiguration(model)
            if model.nq == model.nv
            else pin.integrate(model, pin.neutral(model), rng.uniform(-np.pi, np.pi, model.nv))
        )
        worst = np.maximum(worst, np.abs(pin.computeGeneralizedGravity(model, data, q)))
    return worst


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_random_serial_chains_settle_on_the_defaults(tmp_path, seed):
    """3–7 joints, link masses 0.05–5 kg (light wrists included), effort limits 2 × gravity + 0.5 N·m."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 8))
    masses = np.sort(rng.uniform(0.05, 5.0, n))[::-1]  # heavy at the base, light at the wrist
    lengths = rng.uniform(0.05, 0.4, n)
    axes = [("0 1 0", "1 0 0", "0 0 1")[int(k)] for k in rng.integers(0, 3, n)]
    axes[0] = "0 0 1"
    path = _write(tmp_path / "chain.urdf", _chain_urdf(masses, lengths, axes))
    limit = 2.0 * _gravity_bound(path) + 0.5
    _settles({"robot": path, "plant": {"torque_limit": limit.tolist()}})


#: Chains of ``random_chain_urdf`` (light wrists, masses over two decades) that did not settle or ran away
#: under issue 20's rule (the coupled bound at 1 over 64 configurations, Λ = 25), and two that did.
LIGHT_WRIST_SEEDS = [1009, 1011, 1012, 1014, 1019, 1020, 1000, 1001]


@pytest.mark.slow
@pytest.mark.parametrize("seed", LIGHT_WRIST_SEEDS)
def test_random_chains_with_a_light_wrist_settle_on_the_defaults(tmp_path, seed):
    """3–8 joints, link masses over 0.05–5 kg, a wrist of 0.01–0.05 kg (``elbowsat.models.random_chain``)."""
    from elbowsat.models.random_chain import random_chain_urdf

    _settles({"robot": _write(tmp_path / f"chain{seed}.urdf", random_chain_urdf(seed))})


def test_a_random_chain_is_the_same_for_the_same_seed():
    from elbowsat.models.random_chain import random_chain_urdf

    assert random_chain_urdf(3) == random_chain_urdf(3) != random_chain_urdf(4)
    model = pin.buildModelFromXML(random_chain_urdf(3))
    assert 3 <= model.nv <= 8 and model.inertias[model.nv].mass <= 0.05  # the light wrist


def test_one_joint_arm_settles(tmp_path):
    """nv = 1: Pinocchio's regressor has shape (10,) there, the package reshapes it."""
    path = _write(tmp_path / "one.urdf", _chain_urdf([1.0], [0.3], ["0 1 0"], effort=10.0))
    result = _settles({"robot": path})
    assert result.p.shape[1] == 1


def test_continuous_joints_start_at_zero_and_settle(tmp_path):
    path = _write(tmp_path / "cont.urdf", _chain_urdf([2.0, 1.0], [0.3, 0.3], ["0 1 0", "0 1 0"], continuous=True))
    setup = elbowsat.Scenario.from_dict({"robot": path}).build()
    assert setup.robot.nq == 4 and setup.robot.nv == 2
    np.testing.assert_allclose(setup.trajectory.q0, [1.0, 0.0, 1.0, 0.0])  # (cos, sin) of angle 0
    _settles({"robot": path})


def test_default_move_stays_inside_both_ends_of_every_range(tmp_path):
    """Narrow and one-sided ranges: the move goes towards the end with more room, by at most 0.5 rad."""
    text = _chain_urdf([1.0, 1.0, 1.0], [0.3, 0.3, 0.3], ["0 1 0"] * 3).replace(
        'lower="-2.8" upper="2.8"', 'lower="-0.2" upper="0.3"', 1
    )
    path = _write(tmp_path / "narrow.urdf", text)
    setup = elbowsat.Scenario.from_dict({"robot": path}).build()
    model = setup.robot.model
    for q in (setup.trajectory.q0, setup.trajectory.qf):
        assert np.all(q >= model.lowerPositionLimit) and np.all(q <= model.upperPositionLimit)
    assert np.all(np.abs(setup.trajectory.qf - setup.trajectory.q0) <= 0.5 + 1e-12)
