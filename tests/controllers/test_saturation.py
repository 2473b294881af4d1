"""Saturation (15) with ERRATA 3, and the bound (2) on the controller's output for random states."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import elbowsat

ROBOT_NAMES = ("planar_elbow", "ur5", "panda")

finite = st.floats(min_value=-1e12, max_value=1e12, allow_nan=False, allow_infinity=False)
positive = st.floats(min_value=1e-6, max_value=1e6, allow_nan=False, allow_infinity=False)


@st.composite
def command_and_limit(draw):
    n = draw(st.integers(min_value=1, max_value=8))
    v = draw(arrays(np.float64, n, elements=finite))
    limit = draw(arrays(np.float64, n, elements=positive))
    return v, limit


@given(command_and_limit())
def test_saturation_is_bounded_and_exact_inside(case):
    v, limit = case
    u = elbowsat.saturate(v, limit)
    assert u.shape == v.shape
    assert np.all(np.abs(u) <= limit)
    inside = np.abs(v) < limit
    np.testing.assert_array_equal(u[inside], v[inside])
    # ERRATA 3: the saturated branch is ū_i sgn(v_i), not sgn(v_i)
    outside = ~inside
    np.testing.assert_array_equal(u[outside], limit[outside] * np.sign(v[outside]))


def test_saturation_examples():
    limit = np.array([13.0, 4.0])
    np.testing.assert_array_equal(elbowsat.saturate(np.array([20.0, -0.5]), limit), [13.0, -0.5])
    np.testing.assert_array_equal(elbowsat.saturate(np.array([-13.0, 4.0]), limit), [-13.0, 4.0])
    np.testing.assert_array_equal(elbowsat.saturate(np.array([-1e300, 1e300]), limit), [-13.0, 4.0])


@pytest.fixture(scope="module")
def controllers(robots):
    return {name: elbowsat.AdaptiveSaturatedController(robots[name]) for name in ROBOT_NAMES}


def _state_strategy(nv, magnitude):
    element = st.floats(min_value=-magnitude, max_value=magnitude, allow_nan=False, allow_infinity=False)
    return st.lists(arrays(np.float64, (5, nv), elements=element), min_size=1, max_size=6)


def _check_bounded(controller, samples):
    controller.reset()
    limit = controller.torque_limit
    for q, v, q_d, v_d, a_d in samples:
        before = controller.state
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                u = controller.update(q, v, q_d, v_d, a_d)
        except elbowsat.NonFiniteError:
            # a next state that would not be finite (inputs near 1e150, or literal's blow-up, ERRATA 9)
            # raises with no torque at all and leaves the controller as it was (issue 10, item 6)
            after = controller.state
            for field in ("u", "v", "eta", "theta_hat"):
                np.testing.assert_array_equal(getattr(after, field), getattr(before, field))
            return
        assert np.all(np.isfinite(u))
        assert np.all(np.abs(u) <= limit)
        state = controller.state
        np.testing.assert_array_equal(state.u, u)
        np.testing.assert_allclose(state.delta, state.u - state.v, rtol=1e-12, atol=1e-9 * np.abs(state.v).max())


@pytest.mark.parametrize("name", ROBOT_NAMES)
@pytest.mark.parametrize("magnitude", [3.0, 1e3, 1e8, 1e150])
def test_controller_output_respects_the_bounds(controllers, name, magnitude):
    controller = controllers[name]
    nv = controller.nv

    @settings(max_examples=40, deadline=None)
    @given(_state_strategy(nv, magnitude))
    def check(samples):
        _check_bounded(controller, samples)

    check()
