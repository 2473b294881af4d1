"""pid-antiwindup: the bound, the back-calculation identity, a bounded integrator, the gain rule, settling."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import elbowsat
from elbowsat.controllers import CONTROLLERS
from elbowsat.controllers.pid_antiwindup import PIDAntiWindupController, PIDGains
from elbowsat.exceptions import ElbowsatError, InvalidGainError, ScenarioError
from elbowsat.models.effective_inertia import smallest_effective_inertia
from elbowsat.models.inertial import scaled_model

DT = 0.001
TIGHT = np.array([1.0, 0.5])  # N·m: binds for any sizeable error

_coordinate = st.floats(min_value=-20.0, max_value=20.0, allow_nan=False, allow_infinity=False)
_vector = st.tuples(_coordinate, _coordinate).map(np.array)


@pytest.fixture(scope="module")
def tight():
    return PIDAntiWindupController(elbowsat.load_robot("planar_elbow"), dt=DT, torque_limit=TIGHT)


@settings(max_examples=40, deadline=None, derandomize=True, database=None)
@given(q=_vector, v=_vector, q_d=_vector, v_d=_vector)
def test_the_bound_holds_and_u_is_sat_v(tight, q, v, q_d, v_d):
    u = tight.update(q, v, q_d, v_d, np.zeros(2))
    assert np.all(np.abs(u) <= TIGHT)
    np.testing.assert_array_equal(u, np.clip(tight.state.v, -TIGHT, TIGHT))


def test_the_law_by_hand(elbow):
    """v = G0(q) − K_p p − K_d ṗ + I with G0 of the 0.75 model, and I advanced by the back-calculation."""
    controller = PIDAntiWindupController(elbow, dt=DT, torque_limit=TIGHT)
    nominal = scaled_model(elbow.model, 0.75)
    q, v, q_d, v_d = np.array([0.3, -0.2]), np.array([0.1, 0.4]), np.array([0.5, 0.1]), np.array([0.0, 0.2])
    for _ in range(3):
        before = controller.integral.copy()
        u = controller.update(q, v, q_d, v_d, np.zeros(2))
        p = q - q_d
        gravity = pin.computeGeneralizedGravity(nominal, nominal.createData(), q)
        expected_v = gravity - controller.Kp * p - controller.Kd * (v - v_d) + before
        np.testing.assert_allclose(controller.state.v, expected_v, rtol=1e-12, atol=1e-12)
        # the back-calculation identity: İ = −K_i p + (u − v)/T_t, with δ = u − v of (17)
        rate = (controller.integral - before) / DT
        np.testing.assert_allclose(rate, -controller.Ki * p + (u - expected_v) / controller.Tt, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(controller.state.delta, u - expected_v, atol=1e-12)


def _held(elbow, scheme, steps):
    """The integrator after ``steps`` samples with the arm held 1 rad from the goal (the bound binds)."""
    controller = PIDAntiWindupController(elbow, dt=DT, torque_limit=TIGHT, gains=PIDGains(anti_windup=scheme))
    q, zero = np.zeros(2), np.zeros(2)
    q_d = np.array([1.0, 1.0])
    history = []
    for _ in range(steps):
        controller.update(q, zero, q_d, zero, zero)
        history.append(controller.integral.copy())
    return controller, np.array(history)


def test_back_calculation_keeps_the_integrator_at_its_fixed_point(elbow):
    """Saturated with p fixed, İ = 0 at v* = u − T_t K_i p: I converges there instead of winding up."""
    controller, history = _held(elbow, "back-calculation", 3000)
    p = -np.ones(2)
    nominal = scaled_model(elbow.model, 0.75)
    gravity = pin.computeGeneralizedGravity(nominal, nominal.createData(), np.zeros(2))
    u = controller.state.u
    np.testing.assert_allclose(np.abs(u), TIGHT)  # still saturated
    v_star = u - controller.Tt * controller.Ki * p
    I_star = v_star - (gravity - controller.Kp * p)
    np.testing.assert_allclose(history[-1], I_star, rtol=1e-6)
    assert np.all(np.abs(history[-1] - history[-500]) < 1e-6 * np.abs(I_star))  # settled, not growing


def test_without_anti_windup_the_integrator_winds_up_and_conditional_freezes_it(elbow):
    wound_controller, wound = _held(elbow, "none", 2000)
    _, frozen = _held(elbow, "conditional", 2000)
    # İ = −K_i p for ever: the integrator grows linearly while the bound binds
    rate = np.diff(wound[-100:], axis=0) / DT
    np.testing.assert_allclose(rate, np.broadcast_to(wound_controller.Ki, rate.shape), rtol=1e-9)
    np.testing.assert_array_equal(frozen[-1], np.zeros(2))  # the error drives into the bound: İ = 0


@pytest.mark.parametrize("robot", ["planar_elbow", "panda"])
def test_the_sampling_aware_gain_rule(robot):
    model = elbowsat.load_robot(robot).model
    gains = PIDGains()
    controller = PIDAntiWindupController(model, dt=DT, torque_limit=100.0, gains=gains)
    m = smallest_effective_inertia(model)
    omega = min(gains.omega0, gains.sampling / (2 * gains.zeta * DT))
    np.testing.assert_allclose(controller.Kp, omega**2 * m)
    np.testing.assert_allclose(controller.Kd, 2 * gains.zeta * omega * m)
    assert np.all(DT * controller.Kd / m <= gains.sampling + 1e-12)
    assert controller.Tt == pytest.approx(np.sqrt(controller.Ti * controller.Td))
    assert controller.Ti == pytest.approx(gains.ti_ratio * controller.Td)
    np.testing.assert_allclose(controller.Ki, controller.Kp / controller.Ti)
    slow = PIDAntiWindupController(model, dt=0.01, torque_limit=100.0)  # the period now limits ω
    assert slow.omega == pytest.approx(gains.sampling / (2 * gains.zeta * 0.01))


def test_settles_under_an_unknown_payload_where_pd_does_not():
    """Elbow, Section 4's move with an unknown 0.2 kg payload and Ψ = 1.3 I, 3 s: the integral removes the offset."""
    values = {"duration": 3.0, "plant": {"payload": 0.2}}
    pid = elbowsat.Scenario.from_dict(values, controller="pid-antiwindup").run().metrics()
    pd = elbowsat.Scenario.from_dict(values, controller="pd-gravity").run().metrics()
    assert pid["status"] == "settled" and pid["final_tracking_error"] <= 0.01, pid["final_tracking_error"]
    assert pid["limit_violations"] == 0
    assert pid["final_tracking_error"] < 0.1 * pd["final_tracking_error"]


