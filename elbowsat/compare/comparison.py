"""Comparison runs: several controllers on one plant, one noise seed and the same bounds.

A comparison is a sweep along one axis, the controllers (:func:`comparison_sweep`), on the sweep
engine's process pool: each controller runs in a worker process on a copy of the scenario in which
only the controller changes. The scenario's ``[controller]`` table is shared: each controller
takes the keys it knows (Λ, K, Γ, θ̂(0), the regressor and the nominal model are common to
several), so that a structure shared with ``proposed`` keeps the same values.
"""

from __future__ import annotations

import contextlib
import json
import os
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from elbowsat._io import write_json
from elbowsat._validation import format_choices
from elbowsat._version import versions
from elbowsat.controllers import CONTROLLERS
from elbowsat.exceptions import ElbowsatError, OptionError, RunFileError, ScenarioError
from elbowsat.sim.result import METRICS_FILE, SimulationResult, check_scenario, load_result
from elbowsat.sim.scenario import Scenario
from elbowsat.sweep.backends import Live
from elbowsat.sweep.jobs import Job, JobOutcome
from elbowsat.sweep.pool import ProcessPoolBackend
from elbowsat.sweep.spec import SweepSpec

__all__ = [
    "COMPARISON_FILE",
    "OPTIMUM",
    "ComparisonResult",
    "add_optimum_ratios",
    "compare",
    "comparison_sweep",
    "default_controllers",
    "parse_controllers",
    "read_comparison",
    "scenario_label",
]

COMPARISON_FILE = "comparison.json"

#: The controller whose RMS is the scenario's lower bound (the offline optimum on the true plant).
OPTIMUM = "optimal"


@dataclass(frozen=True)
class ComparisonResult:
    """The outcome of :func:`compare`.

    Attributes:
        directory: Folder holding ``comparison.json`` and one run folder per controller.
        rows: One record per controller: its metrics, or ``{"controller", "error"}`` if it failed.
        scenario: The scenario, as plain values.
        label: The scenario's name (a shipped scenario's name or the file's stem), if known.
    """

    directory: Path
    rows: list[dict[str, Any]]
    scenario: dict[str, Any]
    label: str | None = None

    def results(self) -> dict[str, SimulationResult]:
        """The saved runs by controller name (failed controllers are left out)."""
        return {
            row["controller"]: load_result(self.directory / row["controller"])
            for row in self.rows
            if "error" not in row
        }


def default_controllers() -> tuple[list[str], dict[str, str]]:
    """Every registered controller that can run here, and those left out with the reason.

    A controller whose optional extra is missing (``Controller.missing_extra``) is left out of the
    default list; named explicitly, it runs and its row records the one-line error.
    """
    names, left_out = [], {}
    for name, cls in CONTROLLERS.items():
        reason = cls.missing_extra()
        if reason is None:
            names.append(name)
        else:
            left_out[name] = reason
    return names, left_out


def parse_controllers(text: str | None) -> list[str]:
    """Controller names from a comma-separated list; ``None`` means all that can run here.

    Raises:
        ScenarioError: On an empty list or an unknown name (the message lists the valid ones).
    """
    if text is None:
        return default_controllers()[0]
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise ScenarioError(
            f"--controllers is empty: give a comma-separated list of {format_choices(list(CONTROLLERS))}"
        )
    unknown = [name for name in names if name not in CONTROLLERS]
    if unknown:
        raise ScenarioError(f"unknown controller {unknown[0]!r}: choose from {format_choices(list(CONTROLLERS))}")
    return list(dict.fromkeys(names))


def scenario_label(path: str | os.PathLike[str] | None, robot: str | None = None) -> str:
    """The name a comparison's scenario is known by: the file's stem, or the robot's default comparison."""
    from elbowsat.sim.loading import COMPARISON_DEFAULTS

    if path is not None:
        return Path(path).stem
    name = robot or "planar_elbow"
    return COMPARISON_DEFAULTS.get(name, f"{Path(name).stem} (generic default)")


