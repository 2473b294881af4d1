"""The model reference (16) and Lemma 1's bound, as it holds for every K ≻ 0 (ERRATA 14) and as printed (19).

D0 and C0 are checked against 0.75 × the true model's D and C (ERRATA 12), computed here from
the unscaled model; the bound is checked by integrating (16) in the test itself.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import elbowsat
from elbowsat.models.inertial import scaled_model

ROBOT_NAMES = ("planar_elbow", "ur5", "panda")


def _alpha19(d_m, d_M, K, Psi0):
    """Lemma 1's gain (19) as printed, typed from the paper."""
    lam_K, lam_Psi = np.min(K), np.max(Psi0)
    return math.sqrt(d_M * lam_Psi / (d_m * (2 * lam_K - lam_Psi)))


def _alpha(d_m, d_M, K, Psi0):
    """Lemma 1's gain for every K ≻ 0, typed from ERRATA 14: √(d_M/d_m) λmax(Ψ0)/λmin(K)."""
    return math.sqrt(d_M / d_m) * np.max(Psi0) / np.min(K)


def _D_and_C(model, q, v):
    data = model.createData()
    upper = np.array(pin.crba(model, data, q))
    D = np.triu(upper) + np.triu(upper, 1).T
    return D, np.array(pin.computeCoriolisMatrix(model, data, q, v))


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_derivative_solves_eq16_with_three_quarters_of_the_model(robots, name, rng, random_configuration):
    model = robots[name].model
    nv = model.nv
    K, Psi0 = rng.uniform(1.0, 10.0, nv), rng.uniform(0.5, 1.5, nv)
    reference = elbowsat.ModelReference(scaled_model(model, 0.75), K, Psi0)
    for _ in range(10):
        q = random_configuration(model, rng)
        v, eta, delta = rng.uniform(-3, 3, nv), rng.normal(size=nv), rng.normal(size=nv)
        D, C = _D_and_C(model, q, v)
        D0, C0 = 0.75 * D, 0.75 * C
        eta_dot = reference.derivative(q, v, eta, delta)
        np.testing.assert_allclose(D0 @ eta_dot, -(C0 + np.diag(K)) @ eta + Psi0 * delta, atol=1e-9)
        np.testing.assert_allclose(reference.mass_matrix(q), D0, atol=1e-12)


