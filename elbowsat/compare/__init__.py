"""``elbowsat compare``: several controllers on one plant, one noise seed and the same bounds.

:mod:`~elbowsat.compare.comparison` runs them (a sweep along the controllers, on the sweep
engine's process pool) and reads a comparison folder back; :mod:`~elbowsat.compare.command` is
the command's handler. It sits above :mod:`elbowsat.sim` and :mod:`elbowsat.sweep`, whose
scenarios and pool it uses: neither imports it.
"""

from elbowsat.compare.comparison import (
    COMPARISON_FILE,
    OPTIMUM,
    ComparisonResult,
    add_optimum_ratios,
    compare,
    comparison_sweep,
    default_controllers,
    parse_controllers,
    read_comparison,
    scenario_label,
)

__all__ = [
    "COMPARISON_FILE",
    "OPTIMUM",
    "ComparisonResult",
    "add_optimum_ratios",
    "compare",
    "comparison_sweep",
    "default_controllers",
    "parse_controllers",
    "read_comparison",
    "scenario_label",
]
