"""The plant family: friction and armature against analytic truth, the base class, bad input.

The one-joint model is a rotor about a vertical axis (gravity does no work on it), so its
equation of motion is (I + J_a) q̈ = τ − b q̇ − f_c tanh(q̇ / v_s), solved in closed form for the
viscous case and by scipy's DOP853 at tight tolerances otherwise.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROTOR_INERTIA
from scipy.integrate import solve_ivp

import elbowsat
from elbowsat.exceptions import InvalidGainError, ScenarioError
from elbowsat.plants import ENGINES, PinocchioPlant, Plant
from elbowsat.sim import SERIES, Scenario, load_scenario


def _coast(plant: Plant, v0: float, duration: float, dt: float = 0.001) -> np.ndarray:
    """Velocity samples of the rotor coasting from q̇ = v0 with no torque."""
    q, v = np.zeros(1), np.array([v0])
    out = [v0]
    for _ in range(round(duration / dt)):
        step = plant.step(q, v, np.zeros(1), dt)
        q, v = step.q, step.v
        out.append(float(v[0]))
    return np.array(out)


@pytest.mark.parametrize("armature", [0.0, 0.03])
def test_viscous_friction_decays_exponentially(rotor, armature):
    """q̇(t) = q̇(0) exp(−b t / (I + J_a)), the closed-form solution."""
    b = 0.2
    plant = PinocchioPlant(rotor, viscous_friction=b, armature=armature)
    v = _coast(plant, 3.0, 0.5)
    t = np.arange(v.size) * 0.001
    np.testing.assert_allclose(v, 3.0 * np.exp(-b * t / (ROTOR_INERTIA + armature)), rtol=1e-9)


def test_coulomb_friction_matches_the_smooth_model(rotor):
    """The tanh model integrated by the plant (with its sub-steps) against DOP853 of the same ODE."""
    b, fc, width = 0.01, 0.3, 0.02
    plant = PinocchioPlant(rotor, viscous_friction=b, coulomb_friction=fc, coulomb_width=width)
    assert plant.substeps_for(np.zeros(1), 0.001) == int(np.ceil(0.001 * (b + fc / width) / ROTOR_INERTIA))
    v = _coast(plant, 2.0, 0.5)
    t = np.arange(v.size) * 0.001

    def rhs(_, x):
        return [-(b * x[0] + fc * np.tanh(x[0] / width)) / ROTOR_INERTIA]

    ref = solve_ivp(rhs, (0, t[-1]), [2.0], t_eval=t, method="DOP853", rtol=1e-12, atol=1e-12).y[0]
    np.testing.assert_allclose(v, ref, atol=1e-6)  # RK4 at h λ_max ≤ 1: 4e-7 rad/s where it stops
    # sliding: the dry friction decelerates at about f_c / I; it stops near I v0 / f_c = 0.33 s
    assert v[100] == pytest.approx(2.0 - fc / ROTOR_INERTIA * 0.1, rel=0.03)
    assert abs(v[-1]) < 1e-3


def test_armature_adds_to_the_diagonal_of_D(robots, rng):
    """From rest, q̈ = (D + diag J_a)⁻¹ (Ψ u − G): D from pinocchio.crba on the model without armature."""
    robot = robots["panda"]
    armature = np.linspace(0.1, 0.4, robot.nv)
    plant = PinocchioPlant(robot, armature=armature, torque_limit=1e3)
    model, data = robot.model, robot.model.createData()
    q = pin.randomConfiguration(model)
    u = rng.uniform(-5, 5, robot.nv)
    D = pin.crba(model, data, q)
    D = np.triu(D) + np.triu(D, 1).T + np.diag(armature)
    expected = np.linalg.solve(D, u - pin.computeGeneralizedGravity(model, data, q))
    dt = 1e-6
    step = plant.step(q, np.zeros(robot.nv), u, dt)
    np.testing.assert_allclose(step.v / dt, expected, rtol=1e-5, atol=1e-8)


def test_the_simulator_sees_only_the_base_class(elbow):
    """Both engines are Plants, the top level exports the Pinocchio plant, and the base is abstract."""
    assert issubclass(ENGINES["pinocchio"], Plant) and issubclass(ENGINES["mujoco"], Plant)
    assert elbowsat.PinocchioPlant is PinocchioPlant
    with pytest.raises(TypeError):
        Plant(elbow)  # type: ignore[abstract]


def test_defaults_leave_the_run_as_it_was():
    """Realism keys at their neutral values change no bit, and q̃ = q exactly."""
    base = load_scenario("planar_elbow").to_dict()
    base["duration"] = 0.5
    plain = Scenario.from_dict(base).run()
    explicit = dict(base)
    explicit["plant"] = dict(base["plant"], viscous_friction=0.0, coulomb_friction=0.0, armature=0.0, delay=0)
    explicit["sensor"] = {"position_resolution": 0.0, "position_noise": 0.0, "velocity": "exact"}
    again = Scenario.from_dict(explicit).run()
    for name in SERIES:
        np.testing.assert_array_equal(getattr(plain, name), getattr(again, name))
    np.testing.assert_array_equal(plain.q_meas, plain.q)
    np.testing.assert_array_equal(plain.v_meas, plain.v)


def test_friction_and_delay_slow_the_move_but_the_log_uses_the_truth():
    """With friction and sensing, p is computed from the true q (not from q̃)."""
    data = load_scenario("planar_elbow").to_dict()
    data["duration"] = 0.6
    data["plant"].update(coulomb_friction=[1.3, 0.4], viscous_friction=0.1, delay=1)
    data["sensor"] = {"position_resolution": 1e-3, "velocity": "difference", "velocity_cutoff": 100.0}
    result = Scenario.from_dict(data).run()
    assert result.info.plant["delay"] == 1
    np.testing.assert_allclose(result.p, result.q - result.q_d, atol=1e-12)
    assert np.abs(result.q_meas - result.q).max() <= 0.5e-3 + 1e-12
    assert not np.array_equal(result.q_meas, result.q)


@pytest.mark.parametrize(
    ("plant", "message"),
    [
        ({"viscous_friction": -0.1}, "plant.viscous_friction must be ≥ 0"),
        ({"coulomb_friction": [1.0, -1.0]}, "plant.coulomb_friction must be ≥ 0"),
        ({"armature": -1.0}, "plant.armature must be ≥ 0"),
        ({"delay": -1}, "plant.delay must be between 0 and"),
        ({"engine": "bullet"}, "unknown plant.engine 'bullet': choose one of 'pinocchio', 'mujoco'"),
        ({"coulomb_width": 0.0}, "plant.coulomb_width must be positive"),
    ],
)
def test_bad_plant_keys_are_one_line_errors(plant, message):
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict({"plant": plant})
    assert message in str(info.value) and "\n" not in str(info.value)


def test_wrong_length_names_the_key():
    with pytest.raises(ScenarioError, match=r"plant.armature must have 2 entries"):
        Scenario.from_dict({"plant": {"armature": [0.1, 0.2, 0.3]}}).build()


def test_plant_constructor_rejects_negative_values(elbow):
    with pytest.raises(InvalidGainError, match="viscous_friction"):
        PinocchioPlant(elbow, viscous_friction=-1.0)
    with pytest.raises(InvalidGainError, match="delay"):
        PinocchioPlant(elbow, delay=-2)


def test_cli_rejects_a_negative_friction_with_exit_2(tmp_path: Path, capsys):
    """The CLI's entry point: exit 2, one line, no traceback."""
    from elbowsat.cli import main

    scenario = tmp_path / "bad.toml"
    scenario.write_text("[plant]\ncoulomb_friction = -0.5\n")
    assert main(["simulate", str(scenario), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "plant.coulomb_friction must be ≥ 0" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
