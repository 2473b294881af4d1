"""Reading scenarios: a TOML file, a shipped scenario by name, or a robot's defaults."""

from __future__ import annotations

import importlib.resources
import os
from pathlib import Path

from elbowsat._toml import read_toml_file
from elbowsat._validation import format_choices
from elbowsat.exceptions import ScenarioError
from elbowsat.sim.scenario import Scenario, default_scenario
from elbowsat.sim.schema import controller_table

__all__ = ["COMPARISON_DEFAULTS", "load_comparison_scenario", "load_scenario", "shipped_scenarios"]


def shipped_scenarios() -> dict[str, Path]:
    """The scenarios shipped with elbowsat, by name (``elbowsat/scenarios/<name>.toml``)."""
    folder = Path(str(importlib.resources.files("elbowsat"))) / "scenarios"
    return {path.stem: path for path in sorted(folder.glob("*.toml"))}


#: Default comparison scenario of each registered robot (``elbowsat compare --robot NAME``).
COMPARISON_DEFAULTS = {"planar_elbow": "planar_elbow", "ur5": "ur5_binding", "panda": "panda_binding"}


def load_comparison_scenario(path: str | os.PathLike[str] | None = None, *, robot: str | None = None) -> Scenario:
    """The scenario of ``elbowsat compare``: ``path``, else the robot's default comparison scenario."""
    if path is None and (robot or "planar_elbow") in COMPARISON_DEFAULTS:
        path = COMPARISON_DEFAULTS[robot or "planar_elbow"]
        robot = None
    return load_scenario(path, robot=robot)


def load_scenario(
    path: str | os.PathLike[str] | None = None, *, robot: str | None = None, controller: str | None = None
) -> Scenario:
    """Read a scenario TOML file (or only the defaults when ``path`` is None).

    Args:
        path: The ``.toml`` file, or the name of a shipped scenario (see :func:`shipped_scenarios`).
        robot: Override of its ``robot`` key.
        controller: Override of its ``controller`` key.

    Raises:
        ScenarioError: If the file is missing, is not valid TOML, or has a bad key or value.
    """
    if path is None:  # the robot's default scenario itself, its [controller] table included
        name = robot or "planar_elbow"
        return Scenario.from_dict(default_scenario(name).to_dict(), robot=name, controller=controller)
    file = Path(path)
    if not file.is_file():
        shipped = shipped_scenarios()
        if str(path) not in shipped:
            raise ScenarioError(
                f"scenario file not found: {file} (shipped scenarios are {format_choices(list(shipped))})"
            )
        file = shipped[str(path)]
    data = controller_table(read_toml_file(file, ScenarioError, "scenario"))
    trajectory = data.get("trajectory")
    if isinstance(trajectory, dict) and isinstance(trajectory.get("path"), str):  # relative to the scenario file
        trajectory["path"] = str((file.parent / Path(trajectory["path"]).expanduser()).resolve())
    return Scenario.from_dict(data, robot=robot, controller=controller)
