"""Waypoints with times (trajectories/waypoints.py, spline.py): a C² spline through the points, within the limits."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import elbowsat
from elbowsat.exceptions import TrajectoryError
from elbowsat.trajectories import Waypoints

TIMES = [0.0, 0.6, 1.5, 2.0]
POINTS = [[0.0, 0.0], [0.5, 1.0], [1.0, 1.5], [1.0, 2.0]]


@pytest.fixture
def waypoints(elbow):
    return Waypoints(elbow.model, TIMES, POINTS)


def test_passes_through_the_points_at_rest_at_both_ends(waypoints):
    ref = waypoints.sample(np.array(TIMES))
    np.testing.assert_allclose(ref.q, POINTS, atol=1e-12)
    np.testing.assert_allclose(ref.v[[0, -1]], 0.0, atol=1e-12)
    assert waypoints.q0.tolist() == POINTS[0] and waypoints.qf.tolist() == POINTS[-1] and waypoints.td == 2.0


def test_is_c2_with_derivatives_that_match_finite_differences(waypoints):
    h = 1e-6
    for t in np.linspace(0.05, 1.95, 23):
        up, down, at = waypoints(t + h), waypoints(t - h), waypoints(t)
        np.testing.assert_allclose((up.q - down.q) / (2 * h), at.v, atol=1e-6)
        np.testing.assert_allclose((up.v - down.v) / (2 * h), at.a, atol=1e-5)
    for knot in TIMES[1:-1]:  # the acceleration does not jump at an inner point: C²
        np.testing.assert_allclose(waypoints(knot - 1e-9).a, waypoints(knot + 1e-9).a, atol=1e-6)


def test_holds_the_last_point_after_the_last_time(waypoints):
    ref = waypoints.sample(np.array([2.0, 2.5, 10.0]))
    np.testing.assert_allclose(ref.q, [POINTS[-1]] * 3, atol=1e-12)
    assert not ref.v.any() and not ref.a.any()


def test_sample_is_the_per_call_reference_bit_for_bit(waypoints):
    times = np.linspace(0.0, 3.0, 301)
    rows = waypoints.sample(times)
    for k in (0, 17, 150, 200, 300):
        ref = waypoints(float(times[k]))
        assert (rows.q[k] == ref.q).all() and (rows.v[k] == ref.v).all() and (rows.a[k] == ref.a).all()


def test_continuous_joints_go_through_the_tangent_space(continuous_elbow_urdf):
    robot = elbowsat.load_robot(continuous_elbow_urdf, torque_limit=[13.0, 4.0])
    model = robot.model
    q0 = pin.neutral(model)
    points = [q0, pin.integrate(model, q0, np.array([2.0, -1.0])), pin.integrate(model, q0, np.array([3.5, 1.0]))]
    trajectory = Waypoints(model, [0.0, 1.0, 2.0], points)
    ref = trajectory.sample(np.array([0.0, 1.0, 2.0]))
    assert ref.q.shape == (3, 4) and ref.v.shape == (3, 2)
    np.testing.assert_allclose(ref.q, points, atol=1e-12)
    # 3.5 rad on the first joint is reached onwards from 2 rad, not back by the shortest arc to 3.5 − 2π
    assert 2.0 < pin.difference(model, q0, trajectory(1.5).q)[0] < np.pi


@pytest.mark.parametrize(
    ("times", "points", "message"),
    [
        ([0.0, 1.0, 1.0], [[0, 0], [1, 1], [1, 2]], r"times must increase: times\[2\] = 1 s follows times\[1\] = 1 s"),
        ([0.0, 2.0, 1.0], [[0, 0], [1, 1], [1, 2]], r"times must increase: times\[2\] = 1 s"),
        ([0.5, 1.0], [[0, 0], [1, 1]], r"the first time must be 0 s"),
        ([0.0, 1.0], [[0, 0], [1, 1], [1, 2]], r"3 points for 2 times: give one point per time"),
        ([0.0, 1.0], [[0, 0], [1, 1, 1]], r"point 1 has 3 entries, the robot has nq = 2"),
        ([0.0, 1.0], [[0, 0], [1, np.nan]], r"point 1 is not finite"),
        ([0.0, np.inf], [[0, 0], [1, 1]], r"times\[1\] is not finite"),
        ([0.0, 1.0], [[0, 0], [1, 4.0]], r"point 1 puts joint 'elbow' at 4, outside its limits \[-3.14159, 3.14159\]"),
        ([0.0], [[0, 0]], r"at least 2 times"),
    ],
)
def test_bad_waypoints_are_refused_in_one_line(elbow, times, points, message):
    with pytest.raises(TrajectoryError, match=message) as caught:
        Waypoints(elbow.model, times, points, where="trajectory")
    assert "\n" not in str(caught.value) and str(caught.value).startswith("trajectory: ")


def test_a_spline_that_overshoots_a_limit_between_the_points_is_refused(elbow):
    """Each point is inside [−π, π], but the spline swings past π between the last two."""
    with pytest.raises(
        TrajectoryError, match=r"the spline takes joint 'elbow' to [\d.]+ at t = [\d.]+ s, outside its limits"
    ):
        Waypoints(elbow.model, [0.0, 0.1, 2.0], [[0.0, 0.0], [0.0, 3.0], [0.0, 3.1]])


def test_a_scenario_runs_waypoints_and_settles():
    scenario = elbowsat.Scenario.from_dict(
        {"duration": 3.0, "trajectory": {"kind": "waypoints", "times": TIMES, "points": POINTS}}
    )
    assert set(scenario.data["trajectory"]) == {"kind", "times", "points"}  # no q0, qf, td inherited
    result = scenario.run()
    assert result.metrics()["status"] == "settled"
    np.testing.assert_allclose(result.q_d[-1], POINTS[-1], atol=1e-12)


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"kind": "waypoints", "times": [0.0, 1.0]}, r"kind = 'waypoints' needs 'trajectory.points'"),
        (
            {"kind": "waypoints", "times": [0, 1], "points": [[0, 0], [1, 1]], "td": 1.0},
            r"trajectory.td does not apply",
        ),
        ({"kind": "file"}, r"kind = 'file' needs 'trajectory.path'"),
        ({"times": [0, 1]}, r"trajectory.times does not apply to kind = 'cubic'"),
        ({"kind": "waypoints", "times": [0, 1], "points": [0, 1]}, r"'trajectory.points' must be a list of lists"),
        (
            {"kind": "spline"},
            r"unknown trajectory.kind 'spline': choose one of 'cubic', 'file', 'quintic', 'waypoints'",
        ),
    ],
)
def test_scenario_keys_of_each_kind(table, message):
    with pytest.raises(elbowsat.ScenarioError, match=message):
        elbowsat.Scenario.from_dict({"trajectory": table})
