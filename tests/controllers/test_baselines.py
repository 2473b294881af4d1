"""The baseline controllers: their laws by hand on the elbow, the bound, fair tuning, convergence.

The hand computations use the paper's elbow typed in ``conftest.py`` (eq. 53 with Table 1, the C
of ERRATA 1 and the regressor of ERRATA 2), not the package's Pinocchio dynamics. The nominal
model of every baseline is 0.75 × the URDF (ERRATA 12), so D0 = 0.75 D, C0 = 0.75 C, G0 = 0.75 G.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import THETA_TABLE1, AnalyticElbow
from hypothesis import given, settings
from hypothesis import strategies as st

import elbowsat
from elbowsat.controllers import (
    CONTROLLERS,
    ComputedTorqueController,
    OracleController,
    PDGravityController,
    SadeghHorowitzController,
    SlotineLiController,
)
from elbowsat.exceptions import ElbowsatError, InvalidGainError, ScenarioError

BASELINES = ("pd-gravity", "computed-torque", "oracle", "slotine-li", "sadegh-horowitz")
#: The paper's Section 4 gains and bounds: Λ = I, K = diag(15, 3), Γ = 0.2 I, θ̂(0) = 0.5 θ, ū = (13, 4).
LAMBDA = 1.0
K = np.array([15.0, 3.0])
GAMMA = 0.2
THETA_HAT0 = 0.5 * THETA_TABLE1
LIMIT = np.array([13.0, 4.0])
DT = 0.001
NOMINAL = 0.75
#: The gains above, Section 4's (the elbow's defaults are the sampling-aware ones of any URDF).
PAPER = elbowsat.AdaptiveSaturatedGains.paper()
#: A payload at the elbow's tip (0.4 m along link 2): the plant's Table 1 θ changes by
#: m (l1² + l2², l1 l2, l2², l1, l2) with l1 = l2 = 0.4 m.
PAYLOAD = 0.5


def _states(rng: np.random.Generator, count: int = 12):
    """Random (q, q̇, q_d, q̇_d, q̈_d) of the elbow, some far from the reference."""
    for _ in range(count):
        yield (
            rng.uniform(-np.pi, np.pi, 2),
            rng.uniform(-3.0, 3.0, 2),
            rng.uniform(-np.pi, np.pi, 2),
            rng.uniform(-3.0, 3.0, 2),
            rng.uniform(-10.0, 10.0, 2),
        )


def _check_output(controller, u, v_expected, limit=LIMIT):
    """state.v is the hand law, u its saturation (15) with ERRATA 3, δ = u − v."""
    state = controller.state
    np.testing.assert_allclose(state.v, v_expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(u, np.clip(v_expected, -limit, limit), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(state.delta, u - state.v, rtol=0, atol=1e-12)


def _paper_scenario_controller(name: str, **values):
    """``name`` built from the robot's default scenario (Section 4's, with the paper's gains, on the elbow)."""
    robot = values.pop("robot", "planar_elbow")
    data = {**elbowsat.load_scenario(robot=robot).to_dict(), **values}
    return elbowsat.Scenario.from_dict(data, controller=name).build().controller


# --- the laws by hand --------------------------------------------------------------------------


def test_pd_gravity_by_hand(elbow, analytic_elbow, rng):
    """v = G0(q) − K r with G0 = 0.75 G and r = ṗ + Λ p."""
    controller = PDGravityController(elbow, dt=DT, gains=PAPER)
    for q, v, q_d, v_d, a_d in _states(rng):
        u = controller.update(q, v, q_d, v_d, a_d)
        r = (v - v_d) + LAMBDA * (q - q_d)
        _check_output(controller, u, NOMINAL * analytic_elbow.G(q) - K * r)
        assert controller.state.theta_hat.size == 0