def test_reset_zeroes_the_integrator(elbow):
    controller = PIDAntiWindupController(elbow, dt=DT)
    controller.update(np.zeros(2), np.zeros(2), np.ones(2), np.zeros(2), np.zeros(2))
    assert np.any(controller.integral != 0)
    controller.reset()
    np.testing.assert_array_equal(controller.integral, np.zeros(2))


@pytest.mark.parametrize(
    ("options", "fragment"),
    [
        ({"anti_windup": "clamp"}, "'back-calculation', 'conditional', 'none'"),
        ({"sampling": 2.5}, "below 2"),
        ({"omega0": 0.0}, "omega0 must be positive"),
        ({"tracking_time": -1.0}, "tracking_time must be positive"),
        ({"tracking_time": 1e-5}, "at least dt"),
        ({"Lambda": 1.0}, "'omega0'"),
    ],
)
def test_bad_options_are_one_line_errors(options, fragment):
    scenario = elbowsat.Scenario.from_dict({"controller": "pid-antiwindup", "controller_options": options})
    with pytest.raises(ElbowsatError) as info:
        scenario.build()
    assert isinstance(info.value, (InvalidGainError, ScenarioError))
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_registered():
    assert CONTROLLERS["pid-antiwindup"] is PIDAntiWindupController
    assert not PIDAntiWindupController.is_reference
