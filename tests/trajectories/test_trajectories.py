"""Trajectories: the cubic of eq. (55), the quintic, and holding q_f after t_d."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import elbowsat

Q0, QF, TD = np.array([0.0, 0.0]), np.array([1.0, 2.0]), 1.0


def eq55(t, td, q0, qf):
    """Eq. (55), typed from the paper."""
    return q0 + (-2 * t**3 / td**3 + 3 * t**2 / td**2) * (qf - q0)


def _central(f, t, h=1e-5):
    return (f(t + h) - f(t - h)) / (2 * h)


@pytest.fixture
def cubic(elbow):
    return elbowsat.Cubic(elbow.model, Q0, QF, TD)


@pytest.fixture
def quintic(elbow):
    return elbowsat.Quintic(elbow.model, Q0, QF, TD)


@pytest.mark.parametrize("td", [1.0, 0.6, 2.5])
def test_cubic_is_eq55(elbow, td):
    q0, qf = np.array([-0.3, 0.5]), np.array([1.2, -0.7])
    trajectory = elbowsat.Cubic(elbow.model, q0, qf, td)
    for t in np.linspace(0.0, td, 41):
        np.testing.assert_allclose(trajectory(t).q, eq55(t, td, q0, qf), atol=1e-14)


def test_cubic_endpoints(cubic):
    np.testing.assert_array_equal(cubic(0.0).q, Q0)
    np.testing.assert_allclose(cubic(TD).q, QF, atol=1e-15)
    np.testing.assert_array_equal(cubic(0.0).v, 0.0)
    np.testing.assert_allclose(cubic(TD).v, 0.0, atol=1e-15)
    # eq. (55): q̈_d(0) = 6 (q_f − q_0) / t_d², where the acceleration jumps
    np.testing.assert_allclose(cubic(0.0).a, 6 * (QF - Q0) / TD**2)


@pytest.mark.parametrize("kind", ["cubic", "quintic"])
def test_derivatives_match_finite_differences(cubic, quintic, kind):
    trajectory = {"cubic": cubic, "quintic": quintic}[kind]
    for t in np.linspace(0.05, TD - 0.05, 19):
        np.testing.assert_allclose(trajectory(t).v, _central(lambda s: trajectory(s).q, t), atol=1e-8)
        np.testing.assert_allclose(trajectory(t).a, _central(lambda s: trajectory(s).v, t), atol=1e-7)


def test_cubic_velocity_by_differentiating_eq55(elbow):
    td, q0, qf = 0.8, np.array([0.2, -0.4]), np.array([-1.0, 1.5])
    trajectory = elbowsat.Cubic(elbow.model, q0, qf, td)
    for t in (0.1, 0.4, 0.7):
        np.testing.assert_allclose(trajectory(t).v, _central(lambda s: eq55(s, td, q0, qf), t), atol=1e-8)


def test_quintic_rests_at_both_ends(quintic):
    for t in (0.0, TD):
        np.testing.assert_allclose(quintic(t).v, 0.0, atol=1e-14)
        np.testing.assert_allclose(quintic(t).a, 0.0, atol=1e-13)
    np.testing.assert_array_equal(quintic(0.0).q, Q0)
    np.testing.assert_allclose(quintic(TD).q, QF, atol=1e-15)
    # s(1/2) = 1/2 by symmetry
    np.testing.assert_allclose(quintic(TD / 2).q, (Q0 + QF) / 2, atol=1e-15)


def test_quintic_acceleration_is_continuous_at_the_ends(quintic):
    h = 1e-6
    np.testing.assert_allclose(quintic(h).a, 0.0, atol=1e-3)
    np.testing.assert_allclose(quintic(TD - h).a, 0.0, atol=1e-3)


@pytest.mark.parametrize("kind", ["cubic", "quintic"])
@pytest.mark.parametrize("t", [TD, TD + 1e-9, 1.5 * TD, 10.0 * TD, 1e6])
def test_holds_qf_after_td(cubic, quintic, kind, t):
    reference = {"cubic": cubic, "quintic": quintic}[kind](t)
    np.testing.assert_allclose(reference.q, QF, atol=1e-15)
    np.testing.assert_array_equal(reference.v, 0.0)
    np.testing.assert_array_equal(reference.a, 0.0)


def test_velocity_is_continuous_at_td(cubic):
    np.testing.assert_allclose(cubic(TD - 1e-7).v, cubic(TD).v, atol=1e-5)


def test_cubic_stays_between_the_end_points(cubic):
    for t in np.linspace(0.0, 2 * TD, 101):
        q = cubic(t).q
        assert np.all(q >= np.minimum(Q0, QF) - 1e-15) and np.all(q <= np.maximum(Q0, QF) + 1e-15)


def test_continuous_joints_follow_the_geodesic(continuous_elbow_urdf):
    robot = elbowsat.load_robot(continuous_elbow_urdf, torque_limit=[13.0, 4.0])
    model = robot.model
    q0 = pin.neutral(model)
    step = np.array([1.0, 2.0])
    qf = pin.integrate(model, q0, step)
    trajectory = elbowsat.Cubic(model, q0, qf, TD)
    for t in np.linspace(0.0, TD, 11):
        reference = trajectory(t)
        assert reference.q.shape == (4,) and reference.v.shape == (2,)
        np.testing.assert_allclose(pin.difference(model, q0, reference.q), eq55(t, TD, np.zeros(2), step), atol=1e-12)
    np.testing.assert_allclose(trajectory(2 * TD).q, qf, atol=1e-12)


def test_positions_samples_the_trajectory(cubic):
    times = np.linspace(0.0, 1.5, 7)
    np.testing.assert_allclose(cubic.positions(times), [eq55(min(t, TD), TD, Q0, QF) for t in times], atol=1e-14)


@pytest.mark.parametrize("td", [0.0, -1.0, float("nan"), float("inf")])
def test_invalid_duration(elbow, td):
    with pytest.raises(elbowsat.ElbowsatError, match="td must be a positive duration"):
        elbowsat.Cubic(elbow.model, Q0, QF, td)


def test_wrong_length_end_point(elbow):
    with pytest.raises(elbowsat.ShapeError, match="qf must have length 2"):
        elbowsat.Quintic(elbow.model, Q0, [1.0, 2.0, 3.0], TD)


def test_registry_kinds():
    from elbowsat.trajectories import TRAJECTORIES

    assert TRAJECTORIES["cubic"] is elbowsat.Cubic
    assert TRAJECTORIES["quintic"] is elbowsat.Quintic


class _Circle(elbowsat.Trajectory):
    """A trajectory of its own (not point-to-point): the base class's sample() must call it at each time."""

    def __call__(self, t):
        return elbowsat.Reference(np.array([np.sin(t), np.cos(t)]), np.array([np.cos(t), -np.sin(t)]), -np.ones(2) * t)


