"""Every adaptive controller computes its next state, checks it, and only then commits it (issue 10, item 6).

A state that would become non-finite raises NonFiniteError and leaves the controller as it was;
otherwise the torque is bounded and the state finite. Property test over states up to |x| ≤ 1e6
and extreme values (hypothesis, bounded number of examples).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import elbowsat
from elbowsat.exceptions import NonFiniteError

ADAPTIVE = ("proposed", "literal", "slotine-li", "sadegh-horowitz")
EXTREMES = (0.0, 1e-300, 1e6, -1e6, 1e150, -1e150, 1e300, -1e300)
REPRODUCERS = (
    ([1e6, -1e6], [1e6, 1e6], [0, 0], [0, 0], [1e6, 1e6]),
    ([0, 0], [1e150, 1e150], [0, 0], [0, 0], [0, 0]),
    ([0, 0], [0, 0], [0, 0], [0, 0], [1e300, 1e300]),
)


@pytest.fixture(scope="module")
def controllers(robots):
    return {name: elbowsat.CONTROLLERS[name](robots["planar_elbow"]) for name in ADAPTIVE}


def _state(c):
    s = c.state
    return (
        s.u.copy(),
        s.eta.copy(),
        s.theta_hat.copy(),
        np.asarray(c.theta_hat).copy(),
        np.asarray(getattr(c, "eta", np.zeros(0))).copy(),
        float(getattr(c, "zeta_hat", 0.0)),
    )


def _check(c, args):
    before = _state(c)
    try:
        u = c.update(*args)
    except NonFiniteError:
        for x, y in zip(before, _state(c), strict=True):
            np.testing.assert_array_equal(x, y)
        return False
    assert np.all(np.abs(u) <= c.torque_limit)
    assert all(np.isfinite(x).all() for x in _state(c))
    return True


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("name", ADAPTIVE)
def test_issue_reproducers(controllers, name):
    c = controllers[name]
    for args in REPRODUCERS:
        c.reset()
        c.update([0.1, 0.1], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
        _check(c, args)
        c.update([0.1, 0.1], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])  # usable afterwards
        assert all(np.isfinite(x).all() for x in _state(c))


value = st.one_of(st.floats(-1e6, 1e6), st.sampled_from(EXTREMES))
vector = st.lists(value, min_size=2, max_size=2)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(ADAPTIVE), warm=st.booleans(), args=st.tuples(vector, vector, vector, vector, vector))
def test_random_states_commit_only_finite_states(controllers, name, warm, args):
    c = controllers[name]
    c.reset()
    if warm:  # a sample where the bounds bind first, so that η ≠ 0
        c.update([0.5, -0.5], [1.0, 2.0], [0.0, 0.0], [0.0, 0.0], [300.0, 300.0])
    _check(c, args)
