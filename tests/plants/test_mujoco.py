"""The MuJoCo plant against the Pinocchio one, on MuJoCo's own compile of the same URDF.

The engines share nothing but the URDF file: MuJoCo's compiler reads it (elbowsat only strips the
geometry and sets compiler flags), and MuJoCo's RK4 integrates it. Agreement is checked on the
mass matrix and gravity (to round-off), then on the shipped default scenarios of the elbow, UR5 and
Panda, shortened to :data:`DURATIONS` to keep the test bounded: RMS tracking errors within 2 %
(they agree to ~1e-12 relative) and trajectories within 1e-8 rad.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip("mujoco")  # the [test] extra installs it; without it this file cannot run

import mujoco
from conftest import ROTOR_INERTIA

import elbowsat
from elbowsat.exceptions import RobotError
from elbowsat.plants import MujocoPlant, PinocchioPlant
from elbowsat.plants.mujoco import MissingExtraError, import_mujoco
from elbowsat.sim import Scenario, load_scenario

#: Shortened durations of the shipped default scenarios, in s (each default move lasts 2 s).
DURATIONS = {"planar_elbow": 1.5, "ur5": 1.0, "panda": 1.0}
TRAJECTORY_TOLERANCE = 1e-8  # rad


def _mass_and_gravity(plant: MujocoPlant, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    m, d = plant.mj_model, plant.mj_data
    d.qpos[plant._qadr] = plant._to_mujoco(q)
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return M[np.ix_(plant._vadr, plant._vadr)], d.qfrc_bias[plant._vadr].copy()


@pytest.mark.parametrize("name", ["planar_elbow", "ur5", "panda"])
def test_mujoco_reads_the_urdf_inertias_as_pinocchio_does(robots, name):
    """M(q) and G(q) agree to round-off, payload included (Panda's fingers are locked)."""
    robot = robots[name]
    plant = MujocoPlant(robot, payload=1.5, armature=0.02)
    model, data = plant.model, plant.model.createData()
    for seed in range(3):
        np.random.seed(seed)  # pin.randomConfiguration draws from NumPy's global generator
        q = pin.randomConfiguration(model)
        M, g = _mass_and_gravity(plant, q)
        D = pin.crba(model, data, q)
        D = np.triu(D) + np.triu(D, 1).T + 0.02 * np.eye(model.nv)
        np.testing.assert_allclose(M, D, atol=1e-12)
        np.testing.assert_allclose(g, pin.computeGeneralizedGravity(model, data, q), atol=1e-11)


@pytest.mark.parametrize("name", list(DURATIONS))
def test_engines_agree_on_the_frictionless_default_scenarios(name):
    data = load_scenario(name).to_dict()
    data["duration"] = DURATIONS[name]
    runs = {}
    for engine in ("pinocchio", "mujoco"):
        data["plant"]["engine"] = engine
        runs[engine] = Scenario.from_dict(data).run()
    a, b = runs["pinocchio"], runs["mujoco"]
    assert b.info.plant["engine"] == "mujoco"
    rms_a, rms_b = a.metrics()["rms_tracking_error"], b.metrics()["rms_tracking_error"]
    assert abs(rms_b / rms_a - 1) <= 0.02
    assert np.abs(a.q - b.q).max() <= TRAJECTORY_TOLERANCE
    np.testing.assert_array_equal(a.w, b.w)  # the same disturbance draws


def test_continuous_joints_map_to_hinges(continuous_elbow_urdf: Path):
    """nq = 4, nv = 2: (cos, sin) pairs become hinge angles and back; the engines agree."""
    robot = elbowsat.load_robot(str(continuous_elbow_urdf), torque_limit=[13.0, 4.0])
    assert robot.nq == 4
    mj, pn = MujocoPlant(robot, payload=0.3), PinocchioPlant(robot, payload=0.3)
    q = np.asarray(pin.integrate(robot.model, pin.neutral(robot.model), np.array([0.7, -2.5])))
    v = np.array([0.4, -1.0])
    for _ in range(200):
        a, b = pn.step(q, v, np.array([2.0, -0.5]), 0.001), mj.step(q, v, np.array([2.0, -0.5]), 0.001)
        np.testing.assert_allclose(b.q, a.q, atol=1e-10)
        np.testing.assert_allclose(b.v, a.v, atol=1e-9)
        q, v = a.q, a.v


def test_damping_and_armature_in_mujoco_terms(rotor, robots):
    """MuJoCo's joint damping b and armature J_a: q̇(t) = q̇(0) exp(−b t / (I + J_a)) on the rotor,
    and on UR5 the two engines agree with both on."""
    b, armature = 0.2, 0.03
    plant = MujocoPlant(rotor, viscous_friction=b, armature=armature)
    q, v = np.zeros(1), np.array([3.0])
    for k in range(1, 501):
        step = plant.step(q, v, np.zeros(1), 0.001)
        q, v = step.q, step.v
        assert v[0] == pytest.approx(3.0 * np.exp(-b * k * 0.001 / (ROTOR_INERTIA + armature)), rel=1e-9)
    robot = robots["ur5"]
    mj = MujocoPlant(robot, viscous_friction=0.5, armature=0.1)
    pn = PinocchioPlant(robot, viscous_friction=0.5, armature=0.1)
    q, v = np.array([0.0, -1.2, 1.2, -1.5, -1.5, 0.0]), np.full(6, 0.5)
    for _ in range(300):
        a, c = pn.step(q, v, np.zeros(6), 0.001), mj.step(q, v, np.zeros(6), 0.001)
        np.testing.assert_allclose(c.q, a.q, atol=1e-10)
        q, v = a.q, a.v


def _hold(plant, tau: float, steps: int = 500) -> tuple[float, float]:
    """Velocity after ``steps`` ms under a constant torque from rest, and its last-step change."""
    q, v = np.zeros(1), np.zeros(1)
    previous = 0.0
    for _ in range(steps):
        previous = float(v[0])
        step = plant.step(q, v, np.array([tau]), 0.001)
        q, v = step.q, step.v
    return float(v[0]), float(v[0]) - previous


def test_the_two_dry_friction_models(rotor):
    """Below f_c both creep: tanh at v_s atanh(τ/f_c), MuJoCo's soft frictionloss linearly in τ;
    above f_c both slide against exactly f_c (q̈ = (τ − f_c)/I once |q̇| ≫ v_s)."""
    fc, width = 1.0, 0.02
    tanh = PinocchioPlant(rotor, coulomb_friction=fc, coulomb_width=width)
    soft = MujocoPlant(rotor, coulomb_friction=fc)
    for tau in (0.25, 0.5):
        assert _hold(tanh, tau)[0] == pytest.approx(width * np.arctanh(tau / fc), rel=1e-3)
    creep = [_hold(soft, tau)[0] for tau in (0.25, 0.5)]
    assert 0 < creep[0] < 0.05 and creep[1] / creep[0] == pytest.approx(2.0, rel=1e-3)
    for plant in (tanh, soft):
        _, dv = _hold(plant, 1.5, steps=300)
        assert dv / 0.001 == pytest.approx((1.5 - fc) / ROTOR_INERTIA, rel=1e-3)


def test_a_urdf_mujoco_cannot_compile_is_one_line(tmp_path: Path):
    """A moving link without mass: Pinocchio loads it, MuJoCo refuses; its reason is in one line."""
    path = tmp_path / "massless.urdf"
    path.write_text(
        """<?xml version="1.0"?>
<robot name="massless">
  <link name="base"/>
  <joint name="j" type="revolute"><parent link="base"/><child link="tip"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <link name="tip"/>
</robot>
"""
    )
    robot = elbowsat.load_robot(str(path))
    with pytest.raises(RobotError) as info:
        MujocoPlant(robot)
    message = str(info.value)
    assert message.startswith(f"MuJoCo cannot compile {path}") and "mass" in message and "\n" not in message


def test_missing_mujoco_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(MissingExtraError, match=r"pip install 'elbowsat\[mujoco\]'"):
        import_mujoco()
    with pytest.raises(ImportError):  # the built-in it refines
        Scenario.from_dict({"plant": {"engine": "mujoco"}}).build()


@pytest.mark.slow
def test_a_mujoco_run_has_the_same_folder_figures_and_replay(tmp_path: Path, monkeypatch, capsys):
    """``elbowsat simulate`` on MuJoCo with friction, sensing and delay 1; then figures and a replay page."""
    from elbowsat.cli import main

    scenario = tmp_path / "mujoco.toml"
    scenario.write_text(
        'duration = 0.2\n[plant]\nengine = "mujoco"\ncoulomb_friction = 0.5\nviscous_friction = 0.1\ndelay = 1\n'
        '[sensor]\nposition_resolution = 1e-4\nvelocity = "difference"\nvelocity_cutoff = 200.0\n'
    )
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", str(scenario), "--out", "run"]) == 0
    run = tmp_path / "run"
    assert {"run.npz", "metrics.json", "scenario.json"} <= {p.name for p in run.iterdir()}
    assert list(run.glob("*.png")) or list((run / "figures").glob("*.png"))
    result = elbowsat.load_result(run)
    assert result.info.plant["engine"] == "mujoco" and result.q_meas.shape == result.q.shape
    page = elbowsat.replay(run, html=tmp_path / "replay.html")
    assert page.is_file() and page.stat().st_size > 1000


def test_the_shipped_realistic_example_runs_on_both_engines():
    """examples/realistic_panda*.toml: the same scenario but for the engine; `proposed` does not diverge."""
    root = Path(__file__).resolve().parents[2] / "examples"
    scenarios = {e: load_scenario(root / f"realistic_panda{e}.toml") for e in ("", "_mujoco")}
    a, b = scenarios[""].to_dict(), scenarios["_mujoco"].to_dict()
    assert a["plant"].pop("engine") == "pinocchio" and b["plant"].pop("engine") == "mujoco"
    assert a == b
    for scenario in scenarios.values():
        data = scenario.to_dict()
        data["duration"] = 0.3  # the start of the move, to keep the test bounded
        result = Scenario.from_dict(data).run()
        assert not result.diverged and result.info.plant["delay"] == 1


PRISMATIC_URDF = """<?xml version="1.0"?>
<robot name="slider">
  <link name="base"/>
  <joint name="turn" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="20" velocity="5"/></joint>
  <link name="arm"><inertial><origin xyz="0.2 0 0"/><mass value="1.5"/>
    <inertia ixx="0.01" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="bracket" type="fixed"><parent link="arm"/><child link="rail"/>
    <origin xyz="0.4 0 0" rpy="0 0.3 0"/></joint>
  <link name="rail"><inertial><origin xyz="0 0 0.05"/><mass value="0.4"/>
    <inertia ixx="0.002" iyy="0.002" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="slide" type="prismatic"><parent link="rail"/><child link="carriage"/><axis xyz="1 0 0"/>
    <limit lower="-0.2" upper="0.2" effort="30" velocity="1"/></joint>
  <link name="carriage"><inertial><origin xyz="0.02 0 0"/><mass value="0.8"/>
    <inertia ixx="0.001" iyy="0.002" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial></link>
</robot>
"""


def test_prismatic_and_mid_chain_fixed_joints(tmp_path: Path):
    """A revolute joint, a fixed joint mid-chain, a prismatic joint: the engines agree, friction on."""
    path = tmp_path / "slider.urdf"
    path.write_text(PRISMATIC_URDF)
    robot = elbowsat.load_robot(str(path))
    options = {"payload": 0.2, "viscous_friction": [0.05, 1.0], "armature": [0.01, 0.1]}
    mj, pn = MujocoPlant(robot, **options), PinocchioPlant(robot, **options)
    q, v = np.array([0.3, 0.05]), np.array([0.2, -0.1])
    for _ in range(300):
        a, b = pn.step(q, v, np.array([1.0, -2.0]), 0.001), mj.step(q, v, np.array([1.0, -2.0]), 0.001)
        np.testing.assert_allclose(b.q, a.q, atol=1e-10)
        np.testing.assert_allclose(b.v, a.v, atol=1e-9)
        q, v = a.q, a.v


def test_a_non_finite_state_is_not_reset_by_mujoco(robots, tmp_path: Path, monkeypatch):
    """MuJoCo's auto-reset is off: a NaN reaches the simulator, which marks the run diverged."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT in the working directory
    plant = MujocoPlant(robots["planar_elbow"])
    step = plant.step(np.zeros(2), np.array([np.nan, 0.0]), np.zeros(2), 0.001)
    assert not np.isfinite(step.v).all()