def _kinds(model, q0, qf):
    return [elbowsat.Cubic(model, q0, qf, 0.37), elbowsat.Quintic(model, q0, qf, 0.37)]


@pytest.mark.parametrize("space", ["revolute", "continuous"])
def test_sample_is_the_per_call_reference_bit_for_bit(elbow, continuous_elbow_urdf, space):
    """The simulator samples the reference in advance: each row must be trajectory(t) exactly, nq ≠ nv included."""
    if space == "revolute":
        model, q0, qf = elbow.model, np.array([-0.3, 0.5]), np.array([1.2, -0.7])
    else:
        model = elbowsat.load_robot(continuous_elbow_urdf, torque_limit=[13.0, 4.0]).model
        q0 = pin.neutral(model)
        qf = pin.integrate(model, q0, np.array([1.0, 2.5]))
    times = np.arange(0, 600) * 1e-3  # k dt, as the simulator's grid: before, at and after t_d = 0.37 s
    for trajectory in (*_kinds(model, q0, qf), _Circle()):
        rows = trajectory.sample(times)
        assert rows.q.shape == (times.size, model.nq if not isinstance(trajectory, _Circle) else 2)
        for k, t in enumerate(times.tolist()):
            one = trajectory(t)
            for got, want in zip(rows, one, strict=True):
                assert np.array_equal(got[k], want), (type(trajectory).__name__, t)


def test_sample_of_times_after_the_motion_only(cubic):
    rows = cubic.sample(np.array([1.5, 2.0]))
    assert np.array_equal(rows.q, np.array([QF, QF])) and not rows.v.any() and not rows.a.any()
