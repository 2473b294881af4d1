"""Dynamics: D, C, G against the paper's eq. (53), and Property 1 on every robot."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import elbowsat

ROBOT_NAMES = ("planar_elbow", "ur5", "panda")


def _random_state(model, rng, random_configuration):
    return random_configuration(model, rng), rng.uniform(-3.0, 3.0, model.nv)


def _mass_matrix_fd_derivative(model, q, v, step=1e-6):
    """Ḋ(q, q̇) = d/dt D(q(t)) by a central difference along q̇, with Pinocchio's crba directly."""
    data = model.createData()

    def D(q):
        upper = np.array(pin.crba(model, data, q))
        return np.triu(upper) + np.triu(upper, 1).T

    return (D(pin.integrate(model, q, step * v)) - D(pin.integrate(model, q, -step * v))) / (2 * step)


def test_elbow_matches_eq53_at_random_states(elbow, analytic_elbow, rng):
    dyn = elbowsat.Dynamics(elbow.model)
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, 2)
        v = rng.uniform(-5.0, 5.0, 2)
        np.testing.assert_allclose(dyn.mass_matrix(q), analytic_elbow.D(q), atol=1e-12)
        np.testing.assert_allclose(dyn.coriolis_matrix(q, v), analytic_elbow.C(q, v), atol=1e-12)
        np.testing.assert_allclose(dyn.gravity(q), analytic_elbow.G(q), atol=1e-12)


def test_elbow_inverse_and_forward_dynamics_match_eq53(elbow, analytic_elbow, rng):
    dyn = elbowsat.Dynamics(elbow.model)
    for _ in range(50):
        q, v, a = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5, 5, 2), rng.uniform(-20, 20, 2)
        tau = analytic_elbow.D(q) @ a + analytic_elbow.C(q, v) @ v + analytic_elbow.G(q)
        np.testing.assert_allclose(dyn.inverse_dynamics(q, v, a), tau, atol=1e-11)
        np.testing.assert_allclose(dyn.forward_dynamics(q, v, tau), a, atol=1e-9)


def test_misprinted_coriolis_matrix_is_not_the_models(elbow, analytic_elbow):
    """ERRATA 1: the C printed in Section 4 differs from the model's (this test has power)."""
    dyn = elbowsat.Dynamics(elbow.model)
    q, v = np.array([0.3, 0.9]), np.array([1.0, -2.0])
    assert not np.allclose(dyn.coriolis_matrix(q, v), analytic_elbow.C_misprinted(q, v), atol=1e-3)


def test_analytic_elbow_skew_symmetry_only_with_corrected_C(analytic_elbow, rng):
    """Property 1 ii) on the typed eq. (53): holds for ERRATA 1's C, fails for the printed one."""
    step = 1e-6
    for _ in range(20):
        q, v = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        D_dot = (analytic_elbow.D(q + step * v) - analytic_elbow.D(q - step * v)) / (2 * step)
        N = D_dot - 2 * analytic_elbow.C(q, v)
        np.testing.assert_allclose(N + N.T, 0.0, atol=1e-8)
    q, v = np.array([0.2, 0.7]), np.array([1.5, -0.5])
    D_dot = (analytic_elbow.D(q + step * v) - analytic_elbow.D(q - step * v)) / (2 * step)
    N_bad = D_dot - 2 * analytic_elbow.C_misprinted(q, v)
    assert np.abs(N_bad + N_bad.T).max() > 1e-2


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_D_dot_minus_2C_is_skew_symmetric(robots, name, rng, random_configuration):
    model = robots[name].model
    dyn = elbowsat.Dynamics(model)
    for _ in range(20):
        q, v = _random_state(model, rng, random_configuration)
        D_dot = _mass_matrix_fd_derivative(model, q, v)
        assert np.abs(D_dot).max() > 1e-3  # the check is not vacuous
        N = D_dot - 2 * dyn.coriolis_matrix(q, v)
        scale = max(1.0, np.abs(D_dot).max())
        np.testing.assert_allclose(N + N.T, 0.0, atol=1e-7 * scale)
        z = rng.normal(size=model.nv)
        assert abs(z @ N @ z) <= 1e-7 * scale * (z @ z)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_mass_matrix_derivative_agrees_with_independent_fd(robots, name, rng, random_configuration):
    model = robots[name].model
    dyn = elbowsat.Dynamics(model)
    for _ in range(5):
        q, v = _random_state(model, rng, random_configuration)
        np.testing.assert_allclose(
            dyn.mass_matrix_derivative(q, v), _mass_matrix_fd_derivative(model, q, v, step=1e-5), atol=1e-6
        )


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_mass_matrix_is_symmetric_positive_definite(robots, name, rng, random_configuration):
    model = robots[name].model
    dyn = elbowsat.Dynamics(model)
    for _ in range(30):
        D = dyn.mass_matrix(random_configuration(model, rng))
        np.testing.assert_array_equal(D, D.T)
        assert np.linalg.eigvalsh(D).min() > 0


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_inverse_dynamics_is_D_a_plus_C_v_plus_G(robots, name, rng, random_configuration):
    """RNEA = D a + C(q, q̇) q̇ + G with the three terms from the package's own accessors."""
    model = robots[name].model
    dyn = elbowsat.Dynamics(model)
    for _ in range(10):
        q, v = _random_state(model, rng, random_configuration)
        a = rng.uniform(-5, 5, model.nv)
        expected = dyn.mass_matrix(q) @ a + dyn.coriolis_matrix(q, v) @ v + dyn.gravity(q)
        np.testing.assert_allclose(dyn.inverse_dynamics(q, v, a), expected, atol=1e-9)
        np.testing.assert_allclose(dyn.forward_dynamics(q, v, expected), a, atol=1e-7)


def test_methods_return_new_arrays(elbow):
    dyn = elbowsat.Dynamics(elbow.model)
    q = np.array([0.1, 0.2])
    first = dyn.mass_matrix(q)
    first[0, 0] = 1e9
    np.testing.assert_allclose(dyn.mass_matrix(q)[0, 0], 0.42 + 2 * 0.08 * np.cos(0.2))
    g = dyn.gravity(q)
    g[:] = 0.0
    assert np.all(dyn.gravity(q) != 0.0)
