"""Moved to :mod:`elbowsat.models.inertial`; re-exported here so that ``elbowsat.inertial`` imports keep working."""

from elbowsat.models.inertial import (
    STANDARD_PARAMETER_NAMES,
    scaled_model,
    standard_parameter_names,
    standard_parameters,
    with_payload,
    without_gravity,
)

__all__ = [
    "STANDARD_PARAMETER_NAMES",
    "scaled_model",
    "standard_parameter_names",
    "standard_parameters",
    "with_payload",
    "without_gravity",
]
