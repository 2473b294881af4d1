"""The robot and its model: URDF loading, D, C, G of (1), the regressor Y of (3) and its base parameters.

One concept per module: :mod:`~elbowsat.models.robots` (``load_robot``, the registry),
:mod:`~elbowsat.models.urdf_check` (the checks of a URDF's text and of the model parsed from it),
:mod:`~elbowsat.models.dynamics` (D, C, G from Pinocchio), :mod:`~elbowsat.models.regressor`
(Y(q, q̇, q̇_r, q̈_r) θ), :mod:`~elbowsat.models.base_parameters` (the identifiable combinations),
:mod:`~elbowsat.models.inertial` (standard parameters, payload, scaled models) and
:mod:`~elbowsat.models.configurations` (deterministic Halton sample states).
"""

from elbowsat.models.base_parameters import BaseParameters, base_parameters
from elbowsat.models.dynamics import Dynamics
from elbowsat.models.regressor import REGRESSORS, ElbowPaperRegressor, Regressor, SlotineLiRegressor, make_regressor
from elbowsat.models.robots import ROBOTS, Robot, RobotSpec, load_robot

__all__ = [
    "REGRESSORS",
    "ROBOTS",
    "BaseParameters",
    "Dynamics",
    "ElbowPaperRegressor",
    "Regressor",
    "Robot",
    "RobotSpec",
    "SlotineLiRegressor",
    "base_parameters",
    "load_robot",
    "make_regressor",
]
