"""Moved to :mod:`elbowsat.models.base_parameters`; re-exported here so that old imports keep working."""

from elbowsat.models.base_parameters import BaseParameters, base_parameters

__all__ = ["BaseParameters", "base_parameters"]
