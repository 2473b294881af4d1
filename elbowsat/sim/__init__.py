"""The simulator: the closed loop (:mod:`~elbowsat.sim.simulation`) and its record (:mod:`~elbowsat.sim.result`)."""

from elbowsat.sim.result import (
    DEFAULT_SETTLE_TOLERANCE,
    METRICS_FILE,
    RUN_FILE,
    SERIES,
    STATUSES,
    SimulationResult,
    load_result,
)
from elbowsat.sim.simulation import RUNAWAY_VELOCITY, available_memory, check_memory, log_bytes, simulate

__all__ = [
    "DEFAULT_SETTLE_TOLERANCE",
    "METRICS_FILE",
    "RUNAWAY_VELOCITY",
    "RUN_FILE",
    "SERIES",
    "STATUSES",
    "SimulationResult",
    "available_memory",
    "check_memory",
    "load_result",
    "log_bytes",
    "simulate",
]
