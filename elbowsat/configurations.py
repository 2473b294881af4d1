"""Moved to :mod:`elbowsat.models.configurations`; re-exported here so that old imports keep working."""

from elbowsat.models.configurations import configuration_from_unit, halton_points

__all__ = ["configuration_from_unit", "halton_points"]