@pytest.mark.parametrize("omega_n", [10.0, 4.0])
def test_computed_torque_by_hand(elbow, analytic_elbow, rng, omega_n):
    """v = D0 a + C0 q̇ + G0 with a = q̈_d − K_d ṗ − K_p p, K_p = ω_n², K_d = 2 ω_n."""
    controller = ComputedTorqueController(elbow, dt=DT, omega_n=omega_n)
    assert (controller.Kp, controller.Kd) == (omega_n**2, 2 * omega_n)
    for q, v, q_d, v_d, a_d in _states(rng):
        u = controller.update(q, v, q_d, v_d, a_d)
        a = a_d - 2 * omega_n * (v - v_d) - omega_n**2 * (q - q_d)
        D, C, G = analytic_elbow.D(q), analytic_elbow.C(q, v), analytic_elbow.G(q)
        _check_output(controller, u, NOMINAL * (D @ a + C @ v + G))


def test_computed_torque_default_is_omega_n_10(elbow):
    controller = _paper_scenario_controller("computed-torque")
    assert (controller.omega_n, controller.Kp, controller.Kd) == (10.0, 100.0, 20.0)


@pytest.fixture
def loaded_plant(elbow):
    """The elbow with a payload and Ψ ≠ I: the truth only the oracle may read."""
    return elbowsat.PinocchioPlant(elbow, input_scaling=[1.3, 1.1], payload=PAYLOAD)


def test_oracle_by_hand_with_a_payload(elbow, loaded_plant, rng):
    """v = Ψ⁻¹ RNEA_true(q, q̇, a): the plant's model (payload included) divided by the true Ψ."""
    psi = np.array([1.3, 1.1])
    data = loaded_plant.model.createData()
    built = OracleController.from_options(elbow, dt=DT, torque_limit=LIMIT, options={}, plant=loaded_plant)
    for controller in (OracleController.for_plant(loaded_plant, dt=DT), built):
        assert controller.is_reference
        for q, v, q_d, v_d, a_d in _states(rng, 6):
            u = controller.update(q, v, q_d, v_d, a_d)
            a = a_d - 20.0 * (v - v_d) - 100.0 * (q - q_d)
            expected = np.asarray(pin.rnea(loaded_plant.model, data, q, v, a)) / psi
            _check_output(controller, u, expected)


def test_oracle_by_hand_from_the_analytic_model(elbow, loaded_plant, rng):
    """The same law with the payload's Table 1 θ typed by hand (eq. 53), independent of Pinocchio."""
    m, l1, l2 = PAYLOAD, 0.4, 0.4
    loaded = AnalyticElbow(theta=THETA_TABLE1 + m * np.array([l1**2 + l2**2, l1 * l2, l2**2, l1, l2]))
    psi = np.array([1.3, 1.1])
    controller = OracleController.for_plant(loaded_plant, dt=DT)
    for q, v, q_d, v_d, a_d in _states(rng):
        u = controller.update(q, v, q_d, v_d, a_d)
        a = a_d - 20.0 * (v - v_d) - 100.0 * (q - q_d)
        expected = (loaded.D(q) @ a + loaded.C(q, v) @ v + loaded.G(q)) / psi
        _check_output(controller, u, expected)


def test_oracle_knows_what_computed_torque_does_not(elbow, loaded_plant):
    """With a payload and Ψ ≠ I the oracle's torque differs from computed torque on the nominal model."""
    oracle = OracleController.for_plant(loaded_plant, dt=DT)
    nominal = ComputedTorqueController(elbow, dt=DT)
    q, zero = np.array([0.3, 0.5]), np.zeros(2)
    oracle.update(q, zero, q, zero, zero)
    nominal.update(q, zero, q, zero, zero)
    assert np.abs(oracle.state.v - nominal.state.v).max() > 0.5


