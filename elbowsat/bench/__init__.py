"""Micro-benchmark behind ``elbowsat bench``: the controller's cost per sample against one regressor call.

:mod:`~elbowsat.bench.run` times each robot on its default and its ``_binding`` scenario
(:func:`run_benchmark`); :mod:`~elbowsat.bench.record` holds what it records
(:class:`BenchmarkRecord`, :func:`environment`); :mod:`~elbowsat.bench.table` prints the records
and the Panda targets (:func:`format_table`); :mod:`~elbowsat.bench.timing` has the per-call clocks
and the kernel's breakdown; :mod:`~elbowsat.bench.sim_step` times the simulator's steps as the loop
runs; and :mod:`~elbowsat.bench.scaling` times generated serial chains of 2–30 joints
(:func:`run_scaling`, :func:`format_scaling`). Nothing here asserts a time; ``import elbowsat``
does not import this package.
"""

from elbowsat.bench.record import BenchmarkRecord, environment
from elbowsat.bench.run import DEFAULT_ROBOTS, run_benchmark
from elbowsat.bench.scaling import DEFAULT_SIZES, ScalingRecord, format_scaling, run_scaling, serial_chain
from elbowsat.bench.table import TARGET_ROBOT, TARGETS, format_table

__all__ = [
    "DEFAULT_ROBOTS",
    "DEFAULT_SIZES",
    "TARGETS",
    "TARGET_ROBOT",
    "BenchmarkRecord",
    "ScalingRecord",
    "environment",
    "format_scaling",
    "format_table",
    "run_benchmark",
    "run_scaling",
    "serial_chain",
]
