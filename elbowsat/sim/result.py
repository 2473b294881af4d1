"""The record of a simulated run, its metrics, and how it is saved and loaded."""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from elbowsat._io import atomic_write, write_json
from elbowsat.exceptions import RunFileError
from elbowsat.models.actuators import at_bound as actuator_at_bound
from elbowsat.sim.run_info import RunInfo, read_only

__all__ = [
    "DEFAULT_SETTLE_TOLERANCE",
    "METRICS_FILE",
    "RUN_FILE",
    "SERIES",
    "STATUSES",
    "SimulationResult",
    "load_result",
]

RUN_FILE = "run.npz"
METRICS_FILE = "metrics.json"

#: Final ‖p‖ in rad at or below which a run is ``settled`` (the scenario key ``settle_tolerance``).
DEFAULT_SETTLE_TOLERANCE = 0.01

#: A run's outcome in one word (``metrics.json: status``), with what each means.
STATUSES = {
    "settled": "final ‖p‖ ≤ settle_tolerance",
    "not_settled": "ran to the end with final ‖p‖ > settle_tolerance",
    "diverged": "stopped early on a non-finite or runaway state",
    "interrupted": "stopped by SIGINT or SIGTERM; the samples done so far are saved",
}

#: Time series of a run, first axis the sample index: name → description (each is an attribute of
#: :class:`SimulationResult`; the order is that of ``run.npz``).
SERIES = {
    "t": "time of the sample [s], (steps,)",
    "q": "configuration, (steps, nq)",
    "v": "velocity [rad/s], (steps, nv)",
    "q_meas": "configuration the controller read from the sensor, (steps, nq)",
    "v_meas": "velocity the controller read from the sensor [rad/s], (steps, nv)",
    "q_d": "desired configuration, (steps, nq)",
    "v_d": "desired velocity [rad/s], (steps, nv)",
    "a_d": "desired acceleration [rad/s²], (steps, nv)",
    "p": "tracking error p = q ⊖ q_d of (4) [rad], (steps, nv)",
    "r": "filtered error r = ṗ + Λp of (5) [rad/s], (steps, nv)",
    "u": "torque applied, bounded by (15) [N·m], (steps, nv)",
    "v_cmd": "required control v before saturation [N·m], (steps, nv)",
    "delta": "deficit δ = u − v of (17) [N·m], (steps, nv)",
    "eta": "auxiliary state η of (16) [rad/s], (steps, nv)",
    "theta_hat": "parameter estimate θ̂, (steps, ℓ)",
    "zeta_hat": "robust estimate ζ̂ of (28), (steps,)",
    "Phi": "Φ of (24), (steps,)",
    "w": "disturbance drawn [N·m], (steps, nv)",
}

#: The series with one value per sample (shape (steps,)); the others have a column per coordinate.
_FLAT_SERIES = frozenset({"t", "zeta_hat", "Phi"})


