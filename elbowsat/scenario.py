"""Scenarios: a run described in TOML, validated key by key, then built and simulated.

Every key is optional; the defaults are the paper's Section 4 on the elbow, and a shipped default
scenario for each other registered robot (``elbowsat/scenarios/<robot>.toml``). The default
scenario's ``[controller]`` table (Section 4's gains on the elbow) applies only when that scenario
itself runs (:func:`load_scenario` without a path); any other scenario without a table gets the
controller's sampling-aware defaults. For any other
URDF the default move goes from the middle of the joint ranges by 0.5 rad per joint in 2 s.
"""

from __future__ import annotations

import copy
import difflib
import importlib.resources
import os
import sys
import warnings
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
from elbowsat.exceptions import ElbowsatError, FeasibilityWarning, ScenarioError, ShapeError
from elbowsat.feasibility import Feasibility, assess
from elbowsat.plants import Plant, build_plant
from elbowsat.plants.factory import check_realism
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
    "sensor": "table",
    "controller_options": "table",
    "output": "table",
}
_OUTPUT = {"log_every": "integer"}
_TRAJECTORY = {"kind": "string", "q0": "vector", "qf": "vector", "td": "number"}
_PLANT = {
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
}
_SENSOR = {
    "position_resolution": "number",
    "position_noise": "number",
    "velocity_noise": "number",
    "velocity": "string",
    "velocity_cutoff": "number",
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
        robot_name = robot if robot is not None else raw.get("robot", "planar_elbow")
        _check_type("robot", robot_name, "string")
        if not robot_name.strip():
            raise ScenarioError(
                f"scenario key 'robot' is empty: give a registered robot ({format_choices(list(ROBOTS))})"
                " or a URDF path"
            )
        merged = default_scenario(robot_name).data if isinstance(robot_name, str) else {}
        merged = copy.deepcopy(merged)
        # the default scenario's [controller] table is its own (Section 4's gains on the elbow): a
        # scenario that gives none gets the controller's defaults, the same for every robot
        merged["controller_options"] = {}
        for key, value in raw.items():
            if _TOP[key] == "table":
                table = {"trajectory": _TRAJECTORY, "plant": _PLANT, "sensor": _SENSOR, "output": _OUTPUT}.get(key)
                if not isinstance(value, dict):
                    raise ScenarioError(f"scenario key {key!r} must be a table ([{key}])")
                if table is not None:
                    _check_keys(value, table, f"{key}.")
                    for sub, item in value.items():
                        _check_type(f"{key}.{sub}", item, table[sub])
                    merged.setdefault(key, {}).update(value)
                else:
                    merged[key] = dict(value)
            else:
                _check_type(key, value, _TOP[key])
                merged[key] = value
        merged["robot"] = robot_name
        if controller is not None:
            merged["controller"] = controller
        if controller is not None and merged["controller"] in CONTROLLERS:
            # a [controller] table written for another controller (the file's, when --controller
            # replaces it, as in `elbowsat compare`) keeps only the keys this controller takes
            accepted = CONTROLLERS[merged["controller"]].options
            merged["controller_options"] = {k: v for k, v in merged["controller_options"].items() if k in accepted}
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
    def log_every(self) -> int:
        """Record one control sample in ``log_every`` (``[output] log_every``, default 1)."""
        return int(self.data.get("output", {}).get("log_every", 1))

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
        if int(self.duration / self.dt * (1 + 1e-9)) < 2:
            raise ScenarioError(
                f"dt = {self.dt} s fits {int(self.duration / self.dt)} control period in duration = {self.duration} s:"
                " at least 2 are needed; lower dt or raise duration"
            )
        if self.seed < 0:
            raise ScenarioError(f"scenario key 'seed' must be a non-negative integer, got {self.seed}")
        if self.log_every < 1:
            raise ScenarioError(f"scenario key 'output.log_every' must be an integer ≥ 1, got {self.log_every}")
        for key, value in self.data.get("controller_options", {}).items():
            if isinstance(value, list) and not value:
                raise ScenarioError(
                    f"scenario key 'controller.{key}' is an empty list: give a number, or one number per entry"
                )
        kind = self.data["trajectory"]["kind"]
        if kind not in TRAJECTORIES:
            raise ScenarioError(
                f"unknown trajectory.kind {kind!r}: choose one of {format_choices(sorted(TRAJECTORIES))}"
            )
        check_realism(self.data["plant"], self.data.get("sensor", {}), self.dt)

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
        for key in ("q0", "qf"):
            if key in traj:
                _check_in_limits(robot, f"trajectory.{key}", traj[key])
        q0, qf = _default_move(robot.model) if "q0" not in traj or "qf" not in traj else (None, None)
        trajectory = TRAJECTORIES[traj["kind"]](robot.model, traj.get("q0", q0), traj.get("qf", qf), float(traj["td"]))
        spec = {**plant_spec, "disturbance": plant_spec.get("disturbance", default_disturbance(robot.model))}
        plant = build_plant(robot, spec, self.data.get("sensor", {}), seed=self.seed, dt=self.dt)
        try:
            controller = CONTROLLERS[self.controller].from_options(
                robot, dt=self.dt, torque_limit=robot.torque_limit, options=self.data["controller_options"], plant=plant
            )
        except (ValueError, TypeError, IndexError) as exc:
            if isinstance(exc, ElbowsatError):
                raise
            raise ScenarioError(
                f"the [controller] options of {self.controller!r} are invalid ({type(exc).__name__}: {exc}):"
                " give numbers, or one number per joint"
            ) from exc
        return Setup(robot, controller, plant, trajectory)

    def resolved(self, setup: Setup) -> dict[str, Any]:
        """The scenario as plain values with the trajectory's q0 and qf filled in (generic defaults)."""
        data = self.to_dict()
        data["trajectory"]["q0"] = setup.trajectory.q0.tolist()
        data["trajectory"]["qf"] = setup.trajectory.qf.tolist()
        data["plant"]["disturbance"] = setup.plant.disturbance
        return data

    def run(
        self,
        progress: Callable[[int, int], None] | None = None,
        setup: Setup | None = None,
        stop: Callable[[], bool] | None = None,
    ) -> SimulationResult:
        """Simulate the scenario (building it unless ``setup`` is given); the metadata holds the scenario.

        ``stop`` is asked before every sample; when it returns true the run ends, marked
        ``interrupted`` (see :func:`~elbowsat.simulation.simulate`).
        """
        setup = setup if setup is not None else self.build()
        feasibility = self.feasibility(setup)
        for message in feasibility.warnings(setup.robot.joint_names):
            warnings.warn(message, FeasibilityWarning, stacklevel=2)
        meta = {
            "scenario": self.resolved(setup),
            "seed": self.seed,
            "robot": setup.robot.name,
            "urdf_path": str(setup.robot.urdf_path),
            "joint_names": list(setup.robot.joint_names),
            "controller_settings": setup.controller.describe(),
            "versions": versions(),
            "settle_tolerance": self.settle_tolerance,
            "feasibility": feasibility.to_dict(),
            "reference": setup.controller.is_reference,
        }
        regressor = getattr(setup.controller, "regressor", None)
        if isinstance(regressor, Regressor):  # the true parameters, for the estimate's error
            meta["theta_true"] = regressor.parameters(setup.plant.model).tolist()
        return simulate(
            setup.controller,
            setup.plant,
            setup.trajectory,
            self.duration,
            progress=progress,
            meta=meta,
            log_every=self.log_every,
            stop=stop,
        )

    def feasibility(self, setup: Setup) -> Feasibility:
        """What holding q_f and following the path need from the true plant, against ψ ū (before the run)."""
        plant = setup.plant
        capacity = np.asarray(plant.input_scaling) * np.asarray(plant.torque_limit)
        return assess(plant.model, capacity, float(plant.disturbance), setup.trajectory, self.duration, self.dt)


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
            "plant": {"input_scaling": 1.0, "payload": 0.0},  # disturbance: see default_disturbance
            "controller_options": {},
        }
    )


