"""elbowsat: adaptive bounded control of torque-limited robot arms on any URDF, through Pinocchio.

The controller of Tran, Ge and He (2016), "Adaptive control for an uncertain robotic manipulator
with input saturations", Control Theory and Technology 14(2), with a sampled-data simulator and the
paper's Section 4. ``import elbowsat`` imports neither matplotlib nor meshcat.
"""

from elbowsat._version import __version__
from elbowsat.controllers import (
    CONTROLLERS,
    AdaptiveSaturatedController,
    AdaptiveSaturatedGains,
    Controller,
    ControllerState,
    LiteralAdaptiveSaturatedController,
)
from elbowsat.controllers.adaptive.model_reference import ModelReference, lemma1_gain, lemma1_gain_printed
from elbowsat.exceptions import (
    ActuatorError,
    ElbowsatError,
    ElbowsatWarning,
    FeasibilityWarning,
    InvalidGainError,
    NonFiniteError,
    OptionError,
    OutputError,
    ReplayError,
    ResourceError,
    RobotError,
    RunFileError,
    SamplingMarginWarning,
    ScenarioError,
    ShapeError,
    TrajectoryError,
    UnknownRobotError,
)
from elbowsat.models.actuators import Actuators, saturate
from elbowsat.models.base_parameters import BaseParameters, base_parameters
from elbowsat.models.dynamics import Dynamics
from elbowsat.models.regressor import ElbowPaperRegressor, Regressor, SlotineLiRegressor, make_regressor
from elbowsat.models.robots import ROBOTS, Robot, load_robot
from elbowsat.plants.pinocchio import PinocchioPlant
from elbowsat.sim import Scenario, default_scenario, load_scenario
from elbowsat.sim.result import SimulationResult, load_result
from elbowsat.sim.run_info import RunInfo
from elbowsat.sim.simulation import simulate
from elbowsat.trajectories import Cubic, FileTrajectory, Quintic, Reference, Trajectory, Waypoints
from elbowsat.viz.replay import replay  # meshcat is imported only when a replay is asked for

__all__ = [
    "CONTROLLERS",
    "ROBOTS",
    "ActuatorError",
    "Actuators",
    "AdaptiveSaturatedController",
    "AdaptiveSaturatedGains",
    "BaseParameters",
    "Controller",
    "ControllerState",
    "Cubic",
    "Dynamics",
    "ElbowPaperRegressor",
    "ElbowsatError",
    "ElbowsatWarning",
    "FeasibilityWarning",
    "FileTrajectory",
    "InvalidGainError",
    "LiteralAdaptiveSaturatedController",
    "ModelReference",
    "NonFiniteError",
    "OptionError",
    "OutputError",
    "PinocchioPlant",
    "Quintic",
    "Reference",
    "Regressor",
    "ReplayError",
    "ResourceError",
    "Robot",
    "RobotError",
    "RunFileError",
    "RunInfo",
    "SamplingMarginWarning",
    "Scenario",
    "ScenarioError",
    "ShapeError",
    "SimulationResult",
    "SlotineLiRegressor",
    "Trajectory",
    "TrajectoryError",
    "UnknownRobotError",
    "Waypoints",
    "__version__",
    "base_parameters",
    "default_scenario",
    "lemma1_gain",
    "lemma1_gain_printed",
    "load_result",
    "load_robot",
    "load_scenario",
    "make_regressor",
    "replay",
    "saturate",
    "simulate",
]


def __getattr__(name: str) -> object:
    """``elbowsat.compare``, the comparison module, imported on first use (it starts worker processes)."""
    if name == "compare":
        import importlib

        return importlib.import_module("elbowsat.compare")
    raise AttributeError(f"module 'elbowsat' has no attribute {name!r}")