def _row(outcome: JobOutcome, out: Path) -> dict[str, Any]:
    """A controller's row of ``comparison.json``: its run's ``metrics.json``, or its one-line error."""
    name = outcome.row["controller"]
    reference = CONTROLLERS[name].is_reference
    if outcome.error is not None:
        reason = outcome.reason or outcome.error
        return {
            "controller": name,
            "error": reason if outcome.row["status"] == "error" else outcome.error,
            "reference": reference,
        }
    row = json.loads((out / name / METRICS_FILE).read_text(encoding="utf-8"))  # the run as saved
    row["reference"] = reference
    return row


def _warn_once(outcomes: Sequence[JobOutcome], rows: list[dict[str, Any]]) -> None:
    """Say each distinct warning of the runs once, naming the controllers it came from.

    The rows keep their warnings' messages as ``warnings`` (in ``comparison.json``).
    """
    sources: dict[tuple[type[Warning], str], list[str]] = {}
    for outcome, row in zip(outcomes, rows, strict=True):
        messages = list(dict.fromkeys(message for _, message in outcome.warnings))
        if messages:
            row["warnings"] = messages
        for category, message in outcome.warnings:
            names = sources.setdefault((category, message), [])
            if row["controller"] not in names:
                names.append(row["controller"])
    every = len(rows) > 1 and all(len(names) == len(rows) for names in sources.values())
    for (category, message), names in sources.items():
        who = "every controller" if every and len(names) == len(rows) else ", ".join(names)
        warnings.warn(category(f"{who}: {message}"), stacklevel=3)


def _warm_up(jobs: Sequence[Job]) -> None:
    """Compile ``proposed``'s numba kernel once here, so that the workers load it from numba's cache."""
    job = next((job for job in jobs if job.controller == "proposed"), None)
    if job is None:
        return
    with warnings.catch_warnings(), contextlib.suppress(ElbowsatError):  # the worker says them, and its error
        warnings.simplefilter("ignore")
        setup = Scenario.from_dict(job.scenario).build()
        start = setup.trajectory(0.0)
        setup.controller.warm_up(start.q, np.zeros(setup.robot.nv), start.q, start.v, start.a)


def add_optimum_ratios(rows: list[dict[str, Any]]) -> float | None:
    """Add ``rms_ratio_to_optimal`` (RMS / RMS of ``optimal``) to every completed row, in place.

    Nothing is added when ``optimal`` is not among the rows, failed or diverged.

    Returns:
        The optimum's RMS ‖p‖ in rad, or None.
    """
    done = [row for row in rows if "error" not in row and not row.get("diverged")]
    optimum = next((row for row in done if row["controller"] == OPTIMUM), None)
    if optimum is None or not optimum["rms_tracking_error"] > 0:
        return None
    bound = float(optimum["rms_tracking_error"])
    for row in done:
        row["rms_ratio_to_optimal"] = float(row["rms_tracking_error"]) / bound
    return bound


def comparison_sweep(
    scenario: Scenario, controllers: Sequence[str], gains: Mapping[str, Mapping[str, Any]] | None = None
) -> SweepSpec:
    """The comparison as a sweep along one axis, the controllers: one point, the scenario's seed.

    Each controller takes the scenario's ``[controller]`` keys it knows, then its own ``gains``.
    """
    return SweepSpec(
        base=scenario.to_dict(),
        controllers=tuple(controllers),
        seeds=(scenario.seed,),
        grid={},
        random={},
        gains={name: dict(values) for name, values in (gains or {}).items()},
    )


