"""The adaptive saturated controller: Section 4, UR5 and Panda, and updates computed by hand.

The hand computations use the paper's equations (4)–(28) with the elbow's typed model
(eq. 53, ERRATA 1 and 2), D0 = 0.75 D and C0 = 0.75 C (ERRATA 12).
"""

from __future__ import annotations

import numpy as np
import pytest

import elbowsat
from elbowsat.exceptions import InvalidGainError, NonFiniteError, RobotError, ShapeError

SECTION4_THETA_HAT0 = np.array([0.21, 0.04, 0.06, 0.35, 0.10])
PAPER = {"K": np.array([15.0, 3.0]), "Lambda": 1.0, "Gamma": 0.2, "k1": 1.0, "k2": 0.03, "k3": 5.0}
#: Section 4's gains, which the hand computations below use (the elbow's defaults are the generic ones).
SECTION4 = elbowsat.AdaptiveSaturatedGains.paper()


@pytest.fixture(scope="module")
def arm_runs():
    """The shipped UR5 and Panda scenarios, run once each."""
    return {
        name: (elbowsat.load_scenario(robot=name), elbowsat.load_scenario(robot=name).run())
        for name in ("ur5", "panda")
    }


def _final_error(result):
    return float(np.linalg.norm(result.p[-1]))


# --- closed loop -----------------------------------------------------------------------------


def test_section4_converges_within_the_bounds(section4_result):
    result = section4_result
    assert not result.diverged
    assert result.steps == 10_000
    assert _final_error(result) <= 0.02
    assert result.metrics()["limit_violations"] == 0
    assert np.all(np.abs(result.u) <= np.array([13.0, 4.0]))
    np.testing.assert_allclose(result.q_d[-1], [1.0, 2.0])


def test_section4_never_saturates(section4_result):
    """ERRATA 8: as printed, max |u| ≈ (11.4, 3.6) < ū, so δ = 0, η = 0, Φ = 0 and ζ̂ never moves."""
    result = section4_result
    assert np.all(np.abs(result.v_cmd).max(axis=0) < np.array([13.0, 4.0]))
    np.testing.assert_allclose(np.abs(result.u).max(axis=0), [11.4, 3.6], atol=0.15)
    assert np.all(result.delta == 0.0)
    assert np.all(result.eta == 0.0)
    assert np.all(result.zeta_hat == 0.0)


def test_paper_regressor_starts_from_half_of_table1(elbow):
    controller = elbowsat.AdaptiveSaturatedController(elbow, regressor="paper", gains=SECTION4)
    np.testing.assert_allclose(controller.state.theta_hat, SECTION4_THETA_HAT0, rtol=5e-16, atol=0)
    scenario = elbowsat.Scenario.from_dict({"controller": {"regressor": "paper", "theta_hat0_scale": 0.5}})
    built = scenario.build().controller
    np.testing.assert_allclose(built.state.theta_hat, SECTION4_THETA_HAT0, rtol=5e-16, atol=0)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_arm_default_scenarios_converge(arm_runs, name):
    scenario, result = arm_runs[name]
    # the shipped scenario is the hard case: an unknown payload and an unknown Ψ ≠ I
    assert scenario.data["plant"]["payload"] == 2.0
    assert not np.allclose(scenario.data["plant"]["input_scaling"], 1.0)
    assert not result.diverged
    assert result.steps == round(scenario.duration / scenario.dt)
    assert _final_error(result) <= 0.02
    assert result.metrics()["limit_violations"] == 0
    assert np.all(np.abs(result.u) <= result.torque_limit)


# --- hand computation ------------------------------------------------------------------------


