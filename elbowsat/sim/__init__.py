"""Running the arm: scenarios (TOML, validated), the closed loop, and its record.

:mod:`~elbowsat.sim.scenario` (``Scenario``, built and run), :mod:`~elbowsat.sim.schema` (its
keys), :mod:`~elbowsat.sim.loading` (files and shipped scenarios), :mod:`~elbowsat.sim.simulation`
(the sampled closed loop), :mod:`~elbowsat.sim.result` (``SimulationResult``, metrics, run.npz),
:mod:`~elbowsat.sim.run_info` (its typed metadata, ``RunInfo``) and :mod:`~elbowsat.sim.feasibility`
(what the true plant needs against what its actuators give).
"""

from elbowsat._version import versions
from elbowsat.sim.loading import COMPARISON_DEFAULTS, load_comparison_scenario, load_scenario, shipped_scenarios
from elbowsat.sim.result import (
    DEFAULT_SETTLE_TOLERANCE,
    METRICS_FILE,
    RUN_FILE,
    SERIES,
    STATUSES,
    SimulationResult,
    load_result,
)
from elbowsat.sim.run_info import RunInfo
from elbowsat.sim.scenario import Scenario, Setup, default_disturbance, default_scenario
from elbowsat.sim.schema import scenario_keys
from elbowsat.sim.simulation import RUNAWAY_VELOCITY, available_memory, check_memory, log_bytes, simulate

__all__ = [
    "COMPARISON_DEFAULTS",
    "DEFAULT_SETTLE_TOLERANCE",
    "METRICS_FILE",
    "RUNAWAY_VELOCITY",
    "RUN_FILE",
    "SERIES",
    "STATUSES",
    "RunInfo",
    "Scenario",
    "Setup",
    "SimulationResult",
    "available_memory",
    "check_memory",
    "default_disturbance",
    "default_scenario",
    "load_comparison_scenario",
    "load_result",
    "load_scenario",
    "log_bytes",
    "scenario_keys",
    "shipped_scenarios",
    "simulate",
    "versions",
]