def compare(
    scenario: Scenario,
    controllers: Sequence[str] | None = None,
    out: str | os.PathLike[str] = "comparison",
    *,
    workers: int | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    stop: Callable[[], bool] | None = None,
    label: str | None = None,
    gains: Mapping[str, Mapping[str, Any]] | None = None,
) -> ComparisonResult:
    """Run ``controllers`` on ``scenario`` in parallel and write the comparison into ``out``.

    The comparison is a sweep along the controllers (:func:`comparison_sweep`), run on the
    sweep engine's process pool (:class:`~elbowsat.sweep.pool.ProcessPoolBackend`), live:
    each run reports its progress and stops, saved, on ``stop``.

    Args:
        scenario: The scenario; its ``controller`` key is replaced by each name in turn.
        controllers: Names, each run once (default: all of :data:`~elbowsat.controllers.CONTROLLERS` that can run
            here, see :func:`default_controllers`).
        out: Output folder: ``<controller>/`` (``metrics.json``, ``run.npz``, ``scenario.json``)
            and ``comparison.json``.
        workers: Worker processes, ≥ 1 (default: the number of CPUs, at most one per controller).
        progress: Called as ``progress(controller, step, total)``; ``step = -1`` when it ends.
        stop: Asked about ten times a second; once true, every run ends at its next sample and
            is saved with status ``interrupted``.
        label: The scenario's name, written to ``comparison.json`` as ``scenario_name``.
        gains: Controller → ``[controller]`` keys for that controller only (``--gains FILE``).

    Returns:
        The :class:`ComparisonResult`.

    Raises:
        OptionError: If ``workers`` is not a positive integer.
    """
    names = list(dict.fromkeys(controllers)) if controllers is not None else default_controllers()[0]
    if not names:
        raise ScenarioError("no controller to compare")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise OptionError(f"workers must be a positive integer, got {workers!r}")
    with warnings.catch_warnings():  # each run says its own warnings, once (_warn_once)
        warnings.simplefilter("ignore")
        scenario.build()  # fail early, before any worker, on a bad scenario
    jobs = [job._replace(folder=job.controller) for job in comparison_sweep(scenario, names, gains).jobs()]
    _warm_up(jobs)
    directory = Path(out)
    directory.mkdir(parents=True, exist_ok=True)
    count = max(1, min(workers or os.cpu_count() or 1, len(names)))

    def report(job: Job, step: int, total: int) -> None:
        if progress is not None:
            progress(job.controller, step, total)

    with ProcessPoolBackend(count) as backend:
        done = {o.row["controller"]: o for o in backend.run(jobs, str(directory), Live(report, stop))}
    outcomes = [done[name] for name in names]
    rows = [_row(outcome, directory) for outcome in outcomes]
    _warn_once(outcomes, rows)
    add_optimum_ratios(rows)
    content = {
        "scenario_name": label,
        "scenario": scenario.to_dict(),
        "versions": versions(),
        "controllers": rows,
    }
    write_json(directory / COMPARISON_FILE, content)
    return ComparisonResult(directory=directory, rows=rows, scenario=scenario.to_dict(), label=label)


def read_comparison(folder: str | os.PathLike[str]) -> tuple[dict[str, Any], list[str]]:
    """``comparison.json`` of ``folder`` as input: its content and the runs that succeeded, in order.

    A comparison's runs are its own subfolders: a name such as ``../elsewhere`` is refused, and the
    scenario is validated with the scenario's schema (:func:`~elbowsat.sim.result.check_scenario`).

    Raises:
        RunFileError: If the file cannot be read, is malformed, or names a run outside ``folder``.
    """
    where = Path(folder) / COMPARISON_FILE
    try:
        content = json.loads(where.read_text(encoding="utf-8"))
        names = [row["controller"] for row in content["controllers"] if "error" not in row]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise RunFileError(f"cannot read {where}: {exc}") from exc
    for name in names:  # a run of the comparison is a folder inside it, never ../elsewhere
        if not (isinstance(name, str) and name not in ("", ".", "..") and Path(name).name == name):
            raise RunFileError(
                f"{where} names the run {name!r}, which is not a folder inside {folder}: a comparison's runs are"
                " its own subfolders; rerun `elbowsat compare`"
            )
    check_scenario(content.get("scenario"), str(where))
    return content, names
