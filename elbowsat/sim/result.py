"""The record of a simulated run, its metrics, and how it is saved and loaded."""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from elbowsat._io import atomic_write, write_json
from elbowsat.exceptions import RunFileError
from elbowsat.models.actuators import at_bound as actuator_at_bound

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

#: Time series of a run, each of shape (steps, ·): name → description.
SERIES = {
    "t": "time of the sample [s]",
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


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """A run: time series (read-only arrays, see :data:`SERIES`) and metadata.

    Attributes:
        series: Arrays by name, first axis the sample index.
        meta: Robot, controller, scenario, torque limit, dt, diverged flag and reason, timing.
    """

    series: dict[str, NDArray[np.float64]]
    meta: dict[str, Any] = field(default_factory=dict)

    def __getattr__(self, name: str) -> NDArray[np.float64]:
        series = self.__dict__.get("series", {})
        if name in series:
            return series[name]
        raise AttributeError(name)

    @property
    def steps(self) -> int:
        """Number of control samples recorded."""
        return int(self.series["t"].shape[0])

    @property
    def diverged(self) -> bool:
        """Whether the run stopped early on a non-finite or runaway state."""
        return bool(self.meta.get("diverged", False))

    @property
    def status(self) -> str:
        """The run's outcome in one word, one of :data:`STATUSES`.

        ``interrupted`` and ``diverged`` come from the run's metadata; a complete run is
        ``settled`` when its final ‖p‖ is at most the scenario's ``settle_tolerance`` (rad,
        default :data:`DEFAULT_SETTLE_TOLERANCE`), else ``not_settled``.
        """
        if self.meta.get("interrupted"):
            return "interrupted"
        if self.diverged:
            return "diverged"
        p = self.series["p"]
        final = float(np.linalg.norm(p[-1])) if p.shape[0] else float("nan")
        return "settled" if final <= self.settle_tolerance else "not_settled"

    @property
    def settle_tolerance(self) -> float:
        """Final ‖p‖ in rad at or below which the run is ``settled``."""
        return float(self.meta.get("settle_tolerance", DEFAULT_SETTLE_TOLERANCE))

    @property
    def torque_limit(self) -> NDArray[np.float64]:
        """Bound ū in N·m, shape (nv,)."""
        return np.asarray(self.meta["torque_limit"], dtype=float)

    def metrics(self) -> dict[str, Any]:
        """Summary figures of the run (the ``metrics.json`` contract).

        Tracking errors are Euclidean norms of p in rad. ``limit_violations`` counts samples in
        which some commanded |u_i| exceeded ū_i; ``saturated_fraction`` is, per joint, the
        fraction of samples with |u_i| at its bound, and ``saturated_time_s`` the time with some
        joint at its bound. ``parameter_error`` is ‖θ̂(T) − θ‖/‖θ‖ against the true plant's
        parameters (payload included) for adaptive controllers, else None. A controller that keeps
        counters (the MPC's solves and failed solves) adds ``controller_statistics``.
        """
        p = self.series["p"]
        u = self.series["u"]
        limit = self.torque_limit
        norms = np.linalg.norm(p, axis=1) if p.size else np.zeros(0)
        finite = norms[np.isfinite(norms)]
        steps = self.steps
        at_bound = actuator_at_bound(u, limit)  # the actuators' test, as the simulator counted it
        dt = float(self.meta.get("dt", 0.0))
        simulated = int(self.meta.get("simulated_steps", steps))  # more than steps with log_every > 1
        if "saturated_samples" in self.meta:  # counted over every sample by the simulator
            counts = np.asarray(self.meta["saturated_samples"], dtype=float)
            fraction = (counts / simulated).tolist() if simulated else []
            saturated_time = float(self.meta["saturated_any_samples"]) * dt
        else:
            fraction = at_bound.mean(axis=0).tolist() if steps else []
            saturated_time = (at_bound.any(axis=1).sum() * dt).item() if steps else 0.0
        metrics = {
            "robot": self.meta.get("robot"),
            "controller": self.meta.get("controller"),
            "steps": steps,
            "duration": float(simulated * dt),
            "rms_tracking_error": float(np.sqrt(np.mean(finite**2))) if finite.size else float("nan"),
            "max_tracking_error": float(finite.max()) if finite.size else float("nan"),
            "final_tracking_error": float(norms[-1]) if steps else float("nan"),
            "max_abs_torque": np.abs(u).max(axis=0).tolist() if steps else [],
            "torque_limit": limit.tolist(),
            "limit_violations": int(self.meta.get("limit_violations", 0)),
            "saturated_fraction": fraction,
            "saturated_time_s": saturated_time,
            "parameter_error": self._parameter_error(),
            "feasibility": self.meta.get("feasibility"),
            "status": self.status,
            "settle_tolerance": self.settle_tolerance,
            "diverged": self.diverged,
            "divergence_reason": self.meta.get("divergence_reason"),
            "diverged_at_s": self.meta.get("diverged_at_s"),
            "wall_time_s": float(self.meta.get("wall_time_s", float("nan"))),
            "compile_time_s": float(self.meta.get("compile_time_s", 0.0)),
            "interrupted": bool(self.meta.get("interrupted", False)),
            "interrupted_at_s": self.meta.get("interrupted_at_s"),
            "log_every": int(self.meta.get("log_every", 1)),
            "outside_range_time_s": float(self.meta.get("outside_range_time_s", 0.0)),
            "range_excess": self.meta.get("range_excess", {}),
        }
        if "controller_statistics" in self.meta:
            metrics["controller_statistics"] = self.meta["controller_statistics"]
        return metrics

    def _parameter_error(self) -> float | None:
        """‖θ̂(T) − θ‖ / ‖θ‖ against the plant's true parameters, where both are known."""
        truth = self.meta.get("theta_true")
        theta = self.series.get("theta_hat")
        if truth is None or theta is None or not theta.size or not self.steps or self.diverged:
            return None
        true = np.asarray(truth, dtype=float)
        return float(np.linalg.norm(theta[-1] - true) / max(float(np.linalg.norm(true)), 1e-12))

    def save(self, directory: str | os.PathLike[str]) -> tuple[Path, Path]:
        """Write ``run.npz`` (series and metadata) and ``metrics.json`` into ``directory``, atomically.

        Returns:
            The paths of the two files.
        """
        out = Path(directory)
        arrays: dict[str, Any] = {"meta": np.array(json.dumps(self.meta)), **self.series}
        run = atomic_write(out / RUN_FILE, lambda handle: np.savez_compressed(handle, **arrays))  # no copy in memory
        metrics = write_json(out / METRICS_FILE, self.metrics())
        return run, metrics


def load_result(path: str | os.PathLike[str]) -> SimulationResult:
    """Load a run saved by :meth:`SimulationResult.save` (a run folder or its ``run.npz``).

    Only plain arrays and the JSON metadata are read; pickled objects are never loaded.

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
    check_meta(meta, str(target))
    for array in series.values():
        array.setflags(write=False)
    return SimulationResult(series=series, meta=meta)


#: Keys of a run's metadata that readers use, and the types they must have (``str`` or None allowed).
_META_TEXT = ("robot", "controller", "urdf_path")


def check_meta(meta: dict[str, Any], where: str) -> None:
    """Validate a run's metadata as input: its scenario with the scenario's own schema, the names it gives.

    A run folder may come from anywhere (copied, edited by hand): what replay and comparisons read from
    it is checked here, so that a bad value is one line, not a traceback.

    Args:
        meta: The metadata (``run.npz``'s ``meta``, or ``comparison.json``).
        where: The file it was read from, for the message.

    Raises:
        RunFileError: Naming the key, its value and the fix.
    """
    from elbowsat.exceptions import ScenarioError
    from elbowsat.sim.scenario import Scenario

    for key in _META_TEXT:
        if meta.get(key) is not None and not isinstance(meta[key], str):
            raise RunFileError(
                f"{where}: metadata key {key!r} must be a string, got {meta[key]!r}; rerun the simulation"
            )
    names = meta.get("joint_names")
    if names is not None and not (isinstance(names, list) and all(isinstance(n, str) for n in names)):
        raise RunFileError(f"{where}: metadata key 'joint_names' must be a list of strings; rerun the simulation")
    scenario = meta.get("scenario")
    if scenario is None:
        return
    if not isinstance(scenario, dict):
        raise RunFileError(f"{where}: metadata key 'scenario' must be a table, got {scenario!r}; rerun the simulation")
    try:
        Scenario.from_dict(scenario)
    except ScenarioError as exc:
        raise RunFileError(f"{where}: its scenario is not valid ({exc}); rerun the simulation") from None
