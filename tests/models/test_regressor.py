"""The Slotine–Li regressor of eq. (8) and the paper's (54) with ERRATA 2.

The truth D ω̇ + C(q, q̇) ω + G is computed in each test with Pinocchio's crba,
computeCoriolisMatrix and computeGeneralizedGravity (or the paper's typed eq. 53).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import elbowsat
from elbowsat.exceptions import RobotError

ROBOT_NAMES = ("planar_elbow", "ur5", "panda")


def _slotine_li_truth(model, q, v, omega, omega_dot):
    """D(q) ω̇ + C(q, q̇) ω + G(q), from three independent Pinocchio calls."""
    data = model.createData()
    upper = np.array(pin.crba(model, data, q))
    D = np.triu(upper) + np.triu(upper, 1).T
    C = np.array(pin.computeCoriolisMatrix(model, data, q, v))
    G = np.array(pin.computeGeneralizedGravity(model, data, q))
    return D @ omega_dot + C @ omega + G


def _standard_parameters_by_hand(model):
    """(m, m c, I about the joint origin) per body in the order m, mcx, mcy, mcz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz."""
    out = []
    for inertia in list(model.inertias)[1:]:
        m, c, Ic = inertia.mass, np.array(inertia.lever), np.array(inertia.inertia)
        Io = Ic + m * (c @ c * np.eye(3) - np.outer(c, c))
        out.append([m, *(m * c), Io[0, 0], Io[0, 1], Io[1, 1], Io[0, 2], Io[1, 2], Io[2, 2]])
    return np.concatenate(out)


def _random_args(model, rng, random_configuration):
    q = random_configuration(model, rng)
    v, omega = rng.uniform(-3, 3, model.nv), rng.uniform(-3, 3, model.nv)
    omega_dot = rng.uniform(-10, 10, model.nv)
    return q, v, omega, omega_dot


@pytest.fixture(scope="module")
def regressors(robots):
    """(robot, kind) → regressor, built once (base parameters take a moment on Panda)."""
    return {
        (name, kind): elbowsat.make_regressor(robots[name].model, kind)
        for name in ROBOT_NAMES
        for kind in ("base", "standard")
    }


@pytest.mark.parametrize("kind", ["base", "standard"])
@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_Y_theta_is_D_omega_dot_plus_C_omega_plus_G(robots, regressors, name, kind, rng, random_configuration):
    model = robots[name].model
    Y_of = regressors[name, kind]
    theta = Y_of.parameters(model)
    assert theta.shape == (Y_of.count,)
    for _ in range(10):
        q, v, omega, omega_dot = _random_args(model, rng, random_configuration)
        Y = Y_of(q, v, omega, omega_dot)
        assert Y.shape == (model.nv, Y_of.count)
        truth = _slotine_li_truth(model, q, v, omega, omega_dot)
        np.testing.assert_allclose(Y @ theta, truth, atol=1e-9 * max(1.0, np.abs(truth).max()))


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_standard_parameters_are_the_bodies_inertias(robots, regressors, name):
    model = robots[name].model
    theta = regressors[name, "standard"].parameters(model)
    np.testing.assert_allclose(theta, _standard_parameters_by_hand(model), atol=1e-14)
    assert len(regressors[name, "standard"].names) == 10 * model.nv


def test_paper_regressor_identity_on_the_elbow(elbow, analytic_elbow, rng):
    Y_of = elbowsat.make_regressor(elbow.model, "paper")
    theta = analytic_elbow.theta  # Table 1, typed
    for _ in range(50):
        q, v = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        omega, omega_dot = rng.uniform(-3, 3, 2), rng.uniform(-10, 10, 2)
        Y = Y_of(q, v, omega, omega_dot)
        pinocchio_truth = _slotine_li_truth(elbow.model, q, v, omega, omega_dot)
        paper_truth = analytic_elbow.D(q) @ omega_dot + analytic_elbow.C(q, v) @ omega + analytic_elbow.G(q)
        np.testing.assert_allclose(Y @ theta, pinocchio_truth, atol=1e-11)
        np.testing.assert_allclose(Y @ theta, paper_truth, atol=1e-11)


def test_paper_regressor_is_errata2_matrix(elbow, analytic_elbow, rng):
    Y_of = elbowsat.make_regressor(elbow.model, "paper")
    for _ in range(50):
        args = (rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2), rng.uniform(-9, 9, 2))
        np.testing.assert_allclose(Y_of(*args), analytic_elbow.Y(*args), rtol=1e-14, atol=1e-14)


def test_printed_regressor_54_has_the_wrong_sign(elbow, analytic_elbow):
    """ERRATA 2: (54) as printed is −Y; it does not satisfy eq. (8) (this test has power)."""
    q, v, omega, omega_dot = np.array([0.3, 0.8]), np.array([1.0, -1.0]), np.array([0.5, 2.0]), np.array([1.0, 3.0])
    truth = _slotine_li_truth(elbow.model, q, v, omega, omega_dot)
    assert not np.allclose(-analytic_elbow.Y(q, v, omega, omega_dot) @ analytic_elbow.theta, truth, atol=1e-3)


def test_paper_parameters_of_the_urdf_are_table1(elbow, analytic_elbow):
    theta = elbowsat.make_regressor(elbow.model, "paper").parameters(elbow.model)
    np.testing.assert_allclose(theta, analytic_elbow.theta, rtol=1e-14)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_regressor_is_slotine_li_not_computed_torque(robots, regressors, name, rng, random_configuration):
    """Y(q, q̇, ω, ω̇) depends on ω apart from q̇; it is Pinocchio's W(q, q̇, ω̇) only when ω = q̇."""
    model = robots[name].model
    Y_of = regressors[name, "standard"]
    data = model.createData()
    for _ in range(5):
        q, v, omega, omega_dot = _random_args(model, rng, random_configuration)
        W = np.array(pin.computeJointTorqueRegressor(model, data, q, v, omega_dot))
        assert not np.allclose(Y_of(q, v, omega, omega_dot), W, atol=1e-6)
        np.testing.assert_allclose(Y_of(q, v, v, omega_dot), W, atol=1e-10)
        # and the base regressor keeps exactly the basis columns of it
        base = regressors[name, "base"]
        np.testing.assert_allclose(base(q, v, v, omega_dot), W[:, base.basis.columns], atol=1e-10)