class HandController:
    """The sampled law of the paper, typed for the elbow with the paper's regressor (ERRATA 2).

    Φ uses the previous sample's η̇ and a backward difference for η̈ (the literal law); the states
    advance by forward Euler over dt.
    """

    def __init__(
        self, elbow_model, *, K, Psi0, Lambda, Gamma, theta_hat0, dt, limit, k=(1.0, 0.03, 5.0, 2.0, 0.1), b=2.0
    ):
        self.m = elbow_model
        self.K, self.Psi0, self.Lambda, self.Gamma = (np.asarray(x, dtype=float) for x in (K, Psi0, Lambda, Gamma))
        self.k1, self.k2, self.k3, self.k4, self.k5 = k
        self.b, self.dt, self.limit = b, dt, np.asarray(limit)
        self.theta_hat = np.array(theta_hat0, dtype=float)
        self.eta = np.zeros(2)
        self.eta_dot = np.zeros(2)
        self.eta_ddot = np.zeros(2)
        self.zeta_hat = 0.0

    def update(self, q, v, q_d, v_d, a_d):
        p = q - q_d  # (4)
        p_dot = v - v_d
        r = p_dot + self.Lambda * p  # (5)
        omega = v_d - self.Lambda * p  # (7)
        omega_dot = a_d - self.Lambda * p_dot
        Y = self.m.Y(q, v, omega, omega_dot)  # (8), ERRATA 2
        z = r - self.eta  # (20)
        Phi = self.b * (np.linalg.norm(self.eta_dot) + np.linalg.norm(self.eta_ddot) * np.linalg.norm(self.eta))  # (24)
        eps = self.k4 / (Phi + self.k5)
        robust = self.zeta_hat * Phi * z / (np.linalg.norm(z) + eps)
        v_req = -(self.K * r - Y @ self.theta_hat + robust) / self.Psi0  # (26)
        u = np.where(np.abs(v_req) >= self.limit, self.limit * np.sign(v_req), v_req)  # (15), ERRATA 3
        delta = u - v_req  # (17)
        snapshot = {
            "u": u,
            "v": v_req,
            "delta": delta,
            "eta": self.eta,
            "theta_hat": self.theta_hat,
            "zeta_hat": self.zeta_hat,
            "Phi": Phi,
        }
        # (16) with D0 = 0.75 D and C0 = 0.75 C
        D0, C0 = 0.75 * self.m.D(q), 0.75 * self.m.C(q, v)
        eta_dot = np.linalg.solve(D0, -(C0 + np.diag(self.K)) @ self.eta + self.Psi0 * delta)
        self.eta_ddot = (eta_dot - self.eta_dot) / self.dt
        self.eta_dot = eta_dot
        # (16) and (27) over the period by one implicit Euler step in (θ̂⁺, η⁺), the measurements held:
        #   (I + dt Γ k2) θ̂⁺ − dt Γ Yᵀ η⁺ = θ̂ − dt Γ Yᵀ r
        #   (D0 + dt (C0 + K)) η⁺ − dt Ψ0 δ⁺ = D0 η,  δ⁺ = δ − S Ψ0⁻¹ Y (θ̂⁺ − θ̂), S: the saturated joints
        n, S = self.theta_hat.size, np.diag((delta != 0).astype(float))
        leak = np.eye(n) + self.dt * np.diag(self.Gamma * self.k2 * np.ones(n))
        system = np.block(
            [
                [leak, -self.dt * self.Gamma[:, None] * Y.T],
                [self.dt * S @ Y, D0 + self.dt * (C0 + np.diag(self.K))],
            ]
        )
        rhs = np.concatenate(
            [
                self.theta_hat - self.dt * self.Gamma * (Y.T @ r),
                D0 @ self.eta + self.dt * (self.Psi0 * delta + S @ Y @ self.theta_hat),
            ]
        )
        solution = np.linalg.solve(system, rhs)
        self.theta_hat, self.eta = solution[:n], solution[n:]
        z_norm = np.linalg.norm(z)
        self.zeta_hat = self.zeta_hat + self.dt * (
            self.k1 * z_norm**2 * Phi / (z_norm + eps) - self.k2 * self.k3 * self.zeta_hat
        )  # (28)
        return snapshot


