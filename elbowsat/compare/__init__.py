"""``elbowsat compare``: several controllers on one plant, one noise seed and the same bounds.

:mod:`~elbowsat.compare.comparison` runs them (each in its own worker process) and reads a
comparison folder back; :mod:`~elbowsat.compare.command` is the command's handler. It sits above
:mod:`elbowsat.sim`, whose scenarios it runs: nothing in ``sim`` imports it.
"""

from elbowsat.compare.comparison import (
    COMPARISON_FILE,
    OPTIMUM,
    ComparisonResult,
    add_optimum_ratios,
    compare,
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
    "default_controllers",
    "parse_controllers",
    "read_comparison",
    "scenario_label",
]