def test_elbow_reference_uses_three_quarters_of_eq53(elbow, analytic_elbow, rng):
    K, Psi0 = np.array([15.0, 3.0]), np.ones(2)
    gains = elbowsat.AdaptiveSaturatedGains.paper()
    reference = elbowsat.AdaptiveSaturatedController(elbow, gains=gains).model_reference
    for _ in range(20):
        q, v, eta, delta = (rng.uniform(-3, 3, 2) for _ in range(4))
        D0, C0 = 0.75 * analytic_elbow.D(q), 0.75 * analytic_elbow.C(q, v)
        expected = np.linalg.solve(D0, -(C0 + np.diag(K)) @ eta + Psi0 * delta)
        np.testing.assert_allclose(reference.derivative(q, v, eta, delta), expected, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_storage_function_derivative_is_a2(robots, name, rng, random_configuration):
    """V2 = ½ ηᵀ D0 η has V̇2 = −ηᵀ K η + ηᵀ Ψ0 δ (a2): condition (18) holds for the nominal model."""
    model = robots[name].model
    nominal = scaled_model(model, 0.75)
    nv = model.nv
    K, Psi0 = rng.uniform(1.0, 10.0, nv), rng.uniform(0.5, 1.5, nv)
    reference = elbowsat.ModelReference(nominal, K, Psi0)
    h = 1e-6
    for _ in range(5):
        q = random_configuration(model, rng)
        v, eta, delta = rng.uniform(-3, 3, nv), rng.normal(size=nv), rng.normal(size=nv)
        eta_dot = reference.derivative(q, v, eta, delta)
        D0_dot = (
            reference.mass_matrix(pin.integrate(model, q, h * v))
            - reference.mass_matrix(pin.integrate(model, q, -h * v))
        ) / (2 * h)
        V2_dot = 0.5 * eta @ D0_dot @ eta + eta @ reference.mass_matrix(q) @ eta_dot
        expected = -eta @ (K * eta) + eta @ (Psi0 * delta)
        assert V2_dot == pytest.approx(expected, rel=1e-6, abs=1e-6)


def _drive(reference, model, q_of, v_of, delta_of, duration, dt):
    """Forward-Euler integration of (16) from η(0) = 0 along a prescribed q(t); returns ‖η‖ and the D0 eigenvalues."""
    eta = np.zeros(model.nv)
    norms, eigs, deltas = [], [], []
    for k in range(round(duration / dt)):
        t = k * dt
        q, v, delta = q_of(t), v_of(t), delta_of(t)
        eigs.append(np.linalg.eigvalsh(reference.mass_matrix(q))[[0, -1]])
        deltas.append(np.linalg.norm(delta))
        eta = eta + dt * reference.derivative(q, v, eta, delta)
        norms.append(np.linalg.norm(eta))
    eigs = np.array(eigs)
    return np.array(norms), eigs[:, 0].min(), eigs[:, 1].max(), max(deltas)


def _piecewise_random_delta(rng, nv, bound, hold, duration):
    """δ(t), constant on intervals of ``hold`` s, each entry uniform in [−bound, bound]."""
    values = rng.uniform(-bound, bound, (int(duration / hold) + 2, nv))
    return lambda t: values[int(t / hold)]


@pytest.mark.parametrize(
    ("K", "Psi0"),
    [
        ((15.0, 3.0), (1.0, 1.0)),  # Section 4
        ((0.6, 0.6), (1.0, 1.0)),  # close to the printed limit 2 λmin(K) = λmax(Ψ0)
        ((0.2, 0.3), (1.0, 1.0)),  # below it: (19) gives nothing, ERRATA 14 still bounds η
        ((2.0, 4.0), (1.5, 3.0)),
    ],
)
def test_lemma1_bound_along_a_prescribed_motion_of_the_elbow(elbow, rng, K, Psi0):
    K, Psi0 = np.array(K), np.array(Psi0)
    model = elbow.model
    reference = elbowsat.ModelReference(scaled_model(model, 0.75), K, Psi0)

    def q_of(t):
        return np.array([np.sin(t), 2.0 * np.cos(1.3 * t)])

    def v_of(t):
        return np.array([np.cos(t), -2.6 * np.sin(1.3 * t)])

    delta_of = _piecewise_random_delta(rng, 2, 5.0, 0.02, 3.0)
    norms, d_m, d_M, sup_delta = _drive(reference, model, q_of, v_of, delta_of, 3.0, 2e-4)
    alpha = _alpha(d_m, d_M, K, Psi0)
    assert elbowsat.lemma1_gain(d_m, d_M, K, Psi0) == pytest.approx(alpha, rel=1e-14)
    assert norms.max() > 0.0
    assert norms.max() <= alpha * sup_delta


@pytest.mark.parametrize("k", [5.0, 0.1])  # 0.1: far below the printed 2 λmin(K) > λmax(Ψ0)
def test_lemma1_bound_along_a_prescribed_motion_of_ur5(robots, rng, k):
    model = robots["ur5"].model
    K, Psi0 = np.full(6, k), np.ones(6)
    reference = elbowsat.ModelReference(scaled_model(model, 0.75), K, Psi0)
    q0 = np.array([0.0, -1.2, 1.2, -1.5, -1.5, 0.0])
    amplitude, rate = rng.uniform(0.2, 0.6, 6), rng.uniform(0.5, 2.0, 6)

    def q_of(t):
        return q0 + amplitude * np.sin(rate * t)

    def v_of(t):
        return amplitude * rate * np.cos(rate * t)

    delta_of = _piecewise_random_delta(rng, 6, 20.0, 0.02, 1.0)
    norms, d_m, d_M, sup_delta = _drive(reference, model, q_of, v_of, delta_of, 1.0, 1e-4)
    assert 0.0 < norms.max() <= _alpha(d_m, d_M, K, Psi0) * sup_delta


def test_eta_decays_without_input(elbow):
    """ISS with δ = 0: the storage function ½ ηᵀ D0 η never grows."""
    K, Psi0 = np.array([15.0, 3.0]), np.ones(2)
    reference = elbowsat.ModelReference(scaled_model(elbow.model, 0.75), K, Psi0)
    eta, dt = np.array([1.0, -2.0]), 1e-4
    storage = []
    for k in range(5000):
        t = k * dt
        q, v = np.array([np.sin(3 * t), 1.0 + np.cos(2 * t)]), np.array([3 * np.cos(3 * t), -2 * np.sin(2 * t)])
        storage.append(0.5 * eta @ reference.mass_matrix(q) @ eta)
        eta = eta + dt * reference.derivative(q, v, eta, np.zeros(2))
    storage = np.array(storage)
    assert np.all(np.diff(storage) <= 1e-12)
    assert storage[-1] < 1e-3 * storage[0]


@pytest.mark.parametrize(
    ("K", "Psi0"),
    [((0.5, 3.0), (1.0, 1.0)), ((0.4, 0.4), (1.0, 1.0)), ((3.0, 3.0), (1.0, 6.0)), ((1.0,), (2.5,))],
)
def test_printed_gain_is_infinite_where_its_condition_fails_and_errata14_is_finite(K, Psi0):
    K, Psi0 = np.array(K), np.array(Psi0)
    assert elbowsat.lemma1_gain_printed(0.1, 1.0, K, Psi0) == math.inf
    assert elbowsat.lemma1_gain(0.1, 1.0, K, Psi0) == pytest.approx(_alpha(0.1, 1.0, K, Psi0), rel=1e-14)


@pytest.mark.parametrize(
    ("d_m", "d_M", "K", "Psi0"),
    [(0.02, 0.6, (15.0, 3.0), (1.0, 1.0)), (1.0, 1.0, (1.0,), (1.0,)), (0.5, 2.0, (2.0, 7.0), (0.5, 1.5))],
)
def test_lemma1_gains_match_their_formulas_and_errata14_is_never_weaker(d_m, d_M, K, Psi0):
    K, Psi0 = np.array(K), np.array(Psi0)
    assert elbowsat.lemma1_gain(d_m, d_M, K, Psi0) == pytest.approx(_alpha(d_m, d_M, K, Psi0), rel=1e-14)
    assert elbowsat.lemma1_gain_printed(d_m, d_M, K, Psi0) == pytest.approx(_alpha19(d_m, d_M, K, Psi0), rel=1e-14)
    assert elbowsat.lemma1_gain(d_m, d_M, K, Psi0) <= elbowsat.lemma1_gain_printed(d_m, d_M, K, Psi0) * (1 + 1e-12)


def test_lemma1_unit_case():
    """d_m = d_M = 1, K = 1, Ψ0 = 1: both forms give α = 1 (ε = 1 is the best weight there)."""
    assert elbowsat.lemma1_gain(1.0, 1.0, np.array([1.0]), np.array([1.0])) == pytest.approx(1.0)
    assert elbowsat.lemma1_gain_printed(1.0, 1.0, np.array([1.0]), np.array([1.0])) == pytest.approx(1.0)


def _check_run_against_lemma1(result, D0_of, K, Psi0):
    eigs = np.array([np.linalg.eigvalsh(D0_of(q))[[0, -1]] for q in result.q])
    d_m, d_M = eigs[:, 0].min(), eigs[:, 1].max()
    sup_delta = np.linalg.norm(result.delta, axis=1).max()
    eta_norm = np.linalg.norm(result.eta, axis=1)
    assert eta_norm.max() <= _alpha(d_m, d_M, K, Psi0) * sup_delta + 1e-12
    return sup_delta, eta_norm.max()


def test_lemma1_bound_along_section4(section4_result, analytic_elbow):
    sup_delta, _ = _check_run_against_lemma1(
        section4_result, lambda q: 0.75 * analytic_elbow.D(q), np.array([15.0, 3.0]), np.ones(2)
    )
    assert np.isfinite(sup_delta)


def test_lemma1_bound_along_a_saturating_run(elbow):
    """A run in which the bounds do bind (δ ≠ 0, η ≠ 0): Section 4's move with the elbow's defaults."""
    gains = elbowsat.AdaptiveSaturatedGains()
    controller = elbowsat.AdaptiveSaturatedController(elbow, gains=gains)
    plant = elbowsat.PinocchioPlant(elbow, input_scaling=1.3, disturbance=0.01, rng=np.random.default_rng(0))
    trajectory = elbowsat.Cubic(elbow.model, [0.0, 0.0], [1.0, 2.0], 1.0)
    result = elbowsat.simulate(controller, plant, trajectory, 0.5)
    assert not result.diverged
    reference = controller.model_reference
    sup_delta, eta_max = _check_run_against_lemma1(result, reference.mass_matrix, controller.K, controller.Psi0)
    assert sup_delta > 0.1
    assert eta_max > 0.0
