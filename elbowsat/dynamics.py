"""Moved to :mod:`elbowsat.models.dynamics`; re-exported here so that ``elbowsat.dynamics`` imports keep working."""

from elbowsat.models.dynamics import Dynamics

__all__ = ["Dynamics"]
