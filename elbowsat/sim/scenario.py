"""A scenario: a run described in TOML, validated key by key, then built and simulated.

Every key is optional; the defaults are the paper's Section 4 on the elbow, and a shipped default
scenario for each other registered robot (``elbowsat/scenarios/<robot>.toml``). The default
scenario's ``[controller]`` table (Section 4's gains on the elbow) applies only when that scenario
itself runs (:func:`~elbowsat.sim.loading.load_scenario` without a path); any other scenario without a table gets the
controller's sampling-aware defaults. For any other URDF the default move
(:func:`~elbowsat.trajectories.default_move.default_move`) goes from the middle of the joint ranges
by 0.5 rad per joint in 2 s. The keys and their kinds are in :mod:`elbowsat.sim.schema`; reading
files and shipped scenarios by name is :mod:`elbowsat.sim.loading`.
"""

from __future__ import annotations

import copy
import importlib.resources
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from elbowsat._validation import format_choices
from elbowsat._version import versions
from elbowsat.controllers import CONTROLLERS
from elbowsat.controllers.base import Controller
from elbowsat.controllers.sampling import motion_lambda
from elbowsat.exceptions import ActuatorError, ElbowsatError, FeasibilityWarning, ScenarioError
from elbowsat.models.regressor import Regressor
from elbowsat.models.robots import ROBOTS, Robot, load_robot
from elbowsat.models.urdf_check import MIMIC_CHOICES
from elbowsat.plants import Plant, build_plant
from elbowsat.plants.factory import check_realism
from elbowsat.sim.feasibility import Feasibility, assess, path_demand
from elbowsat.sim.result import DEFAULT_SETTLE_TOLERANCE, SimulationResult
from elbowsat.sim.schema import TABLES, TOP, TRAJECTORY_KINDS, check_keys, check_trajectory_keys, check_type, parse_toml
from elbowsat.sim.simulation import simulate
from elbowsat.trajectories import TRAJECTORIES, FileTrajectory, Trajectory, Waypoints
from elbowsat.trajectories.default_move import default_move
from elbowsat.trajectories.point_to_point import PointToPoint

__all__ = ["DEFAULT_DISTURBANCE_ACCELERATION", "Scenario", "Setup", "default_disturbance", "default_scenario"]