# --- the run -------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """A run: its time series as named read-only float64 arrays, and its metadata :attr:`info`.

    Every series has one row per recorded sample (``steps`` rows, :attr:`steps`; one control
    sample in ``info.log_every``); nq is the configuration size, nv the velocity size (nq ≠ nv
    with a continuous or free joint) and ℓ the number of estimated parameters. Row k holds the
    state at t_k, the controller's output for it, and the η, θ̂, ζ̂ that the output used. The
    names, in the order of ``run.npz``, are those of :data:`SERIES`. The fields cannot be
    reassigned, and the arrays are read-only (a writable array given to the constructor is held
    through a read-only view; one of another dtype is converted to float64).

    Attributes:
        t: Time of the sample in s, shape (steps,).
        q: Configuration, shape (steps, nq): rad (m for a prismatic joint; cos, sin for a continuous one).
        v: Velocity in rad/s, shape (steps, nv).
        q_meas: Configuration the controller read from the sensor, shape (steps, nq) (``q`` with the ideal sensor).
        v_meas: Velocity the controller read from the sensor in rad/s, shape (steps, nv).
        q_d: Desired configuration, shape (steps, nq).
        v_d: Desired velocity in rad/s, shape (steps, nv).
        a_d: Desired acceleration in rad/s², shape (steps, nv).
        p: Tracking error p = q ⊖ q_d of (4) in rad, shape (steps, nv).
        r: Filtered error r = ṗ + Λp of (5) in rad/s, shape (steps, nv).
        u: Torque applied, bounded by (15), in N·m, shape (steps, nv).
        v_cmd: Required control v before saturation in N·m, shape (steps, nv).
        delta: Deficit δ = u − v of (17) in N·m, shape (steps, nv).
        eta: Auxiliary state η of (16) in rad/s, shape (steps, nv).
        theta_hat: Parameter estimate θ̂ in SI units (kg, kg·m, kg·m²), shape (steps, ℓ); ℓ = 0 for
            the controllers that estimate nothing.
        zeta_hat: Robust estimate ζ̂ of (28), shape (steps,).
        Phi: Φ of (24), shape (steps,).
        w: Disturbance drawn in N·m, shape (steps, nv).
        info: The run's metadata (:class:`RunInfo`).
        extra_series: Arrays of a ``run.npz`` that are no series of :data:`SERIES` (a newer file's),
            read-only in their own dtype, kept to be written back.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    v: NDArray[np.float64]
    q_meas: NDArray[np.float64]
    v_meas: NDArray[np.float64]
    q_d: NDArray[np.float64]
    v_d: NDArray[np.float64]
    a_d: NDArray[np.float64]
    p: NDArray[np.float64]
    r: NDArray[np.float64]
    u: NDArray[np.float64]
    v_cmd: NDArray[np.float64]
    delta: NDArray[np.float64]
    eta: NDArray[np.float64]
    theta_hat: NDArray[np.float64]
    zeta_hat: NDArray[np.float64]
    Phi: NDArray[np.float64]
    w: NDArray[np.float64]
    info: RunInfo = field(default_factory=RunInfo)
    extra_series: Mapping[str, NDArray[Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in SERIES:
            object.__setattr__(self, name, read_only(getattr(self, name)))
        clash = set(self.extra_series) & set(SERIES)
        if clash or "meta" in self.extra_series:
            raise ValueError(f"extra_series holds names of series or 'meta': {sorted(clash)}")
        extra = {name: np.asarray(array).view() for name, array in self.extra_series.items()}  # their own dtype
        for array in extra.values():
            array.setflags(write=False)
        object.__setattr__(self, "extra_series", extra)

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, ArrayLike], info: RunInfo | None = None) -> SimulationResult:
        """A result from its series by name (``t`` at least), as ``run.npz`` holds them.

        A name that is no series of :data:`SERIES` goes to :attr:`extra_series`. A series that
        ``arrays`` lacks (a file from before it was recorded, a hand-made run) is filled with
        ``steps`` rows and no column, or NaN for the one-value series ``zeta_hat`` and ``Phi``.
        """
        steps = len(np.asarray(arrays["t"]))
        filled: dict[str, NDArray[np.float64]] = {}
        for name in SERIES:
            if name in arrays:
                filled[name] = read_only(arrays[name])
            else:
                filled[name] = np.full(steps, np.nan) if name in _FLAT_SERIES else np.zeros((steps, 0))
        extra = {name: np.asarray(array) for name, array in arrays.items() if name not in SERIES}
        return cls(**filled, info=info if info is not None else RunInfo(), extra_series=extra)

    def arrays(self) -> dict[str, NDArray[Any]]:
        """Every series by name, in the order of :data:`SERIES`, then :attr:`extra_series` (as in ``run.npz``)."""
        return {**{name: getattr(self, name) for name in SERIES}, **self.extra_series}

    @property
    def steps(self) -> int:
        """Number of control samples recorded."""
        return int(self.t.shape[0])

    @property
    def diverged(self) -> bool:
        """Whether the run stopped early on a non-finite or runaway state (``info.diverged``)."""
        return self.info.diverged

    @property
    def status(self) -> str:
        """The run's outcome in one word, one of :data:`STATUSES`.

        ``interrupted`` and ``diverged`` come from the run's metadata; a complete run is
        ``settled`` when its final ‖p‖ is at most the scenario's ``settle_tolerance`` (rad,
        default :data:`DEFAULT_SETTLE_TOLERANCE`), else ``not_settled``.
        """
        if self.info.interrupted:
            return "interrupted"
        if self.diverged:
            return "diverged"
        p = self.p
        final = float(np.linalg.norm(p[-1])) if p.shape[0] else float("nan")
        return "settled" if final <= self.settle_tolerance else "not_settled"

    @property
    def settle_tolerance(self) -> float:
        """Final ‖p‖ in rad at or below which the run is ``settled`` (``info.settle_tolerance`` or the default)."""
        tolerance = self.info.settle_tolerance
        return float(DEFAULT_SETTLE_TOLERANCE if tolerance is None else tolerance)

    @property
    def torque_limit(self) -> NDArray[np.float64]:
        """Bound ū in N·m, shape (nv,) (``info.torque_limit``)."""
        return self.info.torque_limit

    def metrics(self) -> dict[str, Any]:
        """Summary figures of the run (the ``metrics.json`` contract).

        Tracking errors are Euclidean norms of p in rad. ``limit_violations`` counts samples in
        which some commanded |u_i| exceeded ū_i; ``saturated_fraction`` is, per joint, the
        fraction of samples with |u_i| at its bound, and ``saturated_time_s`` the time with some
        joint at its bound. ``parameter_error`` is ‖θ̂(T) − θ‖/‖θ‖ against the true plant's
        parameters (payload included) for adaptive controllers, else None. A controller that keeps
        counters (the MPC's solves and failed solves) adds ``controller_statistics``.
        """
        info = self.info
        p = self.p
        u = self.u
        limit = self.torque_limit
        norms = np.linalg.norm(p, axis=1) if p.size else np.zeros(0)
        finite = norms[np.isfinite(norms)]
        steps = self.steps
        at_bound = actuator_at_bound(u, limit)  # the actuators' test, as the simulator counted it
        dt = float(info.dt)
        simulated = steps if info.simulated_steps is None else int(info.simulated_steps)  # > steps with log_every > 1
        if info.saturated_samples is not None:  # counted over every sample by the simulator
            counts = np.asarray(info.saturated_samples, dtype=float)
            fraction = (counts / simulated).tolist() if simulated else []
            saturated_time = float(info.saturated_any_samples or 0) * dt
        else:
            fraction = at_bound.mean(axis=0).tolist() if steps else []
            saturated_time = (at_bound.any(axis=1).sum() * dt).item() if steps else 0.0
        metrics = {
            "robot": info.robot,
            "controller": info.controller,
            "steps": steps,
            "duration": float(simulated * dt),
            "rms_tracking_error": float(np.sqrt(np.mean(finite**2))) if finite.size else float("nan"),
            "max_tracking_error": float(finite.max()) if finite.size else float("nan"),
            "final_tracking_error": float(norms[-1]) if steps else float("nan"),
            "max_abs_torque": np.abs(u).max(axis=0).tolist() if steps else [],
            "torque_limit": limit.tolist(),
            "limit_violations": int(info.limit_violations),
            "saturated_fraction": fraction,
            "saturated_time_s": saturated_time,
            "parameter_error": self._parameter_error(),
            "feasibility": info.feasibility,
            "status": self.status,
            "settle_tolerance": self.settle_tolerance,
            "diverged": self.diverged,
            "divergence_reason": info.divergence_reason,
            "diverged_at_s": info.diverged_at_s,
            "wall_time_s": float(info.wall_time_s),
            "compile_time_s": float(info.compile_time_s),
            "interrupted": bool(info.interrupted),
            "interrupted_at_s": info.interrupted_at_s,
            "log_every": int(info.log_every),
            "outside_range_time_s": float(info.outside_range_time_s),
            "range_excess": info.range_excess,
        }
        if info.controller_statistics is not None:
            metrics["controller_statistics"] = info.controller_statistics
        return metrics

    def _parameter_error(self) -> float | None:
        """‖θ̂(T) − θ‖ / ‖θ‖ against the plant's true parameters, where both are known."""
        true = self.info.theta_true
        theta = self.theta_hat
        if true is None or not theta.size or not self.steps or self.diverged:
            return None
        return float(np.linalg.norm(theta[-1] - true) / max(float(np.linalg.norm(true)), 1e-12))

    def save(self, directory: str | os.PathLike[str]) -> tuple[Path, Path]:
        """Write ``run.npz`` (series and metadata) and ``metrics.json`` into ``directory``, atomically.

        ``run.npz`` holds ``meta``, the JSON of :meth:`RunInfo.to_dict`, then :meth:`arrays`.

        Returns:
            The paths of the two files.
        """
        out = Path(directory)
        arrays: dict[str, Any] = {"meta": np.array(json.dumps(self.info.to_dict())), **self.arrays()}
        run = atomic_write(out / RUN_FILE, lambda handle: np.savez_compressed(handle, **arrays))  # no copy in memory
        metrics = write_json(out / METRICS_FILE, self.metrics())
        return run, metrics


def load_result(path: str | os.PathLike[str]) -> SimulationResult:
    """Load a run saved by :meth:`SimulationResult.save` (a run folder or its ``run.npz``).

    Only plain arrays and the JSON metadata are read; pickled objects are never loaded. Files
    written by earlier versions load too: a series they lack is filled as
    :meth:`SimulationResult.from_arrays` says, a metadata key they lack takes its default, and a
    key or an array this version does not know is kept (:attr:`RunInfo.extra`,
    :attr:`SimulationResult.extra_series`).

    Raises:
        RunFileError: If there is no ``run.npz``, or it is truncated, corrupt or not a run.
    """
    target = Path(path)
    if target.is_dir():
        target = target / RUN_FILE
    if not target.is_file():
        raise RunFileError(f"no run found at {path}: give a run folder of elbowsat simulate (with {RUN_FILE})")
    try:
        with np.load(target, allow_pickle=False) as archive:
            if not isinstance(archive, np.lib.npyio.NpzFile):
                raise RunFileError(f"{target} is not a run archive (a .npz file): rerun the simulation")
            meta = json.loads(str(archive["meta"]))
            series = {name: archive[name] for name in archive.files if name != "meta"}
    except RunFileError:
        raise
    except PermissionError as exc:
        raise RunFileError(f"cannot read {target}: {exc.strerror}") from exc
    except zipfile.BadZipFile as exc:
        raise RunFileError(f"{target} is truncated or not a zip archive ({exc}): rerun the simulation") from exc
    except EOFError as exc:
        raise RunFileError(f"{target} is empty or truncated: rerun the simulation") from exc
    except (OSError, KeyError, ValueError, zlib.error, RecursionError, UnicodeDecodeError) as exc:
        raise RunFileError(
            f"{target} is corrupt ({type(exc).__name__}): it cannot be read as an elbowsat run; rerun the simulation"
        ) from exc
    lengths = {array.shape[0] if array.ndim else -1 for array in series.values()}
    if not isinstance(meta, dict) or "t" not in series or len(lengths) != 1 or -1 in lengths:
        raise RunFileError(f"{target} is corrupt: its series are missing or of unequal lengths; rerun the simulation")
    info = RunInfo.from_dict(meta, str(target))  # every key typed, one line for a bad one
    check_scenario(info.scenario, str(target))
    try:
        return SimulationResult.from_arrays(series, info)
    except (ValueError, TypeError) as exc:  # an array of text, for instance
        raise RunFileError(
            f"{target} is corrupt ({exc}): its series are not arrays of numbers; rerun the simulation"
        ) from exc


def check_scenario(scenario: Any, where: str) -> None:
    """Validate the scenario a run or a comparison was read with, by the scenario's own schema.

    A run folder may come from anywhere (copied, edited by hand): the scenario that replay and
    comparisons read from it is checked here, so that a bad value is one line, not a traceback. The
    other metadata keys are typed by :meth:`RunInfo.from_dict <elbowsat.sim.run_info.RunInfo.from_dict>`.

    Args:
        scenario: The ``scenario`` of a run's metadata or of ``comparison.json`` (None: nothing to check).
        where: The file it was read from, for the message.

    Raises:
        RunFileError: Naming the key, its value and the fix.
    """
    from elbowsat.exceptions import ScenarioError
    from elbowsat.sim.scenario import Scenario

    if scenario is None:
        return
    if not isinstance(scenario, dict):
        raise RunFileError(f"{where}: metadata key 'scenario' must be a table, got {scenario!r}; rerun the simulation")
    try:
        Scenario.from_dict(scenario)
    except ScenarioError as exc:
        raise RunFileError(f"{where}: its scenario is not valid ({exc}); rerun the simulation") from None
