"""Tuned gain files: ``DIR/tuned/<robot>/<controller>.toml``, read back by ``--gains FILE``.

A file names its robot and its controller, then the ``[controller]`` keys that tuning chose::

    robot = "planar_elbow"
    controller = "proposed"

    [gains]
    Lambda = 7.3
    K = [21.0, 4.4]

``elbowsat simulate``, ``compare`` and ``sweep`` accept it as ``--gains FILE``: the keys go into the
scenario's ``[controller]`` table for that controller only, and a file tuned for another robot or
controller is refused.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from elbowsat._io import atomic_write
from elbowsat._toml import read_toml_file
from elbowsat._validation import format_choices
from elbowsat.exceptions import GainsFileError

if TYPE_CHECKING:
    from elbowsat.sim import Scenario


__all__ = ["GainsFile", "load_gains", "same_robot", "save_gains", "with_gains"]


def same_robot(a: str, b: str) -> bool:
    """Whether two ``robot`` values name the same robot (a registered name, or the same URDF file)."""
    if a == b:
        return True
    pa, pb = Path(a), Path(b)
    return pa.suffix == ".urdf" and pb.suffix == ".urdf" and pa.resolve() == pb.resolve()


@dataclass(frozen=True)
class GainsFile:
    """Tuned gains of one controller on one robot.

    Attributes:
        robot: The robot's name or URDF path, as the benchmark spec gave it.
        controller: The controller's name.
        gains: The ``[controller]`` keys and values (numbers, or one number per joint).
        note: A comment written at the top of the file (how the gains were obtained).

    Raises:
        GainsFileError: On an unknown controller or a key it does not take, or a non-finite value.
    """

    robot: str
    controller: str
    gains: dict[str, Any] = field(default_factory=dict)
    note: str = ""

    def __post_init__(self) -> None:
        from elbowsat.controllers import CONTROLLERS

        if self.controller not in CONTROLLERS:
            raise GainsFileError(
                f"gains file for unknown controller {self.controller!r}:"
                f" choose from {format_choices(list(CONTROLLERS))}"
            )
        accepted = CONTROLLERS[self.controller].options
        for key, value in self.gains.items():
            if key not in accepted:
                raise GainsFileError(
                    f"gains file: {key!r} is not an option of {self.controller!r}: valid keys are"
                    f" {format_choices(accepted)}"
                )
            values = value if isinstance(value, list) else [value]
            if not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in values):
                raise GainsFileError(f"gains file: {key} must be a finite number or a list of them, got {value!r}")

    def check(self, robot: str, controller: str | None = None) -> None:
        """Refuse the file for another robot (or, when given, another controller).

        Raises:
            GainsFileError: Naming both robots or controllers.
        """
        if not same_robot(self.robot, robot):
            raise GainsFileError(
                f"the gains file was tuned for robot {self.robot!r}, not {robot!r}: tune {robot!r} or drop --gains"
            )
        if controller is not None and controller != self.controller:
            raise GainsFileError(
                f"the gains file was tuned for controller {self.controller!r}, not {controller!r}:"
                f" pass --controller {self.controller} or another file"
            )

    def check_among(self, robot: str, controllers: Sequence[str]) -> None:
        """Refuse the file for another robot, or when its controller is not one of ``controllers``.

        Raises:
            GainsFileError: Naming the robots, or listing the controllers that run.
        """
        self.check(robot)
        if self.controller not in controllers:
            raise GainsFileError(
                f"the gains file was tuned for controller {self.controller!r}, which does not run here: the"
                f" controllers are {format_choices(list(controllers))}; add {self.controller!r} or pass another file"
            )

    def to_toml(self) -> str:
        """The file's text."""
        lines = [f"# {line}" for line in self.note.splitlines()] if self.note else []
        lines += [f"robot = {_toml(self.robot)}", f"controller = {_toml(self.controller)}", "", "[gains]"]
        lines += [f"{key} = {_toml(value)}" for key, value in self.gains.items()]
        return "\n".join(lines) + "\n"


def _toml(value: Any) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(x) for x in value) + "]"
    return repr(float(value))


def save_gains(path: str | os.PathLike[str], gains: GainsFile) -> Path:
    """Write ``gains`` to ``path`` atomically (folders made as needed); the path."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    text = gains.to_toml().encode()
    atomic_write(target, lambda file: file.write(text))
    return target


def load_gains(path: str | os.PathLike[str]) -> GainsFile:
    """Read a gains file.

    Raises:
        GainsFileError: If the file is missing, not TOML, or lacks ``robot``, ``controller`` or ``[gains]``.
    """
    file = Path(path)
    data = read_toml_file(file, GainsFileError, "gains")
    unknown = [key for key in data if key not in ("robot", "controller", "gains")]
    if unknown:
        raise GainsFileError(f"{file}: unknown key {unknown[0]!r}: a gains file has robot, controller and [gains]")
    robot, controller, table = data.get("robot"), data.get("controller"), data.get("gains")
    if not isinstance(robot, str) or not isinstance(controller, str) or not isinstance(table, Mapping):
        raise GainsFileError(f'{file} needs robot = "...", controller = "..." and a [gains] table')
    return GainsFile(robot, controller, dict(table))


def with_gains(scenario: Scenario, gains: GainsFile) -> Scenario:
    """``scenario`` with the file's keys over its ``[controller]`` table; the file must fit it.

    Raises:
        GainsFileError: If the file was tuned for another robot or controller than the scenario's.
    """
    from elbowsat.sim import Scenario

    gains.check(scenario.robot, scenario.controller)
    data = scenario.to_dict()
    data["controller_options"] = {**data.get("controller_options", {}), **gains.gains}
    return Scenario.from_dict(data)
