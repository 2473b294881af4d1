"""Moved to :mod:`elbowsat.models.regressor`; re-exported here so that ``elbowsat.regressor`` imports keep working."""

from elbowsat.models.regressor import REGRESSORS, ElbowPaperRegressor, Regressor, SlotineLiRegressor, make_regressor

__all__ = ["REGRESSORS", "ElbowPaperRegressor", "Regressor", "SlotineLiRegressor", "make_regressor"]
