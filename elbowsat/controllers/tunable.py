"""What a benchmark may tune in a controller: one gain, its range, and how it is searched.

Each controller declares its tunable gains in its own module, next to its defaults, as a tuple of
:class:`Tunable` on the class (``tunables``). ``elbowsat benchmark`` searches them with the same
trial budget for every controller (docs/benchmark.md). A gain that scales with the robot (the
feedback K in N·m·s/rad, which the default rule computes from the model's inertia) is declared
``relative``: the search is over a factor of the default rule's value on that robot, so one range
serves every URDF.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from elbowsat.exceptions import InvalidGainError

__all__ = ["Tunable", "default_value"]


@dataclass(frozen=True)
class Tunable:
    """One tunable gain: a ``[controller]`` option searched over ``[low, high]``.

    Attributes:
        name: The ``[controller]`` option, e.g. ``"K"``.
        low: Lower end of the range (a factor of the default when ``relative``), > 0 when ``log``.
        high: Upper end, > ``low``.
        log: Search log-uniformly (the gain is a scale); else uniformly.
        relative: The value searched is a factor of the default rule's value on the robot
            (a vector gain stays a vector); else the value itself.
        source: Where the range comes from, in one line (docs/benchmark.md lists them).
        default: The shipped default in the searched units, where the controller's
            ``describe()`` does not report it (None: read it from there; a relative gain's is 1).

    Raises:
        InvalidGainError: If the range is empty, not finite, or not positive for a log range.
    """

    name: str
    low: float
    high: float
    log: bool = True
    relative: bool = False
    source: str = ""
    default: float | None = None

    def __post_init__(self) -> None:
        low, high = float(self.low), float(self.high)
        if not (math.isfinite(low) and math.isfinite(high)) or not low < high:
            raise InvalidGainError(
                f"the range of gain {self.name} is empty: [{self.low}, {self.high}]; give low < high, both finite"
            )
        if self.log and low <= 0:
            raise InvalidGainError(f"the log range of gain {self.name} must be positive, got [{self.low}, {self.high}]")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    def with_range(self, low: float, high: float) -> Tunable:
        """The same gain over another range (validated)."""
        return Tunable(self.name, low, high, self.log, self.relative, "the benchmark spec", self.default)

    def start(self, settings: Mapping[str, Any]) -> float | None:
        """The searched number that reproduces the shipped default, clipped into the range; None if unknown.

        Args:
            settings: The controller's ``describe()`` on the robot.
        """
        value: float
        if self.relative:
            value = 1.0
        elif self.default is not None:
            value = self.default
        else:
            try:
                reported = default_value(settings, self.name)
            except InvalidGainError:
                return None
            values = reported if isinstance(reported, list) else [reported]
            if not values or not all(isinstance(x, (int, float)) for x in values):
                return None
            value = float(sorted(values)[len(values) // 2])  # a per-joint default: its median entry
        return min(max(float(value), self.low), self.high)

    def value(self, searched: float, default: Any) -> Any:
        """The ``[controller]`` value for the searched number: itself, or ``searched`` × the default.

        Args:
            searched: The number the search drew.
            default: The default rule's value on the robot (a number or a list), used when
                ``relative``.
        """
        if not self.relative:
            return float(searched)
        if isinstance(default, (list, tuple)):
            return [float(searched) * float(x) for x in default]
        return float(searched) * float(default)

    def to_dict(self) -> dict[str, Any]:
        """The declaration as plain values."""
        return {
            "name": self.name,
            "low": self.low,
            "high": self.high,
            "log": self.log,
            "relative": self.relative,
            "source": self.source,
            "default": self.default,
        }


def default_value(settings: Mapping[str, Any], name: str) -> Any:
    """The value of gain ``name`` in a controller's :meth:`~elbowsat.controllers.base.Controller.describe`.

    The paper's controller nests its gains under ``"gains"``; the others list them at the top.
    Arrays come back as lists.

    Raises:
        InvalidGainError: If the controller does not report the gain.
    """
    table = settings.get("gains", settings)
    if not isinstance(table, Mapping) or name not in table or table[name] is None:
        raise InvalidGainError(f"the controller does not report its default {name}: it cannot be tuned relatively")
    value = table[name]
    return value.tolist() if hasattr(value, "tolist") else value