class Setup(NamedTuple):
    """The objects a scenario builds."""

    robot: Robot
    controller: Controller
    plant: Plant
    trajectory: Trajectory


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. Build it with :func:`~elbowsat.sim.loading.load_scenario` or :meth:`from_dict`.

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
        check_keys(raw, TOP, "")
        robot_name = robot if robot is not None else raw.get("robot", "planar_elbow")
        check_type("robot", robot_name, "string")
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
            if TOP[key] == "table":
                table = TABLES.get(key)
                if not isinstance(value, dict):
                    raise ScenarioError(f"scenario key {key!r} must be a table ([{key}])")
                if table is not None:
                    check_keys(value, table, f"{key}.")
                    for sub, item in value.items():
                        check_type(f"{key}.{sub}", item, table[sub])
                    default_kind = merged.get(key, {}).get("kind", "cubic")
                    if key == "trajectory" and TRAJECTORY_KINDS.get(value.get("kind", default_kind)) != (
                        TRAJECTORY_KINDS.get(default_kind)
                    ):  # another family of motion: the default's q0, qf, td do not carry over
                        merged[key] = {}
                    merged.setdefault(key, {}).update(value)
                else:
                    merged[key] = dict(value)
            else:
                check_type(key, value, TOP[key])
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
        check_trajectory_keys(self.data["trajectory"])
        mimic = self.data.get("mimic_joints", "lock")
        if mimic not in MIMIC_CHOICES:
            raise ScenarioError(
                f"scenario key 'mimic_joints' must be one of {format_choices(MIMIC_CHOICES)}, got {mimic!r}"
            )
        check_realism(self.data["plant"], self.data.get("sensor", {}), self.dt)

    def to_dict(self) -> dict[str, Any]:
        """The scenario as plain values (for JSON), with ``[controller]`` as ``controller_options``."""
        return copy.deepcopy(self.data)

    def build(self) -> Setup:
        """Load the robot and build the controller, the plant and the trajectory.

        Raises:
            ScenarioError: When a vector's length does not match the robot.
            ActuatorError: When ``plant.torque_limit`` or ``plant.input_scaling`` is invalid (named so).
            elbowsat.ElbowsatError: From the robot, the controller or its gains.
        """
        try:
            robot = load_robot(
                self.robot,
                torque_limit=self.data["plant"].get("torque_limit"),
                locked_joints=self.data.get("locked_joints"),
                tip_frame=self.data.get("tip_frame"),
                mimic=self.data.get("mimic_joints", "lock"),
            )
        except ActuatorError as exc:  # the override of ū, validated once by Actuators: name the scenario key
            raise ActuatorError(f"plant.{exc}") from None
        traj = self.data["trajectory"]
        for key in ("q0", "qf"):
            if key in traj and len(traj[key]) != robot.nq:
                raise ScenarioError(
                    f"trajectory.{key} must have {robot.nq} entries for {robot.name} (nq = {robot.nq}),"
                    f" got {len(traj[key])}"
                )
        plant_spec = self.data["plant"]
        for key in ("q0", "qf"):
            if key in traj:
                _check_in_limits(robot, f"trajectory.{key}", traj[key])
        trajectory: Trajectory
        if traj["kind"] == "waypoints":
            trajectory = Waypoints(robot.model, traj["times"], traj["points"], where="trajectory")
        elif traj["kind"] == "file":
            trajectory = FileTrajectory(robot.model, traj["path"])
        else:
            q0, qf = default_move(robot.model) if "q0" not in traj or "qf" not in traj else (None, None)
            trajectory = TRAJECTORIES[traj["kind"]](
                robot.model, traj.get("q0", q0), traj.get("qf", qf), float(traj["td"])
            )
        spec = {**plant_spec, "disturbance": plant_spec.get("disturbance", default_disturbance(robot.model))}
        plant = build_plant(robot, spec, self.data.get("sensor", {}), seed=self.seed, dt=self.dt)
        options = dict(self.data["controller_options"])
        kind = CONTROLLERS[self.controller]
        if "Lambda" in kind.options and "Lambda" not in options:  # the sampling-aware rule's Λ, from the move
            demand = path_demand(robot.model, robot.actuators.limit, trajectory, self.duration, self.dt)
            options["Lambda"] = motion_lambda(demand, self.dt)
        try:
            controller = kind.from_options(
                robot, dt=self.dt, torque_limit=robot.actuators, options=options, plant=plant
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
        if isinstance(setup.trajectory, PointToPoint):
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
        ``interrupted`` (see :func:`~elbowsat.sim.simulation.simulate`).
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
        """What holding q_f and following the path need from the true plant, against ψ ū (before the run).

        The true plant's payload, armature and friction count; the controllers know none of them.
        """
        plant = setup.plant
        return assess(
            plant.model,
            plant.actuators.capacity,
            float(plant.disturbance),
            setup.trajectory,
            self.duration,
            self.dt,
            armature=plant.armature,
            friction=plant.friction if plant.has_friction else None,
        )


def default_scenario(robot: str) -> Scenario:
    """The default scenario of ``robot``: shipped for registered robots, generic otherwise."""
    name = Path(robot).stem if robot not in ROBOTS else robot
    shipped = importlib.resources.files("elbowsat") / "scenarios" / f"{name}.toml"
    if robot in ROBOTS and shipped.is_file():
        data = parse_toml(shipped.read_text(encoding="utf-8"), str(shipped))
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


#####


#: Acceleration [rad/s²] that the default disturbance gives the lightest joint: the paper's w̄ = 0.01 N·m on the
#: elbow's forearm (smallest effective inertia 0.051 kg·m²).
DEFAULT_DISTURBANCE_ACCELERATION = 0.2


def default_disturbance(model: pin.Model) -> float:
    """The generic scenario's w̄ in N·m: min(0.01, 0.2 rad/s² × the smallest effective inertia of any joint).

    The paper's 0.01 N·m would accelerate a 10⁻⁵ kg·m² servo joint by 10³ rad/s² every period, which no
    sampled law at 1 kHz can hold still; scaled by the inertia it disturbs every arm as it disturbs the
    elbow. Give ``plant.disturbance`` to set it.
    """
    from elbowsat.models.effective_inertia import smallest_effective_inertia

    return min(0.01, DEFAULT_DISTURBANCE_ACCELERATION * float(np.min(smallest_effective_inertia(model))))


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
