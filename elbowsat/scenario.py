"""Scenarios: a run described in TOML, validated key by key, then built and simulated.

Every key is optional; the defaults are the paper's Section 4 on the elbow, and a shipped default
scenario for each other registered robot (``elbowsat/scenarios/<robot>.toml``). For any other
URDF the default move goes from the middle of the joint ranges by 0.5 rad per joint in 2 s.
"""

from __future__ import annotations

import copy
import difflib
import importlib.resources
import os
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from elbowsat._validation import format_choices
from elbowsat._version import __version__
from elbowsat.controllers import CONTROLLERS
from elbowsat.controllers.base import Controller
from elbowsat.exceptions import ScenarioError, ShapeError
from elbowsat.plant import Plant
from elbowsat.regressor import Regressor
from elbowsat.result import DEFAULT_SETTLE_TOLERANCE, SimulationResult
from elbowsat.robots import ROBOTS, Robot, load_robot
from elbowsat.simulation import simulate
from elbowsat.trajectories import TRAJECTORIES
from elbowsat.trajectories.point_to_point import PointToPoint

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "COMPARISON_DEFAULTS",
    "Scenario",
    "Setup",
    "default_scenario",
    "load_comparison_scenario",
    "load_scenario",
    "scenario_keys",
    "shipped_scenarios",
    "versions",
]

#: Top-level keys and their types; ``None`` marks a table.
#: Top-level keys and their kinds ("table" for a TOML table).
_TOP = {
    "robot": "string",
    "controller": "string",
    "duration": "number",
    "dt": "number",
    "seed": "integer",
    "settle_tolerance": "number",
    "locked_joints": "strings",
    "tip_frame": "string",
    "trajectory": "table",
    "plant": "table",
    "controller_options": "table",
}
_TRAJECTORY = {"kind": "string", "q0": "vector", "qf": "vector", "td": "number"}
_PLANT = {
    "torque_limit": "diagonal",
    "input_scaling": "diagonal",
    "disturbance": "number",
    "payload": "number",
    "substeps": "integer",
}
_KINDS = {
    "number": "a number",
    "integer": "an integer",
    "string": "a string",
    "vector": "a list of numbers",
    "diagonal": "a number or a list of numbers",
    "strings": "a list of strings",
    "table": "a table",
}


