"""The sweep's ``[cases]``: named sets of dotted keys that vary together, an axis of the sweep.

A grid crosses every key with every other; some studies vary several keys *together* (a
friction model is a Coulomb and a viscous level; a sensor is a resolution, a noise and a
filter). Each case names one such set::

    [cases.ideal]                       # no override: the base scenario

    [cases."friction 10 %"]
    "plant.coulomb_friction" = [1.3, 0.4]
    "plant.viscous_friction" = [0.26, 0.08]

    [cases."12-bit encoder"]
    "sensor.position_resolution" = 0.00153
    "sensor.velocity" = "difference"

The cases are crossed with the grid and the draws; the table gets a ``case`` column (the name)
before the grid's keys. A key given by a case cannot also be in ``[grid]`` or ``[random]``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from elbowsat.exceptions import SweepError

__all__ = ["CASE_COLUMN", "parse_cases"]

#: The table's column that holds the case's name.
CASE_COLUMN = "case"


def parse_cases(
    table: Any, check_key: Callable[[str], None], check_value: Callable[[str, Any, str], None]
) -> dict[str, dict[str, Any]]:
    """Validate ``[cases]``: case name → its dotted keys and values (in the order of the file).

    Args:
        table: The sweep file's ``cases`` value.
        check_key: Raises :class:`SweepError` on an unknown dotted key.
        check_value: ``check_value(key, value, where)`` raises :class:`SweepError` on a value the
            scenario rejects.

    Raises:
        SweepError: If ``cases`` is not a table of tables, or a key or value is invalid.
    """
    if not isinstance(table, Mapping):
        raise SweepError(f"sweep key 'cases' must be a table of named cases ([cases.NAME]), got {table!r}")
    cases: dict[str, dict[str, Any]] = {}
    for name, overrides in table.items():
        if not isinstance(overrides, Mapping):
            raise SweepError(
                f'case {name!r} must be a table of dotted keys such as [cases.{name}] "plant.payload" = 1.0,'
                f" got {overrides!r}"
            )
        for key, value in overrides.items():
            check_key(key)
            check_value(key, value, f"case {name!r}:")
        cases[str(name)] = dict(overrides)
    return cases
