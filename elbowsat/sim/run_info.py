"""The metadata of a simulated run, typed: :class:`RunInfo`, one documented field per key.

:func:`~elbowsat.sim.simulation.simulate` builds it (:meth:`RunInfo.from_dict`), a
:class:`~elbowsat.sim.result.SimulationResult` carries it as ``info``, and ``run.npz`` stores it as
the JSON of :meth:`RunInfo.to_dict`, key for key as before the record existed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from elbowsat.exceptions import RunFileError

__all__ = ["RunInfo", "read_only"]


def read_only(array: ArrayLike) -> NDArray[np.float64]:
    """``array`` as float64 (no copy when it is already), through a read-only view when it is writable."""
    out = np.asarray(array, dtype=np.float64)
    if out.flags.writeable:
        out = out.view()
        out.setflags(write=False)
    return out


# --- metadata ------------------------------------------------------------------------------------

#: How each key of a run's metadata is checked and converted when it is read (:meth:`RunInfo.from_dict`).
_KINDS = {
    "robot": "text",
    "controller": "text",
    "dt": "number",
    "torque_limit": "numbers",
    "plant": "table",
    "limit_violations": "integer",
    "diverged": "flag",
    "divergence_reason": "text",
    "diverged_at_s": "number",
    "wall_time_s": "number",
    "compile_time_s": "number",
    "real_time_factor": "number",
    "log_every": "integer",
    "simulated_steps": "integer",
    "planned_steps": "integer",
    "saturated_samples": "integers",
    "saturated_any_samples": "integer",
    "interrupted": "flag",
    "interrupted_at_step": "integer",
    "interrupted_at_s": "number",
    "outside_range_samples": "integer",
    "range_excess": "table",
    "outside_range_time_s": "number",
    "controller_statistics": "table",
    "scenario": "table",
    "seed": "integer",
    "urdf_path": "text",
    "joint_names": "names",
    "controller_settings": "table",
    "versions": "table",
    "settle_tolerance": "number",
    "feasibility": "table",
    "reference": "flag",
    "theta_true": "numbers",
    "signal": "text",
}

#: Keys that :func:`~elbowsat.sim.simulation.simulate` writes even when they are null; any other
#: field that is None is left out of :meth:`RunInfo.to_dict` (the key is absent, as it was).
_WRITTEN_WHEN_NONE = frozenset(
    {"robot", "divergence_reason", "diverged_at_s", "interrupted_at_step", "interrupted_at_s"}
)

_WHAT = {
    "text": "a string",
    "number": "a number",
    "numbers": "a list of numbers",
    "integer": "an integer",
    "integers": "a list of integers",
    "flag": "true or false",
    "table": "a table",
    "names": "a list of strings",
}


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _is_integer(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


_CHECKS = {
    "text": lambda value: isinstance(value, str),
    "number": _is_number,
    "numbers": lambda value: isinstance(value, list) and all(_is_number(x) for x in value),
    "integer": _is_integer,
    "integers": lambda value: isinstance(value, list) and all(_is_integer(x) for x in value),
    "flag": lambda value: isinstance(value, bool),
    "table": lambda value: isinstance(value, dict),
    "names": lambda value: isinstance(value, list) and all(isinstance(x, str) for x in value),
}


def _convert(kind: str, value: Any) -> Any:
    """A checked JSON value as the field holds it."""
    if kind == "number":
        return float(value)
    if kind == "numbers":
        return read_only(np.array(value, dtype=np.float64).reshape(-1))
    if kind == "integers":
        return tuple(int(x) for x in value)
    if kind == "names":
        return tuple(value)
    return value


def _plain(value: Any) -> Any:
    """A field's value as JSON holds it (the inverse of :func:`_convert`)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    return value


def _no_limit() -> NDArray[np.float64]:
    return read_only(np.zeros(0))


