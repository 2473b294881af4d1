"""A plant from a scenario's ``[plant]`` and ``[sensor]`` tables, with errors that name the key."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from elbowsat._validation import format_choices
from elbowsat.exceptions import ActuatorError, InvalidGainError, ScenarioError, ShapeError
from elbowsat.models.robots import Robot
from elbowsat.plants.base import DEFAULT_COULOMB_WIDTH, MAX_DELAY, MAX_SUBSTEPS, Plant
from elbowsat.plants.end_stop import check_end_stops
from elbowsat.plants.mujoco import MujocoPlant
from elbowsat.plants.pinocchio import PinocchioPlant
from elbowsat.plants.sensor import VELOCITY_MODES, Sensor, check_cutoff

__all__ = ["ENGINES", "SENSOR_STREAM", "build_plant", "check_realism"]

#: Plant engines by scenario name (``[plant] engine``).
ENGINES: dict[str, type[Plant]] = {"pinocchio": PinocchioPlant, "mujoco": MujocoPlant}

#: Index of the sensor's noise stream among the children of the scenario's seed
#: (``np.random.SeedSequence(seed).spawn``); the disturbance keeps ``default_rng(seed)`` itself.
SENSOR_STREAM = 0


def check_realism(plant: Mapping[str, Any], sensor: Mapping[str, Any], dt: float) -> None:
    """Check the realism keys' values (signs, engine, velocity mode, Nyquist) without a robot.

    Raises:
        ScenarioError: Naming the key, on a negative value, an unknown engine or velocity mode, a
            non-whole delay or a cut-off at or above the Nyquist frequency.
    """
    engine = plant.get("engine", "pinocchio")
    if engine not in ENGINES:
        raise ScenarioError(f"unknown plant.engine {engine!r}: choose one of {format_choices(list(ENGINES))}")
    for key in ("viscous_friction", "coulomb_friction", "armature"):
        values = np.atleast_1d(np.asarray(plant.get(key, 0.0), dtype=float))
        if np.any(values < 0):
            raise ScenarioError(f"plant.{key} must be ≥ 0 on every joint, got {plant[key]}")
    width = plant.get("coulomb_width", DEFAULT_COULOMB_WIDTH)
    if not width > 0:
        raise ScenarioError(f"plant.coulomb_width must be positive (rad/s), got {width}")
    if not 0 <= plant.get("delay", 0) <= MAX_DELAY:
        raise ScenarioError(
            f"plant.delay must be between 0 and {MAX_DELAY} whole control periods, got {plant['delay']}"
        )
    if not 1 <= plant.get("substeps", 1) <= MAX_SUBSTEPS:
        raise ScenarioError(f"plant.substeps must be between 1 and {MAX_SUBSTEPS}, got {plant['substeps']}")
    for key in ("position_resolution", "position_noise", "velocity_noise", "velocity_cutoff"):
        if sensor.get(key, 0.0) < 0:
            raise ScenarioError(f"sensor.{key} must be ≥ 0, got {sensor[key]}")
    mode = sensor.get("velocity", "exact")
    if mode not in VELOCITY_MODES:
        raise ScenarioError(f"unknown sensor.velocity {mode!r}: choose one of {format_choices(VELOCITY_MODES)}")
    try:
        check_cutoff(float(sensor.get("velocity_cutoff", 0.0)), dt)
    except InvalidGainError as exc:
        raise ScenarioError(str(exc)) from exc


def build_plant(robot: Robot, plant: Mapping[str, Any], sensor: Mapping[str, Any], *, seed: int, dt: float) -> Plant:
    """The plant of a scenario: ``[plant]`` keys (engine included) and the ``[sensor]`` table.

    The disturbance draws come from ``np.random.default_rng(seed)``, as they always have; the
    sensor's noise from a child of ``np.random.SeedSequence(seed)``, so that turning noise on
    changes no disturbance draw.

    Raises:
        ScenarioError: On a bad value (naming the key) or a vector of the wrong length.
        ActuatorError: On a bad ``plant.input_scaling``, naming it.
        elbowsat.plants.mujoco.MissingExtraError: For ``engine = "mujoco"`` without MuJoCo.
    """
    check_realism(plant, sensor, dt)
    noise = np.random.default_rng(np.random.SeedSequence(seed).spawn(SENSOR_STREAM + 1)[SENSOR_STREAM])
    sensor_model = Sensor(
        robot.model,
        position_resolution=float(sensor.get("position_resolution", 0.0)),
        position_noise=float(sensor.get("position_noise", 0.0)),
        velocity_noise=float(sensor.get("velocity_noise", 0.0)),
        velocity=str(sensor.get("velocity", "exact")),
        velocity_cutoff=float(sensor.get("velocity_cutoff", 0.0)),
        rng=noise,
    )
    sensor_model.reset(dt)
    for key in ("viscous_friction", "coulomb_friction", "armature"):
        value = plant.get(key)
        if isinstance(value, list) and len(value) != robot.nv:
            raise ScenarioError(
                f"plant.{key} must have {robot.nv} entries for {robot.name} (nv = {robot.nv}), got {len(value)}"
            )
    cls: Callable[..., Plant] = ENGINES[plant.get("engine", "pinocchio")]  # both engines take joint_limits
    joint_limits = str(plant.get("joint_limits", "free"))
    try:
        check_end_stops(joint_limits, dt, int(plant.get("substeps", 1)))
    except InvalidGainError as exc:
        raise ScenarioError(str(exc)) from exc
    try:
        return cls(
            robot,  # its actuators' ū, with the true Ψ of [plant] input_scaling
            input_scaling=plant["input_scaling"],
            disturbance=float(plant["disturbance"]),
            payload=float(plant["payload"]),
            rng=np.random.default_rng(seed),
            substeps=int(plant.get("substeps", 1)),
            viscous_friction=plant.get("viscous_friction", 0.0),
            coulomb_friction=plant.get("coulomb_friction", 0.0),
            coulomb_width=float(plant.get("coulomb_width", DEFAULT_COULOMB_WIDTH)),
            armature=plant.get("armature", 0.0),
            sensor=sensor_model,
            delay=int(plant.get("delay", 0)),
            joint_limits=joint_limits,
        )
    except ShapeError as exc:
        raise ScenarioError(f"plant.{exc}") from exc
    except ActuatorError as exc:  # the one error type of ū and Ψ, naming the scenario's key
        raise ActuatorError(f"plant.{exc}") from None