def _compare(state, expected, rtol):
    for name in ("u", "v", "delta", "eta", "theta_hat"):
        np.testing.assert_allclose(getattr(state, name), expected[name], rtol=rtol, atol=1e-12, err_msg=name)
    assert state.zeta_hat == pytest.approx(expected["zeta_hat"], rel=rtol, abs=1e-12)
    assert state.Phi == pytest.approx(expected["Phi"], rel=rtol, abs=1e-12)


def test_first_update_by_hand(elbow, analytic_elbow):
    """From reset η = 0, so Φ = 0 and v = Ψ0⁻¹ (Y θ̂ − K r) with Y typed from ERRATA 2."""
    controller = elbowsat.AdaptiveSaturatedController(elbow, regressor="paper", gains=SECTION4)
    q, v = np.array([0.3, -0.4]), np.array([0.5, 0.2])
    q_d, v_d, a_d = np.array([0.1, 0.2]), np.array([0.3, -0.1]), np.array([1.0, 2.0])
    u = controller.update(q, v, q_d, v_d, a_d)

    p = q - q_d
    r = (v - v_d) + p  # Λ = I
    omega, omega_dot = v_d - p, a_d - (v - v_d)
    Y = analytic_elbow.Y(q, v, omega, omega_dot)
    theta_hat0 = SECTION4_THETA_HAT0
    v_expected = Y @ theta_hat0 - PAPER["K"] * r  # Ψ0 = I
    assert np.all(np.abs(v_expected) < [13.0, 4.0])  # inside the bounds: u = v
    np.testing.assert_allclose(controller.state.v, v_expected, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(u, v_expected, rtol=1e-13, atol=1e-14)
    assert controller.state.Phi == 0.0
    np.testing.assert_array_equal(controller.state.delta, 0.0)

    # (27) by one implicit Euler step, with z = r since η = 0 stays 0
    theta_hat1 = (theta_hat0 - 0.001 * 0.2 * (Y.T @ r)) / (1.0 + 0.001 * 0.2 * 0.03)
    controller.update(q, v, q_d, v_d, a_d)
    np.testing.assert_allclose(controller.state.theta_hat, theta_hat1, rtol=1e-13, atol=1e-15)
    np.testing.assert_array_equal(controller.state.eta, 0.0)  # δ = 0 kept η at 0
    assert controller.state.zeta_hat == 0.0


def test_first_update_by_hand_with_nominal_scaling(elbow, analytic_elbow):
    """Ψ0 ≠ I and K, Λ, Γ non-scalar: v = Ψ0⁻¹ (Y θ̂ − K r) entry by entry."""
    gains = elbowsat.AdaptiveSaturatedGains.paper(
        K=(10.0, 4.0), Psi0=(2.0, 0.5), Lambda=(2.0, 3.0), Gamma=(0.1, 0.2, 0.3, 0.4, 0.5)
    )
    controller = elbowsat.AdaptiveSaturatedController(elbow, regressor="paper", gains=gains, dt=0.002)
    q, v = np.array([-1.0, 0.7]), np.array([0.1, -0.3])
    q_d, v_d, a_d = np.array([-0.9, 0.5]), np.array([0.2, 0.1]), np.array([-0.5, 0.4])
    controller.update(q, v, q_d, v_d, a_d)
    Lam = np.array([2.0, 3.0])
    p, p_dot = q - q_d, v - v_d
    r, omega, omega_dot = p_dot + Lam * p, v_d - Lam * p, a_d - Lam * p_dot
    Y = analytic_elbow.Y(q, v, omega, omega_dot)
    expected = (Y @ SECTION4_THETA_HAT0 - np.array([10.0, 4.0]) * r) / np.array([2.0, 0.5])
    np.testing.assert_allclose(controller.state.v, expected, rtol=1e-13, atol=1e-14)
    Gamma = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
    theta_hat1 = (SECTION4_THETA_HAT0 - 0.002 * Gamma * (Y.T @ r)) / (1.0 + 0.002 * Gamma * 0.03)
    controller.update(q, v, q_d, v_d, a_d)
    np.testing.assert_allclose(controller.state.theta_hat, theta_hat1, rtol=1e-13, atol=1e-15)


def test_saturating_updates_by_hand(elbow, analytic_elbow, rng):
    """Several saturating samples of the printed law: δ, η of (16), Φ of (24), ζ̂ of (28), the robust term of (26)."""
    controller = elbowsat.LiteralAdaptiveSaturatedController(elbow, regressor="paper", gains=SECTION4)
    hand = HandController(
        analytic_elbow,
        K=(15.0, 3.0),
        Psi0=(1.0, 1.0),
        Lambda=(1.0, 1.0),
        Gamma=np.full(5, 0.2),
        theta_hat0=SECTION4_THETA_HAT0,
        dt=0.001,
        limit=(13.0, 4.0),
    )
    q, v = np.array([0.2, 0.4]), np.zeros(2)
    for k in range(4):
        # a reference that runs away, so the bound binds on every sample
        q_d, v_d, a_d = np.array([1.0, 2.0]) * (1 + 0.1 * k), np.array([3.0, 4.0]), np.array([30.0, 40.0])
        expected = hand.update(q, v, q_d, v_d, a_d)
        controller.update(q, v, q_d, v_d, a_d)
        _compare(controller.state, expected, rtol=1e-9)
        assert np.any(expected["delta"] != 0.0)
        q, v = q + 0.001 * v + rng.uniform(-1e-3, 1e-3, 2), v + rng.uniform(-0.05, 0.05, 2)
    assert expected["zeta_hat"] > 0.0 and expected["Phi"] > 0.0  # the robust branch was exercised


# --- state, reset and input checks -----------------------------------------------------------


def _saturating_loop(controller, steps, seed):
    """Closed loop that saturates (Λ = 5, K = (15, 3), θ̂(0) = θ, t_d = 1 s) without diverging; returns the torques."""
    elbow = elbowsat.load_robot("planar_elbow")
    plant = elbowsat.PinocchioPlant(elbow, input_scaling=1.3, disturbance=0.01, rng=np.random.default_rng(seed))
    trajectory = elbowsat.Cubic(elbow.model, [0.0, 0.0], [1.0, 2.0], 1.0)
    q, v, torques = np.zeros(2), np.zeros(2), []
    for k in range(steps):
        ref = trajectory(k * controller.dt)
        u = controller.update(q, v, ref.q, ref.v, ref.a)
        torques.append(u.copy())
        step = plant.step(q, v, u, controller.dt)
        q, v = step.q, step.v
    return np.array(torques)


@pytest.fixture
def saturating_controller(elbow):
    # the paper's K: with the default's eight times larger K this move no longer saturates
    gains = elbowsat.AdaptiveSaturatedGains(Lambda=5.0, K=(15.0, 3.0), Gamma=3.0, theta_hat0_scale=1.0)
    return elbowsat.AdaptiveSaturatedController(elbow, gains=gains)


def test_reset_restores_the_initial_state(saturating_controller):
    controller = saturating_controller
    initial = controller.state
    first = _saturating_loop(controller, 300, seed=3)
    moved = controller.state
    assert np.any(moved.eta != 0.0) and moved.zeta_hat > 0.0  # the loop did move every state
    assert np.any(moved.theta_hat != initial.theta_hat)
    controller.reset()
    after = controller.state
    for name in ("u", "v", "delta", "eta", "theta_hat"):
        np.testing.assert_array_equal(getattr(after, name), getattr(initial, name))
    assert (after.zeta_hat, after.Phi) == (initial.zeta_hat, initial.Phi)
    second = _saturating_loop(controller, 300, seed=3)
    np.testing.assert_array_equal(first, second)


def test_state_snapshot_is_read_only(saturating_controller):
    controller = saturating_controller
    _saturating_loop(controller, 50, seed=0)
    state = controller.state
    for name in ("u", "v", "delta", "eta", "theta_hat"):
        array = getattr(state, name)
        assert not array.flags.writeable
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0
    with pytest.raises(AttributeError):
        state.zeta_hat = 5.0
    # a snapshot is not a view: later updates leave it as it was
    eta_before = state.eta.copy()
    _saturating_loop(controller, 50, seed=1)
    np.testing.assert_array_equal(state.eta, eta_before)


def test_returned_torque_does_not_alias_the_state(saturating_controller):
    """Writing into the returned torque (say, adding a feed-forward in place) must not rewrite the snapshot."""
    controller = saturating_controller
    z = np.zeros(2)
    u = controller.update(np.array([0.1, 0.2]), z, z, z, z)
    saved = controller.state.u.copy()
    try:
        u += 100.0
    except ValueError:
        pass  # a read-only torque would be fine too
    np.testing.assert_array_equal(controller.state.u, saved)


GOOD = (np.array([0.1, 0.2]), np.array([0.3, -0.1]), np.array([0.0, 0.1]), np.array([0.2, 0.0]), np.array([1.0, 1.0]))


@pytest.mark.parametrize("index", range(5))
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_input_raises_and_leaves_the_state(elbow, index, bad):
    names = ("q", "v", "q_d", "v_d", "a_d")
    controller = elbowsat.AdaptiveSaturatedController(elbow)
    twin = elbowsat.AdaptiveSaturatedController(elbow)
    controller.update(*GOOD)
    twin.update(*GOOD)
    before = controller.state
    args = [x.copy() for x in GOOD]
    args[index][1] = bad
    with pytest.raises(NonFiniteError, match=f"non-finite {names[index]}"), np.errstate(invalid="ignore"):
        controller.update(*args)
    after = controller.state
    for name in ("u", "v", "delta", "eta", "theta_hat"):
        np.testing.assert_array_equal(getattr(after, name), getattr(before, name))
    assert (after.zeta_hat, after.Phi) == (before.zeta_hat, before.Phi)
    # the next good sample gives what a controller that never saw the bad one gives
    np.testing.assert_array_equal(controller.update(*GOOD), twin.update(*GOOD))
    np.testing.assert_array_equal(controller.state.theta_hat, twin.state.theta_hat)


def test_non_finite_error_is_an_elbowsat_error():
    assert issubclass(NonFiniteError, elbowsat.ElbowsatError)


@pytest.mark.parametrize(
    ("index", "value", "pattern"),
    [
        (0, np.zeros(3), r"q must have length 2, got shape \(3,\)"),
        (0, np.zeros(1), "q must have length 2"),
        (0, 0.0, r"q must have length 2, got shape \(\)"),
        (0, np.zeros((2, 1)), "q must have length 2"),
        (1, np.zeros(3), "v must have length 2"),
        (2, np.zeros(4), "q_d must have length 2"),
        (4, np.zeros(1), "a_d must have length 2"),
    ],
)
def test_wrong_shape_raises_shape_error(elbow, index, value, pattern):
    controller = elbowsat.AdaptiveSaturatedController(elbow)
    args = list(GOOD)
    args[index] = value
    with pytest.raises(ShapeError, match=pattern):
        controller.update(*args)


def test_wrong_length_on_ur5_names_nq(robots):
    controller = elbowsat.AdaptiveSaturatedController(robots["ur5"])
    z = np.zeros(6)
    with pytest.raises(ShapeError, match="q must have length 6"):
        controller.update(np.zeros(7), z, z, z, z)


def test_lists_are_accepted_like_arrays(elbow):
    a = elbowsat.AdaptiveSaturatedController(elbow)
    b = elbowsat.AdaptiveSaturatedController(elbow)
    np.testing.assert_array_equal(a.update(*[x.tolist() for x in GOOD]), b.update(*GOOD))


# --- construction ----------------------------------------------------------------------------


def test_default_torque_limit_is_the_robots(elbow):
    controller = elbowsat.AdaptiveSaturatedController(elbow)
    np.testing.assert_array_equal(controller.torque_limit, [13.0, 4.0])
    lowered = elbowsat.AdaptiveSaturatedController(elbow, torque_limit=[5.0, 1.0])
    z = np.zeros(2)
    u = lowered.update(np.array([-1.0, -1.0]), z, z, z, z)
    assert np.all(np.abs(u) <= [5.0, 1.0])


def test_accepts_a_pinocchio_model(elbow):
    from_model = elbowsat.AdaptiveSaturatedController(elbow.model, regressor="paper")
    from_robot = elbowsat.AdaptiveSaturatedController(elbow, regressor="paper")
    np.testing.assert_array_equal(from_model.torque_limit, from_robot.torque_limit)
    np.testing.assert_array_equal(from_model.update(*GOOD), from_robot.update(*GOOD))


def test_rejects_a_non_model():
    with pytest.raises(RobotError, match=r"Robot or a pinocchio\.Model"):
        elbowsat.AdaptiveSaturatedController("planar_elbow")


@pytest.mark.parametrize("dt", [0.0, -0.001, float("nan")])
def test_rejects_a_bad_period(elbow, dt):
    with pytest.raises(InvalidGainError, match="dt must be a positive"):
        elbowsat.AdaptiveSaturatedController(elbow, dt=dt)


@pytest.mark.parametrize("limit", [[13.0], [13.0, 0.0], [13.0, np.inf]])
def test_rejects_a_bad_torque_limit(elbow, limit):
    with pytest.raises(elbowsat.ActuatorError, match="torque_limit"):
        elbowsat.AdaptiveSaturatedController(elbow, torque_limit=limit)


def test_theta_hat0_of_the_wrong_length(elbow):
    gains = elbowsat.AdaptiveSaturatedGains(theta_hat0=[0.1, 0.2])
    with pytest.raises(InvalidGainError, match="theta_hat0 must have 5 entries"):
        elbowsat.AdaptiveSaturatedController(elbow, regressor="paper", gains=gains)


def test_explicit_theta_hat0_is_used(elbow):
    gains = elbowsat.AdaptiveSaturatedGains(theta_hat0=[0.4, 0.1, 0.1, 0.7, 0.2])
    controller = elbowsat.AdaptiveSaturatedController(elbow, regressor="paper", gains=gains)
    np.testing.assert_array_equal(controller.state.theta_hat, [0.4, 0.1, 0.1, 0.7, 0.2])


def test_describe_records_the_settings(elbow):
    info = elbowsat.AdaptiveSaturatedController(elbow, regressor="paper", gains=SECTION4).describe()
    assert info["n_params"] == 5
    assert info["regressor"] == "ElbowPaperRegressor"
    assert info["gains"]["K"] == [15.0, 3.0]


def test_registered_under_its_scenario_name():
    assert elbowsat.CONTROLLERS["proposed"] is elbowsat.AdaptiveSaturatedController


def test_state_view_is_the_state_without_copies(elbow):
    """The simulator logs ``state_view`` (no copies); it holds the values ``state`` copies."""
    controller = elbowsat.AdaptiveSaturatedController(elbow)
    q, v = np.array([0.1, -0.2]), np.array([0.3, 0.0])
    controller.update(q, v, np.zeros(2), np.zeros(2), np.zeros(2))
    view, copy = controller.state_view, controller.state
    for a, b in zip(view, copy, strict=True):
        assert np.array_equal(a, b)
    assert not np.shares_memory(view.theta_hat, copy.theta_hat)
    assert controller.state_view.theta_hat is view.theta_hat  # the same arrays, read twice