@dataclass(frozen=True, eq=False)
class RunInfo:
    """A run's metadata: what was run, how it ended, how long it took (``run.npz``'s ``meta``).

    :func:`~elbowsat.sim.simulation.simulate` fills the fields from ``robot`` to
    ``controller_statistics``; :meth:`Scenario.run <elbowsat.sim.scenario.Scenario.run>` adds those
    from ``scenario`` to ``theta_true``; ``elbowsat simulate`` adds ``signal`` to an interrupted
    run. A field that is None was not recorded (its key is absent from the file), except the five
    that ``simulate`` writes as null (``robot``, ``divergence_reason``, ``diverged_at_s``,
    ``interrupted_at_step``, ``interrupted_at_s``). :meth:`to_dict` and :meth:`from_dict` convert
    to and from the JSON mapping stored in ``run.npz``, key for key and in the same order.

    Attributes:
        robot: Registered robot name or URDF path (None when the plant's robot has no name).
        controller: Controller name (``proposed``, ``literal``, …).
        dt: Control period in s.
        torque_limit: Bound ū in N·m, shape (nv,), read-only.
        plant: The true plant as plain values: engine, friction, armature, delay, sensor (``Plant.describe``).
        limit_violations: Samples in which some commanded |u_i| exceeded ū_i, counted over every sample.
        diverged: Whether the run stopped early on a non-finite or runaway state.
        divergence_reason: Why it diverged, in words; None if it did not.
        diverged_at_s: Time of the divergence in s; None if it did not diverge.
        wall_time_s: Wall time of the loop in s (NaN when not recorded).
        compile_time_s: Time in s spent compiling the controller's kernel, off the run's clock.
        real_time_factor: Simulated time over ``wall_time_s`` (NaN when not recorded).
        log_every: One sample in ``log_every`` is recorded.
        simulated_steps: Control samples simulated (``steps`` × ``log_every`` or so); None: the recorded ones.
        planned_steps: Control samples the run was to simulate.
        saturated_samples: Per joint, samples with |u_i| at its bound, counted over every sample;
            None when not recorded (the metrics then count the recorded samples).
        saturated_any_samples: Samples with some joint at its bound, counted over every sample.
        interrupted: Whether SIGINT or SIGTERM stopped the run (the samples done are kept).
        interrupted_at_step: Samples done when it was interrupted; None if it was not.
        interrupted_at_s: Time in s when it was interrupted; None if it was not.
        outside_range_samples: Recorded samples with some joint past its URDF range.
        range_excess: For each joint that left its range: ``past_by`` (rad or m), ``lower``, ``upper``.
        outside_range_time_s: Time in s with some joint past its URDF range.
        controller_statistics: A controller's counters (the MPC's solves and failed solves), if it keeps some.
        scenario: The scenario as plain values, q0 and qf filled in (``scenario.json``).
        seed: The scenario's seed.
        urdf_path: Path of the URDF simulated.
        joint_names: Names of the nv joints, in order.
        controller_settings: The controller's settings: gains, regressor, ``parameter_names``.
        versions: Versions of elbowsat, Pinocchio and NumPy.
        settle_tolerance: Final ‖p‖ in rad at or below which the run is ``settled``; None: the
            default :data:`DEFAULT_SETTLE_TOLERANCE` (see :attr:`SimulationResult.settle_tolerance`).
        feasibility: What holding q_f and following the path need against ψ ū (``Feasibility.to_dict``).
        reference: True for the oracle (a reference, not a controller that could run).
        theta_true: The true plant's base parameters θ (payload included), shape (ℓ,), for adaptive
            controllers; read-only.
        signal: ``"SIGINT"`` or ``"SIGTERM"`` when a signal interrupted the run.
        extra: Every other key, as read (keys of newer files, or given as ``simulate(meta=...)``).
            They are written back after the others.
    """

    robot: str | None = None
    controller: str | None = None
    dt: float = 0.0
    torque_limit: NDArray[np.float64] = field(default_factory=_no_limit)
    plant: Mapping[str, Any] | None = None
    limit_violations: int = 0
    diverged: bool = False
    divergence_reason: str | None = None
    diverged_at_s: float | None = None
    wall_time_s: float = math.nan
    compile_time_s: float = 0.0
    real_time_factor: float = math.nan
    log_every: int = 1
    simulated_steps: int | None = None
    planned_steps: int | None = None
    saturated_samples: tuple[int, ...] | None = None
    saturated_any_samples: int | None = None
    interrupted: bool = False
    interrupted_at_step: int | None = None
    interrupted_at_s: float | None = None
    outside_range_samples: int = 0
    range_excess: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    outside_range_time_s: float = 0.0
    controller_statistics: Mapping[str, Any] | None = None
    scenario: Mapping[str, Any] | None = None
    seed: int | None = None
    urdf_path: str | None = None
    joint_names: tuple[str, ...] | None = None
    controller_settings: Mapping[str, Any] | None = None
    versions: Mapping[str, str] | None = None
    settle_tolerance: float | None = None
    feasibility: Mapping[str, Any] | None = None
    reference: bool | None = None
    theta_true: NDArray[np.float64] | None = None
    signal: str | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "torque_limit", read_only(np.reshape(self.torque_limit, -1)))
        if self.theta_true is not None:
            object.__setattr__(self, "theta_true", read_only(np.reshape(self.theta_true, -1)))
        for name in ("saturated_samples", "joint_names"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, tuple):
                object.__setattr__(self, name, tuple(value))
        clash = set(self.extra) & set(_KINDS)
        if clash:
            raise ValueError(f"extra holds keys that are fields of RunInfo: {sorted(clash)}")

    def to_dict(self) -> dict[str, Any]:
        """The metadata as plain JSON values, in the order of the fields, then :attr:`extra`.

        This is what ``run.npz`` stores as ``meta``; :meth:`from_dict` reads it back.
        """
        data: dict[str, Any] = {}
        for item in fields(self):
            if item.name == "extra":
                continue
            value = getattr(self, item.name)
            if value is not None or item.name in _WRITTEN_WHEN_NONE:
                data[item.name] = _plain(value)
        data.update(self.extra)
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "the run's metadata") -> RunInfo:
        """The metadata of a run from its JSON mapping (``run.npz``'s ``meta``), each key checked.

        A key that is no field lands in :attr:`extra`. A null counts as absent (the default),
        except for the fields that may hold None.

        Args:
            data: The mapping, as :meth:`to_dict` writes it (or as files before this class did).
            where: The file it was read from, for the message.

        Raises:
            RunFileError: If a key has a value of the wrong type, naming the key and the value.
        """
        known: dict[str, Any] = {}
        extra: dict[str, Any] = {}
        for key, value in data.items():
            kind = _KINDS.get(key)
            if kind is None:
                extra[key] = value
            elif value is None and key in _OPTIONAL:
                known[key] = None
            elif _CHECKS[kind](value):
                known[key] = _convert(kind, value)
            else:
                raise RunFileError(
                    f"{where}: metadata key {key!r} must be {_WHAT[kind]}, got {value!r}; rerun the simulation"
                )
        return cls(**known, extra=extra)


#: The fields that may be None (not recorded, or null as ``simulate`` writes it).
_OPTIONAL = frozenset(item.name for item in fields(RunInfo) if item.default is None)
