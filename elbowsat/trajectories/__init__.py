"""Desired trajectories: a small base class and one implementation per file."""

from elbowsat.trajectories.base import Reference, Trajectory
from elbowsat.trajectories.cubic import Cubic
from elbowsat.trajectories.from_file import FileTrajectory
from elbowsat.trajectories.point_to_point import PointToPoint
from elbowsat.trajectories.quintic import Quintic
from elbowsat.trajectories.spline import Spline
from elbowsat.trajectories.waypoints import Waypoints

#: Point-to-point trajectory classes by scenario ``kind`` (the ones built from q0, qf and td).
TRAJECTORIES: dict[str, type[PointToPoint]] = {Cubic.kind: Cubic, Quintic.kind: Quintic}

__all__ = [
    "TRAJECTORIES",
    "Cubic",
    "FileTrajectory",
    "PointToPoint",
    "Quintic",
    "Reference",
    "Spline",
    "Trajectory",
    "Waypoints",
]
