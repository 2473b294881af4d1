"""The plant: RK4 against a tight reference solution of eq. (53), energy, clipping and the disturbance."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import elbowsat
from elbowsat.exceptions import InvalidGainError


def _reference_solution(analytic_elbow, q, v, tau, duration):
    """Eq. (53) integrated by scipy's DOP853 to tolerances far below RK4's error."""

    def rhs(_, x):
        return np.concatenate([x[2:], analytic_elbow.acceleration(x[:2], x[2:], tau)])

    sol = solve_ivp(rhs, (0.0, duration), np.concatenate([q, v]), method="DOP853", rtol=1e-13, atol=1e-13)
    assert sol.success
    return sol.y[:2, -1], sol.y[2:, -1]


@pytest.mark.parametrize("substeps", [1, 4])
def test_one_period_matches_eq53(elbow, analytic_elbow, rng, substeps):
    psi = np.array([1.3, 0.8])
    plant = elbowsat.PinocchioPlant(elbow, input_scaling=psi, substeps=substeps)
    for _ in range(5):
        q, v = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-2, 2, 2)
        u = rng.uniform(-1, 1, 2) * np.array([13.0, 4.0])
        step = plant.step(q, v, u, 0.005)
        q_ref, v_ref = _reference_solution(analytic_elbow, q, v, psi * u, 0.005)
        np.testing.assert_allclose(step.q, q_ref, atol=1e-10)
        np.testing.assert_allclose(step.v, v_ref, atol=1e-9)
        np.testing.assert_array_equal(step.u, u)
        assert not step.violated


def test_rk4_error_is_fourth_order(elbow, analytic_elbow):
    """Halving the step divides the one-period error by about 2⁵ (local error of RK4)."""
    q, v, u = np.array([0.3, -0.5]), np.array([1.0, 2.0]), np.array([2.0, -1.0])
    errors = []
    for dt in (0.04, 0.02):
        step = elbowsat.PinocchioPlant(elbow).step(q, v, u, dt)
        q_ref, v_ref = _reference_solution(analytic_elbow, q, v, u, dt)
        errors.append(np.linalg.norm(np.concatenate([step.q - q_ref, step.v - v_ref])))
    assert 16 < errors[0] / errors[1] < 64


def test_free_motion_conserves_energy(elbow, analytic_elbow):
    """Zero torque, zero disturbance: released at rest, the arm swings and E = ½ q̇ᵀ D q̇ + P stays put."""
    plant = elbowsat.PinocchioPlant(elbow, disturbance=0.0)
    q, v = np.array([0.3, -0.5]), np.zeros(2)
    energy0 = analytic_elbow.energy(q, v)
    zero, max_speed, drift = np.zeros(2), 0.0, 0.0
    for _ in range(1000):
        step = plant.step(q, v, zero, 0.001)
        q, v = step.q, step.v
        max_speed = max(max_speed, np.abs(v).max())
        drift = max(drift, abs(analytic_elbow.energy(q, v) - energy0))
    assert max_speed > 1.0  # it did swing
    assert drift < 1e-8 * max(1.0, abs(energy0))


def test_holding_torque_keeps_the_arm_at_rest(elbow, analytic_elbow):
    """u = Ψ⁻¹ G(q) from eq. (53) balances gravity exactly."""
    psi = np.array([1.3, 1.3])
    plant = elbowsat.PinocchioPlant(elbow, input_scaling=psi)
    q = np.array([0.4, 0.9])
    u = analytic_elbow.G(q) / psi
    state = (q, np.zeros(2))
    for _ in range(200):
        step = plant.step(*state, u, 0.001)
        state = (step.q, step.v)
    np.testing.assert_allclose(state[0], q, atol=1e-10)
    np.testing.assert_allclose(state[1], 0.0, atol=1e-10)


def test_actuators_clip_and_count(elbow):
    plant = elbowsat.PinocchioPlant(elbow)
    q, v = np.array([0.2, 0.1]), np.array([0.5, -0.5])
    over = plant.step(q, v, np.array([20.0, -10.0]), 0.001)
    at_bound = plant.step(q, v, np.array([13.0, -4.0]), 0.001)
    assert over.violated
    assert not at_bound.violated  # |u| = ū is allowed by (2)
    np.testing.assert_array_equal(over.u, [13.0, -4.0])
    np.testing.assert_array_equal(over.q, at_bound.q)
    np.testing.assert_array_equal(over.v, at_bound.v)
    one_joint = plant.step(q, v, np.array([0.0, 4.0000001]), 0.001)
    assert one_joint.violated


def test_plant_torque_limit_override(elbow):
    plant = elbowsat.PinocchioPlant(elbow, torque_limit=[1.0, 1.0])
    step = plant.step(np.zeros(2), np.zeros(2), np.array([2.0, 0.5]), 0.001)
    assert step.violated
    np.testing.assert_array_equal(step.u, [1.0, 0.5])


def _disturbances(seed, bound=0.01, steps=20):
    elbow = elbowsat.load_robot("planar_elbow")
    plant = elbowsat.PinocchioPlant(elbow, disturbance=bound, rng=np.random.default_rng(seed))
    q, v, ws = np.zeros(2), np.zeros(2), []
    for _ in range(steps):
        step = plant.step(q, v, np.array([1.0, 0.5]), 0.001)
        q, v = step.q, step.v
        ws.append(step.w)
    return np.array(ws), q, v


def test_disturbance_is_determined_by_the_seed():
    w1, q1, v1 = _disturbances(7)
    w2, q2, v2 = _disturbances(7)
    w3, q3, _ = _disturbances(8)
    np.testing.assert_array_equal(w1, w2)
    np.testing.assert_array_equal(q1, q2)
    np.testing.assert_array_equal(v1, v2)
    assert not np.array_equal(w1, w3)
    assert not np.array_equal(q1, q3)


def test_disturbance_is_bounded_and_redrawn():
    w, _, _ = _disturbances(0, bound=0.01, steps=500)
    assert np.all(np.abs(w) <= 0.01)
    assert np.abs(w).max() > 0.009  # uniform on [−w̄, w̄], not a smaller interval
    assert len({tuple(x) for x in w}) == len(w)
    assert abs(w.mean()) < 2e-3


def test_disturbance_enters_eq53(elbow, analytic_elbow):
    """The drawn w is added to Ψ u: the step equals eq. (53) with τ = Ψ u + w."""
    psi = np.array([1.3, 1.3])
    plant = elbowsat.PinocchioPlant(elbow, input_scaling=psi, disturbance=0.5, rng=np.random.default_rng(1))
    q, v, u = np.array([0.1, 0.2]), np.array([0.3, 0.4]), np.array([2.0, 1.0])
    step = plant.step(q, v, u, 0.002)
    assert np.all(step.w != 0.0)
    q_ref, v_ref = _reference_solution(analytic_elbow, q, v, psi * u + step.w, 0.002)
    np.testing.assert_allclose(step.q, q_ref, atol=1e-9)
    np.testing.assert_allclose(step.v, v_ref, atol=1e-8)


def test_zero_disturbance_draws_nothing(elbow):
    rng = np.random.default_rng(3)
    plant = elbowsat.PinocchioPlant(elbow, disturbance=0.0, rng=rng)
    step = plant.step(np.zeros(2), np.zeros(2), np.zeros(2), 0.001)
    np.testing.assert_array_equal(step.w, 0.0)


def test_payload_is_a_point_mass_at_the_tip(elbow, analytic_elbow, rng):
    """A mass m at the tip (0.4 m along link 2) adds m(l1² + l2²), m l1 l2, m l2², m l1, m l2 to θ."""
    m, l1, l2 = 2.0, 0.4, 0.4
    theta = analytic_elbow.theta + m * np.array([l1**2 + l2**2, l1 * l2, l2**2, l1, l2])
    loaded = type(analytic_elbow)(theta=theta)
    plant = elbowsat.PinocchioPlant(elbow, payload=m)
    dyn = elbowsat.Dynamics(plant.model)
    for _ in range(10):
        q, v = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-2, 2, 2)
        np.testing.assert_allclose(dyn.mass_matrix(q), loaded.D(q), atol=1e-12)
        np.testing.assert_allclose(dyn.coriolis_matrix(q, v), loaded.C(q, v), atol=1e-12)
        np.testing.assert_allclose(dyn.gravity(q), loaded.G(q), atol=1e-12)
    # the robot itself is not modified
    np.testing.assert_allclose(elbowsat.Dynamics(elbow.model).gravity(np.zeros(2)), analytic_elbow.G(np.zeros(2)))


def test_continuous_joints_stay_on_the_circle(continuous_elbow_urdf):
    robot = elbowsat.load_robot(continuous_elbow_urdf, torque_limit=[13.0, 4.0])
    plant = elbowsat.PinocchioPlant(robot)
    q, v = np.array([1.0, 0.0, 1.0, 0.0]), np.zeros(2)
    for _ in range(500):
        step = plant.step(q, v, np.zeros(2), 0.001)
        q, v = step.q, step.v
    assert q.shape == (4,) and v.shape == (2,)
    np.testing.assert_allclose([q[0] ** 2 + q[1] ** 2, q[2] ** 2 + q[3] ** 2], 1.0, atol=1e-12)
    assert np.abs(v).max() > 1.0


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"disturbance": -0.01}, "disturbance must be a non-negative"),
        ({"disturbance": float("inf")}, "disturbance must be a non-negative"),
        ({"payload": -1.0}, "payload must be a non-negative"),
        ({"substeps": 0}, "substeps must be between 1 and 100000"),
        ({"substeps": 100_001}, "substeps must be between 1 and 100000"),
        ({"delay": 100_001}, "delay must be a whole number of control periods between 0 and 100000"),
    ],
)
def test_invalid_plant_settings(elbow, kwargs, pattern):
    with pytest.raises(InvalidGainError, match=pattern):
        elbowsat.PinocchioPlant(elbow, **kwargs)


def test_wrong_length_input_scaling(elbow):
    with pytest.raises(elbowsat.ActuatorError, match="input_scaling must have 2 entries"):
        elbowsat.PinocchioPlant(elbow, input_scaling=[1.0, 1.0, 1.0])


@pytest.mark.parametrize("scaling", [[1.0, 0.0], -1.3, [1.0, np.nan]])
def test_a_bad_input_scaling_is_the_actuators_error(elbow, scaling):
    with pytest.raises(elbowsat.ActuatorError, match=r"^input_scaling must be positive finite numbers \(Ψ"):
        elbowsat.PinocchioPlant(elbow, input_scaling=scaling)
