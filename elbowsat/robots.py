"""Moved to :mod:`elbowsat.models.robots`; re-exported here so that ``elbowsat.robots`` imports keep working."""

from elbowsat.models.robots import ROBOTS, Robot, RobotSpec, example_robot_data_dir, load_robot, robots_dir

__all__ = ["ROBOTS", "Robot", "RobotSpec", "example_robot_data_dir", "load_robot", "robots_dir"]
