"""Base parameters: their count, the map T, and the rank of the stacked regressor."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import elbowsat

ROBOT_NAMES = ("planar_elbow", "ur5", "panda")


@pytest.fixture(scope="module")
def bases(robots):
    return {name: elbowsat.models.base_parameters(robots[name].model) for name in ROBOT_NAMES}


def _stacked_regressor(model, rng, random_configuration, samples):
    data = model.createData()
    rows = [
        np.array(
            pin.computeJointTorqueRegressor(
                model,
                data,
                random_configuration(model, rng),
                rng.uniform(-2, 2, model.nv),
                rng.uniform(-2, 2, model.nv),
            )
        )
        for _ in range(samples)
    ]
    return np.vstack(rows)


def test_elbow_has_six_base_parameters(bases):
    """ERRATA 7: the rank of Pinocchio's joint-torque regressor of the planar 2R arm is 6."""
    assert bases["planar_elbow"].count == 6
    assert len(bases["planar_elbow"].names) == 6


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_count_is_the_numerical_rank_of_the_stacked_regressor(robots, bases, name, rng, random_configuration):
    model = robots[name].model
    W = _stacked_regressor(model, rng, random_configuration, samples=12 * model.nv)
    sigma = np.linalg.svd(W, compute_uv=False)
    rank = int(np.sum(sigma > 1e-10 * sigma[0]))
    # a clear gap separates the rank from rounding noise, so the rank is unambiguous
    assert sigma[rank - 1] / sigma[0] > 1e-4
    if rank < sigma.size:
        assert sigma[rank] / sigma[0] < 1e-13
    assert bases[name].count == rank


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_T_maps_standard_to_base_parameters(robots, bases, name, rng, random_configuration):
    """Y_base T π = Y_std π for every π, not only the URDF's."""
    model = robots[name].model
    basis = bases[name]
    assert basis.T.shape == (basis.count, 10 * model.nv)
    Y_std = elbowsat.SlotineLiRegressor(model)
    Y_base = elbowsat.SlotineLiRegressor(model, basis)
    for _ in range(5):
        q = random_configuration(model, rng)
        v, omega, omega_dot = (rng.uniform(-3, 3, model.nv) for _ in range(3))
        pi = rng.normal(size=10 * model.nv)
        lhs = Y_base(q, v, omega, omega_dot) @ basis.reduce(pi)
        rhs = Y_std(q, v, omega, omega_dot) @ pi
        np.testing.assert_allclose(lhs, rhs, atol=1e-8 * max(1.0, np.abs(rhs).max()))
        np.testing.assert_allclose(basis.T @ pi, basis.reduce(pi))


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_T_is_identity_on_the_independent_columns(robots, bases, name):
    basis = bases[name]
    np.testing.assert_array_equal(basis.T[:, basis.columns], np.eye(basis.count))
    assert np.all(np.diff(basis.columns) > 0)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_basis_is_read_only(bases, name):
    basis = bases[name]
    assert not basis.T.flags.writeable
    assert not basis.columns.flags.writeable


def test_base_parameters_are_deterministic(elbow):
    first = elbowsat.models.base_parameters(elbow.model)
    second = elbowsat.models.base_parameters(elbow.model)
    np.testing.assert_array_equal(first.T, second.T)
    assert first.names == second.names


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_every_base_parameter_acts_on_the_torques(robots, bases, name, rng, random_configuration):
    """No base column is rounding noise: each carries a non-negligible share of the regressor."""
    model = robots[name].model
    W = _stacked_regressor(model, rng, random_configuration, samples=8 * model.nv)
    norms = np.linalg.norm(W, axis=0)
    weakest = norms[bases[name].columns].min() / norms.max()
    assert weakest > 1e-8, f"a base parameter has a column of relative norm {weakest:.1e}"