#: Acceleration [rad/s²] that the default disturbance gives the lightest joint: the paper's w̄ = 0.01 N·m on the
#: elbow's forearm (smallest effective inertia 0.051 kg·m²).
DEFAULT_DISTURBANCE_ACCELERATION = 0.2


def default_disturbance(model: pin.Model) -> float:
    """The generic scenario's w̄ in N·m: min(0.01, 0.2 rad/s² × the smallest effective inertia of any joint).

    The paper's 0.01 N·m would accelerate a 10⁻⁵ kg·m² servo joint by 10³ rad/s² every period, which no
    sampled law at 1 kHz can hold still; scaled by the inertia it disturbs every arm as it disturbs the
    elbow. Give ``plant.disturbance`` to set it.
    """
    from elbowsat.controllers.gains import smallest_effective_inertia

    return min(0.01, DEFAULT_DISTURBANCE_ACCELERATION * float(np.min(smallest_effective_inertia(model))))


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
    try:
        text = file.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{file} is not a TOML text file (byte {exc.start} is not UTF-8): give a .toml scenario"
        ) from exc
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario {file}: {exc.strerror or exc}") from exc
    data = _parse_toml(text, str(file))
    return Scenario.from_dict(data, robot=robot, controller=controller)


def _parse_toml(text: str, origin: str) -> dict[str, Any]:
    """Parse TOML; the ``[controller]`` table is returned as ``controller_options``."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{origin} is not valid TOML: {exc}") from exc
    except RecursionError as exc:
        raise ScenarioError(f"{origin} is nested too deeply to be a scenario: flatten its arrays and tables") from exc
    if isinstance(data.get("controller"), dict):
        data["controller_options"] = data.pop("controller")
        if "name" in data["controller_options"]:  # TOML holds the name in the table: `[controller] name = ...`
            data["controller"] = data["controller_options"].pop("name")
    return data


def _default_move(model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    """Generic move: from the middle of each joint's range by up to 0.5 rad, inside both ends.

    A joint bounded within 2π starts at the middle of its range and moves towards the end with more
    room, by 0.5 rad or 80 % of that room, whichever is less. A joint without such bounds (a
    continuous joint, or limits wider than 2π) starts at 0 and moves by +0.5 rad.
    """
    from elbowsat.configurations import configuration_from_unit

    q0 = configuration_from_unit(model, np.full(model.nv, 0.5))
    step = np.full(model.nv, 0.5)
    lower = np.asarray(model.lowerPositionLimit, dtype=float)
    upper = np.asarray(model.upperPositionLimit, dtype=float)
    for j in range(1, model.njoints):
        iq, iv, nq, nv = model.idx_qs[j], model.idx_vs[j], model.nqs[j], model.nvs[j]
        if nq != nv:
            continue
        lo, hi, start = lower[iq : iq + nq], upper[iq : iq + nq], q0[iq : iq + nq]
        bounded = np.isfinite(lo) & np.isfinite(hi) & (hi - lo <= 2 * np.pi + 1e-9)
        room_up, room_down = hi - start, start - lo
        step[iv : iv + nv] = np.where(
            bounded,
            np.where(room_up >= room_down, np.minimum(0.5, 0.8 * room_up), -np.minimum(0.5, 0.8 * room_down)),
            0.5,
        )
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


def _check_in_limits(robot: Robot, key: str, values: list[float]) -> None:
    """Refuse a configuration outside the position limits of a joint with finite limits (nq = nv joints)."""
    model = robot.model
    lower = np.asarray(model.lowerPositionLimit, dtype=float)
    upper = np.asarray(model.upperPositionLimit, dtype=float)
    for i in range(1, model.njoints):
        if model.nqs[i] != 1 or model.nvs[i] != 1:  # continuous and multi-dof joints: no interval
            continue
        k = model.idx_qs[i]
        lo, hi = lower[k], upper[k]
        if not (np.isfinite(lo) and np.isfinite(hi)) or lo >= hi:
            continue
        slack = 1e-9 * max(1.0, hi - lo)
        if not lo - slack <= values[k] <= hi + slack:
            raise ScenarioError(
                f"{key}[{k}] = {values[k]:g} is outside the limits [{lo:g}, {hi:g}] of joint {model.names[i]!r}"
                f" of {robot.name}: move it inside, or widen the URDF's <limit>"
            )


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
    if kind in ("number", "vector", "diagonal") and not np.all(np.isfinite(np.asarray(value, dtype=float))):
        raise ScenarioError(f"scenario key {key!r} must be finite (TOML's inf and nan are refused), got {value!r}")
    if kind == "vector" and not value:
        raise ScenarioError(f"scenario key {key!r} must be a non-empty list of numbers, got []")