class Setup(NamedTuple):
    """The objects a scenario builds."""

    robot: Robot
    controller: Controller
    plant: Plant
    trajectory: PointToPoint


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. Build it with :func:`load_scenario` or :meth:`from_dict`.

    Attributes:
        data: The full scenario as plain values, defaults filled in; the TOML ``[controller]``
            table is ``data["controller_options"]``.
    """

    data: dict[str, Any]

    @classmethod
    def from_dict(
        cls, values: Mapping[str, Any], *, robot: str | None = None, controller: str | None = None
    ) -> Scenario:
        """Validate ``values`` (as read from TOML) over the defaults of its robot.

        Args:
            values: Scenario keys; the ``[controller]`` table may be under ``controller``
                (TOML) when the controller's name is not, or under ``controller_options``.
            robot: Override of the ``robot`` key (the CLI's ``--robot``).
            controller: Override of the ``controller`` key (the CLI's ``--controller``).

        Raises:
            ScenarioError: On an unknown key, a wrong type or a wrong vector length.
        """
        raw = dict(values)
        if isinstance(raw.get("controller"), dict):  # the TOML [controller] table
            raw["controller_options"] = raw.pop("controller")
        options = raw.get("controller_options")
        if isinstance(options, dict) and "name" in options:
            # TOML cannot hold both `controller = "..."` and a [controller] table: the name then
            # goes into the table as `name`.
            options = dict(options)
            name = options.pop("name")
            if "controller" in raw and raw["controller"] != name:
                raise ScenarioError(f"controller is given twice: {raw['controller']!r} and controller.name = {name!r}")
            raw["controller"], raw["controller_options"] = name, options
        _check_keys(raw, _TOP, "")
        robot_name = robot or raw.get("robot") or "planar_elbow"
        _check_type("robot", robot_name, "string")
        merged = default_scenario(robot_name).data if isinstance(robot_name, str) else {}
        merged = copy.deepcopy(merged)
        for key, value in raw.items():
            if _TOP[key] == "table":
                table = {"trajectory": _TRAJECTORY, "plant": _PLANT}.get(key)
                if not isinstance(value, dict):
                    raise ScenarioError(f"scenario key {key!r} must be a table ([{key}])")
                if table is not None:
                    _check_keys(value, table, f"{key}.")
                    for sub, item in value.items():
                        _check_type(f"{key}.{sub}", item, table[sub])
                    merged[key].update(value)
                else:
                    merged[key] = dict(value)
            else:
                _check_type(key, value, _TOP[key])
                merged[key] = value
        merged["robot"] = robot_name
        if controller is not None:
            merged["controller"] = controller
        scenario = cls(merged)
        scenario._check_values()
        return scenario

    @property
    def robot(self) -> str:
        """Registered robot name or URDF path."""
        return str(self.data["robot"])

    @property
    def controller(self) -> str:
        """Controller name."""
        return str(self.data["controller"])

    @property
    def duration(self) -> float:
        """Simulated time in s."""
        return float(self.data["duration"])

    @property
    def dt(self) -> float:
        """Control period in s."""
        return float(self.data["dt"])

    @property
    def seed(self) -> int:
        """Seed of every random draw of the run."""
        return int(self.data["seed"])

    @property
    def settle_tolerance(self) -> float:
        """Final ‖p‖ in rad at or below which a run is ``settled`` (default 0.01)."""
        return float(self.data.get("settle_tolerance", DEFAULT_SETTLE_TOLERANCE))

    def _check_values(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ScenarioError(
                f"unknown controller {self.controller!r}: choose one of {format_choices(sorted(CONTROLLERS))}"
            )
        for key in ("duration", "dt", "settle_tolerance"):
            if key in self.data and not float(self.data[key]) > 0:
                raise ScenarioError(f"scenario key {key!r} must be positive, got {self.data[key]}")
        if self.dt > self.duration:
            raise ScenarioError(f"dt ({self.dt} s) must not exceed duration ({self.duration} s)")
        kind = self.data["trajectory"]["kind"]
        if kind not in TRAJECTORIES:
            raise ScenarioError(
                f"unknown trajectory.kind {kind!r}: choose one of {format_choices(sorted(TRAJECTORIES))}"
            )

    def to_dict(self) -> dict[str, Any]:
        """The scenario as plain values (for JSON), with ``[controller]`` as ``controller_options``."""
        return copy.deepcopy(self.data)

    def build(self) -> Setup:
        """Load the robot and build the controller, the plant and the trajectory.

        Raises:
            ScenarioError: When a vector's length does not match the robot.
            elbowsat.ElbowsatError: From the robot, the controller or its gains.
        """
        try:
            robot = load_robot(
                self.robot,
                torque_limit=self.data["plant"].get("torque_limit"),
                locked_joints=self.data.get("locked_joints"),
                tip_frame=self.data.get("tip_frame"),
            )
        except ShapeError as exc:  # the override's length: name the scenario key
            raise ScenarioError(f"plant.{exc}") from exc
        traj = self.data["trajectory"]
        for key in ("q0", "qf"):
            if key in traj and len(traj[key]) != robot.nq:
                raise ScenarioError(
                    f"trajectory.{key} must have {robot.nq} entries for {robot.name} (nq = {robot.nq}),"
                    f" got {len(traj[key])}"
                )
        plant_spec = self.data["plant"]
        for key in ("torque_limit", "input_scaling"):
            value = plant_spec.get(key)
            if isinstance(value, list) and len(value) != robot.nv:
                raise ScenarioError(
                    f"plant.{key} must have {robot.nv} entries for {robot.name} (nv = {robot.nv}), got {len(value)}"
                )
        q0, qf = _default_move(robot.model) if "q0" not in traj or "qf" not in traj else (None, None)
        trajectory = TRAJECTORIES[traj["kind"]](robot.model, traj.get("q0", q0), traj.get("qf", qf), float(traj["td"]))
        rng = np.random.default_rng(self.seed)
        plant = Plant(
            robot,
            torque_limit=robot.torque_limit,
            input_scaling=plant_spec["input_scaling"],
            disturbance=float(plant_spec["disturbance"]),
            payload=float(plant_spec["payload"]),
            rng=rng,
            substeps=int(plant_spec.get("substeps", 1)),
        )
        controller = CONTROLLERS[self.controller].from_options(
            robot, dt=self.dt, torque_limit=robot.torque_limit, options=self.data["controller_options"], plant=plant
        )
        return Setup(robot, controller, plant, trajectory)

    def resolved(self, setup: Setup) -> dict[str, Any]:
        """The scenario as plain values with the trajectory's q0 and qf filled in (generic defaults)."""
        data = self.to_dict()
        data["trajectory"]["q0"] = setup.trajectory.q0.tolist()
        data["trajectory"]["qf"] = setup.trajectory.qf.tolist()
        return data

    def run(self, progress: Callable[[int, int], None] | None = None, setup: Setup | None = None) -> SimulationResult:
        """Simulate the scenario (building it unless ``setup`` is given); the metadata holds the scenario."""
        setup = setup if setup is not None else self.build()
        meta = {
            "scenario": self.resolved(setup),
            "seed": self.seed,
            "robot": setup.robot.name,
            "urdf_path": str(setup.robot.urdf_path),
            "joint_names": list(setup.robot.joint_names),
            "controller_settings": setup.controller.describe(),
            "versions": versions(),
            "settle_tolerance": self.settle_tolerance,
            "reference": setup.controller.is_reference,
        }
        regressor = getattr(setup.controller, "regressor", None)
        if isinstance(regressor, Regressor):  # the true parameters, for the estimate's error
            meta["theta_true"] = regressor.parameters(setup.plant.model).tolist()
        return simulate(setup.controller, setup.plant, setup.trajectory, self.duration, progress=progress, meta=meta)


def versions() -> dict[str, str]:
    """Versions of elbowsat, Pinocchio and NumPy, for reproducibility."""
    return {"elbowsat": __version__, "pinocchio": str(pin.__version__), "numpy": np.__version__}


def default_scenario(robot: str) -> Scenario:
    """The default scenario of ``robot``: shipped for registered robots, generic otherwise."""
    name = Path(robot).stem if robot not in ROBOTS else robot
    shipped = importlib.resources.files("elbowsat") / "scenarios" / f"{name}.toml"
    if robot in ROBOTS and shipped.is_file():
        data = _parse_toml(shipped.read_text(encoding="utf-8"), str(shipped))
        data.setdefault("controller_options", {})
        return Scenario(data)
    return Scenario(
        {
            "robot": robot,
            "controller": "proposed",
            "duration": 6.0,
            "dt": 0.001,
            "seed": 0,
            "trajectory": {"kind": "cubic", "td": 2.0},
            "plant": {"input_scaling": 1.0, "disturbance": 0.01, "payload": 0.0},
            "controller_options": {},
        }
    )


def shipped_scenarios() -> dict[str, Path]:
    """The scenarios shipped with elbowsat, by name (``elbowsat/scenarios/<name>.toml``)."""
    folder = Path(str(importlib.resources.files("elbowsat"))) / "scenarios"
    return {path.stem: path for path in sorted(folder.glob("*.toml"))}


def scenario_keys() -> list[str]:
    """Every key a scenario accepts, as dotted names: ``duration``, ``plant.payload``, ``controller.K``.

    Read from the key tables that :meth:`Scenario.from_dict` validates against: the top-level keys,
    then each table's keys (the table ``name`` is checked against the module's ``_NAME`` dict), and
    ``controller.<option>`` for the options of every registered controller. A table without a fixed
    set of keys is listed as ``name.*``. ``elbowsat sweep`` uses this list for its dotted keys.
    """
    keys: list[str] = []
    for key, kind in _TOP.items():
        if kind != "table":
            keys.append(key)
        elif key == "controller_options":  # the TOML [controller] table
            options = dict.fromkeys(option for cls in CONTROLLERS.values() for option in cls.options)
            keys += [f"controller.{option}" for option in options]
        else:
            table = globals().get(f"_{key.upper()}")
            keys += [f"{key}.{sub}" for sub in table] if isinstance(table, dict) else [f"{key}.*"]
    return keys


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
    if path is None:
        return Scenario.from_dict({}, robot=robot, controller=controller)
    file = Path(path)
    if not file.is_file():
        shipped = shipped_scenarios()
        if str(path) not in shipped:
            raise ScenarioError(
                f"scenario file not found: {file} (shipped scenarios are {format_choices(list(shipped))})"
            )
        file = shipped[str(path)]
    data = _parse_toml(file.read_text(encoding="utf-8"), str(file))
    return Scenario.from_dict(data, robot=robot, controller=controller)


def _parse_toml(text: str, origin: str) -> dict[str, Any]:
    """Parse TOML; the ``[controller]`` table is returned as ``controller_options``."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{origin} is not valid TOML: {exc}") from exc
    if isinstance(data.get("controller"), dict):
        data["controller_options"] = data.pop("controller")
    return data


def _default_move(model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    """Generic move: from the middle of the joint ranges by 0.5 rad per joint, inside the ranges."""
    from elbowsat.configurations import configuration_from_unit

    q0 = configuration_from_unit(model, np.full(model.nv, 0.5))
    step = np.full(model.nv, 0.5)
    if model.nq == model.nv:
        upper = np.asarray(model.upperPositionLimit, dtype=float)
        step = np.where(q0 + step <= upper, step, -step)
    return q0, np.asarray(pin.integrate(model, q0, step))


def _check_keys(values: Mapping[str, Any], allowed: Mapping[str, Any], prefix: str) -> None:
    for key in values:
        if key not in allowed:
            shown = [k for k in allowed if k != "controller_options"]
            close = difflib.get_close_matches(key, shown, n=1)
            hint = f" (did you mean {prefix}{close[0]!r}?)" if close else ""
            raise ScenarioError(f"unknown scenario key {prefix}{key!r}{hint}: valid keys are {format_choices(shown)}")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _check_type(key: str, value: Any, kind: str) -> None:
    checks = {
        "number": _is_number(value),
        "integer": isinstance(value, int) and not isinstance(value, bool),
        "string": isinstance(value, str),
        "vector": isinstance(value, list) and all(_is_number(x) for x in value),
        "diagonal": _is_number(value) or (isinstance(value, list) and all(_is_number(x) for x in value)),
        "strings": isinstance(value, list) and all(isinstance(x, str) for x in value),
        "table": isinstance(value, dict),
    }
    if not checks[kind]:
        raise ScenarioError(f"scenario key {key!r} must be {_KINDS[kind]}, got {value!r}")
