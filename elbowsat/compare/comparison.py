"""Comparison runs: several controllers on one plant, one noise seed and the same bounds.

Each controller runs in its own worker process on a copy of the scenario in which only the
controller changes. The scenario's ``[controller]`` table is shared: each controller takes the keys
it knows (Λ, K, Γ, θ̂(0), the regressor and the nominal model are common to several), so that a
structure shared with ``proposed`` keeps the same values.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import os
import queue as queue_module
import signal
import traceback
import warnings
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from elbowsat._io import write_json
from elbowsat._validation import format_choices
from elbowsat._version import versions
from elbowsat.controllers import CONTROLLERS
from elbowsat.exceptions import ElbowsatError, OptionError, RunFileError, ScenarioError
from elbowsat.sim.result import SimulationResult, check_scenario, load_result
from elbowsat.sim.scenario import Scenario

__all__ = [
    "COMPARISON_FILE",
    "OPTIMUM",
    "ComparisonResult",
    "add_optimum_ratios",
    "compare",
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


#: Set in each worker by :func:`_init_worker`: the comparison's stop request.
_STOP: Any = None


def _init_worker(event: Any) -> None:
    """Worker start: Ctrl-C in a terminal reaches every process; only the parent decides to stop."""
    global _STOP
    _STOP = event
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _stop_requested() -> bool:
    return _STOP is not None and _STOP.is_set()


def _shared_options(scenario: Scenario, name: str) -> dict[str, Any]:
    accepted = CONTROLLERS[name].options
    return {key: value for key, value in scenario.data["controller_options"].items() if key in accepted}


def _run_one(data: dict[str, Any], name: str, out: str, queue: Any) -> dict[str, Any]:
    """Worker: run one controller, save its run, return its metrics (or the error)."""

    def progress(step: int, total: int) -> None:
        if queue is not None:
            queue.put((name, step, total))

    with warnings.catch_warnings(record=True) as caught:  # returned to the parent, which says each once
        warnings.simplefilter("always")
        try:
            scenario = Scenario.from_dict(data, controller=name)
            result = scenario.run(progress=progress, stop=_stop_requested)
            result.save(Path(out) / name)
            row = result.metrics()
            row["reference"] = CONTROLLERS[name].is_reference
        except ElbowsatError as exc:
            row = {"controller": name, "error": str(exc), "reference": CONTROLLERS[name].is_reference}
        except Exception as exc:  # a bug in one run must not lose the others
            detail = traceback.format_exception_only(type(exc), exc)[-1].strip()
            row = {"controller": name, "error": f"unexpected {detail}", "reference": CONTROLLERS[name].is_reference}
        finally:
            if queue is not None:
                queue.put((name, -1, -1))
    row[_CAUGHT] = [(record.category, str(record.message)) for record in caught]
    return row


#: The key under which a worker hands its warnings (category, message) to the parent.
_CAUGHT = "_warnings"


def _warn_once(rows: list[dict[str, Any]]) -> None:
    """Say each distinct warning of the workers once, naming the controllers it came from.

    The rows keep their warnings' messages as ``warnings`` (in ``comparison.json``).
    """
    sources: dict[tuple[type[Warning], str], list[str]] = {}
    for row in rows:
        caught = row.pop(_CAUGHT, [])
        messages = list(dict.fromkeys(message for _, message in caught))
        if messages:
            row["warnings"] = messages
        for category, message in caught:
            names = sources.setdefault((category, message), [])
            if row["controller"] not in names:
                names.append(row["controller"])
    every = len(rows) > 1 and all(len(names) == len(rows) for names in sources.values())
    for (category, message), names in sources.items():
        who = "every controller" if every and len(names) == len(rows) else ", ".join(names)
        warnings.warn(category(f"{who}: {message}"), stacklevel=3)


def _warm_up(scenario: Scenario, names: Sequence[str]) -> None:
    """Compile ``proposed``'s numba kernel once here, so that the workers load it from numba's cache."""
    if "proposed" not in names:
        return
    data = scenario.to_dict()
    data["controller_options"] = _shared_options(scenario, "proposed")
    with warnings.catch_warnings(), contextlib.suppress(ElbowsatError):  # the worker says them, and its error
        warnings.simplefilter("ignore")
        setup = Scenario.from_dict(data, controller="proposed").build()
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

    Args:
        scenario: The scenario; its ``controller`` key is replaced by each name in turn.
        controllers: Names (default: all of :data:`~elbowsat.controllers.CONTROLLERS` that can run
            here, see :func:`default_controllers`).
        out: Output folder: ``<controller>/metrics.json``, ``<controller>/run.npz`` and
            ``comparison.json``.
        workers: Worker processes, ≥ 1 (default: the number of CPUs, at most one per controller).
        progress: Called as ``progress(controller, step, total)``; ``step = -1`` when it ends.
        stop: Asked a few times a second; once true, every run ends at its next check and is
            saved with status ``interrupted``.
        label: The scenario's name, written to ``comparison.json`` as ``scenario_name``.
        gains: Controller → ``[controller]`` keys for that controller only (``--gains FILE``).

    Returns:
        The :class:`ComparisonResult`.

    Raises:
        OptionError: If ``workers`` is not a positive integer.
    """
    names = list(controllers) if controllers is not None else default_controllers()[0]
    if not names:
        raise ScenarioError("no controller to compare")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise OptionError(f"workers must be a positive integer, got {workers!r}")
    with warnings.catch_warnings():  # each worker says its own warnings, once (_warn_once)
        warnings.simplefilter("ignore")
        scenario.build()  # fail early, before any worker, on a bad scenario
    _warm_up(scenario, names)
    directory = Path(out)
    directory.mkdir(parents=True, exist_ok=True)
    count = max(1, min(workers or os.cpu_count() or 1, len(names)))
    context = multiprocessing.get_context("spawn")
    manager = context.Manager() if progress is not None else None
    queue = manager.Queue() if manager is not None else None
    event = context.Event()
    jobs = {}
    try:
        with ProcessPoolExecutor(
            max_workers=count, mp_context=context, initializer=_init_worker, initargs=(event,)
        ) as pool:
            for name in names:
                data = scenario.to_dict()
                data["controller_options"] = {**_shared_options(scenario, name), **(gains or {}).get(name, {})}
                jobs[name] = pool.submit(_run_one, data, name, str(directory), queue)
            pending = set(names)
            while pending:
                if stop is not None and stop():
                    event.set()
                if queue is not None:
                    try:
                        name, step, total = queue.get(timeout=0.2)
                    except queue_module.Empty:
                        continue
                    if step < 0:
                        pending.discard(name)
                    if progress is not None:
                        progress(name, step, total)
                else:
                    done, _ = wait([jobs[name] for name in pending], timeout=0.2, return_when=FIRST_COMPLETED)
                    pending -= {name for name in pending if jobs[name] in done}
            rows = [jobs[name].result() for name in names]
        _warn_once(rows)
        add_optimum_ratios(rows)
    finally:
        if manager is not None:
            manager.shutdown()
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
