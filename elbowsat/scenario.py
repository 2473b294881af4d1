"""Moved to :mod:`elbowsat.sim` (scenario, schema, loading); re-exported so that old imports keep working."""

from elbowsat._version import versions
from elbowsat.sim.loading import COMPARISON_DEFAULTS, load_comparison_scenario, load_scenario, shipped_scenarios
from elbowsat.sim.scenario import (
    DEFAULT_DISTURBANCE_ACCELERATION,
    Scenario,
    Setup,
    default_disturbance,
    default_scenario,
)
from elbowsat.sim.schema import scenario_keys

__all__ = [
    "COMPARISON_DEFAULTS",
    "DEFAULT_DISTURBANCE_ACCELERATION",
    "Scenario",
    "Setup",
    "default_disturbance",
    "default_scenario",
    "load_comparison_scenario",
    "load_scenario",
    "scenario_keys",
    "shipped_scenarios",
    "versions",
]