def test_slotine_li_by_hand(elbow, analytic_elbow, rng):
    """v = Y(q, q̇, ω, ω̇) θ̂ − K r, then θ̂ ← θ̂ − dt Γ Yᵀ r, with Y of ERRATA 2."""
    controller = SlotineLiController(elbow, dt=DT, regressor="paper", gains=PAPER)
    np.testing.assert_allclose(controller.theta_hat, THETA_HAT0, rtol=1e-12, atol=1e-14)
    theta_hat = THETA_HAT0.copy()
    for q, v, q_d, v_d, a_d in _states(rng):
        u = controller.update(q, v, q_d, v_d, a_d)
        p, p_dot = q - q_d, v - v_d
        r, omega, omega_dot = p_dot + LAMBDA * p, v_d - LAMBDA * p, a_d - LAMBDA * p_dot
        Y = analytic_elbow.Y(q, v, omega, omega_dot)
        _check_output(controller, u, Y @ theta_hat - K * r)
        np.testing.assert_allclose(controller.state.theta_hat, theta_hat, rtol=1e-12, atol=1e-14)
        theta_hat = theta_hat - DT * GAMMA * (Y.T @ r)
    np.testing.assert_allclose(controller.theta_hat, theta_hat, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("ka", [None, 2.5, 0.0])
def test_sadegh_horowitz_by_hand(elbow, analytic_elbow, rng, ka):
    """v = Y_d θ̂ − K r − k_a ‖p‖² r with Y_d = Y(q_d, q̇_d, q̇_d, q̈_d); θ̂ ← θ̂ − dt Γ Y_dᵀ r."""
    controller = SadeghHorowitzController(elbow, dt=DT, regressor="paper", ka=ka, gains=PAPER)
    # default k_a = max(2 λmax(D(q_mid)), λmax(K)): the elbow's joint ranges are symmetric, so q_mid = 0
    # and D(0) = [[θ1 + 2θ2, θ3 + θ2], [θ3 + θ2, θ3]] of (53); λmax(K) = 15 is the stronger
    t1, t2, t3 = 0.42, 0.08, 0.12
    default = max(2.0 * np.linalg.eigvalsh(np.array([[t1 + 2 * t2, t3 + t2], [t3 + t2, t3]])).max(), 15.0)
    gain = default if ka is None else ka
    assert controller.ka == pytest.approx(gain, rel=1e-12)
    theta_hat = THETA_HAT0.copy()
    for q, v, q_d, v_d, a_d in _states(rng):
        u = controller.update(q, v, q_d, v_d, a_d)
        p = q - q_d
        r = (v - v_d) + LAMBDA * p
        Y_d = analytic_elbow.Y(q_d, v_d, v_d, a_d)
        _check_output(controller, u, Y_d @ theta_hat - K * r - gain * (p @ p) * r)
        theta_hat = theta_hat - DT * GAMMA * (Y_d.T @ r)
    np.testing.assert_allclose(controller.theta_hat, theta_hat, rtol=1e-12, atol=1e-14)


def test_slotine_li_base_regressor_first_update(elbow, analytic_elbow, rng):
    """With the default base regressor, θ̂(0) = 0.5 θ, so Y θ̂(0) = 0.5 (D ω̇ + C(q, q̇) ω + G) of (8)."""
    for q, v, q_d, v_d, a_d in _states(rng, 6):
        controller = _paper_scenario_controller("slotine-li")
        u = controller.update(q, v, q_d, v_d, a_d)
        p, p_dot = q - q_d, v - v_d
        r, omega, omega_dot = p_dot + p, v_d - p, a_d - p_dot
        D, C, G = analytic_elbow.D(q), analytic_elbow.C(q, v), analytic_elbow.G(q)
        _check_output(controller, u, 0.5 * (D @ omega_dot + C @ omega + G) - K * r)


def test_sadegh_horowitz_base_regressor_first_update(elbow, analytic_elbow, rng):
    """With the base regressor, Y_d θ̂(0) = 0.5 (D(q_d) q̈_d + C(q_d, q̇_d) q̇_d + G(q_d))."""
    for q, v, q_d, v_d, a_d in _states(rng, 6):
        controller = _paper_scenario_controller("sadegh-horowitz")
        u = controller.update(q, v, q_d, v_d, a_d)
        p = q - q_d
        r = (v - v_d) + p
        an = analytic_elbow
        feedforward = 0.5 * (an.D(q_d) @ a_d + an.C(q_d, v_d) @ v_d + an.G(q_d))
        ka = max(2.0 * np.linalg.eigvalsh(an.D(np.zeros(2))).max(), 15.0)  # max(2 λmax(D(q_mid)), λmax(K))
        _check_output(controller, u, feedforward - K * r - ka * (p @ p) * r)


def test_reset_restores_the_estimate(elbow, rng):
    for cls in (SlotineLiController, SadeghHorowitzController):
        controller = cls(elbow, regressor="paper", gains=PAPER)
        for state in _states(rng, 3):
            controller.update(*state)
        assert not np.allclose(controller.theta_hat, THETA_HAT0)
        controller.reset()
        np.testing.assert_allclose(controller.theta_hat, THETA_HAT0, rtol=1e-12)


# --- the bound -------------------------------------------------------------------------------

_coordinate = st.floats(min_value=-50.0, max_value=50.0, allow_nan=False, allow_infinity=False)
_vector = st.tuples(_coordinate, _coordinate).map(np.array)


@pytest.fixture(scope="module")
def bounded_controllers():
    """Every baseline on the elbow with tight bounds ū = (1, 0.5) N·m, so that the bound binds."""
    elbow = elbowsat.load_robot("planar_elbow", torque_limit=[1.0, 0.5])
    plant = elbowsat.PinocchioPlant(elbow, input_scaling=1.3, payload=PAYLOAD)
    return {
        name: CONTROLLERS[name].from_options(elbow, dt=DT, torque_limit=elbow.torque_limit, options={}, plant=plant)
        for name in BASELINES
    }


@pytest.mark.parametrize("name", BASELINES)
@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(q=_vector, v=_vector, q_d=_vector, v_d=_vector, a_d=_vector)
def test_every_baseline_respects_the_bound(bounded_controllers, name, q, v, q_d, v_d, a_d):
    """|u_i| ≤ ū_i for every state, and u = sat(v) of (15)."""
    controller = bounded_controllers[name]
    u = controller.update(q, v, q_d, v_d, a_d)
    limit = controller.torque_limit
    assert np.all(np.abs(u) <= limit)
    np.testing.assert_array_equal(u, np.clip(controller.state.v, -limit, limit))


@pytest.mark.parametrize("name", BASELINES)
def test_bound_binds_on_a_far_reference(elbow, name):
    """A reference 2 rad away drives every baseline into the bound: u_i = ±ū_i, δ ≠ 0."""
    plant = elbowsat.PinocchioPlant(elbow)
    controller = CONTROLLERS[name].from_options(elbow, dt=DT, torque_limit=LIMIT, options={}, plant=plant)
    zero = np.zeros(2)
    u = controller.update(zero, zero, np.array([2.0, 2.0]), zero, zero)
    np.testing.assert_allclose(np.abs(u), LIMIT)
    assert np.all(controller.state.delta != 0.0)


# --- fair tuning -----------------------------------------------------------------------------


def _inertias(model):
    return np.array([model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)])


