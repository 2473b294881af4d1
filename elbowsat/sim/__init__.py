"""Running the arm: scenarios (TOML, validated), the simulation loop, and its results."""

from elbowsat.sim.loading import COMPARISON_DEFAULTS, load_comparison_scenario, load_scenario, shipped_scenarios
from elbowsat.sim.scenario import Scenario, Setup, default_disturbance, default_scenario
from elbowsat.sim.schema import scenario_keys

__all__ = [
    "COMPARISON_DEFAULTS",
    "Scenario",
    "Setup",
    "default_disturbance",
    "default_scenario",
    "load_comparison_scenario",
    "load_scenario",
    "scenario_keys",
    "shipped_scenarios",
]
