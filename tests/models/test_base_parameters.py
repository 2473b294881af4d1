"""Base parameters: their count, the map T, and the rank of the stacked regressor."""

from __future__ import annotations

import importlib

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


# --- large models: streamed, estimated, refused (issue 21) -------------------------------------------


def _chain_urdf(n: int) -> str:
    """A serial chain of ``n`` revolute joints as URDF text (the 200-joint chain of issue 21)."""
    links = "".join(
        f'<link name="l{i}"><inertial><origin xyz="0 0 0.1"/><mass value="1"/>'
        f'<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"/></inertial></link>'
        for i in range(n + 1)
    )
    axes = ("0 0 1", "0 1 0", "1 0 0")
    joints = "".join(
        f'<joint name="j{i + 1}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
        f'<origin xyz="0 0 0.2"/><axis xyz="{axes[i % 3]}"/>'
        f'<limit effort="1000" velocity="3" lower="-2.9" upper="2.9"/></joint>'
        for i in range(n)
    )
    return f'<robot name="chain{n}">{links}{joints}</robot>'


def test_the_streamed_reduction_is_a_valid_base(monkeypatch):
    """Block by block (its R factor only), the reduction keeps the rank and W π = W_I T π at new states."""
    from elbowsat.bench.scaling import serial_chain

    bp_module = importlib.import_module("elbowsat.models.base_parameters")  # the package's name is the function
    model = serial_chain(9)
    direct = elbowsat.models.base_parameters(model)
    monkeypatch.setattr(bp_module, "DIRECT_BYTES", 0)
    streamed = elbowsat.models.base_parameters(model)
    assert streamed.count == direct.count
    rng = np.random.default_rng(3)
    data = model.createData()
    for _ in range(5):
        q = pin.randomConfiguration(model)
        W = np.array(pin.computeJointTorqueRegressor(model, data, q, rng.uniform(-2, 2, 9), rng.uniform(-2, 2, 9)))
        pi = rng.uniform(-1, 1, W.shape[1])
        np.testing.assert_allclose(W[:, streamed.columns] @ streamed.reduce(pi), W @ pi, atol=1e-8)


def test_a_reduction_estimated_above_the_limit_is_refused_in_one_line(monkeypatch, tmp_path, capsys):
    """The 200-joint chain took all 23 GB: refused before any regressor is stacked, with the estimate."""
    from elbowsat.cli import main

    bp_module = importlib.import_module("elbowsat.models.base_parameters")
    monkeypatch.setattr(bp_module, "MAX_SECONDS", 1.0)  # the real limit, 600 s, depends on the machine's speed
    urdf = tmp_path / "chain200.urdf"
    urdf.write_text(_chain_urdf(200))
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'robot = "{urdf}"\nduration = 0.01\n')
    assert main(["simulate", str(scenario), "--no-figures", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert "nv = 200" in err and "320,000 × 2,000 regressor" in err and "above the limit of 1 s" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(("nv", "refused"), [(48, False), (200, False), (217, False), (218, True), (300, True)])
def test_the_limit_is_the_same_on_every_run(nv, refused):
    """A fixed rate, not one timed on a busy machine: nv ≤ 217 passes the 600 s limit, 218 does not."""
    bp_module = importlib.import_module("elbowsat.models.base_parameters")
    if refused:
        with pytest.raises(elbowsat.ElbowsatError, match=f"nv = {nv}: .* above the limit of 600 s"):
            bp_module.check_cost(nv, 8 * nv * nv, 10 * nv)
    else:
        bp_module.check_cost(nv, 8 * nv * nv, 10 * nv)