def test_elbow_paper_regressor_is_slotine_li_not_computed_torque(elbow, rng):
    Y_of = elbowsat.make_regressor(elbow.model, "paper")
    data = elbow.model.createData()
    q, v, omega, omega_dot = rng.uniform(-3, 3, 2), np.array([1.0, -2.0]), np.array([0.5, 1.5]), rng.uniform(-3, 3, 2)
    # the computed-torque form D ω̇ + C(q, q̇) q̇ + G differs from D ω̇ + C(q, q̇) ω + G
    tau_ct = pin.rnea(elbow.model, data, q, v, omega_dot)
    assert not np.allclose(Y_of(q, v, omega, omega_dot) @ Y_of.parameters(elbow.model), tau_ct, atol=1e-6)
    np.testing.assert_allclose(Y_of(q, v, v, omega_dot) @ Y_of.parameters(elbow.model), tau_ct, atol=1e-11)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_regressor_is_affine_in_omega_and_omega_dot(robots, regressors, name, rng, random_configuration):
    model = robots[name].model
    Y_of = regressors[name, "base"]
    q, v, w1, wd1 = _random_args(model, rng, random_configuration)
    _, _, w2, wd2 = _random_args(model, rng, random_configuration)
    zero = np.zeros(model.nv)
    gravity_part = Y_of(q, v, zero, zero)
    left = Y_of(q, v, w1 + 2 * w2, wd1 + 2 * wd2) - gravity_part
    right = (Y_of(q, v, w1, wd1) - gravity_part) + 2 * (Y_of(q, v, w2, wd2) - gravity_part)
    np.testing.assert_allclose(left, right, atol=1e-9)


def test_paper_regressor_rejects_other_robots(robots):
    with pytest.raises(RobotError, match=r"planar elbow.*nq=6, nv=6"):
        elbowsat.make_regressor(robots["ur5"].model, "paper")


def test_unknown_regressor_lists_choices(elbow):
    with pytest.raises(RobotError, match=r"unknown regressor 'exact'.*'base', 'standard', 'paper'"):
        elbowsat.make_regressor(elbow.model, "exact")


def test_paper_regressor_names_and_count(elbow):
    Y_of = elbowsat.make_regressor(elbow.model, "paper")
    assert Y_of.count == 5
    assert Y_of.names == ("theta1", "theta2", "theta3", "theta4", "theta5")