@pytest.mark.parametrize("robot", ["planar_elbow", "ur5"])
def test_baselines_share_the_tuning_of_proposed(robot):
    """Built from the same scenario, the baselines use proposed's Λ, K, Γ, θ̂(0) and nominal model."""
    proposed = _paper_scenario_controller("proposed", robot=robot)
    for name in ("slotine-li", "sadegh-horowitz"):
        baseline = _paper_scenario_controller(name, robot=robot)
        for attribute in ("Lambda", "K", "Gamma"):
            np.testing.assert_array_equal(getattr(baseline, attribute), getattr(proposed, attribute), err_msg=name)
        np.testing.assert_array_equal(baseline.theta_hat, proposed.theta_hat, err_msg=name)
        assert baseline.regressor.names == proposed.regressor.names
    pd = _paper_scenario_controller("pd-gravity", robot=robot)
    np.testing.assert_array_equal(pd.Lambda, proposed.Lambda)
    np.testing.assert_array_equal(pd.K, proposed.K)
    np.testing.assert_allclose(_inertias(pd.nominal), _inertias(proposed.nominal), rtol=1e-15)
    ct = _paper_scenario_controller("computed-torque", robot=robot)
    np.testing.assert_allclose(_inertias(ct.inverse_model), _inertias(proposed.nominal), rtol=1e-15)


def test_elbow_tuning_is_the_papers():
    proposed = _paper_scenario_controller("proposed")
    np.testing.assert_array_equal(proposed.K, K)
    np.testing.assert_array_equal(proposed.Lambda, [LAMBDA, LAMBDA])
    np.testing.assert_allclose(
        _inertias(proposed.nominal), NOMINAL * _inertias(elbowsat.load_robot("planar_elbow").model)
    )


