"""Joint-space waypoints with times, joined by a C² cubic spline that starts and ends at rest."""

from __future__ import annotations

from collections.abc import Iterable

import pinocchio as pin
from numpy.typing import ArrayLike

from elbowsat.trajectories.spline import Spline

__all__ = ["Waypoints"]


class Waypoints(Spline):
    r"""A C² cubic spline through ``points`` at ``times``, at rest at the first and last point.

    The spline (scipy's ``CubicSpline`` with clamped ends) runs in the tangent space of the first
    point, so continuous joints (nq ≠ nv) are handled; it holds the last point after the last time.
    It is checked against the joint limits between the points, not only at them.

    Args:
        model: The robot's model.
        times: Times in s, (n,), n ≥ 2: 0 first, then increasing.
        points: Configurations, one row of nq entries per time.
        where: What errors name (the scenario's ``trajectory`` table by default).

    Raises:
        TrajectoryError: For times that do not start at 0 or do not increase, a wrong number of
            points or of entries, a non-finite value, or a point or a stretch of the spline outside
            a joint's limits; one line each, naming the fix.
    """

    kind = "waypoints"

    def __init__(
        self, model: pin.Model, times: ArrayLike, points: Iterable[ArrayLike], *, where: str = "trajectory"
    ) -> None:
        super().__init__(model, times, points, clamped=True, where=where)
