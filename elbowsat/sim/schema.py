"""The scenario schema: every key a scenario TOML accepts, its kind, and the checks of one value.

:meth:`~elbowsat.sim.scenario.Scenario.from_dict` validates against these tables;
:func:`scenario_keys` lists them as dotted names for ``elbowsat sweep``; the scenario reference
(docs/scenarios.md) documents the same keys, and tests/test_docs.py keeps the two equal.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from typing import Any

import numpy as np

from elbowsat._toml import parse_toml_text
from elbowsat._validation import format_choices
from elbowsat.exceptions import ScenarioError

__all__ = [
    "KINDS",
    "OUTPUT",
    "PLANT",
    "SENSOR",
    "TABLES",
    "TOP",
    "TRAJECTORY",
    "TRAJECTORY_KINDS",
    "check_trajectory_keys",
    "controller_table",
    "parse_toml",
    "scenario_keys",
]

#: Top-level keys and their kinds ("table" for a TOML table).
TOP = {
    "robot": "string",
    "controller": "string",
    "duration": "number",
    "dt": "number",
    "seed": "integer",
    "settle_tolerance": "number",
    "locked_joints": "strings",
    "mimic_joints": "string",
    "tip_frame": "string",
    "trajectory": "table",
    "plant": "table",
    "sensor": "table",
    "controller_options": "table",
    "output": "table",
}
#: ``[output]``: what a run records.
OUTPUT = {"log_every": "integer"}
#: ``[trajectory]``: the reference move.
TRAJECTORY = {
    "kind": "string",
    "q0": "vector",
    "qf": "vector",
    "td": "number",
    "times": "vector",
    "points": "rows",
    "path": "string",
}
#: The ``[trajectory]`` keys of each ``kind`` besides ``kind``: (required, optional).
TRAJECTORY_KINDS = {
    "cubic": ((), ("q0", "qf", "td")),
    "quintic": ((), ("q0", "qf", "td")),
    "waypoints": (("times", "points"), ()),
    "file": (("path",), ()),
}
#: ``[plant]``: the simulated arm and its actuators.
PLANT = {
    "torque_limit": "diagonal",
    "input_scaling": "diagonal",
    "disturbance": "number",
    "payload": "number",
    "substeps": "integer",
    "viscous_friction": "diagonal",
    "coulomb_friction": "diagonal",
    "coulomb_width": "number",
    "armature": "diagonal",
    "delay": "integer",
    "engine": "string",
    "joint_limits": "string",
}
#: ``[sensor]``: what the controller measures.
SENSOR = {
    "position_resolution": "number",
    "position_noise": "number",
    "velocity_noise": "number",
    "velocity": "string",
    "velocity_cutoff": "number",
}
#: The tables with a fixed set of keys, by name; ``[controller]`` takes the controller's options.
TABLES = {"trajectory": TRAJECTORY, "plant": PLANT, "sensor": SENSOR, "output": OUTPUT}
#: Each kind of value, as an error message names it.
KINDS = {
    "number": "a number",
    "integer": "an integer",
    "string": "a string",
    "vector": "a list of numbers",
    "diagonal": "a number or a list of numbers",
    "strings": "a list of strings",
    "rows": "a list of lists of numbers",
    "table": "a table",
}


def scenario_keys() -> list[str]:
    """Every key a scenario accepts, as dotted names: ``duration``, ``plant.payload``, ``controller.K``.

    Read from the tables that :meth:`~elbowsat.sim.scenario.Scenario.from_dict` validates against:
    the top-level keys, then each table's keys, and ``controller.<option>`` for the options of every
    registered controller. ``elbowsat sweep`` uses this list for its dotted keys.
    """
    from elbowsat.controllers import CONTROLLERS

    keys: list[str] = []
    for key, kind in TOP.items():
        if kind != "table":
            keys.append(key)
        elif key == "controller_options":  # the TOML [controller] table
            options = dict.fromkeys(option for cls in CONTROLLERS.values() for option in cls.options)
            keys += [f"controller.{option}" for option in options]
        else:
            keys += [f"{key}.{sub}" for sub in TABLES[key]]
    return keys


def parse_toml(text: str, origin: str) -> dict[str, Any]:
    """Parse a scenario's TOML; the ``[controller]`` table is returned as ``controller_options``.

    Raises:
        ScenarioError: On invalid TOML, or nesting too deep to parse, naming ``origin``.
    """
    return controller_table(parse_toml_text(text, origin, ScenarioError))


def controller_table(data: dict[str, Any]) -> dict[str, Any]:
    """A scenario's parsed TOML with its ``[controller]`` table as ``controller_options`` (and its name)."""
    if isinstance(data.get("controller"), dict):
        data["controller_options"] = data.pop("controller")
        if "name" in data["controller_options"]:  # TOML holds the name in the table: `[controller] name = ...`
            data["controller"] = data["controller_options"].pop("name")
    return data


def check_keys(values: Mapping[str, Any], allowed: Mapping[str, Any], prefix: str) -> None:
    """Refuse a key not in ``allowed``, suggesting the closest one and listing the valid ones."""
    for key in values:
        if key not in allowed:
            shown = [k for k in allowed if k != "controller_options"]
            close = difflib.get_close_matches(key, shown, n=1)
            hint = f" (did you mean {prefix}{close[0]!r}?)" if close else ""
            raise ScenarioError(f"unknown scenario key {prefix}{key!r}{hint}: valid keys are {format_choices(shown)}")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_type(key: str, value: Any, kind: str) -> None:
    """Refuse a value of the wrong kind (see :data:`KINDS`), a non-finite number or an empty vector."""
    checks = {
        "number": _is_number(value),
        "integer": isinstance(value, int) and not isinstance(value, bool),
        "string": isinstance(value, str),
        "vector": isinstance(value, list) and all(_is_number(x) for x in value),
        "diagonal": _is_number(value) or (isinstance(value, list) and all(_is_number(x) for x in value)),
        "strings": isinstance(value, list) and all(isinstance(x, str) for x in value),
        "rows": isinstance(value, list) and all(isinstance(r, list) and all(map(_is_number, r)) for r in value),
        "table": isinstance(value, dict),
    }
    if not checks[kind]:
        raise ScenarioError(f"scenario key {key!r} must be {KINDS[kind]}, got {value!r}")
    finite = [x for row in value for x in row] if kind == "rows" else value
    if kind in ("number", "vector", "diagonal", "rows") and not np.all(np.isfinite(np.asarray(finite, dtype=float))):
        raise ScenarioError(f"scenario key {key!r} must be finite (TOML's inf and nan are refused), got {value!r}")
    if kind in ("vector", "rows") and not value:
        raise ScenarioError(f"scenario key {key!r} must be a non-empty list of numbers, got []")


def check_trajectory_keys(table: Mapping[str, Any]) -> None:
    """Refuse an unknown ``trajectory.kind``, a key that the kind does not take, or a required key left out."""
    kind = table.get("kind", "cubic")
    if kind not in TRAJECTORY_KINDS:
        raise ScenarioError(
            f"unknown trajectory.kind {kind!r}: choose one of {format_choices(sorted(TRAJECTORY_KINDS))}"
        )
    required, optional = TRAJECTORY_KINDS[kind]
    for key in table:
        if key != "kind" and key not in required + optional:
            takes = format_choices(list(required + optional))
            raise ScenarioError(f"trajectory.{key} does not apply to kind = {kind!r}, which takes {takes}")
    missing = [key for key in required if key not in table]
    if missing:
        raise ScenarioError(f"trajectory kind = {kind!r} needs {format_choices([f'trajectory.{k}' for k in missing])}")