@pytest.mark.parametrize("name", ["slotine-li", "sadegh-horowitz", "pd-gravity"])
def test_a_gain_override_reaches_the_baseline(name):
    controller = _paper_scenario_controller(name, controller_options={"K": [20.0, 4.0], "Lambda": 2.0})
    np.testing.assert_array_equal(controller.K, [20.0, 4.0])
    np.testing.assert_array_equal(controller.Lambda, [2.0, 2.0])


# --- closed loop -----------------------------------------------------------------------------


@pytest.mark.parametrize("name", BASELINES)
def test_every_baseline_settles_on_the_unsaturated_elbow(name):
    """Section 4 (ū = (13, 4), Ψ = 1.3 I, |w| ≤ 0.01) for 6 s: ‖p(T)‖ ≤ 0.03 rad, no violation."""
    result = elbowsat.Scenario.from_dict({"duration": 6.0}, controller=name).run()
    metrics = result.metrics()
    assert not result.diverged
    assert result.steps == 6000
    assert metrics["final_tracking_error"] <= 0.03, metrics["final_tracking_error"]
    assert metrics["limit_violations"] == 0
    assert np.all(np.abs(result.u) <= LIMIT)
    assert result.info.reference is (name == "oracle")


# --- bad inputs ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "key"),
    [
        ("pd-gravity", "Gamma"),
        ("computed-torque", "K"),
        ("oracle", "nominal_scale"),
        ("slotine-li", "ka"),
        ("sadegh-horowitz", "omega_n"),
    ],
)
def test_unknown_controller_key_names_it_and_lists_the_valid_ones(name, key):
    scenario = elbowsat.Scenario.from_dict({"controller": name, "controller_options": {key: 1.0}})
    with pytest.raises(ScenarioError) as info:
        scenario.build()
    message = str(info.value)
    assert repr(key) in message and repr(name) in message
    for valid in CONTROLLERS[name].options:
        assert repr(valid) in message, valid
    assert "\n" not in message


def test_oracle_from_options_without_a_plant(elbow):
    with pytest.raises(ScenarioError, match="true plant"):
        OracleController.from_options(elbow, dt=DT, torque_limit=LIMIT, options={})


@pytest.mark.parametrize("omega_n", [-1.0, 0.0, float("nan")])
def test_bad_omega_n(elbow, omega_n):
    with pytest.raises(InvalidGainError, match="omega_n"):
        ComputedTorqueController(elbow, omega_n=omega_n)
    with pytest.raises(InvalidGainError, match="omega_n"):
        OracleController.for_plant(elbowsat.PinocchioPlant(elbow), omega_n=omega_n)
    for name in ("computed-torque", "oracle"):
        with pytest.raises(InvalidGainError, match="omega_n"):
            _paper_scenario_controller(name, controller_options={"omega_n": omega_n})


@pytest.mark.parametrize("ka", [-0.1, float("inf")])
def test_bad_ka(elbow, ka):
    with pytest.raises(InvalidGainError, match="ka"):
        SadeghHorowitzController(elbow, ka=ka)
    with pytest.raises(InvalidGainError, match="ka"):
        _paper_scenario_controller("sadegh-horowitz", controller_options={"ka": ka})


def test_bad_nominal_scale(elbow):
    with pytest.raises(InvalidGainError, match="nominal_scale"):
        ComputedTorqueController(elbow, nominal_scale=-0.5)


@pytest.mark.parametrize("value", ["fast", True, [1.0, 2.0]])
@pytest.mark.parametrize(
    ("name", "key"), [("computed-torque", "omega_n"), ("oracle", "omega_n"), ("sadegh-horowitz", "ka")]
)
def test_non_number_gain_in_a_scenario_is_a_gain_error(name, key, value):
    """A TOML typo such as ``omega_n = "fast"`` must be an elbowsat error naming the key, not a crash."""
    with pytest.raises(ElbowsatError, match=key) as info:
        _paper_scenario_controller(name, controller_options={key: value})
    assert isinstance(info.value, (InvalidGainError, ScenarioError))
