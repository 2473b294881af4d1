"""Figures of a run; moved to :mod:`elbowsat.viz.plotting`, re-exported here so that imports keep working."""

from elbowsat.viz.plotting import *  # noqa: F403
