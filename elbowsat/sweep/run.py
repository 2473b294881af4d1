"""Run a sweep into a folder: resume what is done, append each row, write the summary and figures.

The folder holds ``sweep.json`` (the sweep as run), ``results.csv`` (one row per job),
``errors.jsonl`` (the message of each failed job), ``summary.json`` and the figures; with an
``analysis``, ``analysis.jsonl`` (what it returned for each job); with ``keep_runs``,
``runs/<job_id>/`` holds each kept job's run.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, NamedTuple

from elbowsat._io import remove_entries, write_json
from elbowsat._version import versions
from elbowsat.exceptions import SweepError
from elbowsat.sweep.analysis import ANALYSIS_FILE
from elbowsat.sweep.backends import Backend, make_backend
from elbowsat.sweep.dask_cluster import DaskBackend
from elbowsat.sweep.jobs import Job
from elbowsat.sweep.loading import load_sweep
from elbowsat.sweep.spec import SweepSpec
from elbowsat.sweep.table import ERRORS_FILE, RESULTS_FILE, ResultTable, table_columns

__all__ = ["SPEC_FILE", "SUMMARY_FILE", "SweepResult", "run_sweep"]

SPEC_FILE = "sweep.json"
SUMMARY_FILE = "summary.json"
RUNS_DIR = "runs"
#: Every file and folder a sweep writes (``--overwrite`` removes these, and only these).
_OWN = (
    SPEC_FILE,
    RESULTS_FILE,
    ERRORS_FILE,
    ANALYSIS_FILE,
    SUMMARY_FILE,
    RUNS_DIR,
    "sweep_ratio_box.png",
    "sweep_ratio_vs_key.png",
)


class SweepResult(NamedTuple):
    """The outcome of :func:`run_sweep`.

    Attributes:
        directory: The sweep's folder.
        summary: The content of ``summary.json``.
        figures: The figures written.
    """

    directory: Path
    summary: dict[str, Any]
    figures: list[Path]

    @property
    def table(self) -> Path:
        """``results.csv``."""
        return self.directory / RESULTS_FILE


def _check_directory(directory: Path, spec: SweepSpec, overwrite: bool) -> bool:
    """Whether ``directory`` must be cleared first; refuses another sweep's folder without ``overwrite``."""
    if not directory.exists():
        return False
    if not directory.is_dir():
        raise SweepError(f"--out {directory} is a file: choose a folder")
    if not any(directory.iterdir()):
        return False
    spec_file = directory / SPEC_FILE
    if spec_file.is_file():
        try:
            previous = json.loads(spec_file.read_text(encoding="utf-8")).get("fingerprint")
        except (OSError, ValueError):
            previous = None
        if previous == spec.fingerprint():
            changed = _changed_versions(spec_file)
            if not changed:
                return False  # the same sweep, by the same versions: resume
            if overwrite:
                return True
            raise SweepError(
                f"{directory} was computed with other versions ({', '.join(changed)}): its rows and new ones would"
                " mix in one table; pass --overwrite to recompute it, or choose another --out"
            )
        if overwrite:
            return True
        raise SweepError(
            f"{directory} holds another sweep (fingerprint {previous}, this one {spec.fingerprint()}):"
            " pass --overwrite to replace it, or choose another --out"
        )
    if overwrite:
        return True
    raise SweepError(f"{directory} is not empty and holds no sweep: choose another --out, or pass --overwrite")


#: The versions a resumed folder must share with this process: rows by two of them would mix in one table.
RESUME_VERSIONS = ("elbowsat", "pinocchio", "numpy")


def _changed_versions(spec_file: Path) -> list[str]:
    """What differs between the versions recorded in ``sweep.json`` and this process's (``name old → new``).

    Folders written before the versions were recorded are taken as they are.
    """
    try:
        recorded = json.loads(spec_file.read_text(encoding="utf-8")).get("versions") or {}
    except (OSError, ValueError):
        recorded = {}
    current = versions()
    return [
        f"{name} {recorded[name]} → {current[name]}"
        for name in RESUME_VERSIONS
        if name in recorded and recorded[name] != current[name]
    ]


def run_sweep(
    spec: SweepSpec | Mapping[str, Any] | str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    overwrite: bool = False,
    keep_runs: bool | Callable[[Job], bool] = False,
    figures: bool = True,
    progress: Callable[[int, int], None] | None = None,
    backend: Backend | None = None,
) -> SweepResult:
    """Run every job of ``spec`` not yet in ``out`` and write the table, the summary and the figures.

    Args:
        spec: A :class:`SweepSpec`, or what :func:`load_sweep` reads (a path or a dict).
        out: The sweep's folder. A folder of the same sweep is resumed: only the missing jobs run.
        workers: Worker processes of the local pool or of ``scheduler="local"`` (default: the CPUs).
        scheduler: None for the local process pool, ``"local"`` for a Dask ``LocalCluster``, or
            the address of a running Dask scheduler (``tcp://HOST:PORT``).
        overwrite: Replace a folder that holds another sweep (only the sweep's own files go).
        keep_runs: Also save each job's run into ``out/runs/<job_id>/``; or a predicate of the
            :class:`~elbowsat.sweep.jobs.Job` (called in this process) that says which jobs' runs
            to save, e.g. ``lambda job: job.swept["trajectory.td"] == 0.5``.
        figures: Draw the figures (matplotlib) at the end.
        progress: Called as ``progress(done, total)`` after each row, reused rows included.
        backend: A :class:`~elbowsat.sweep.backends.Backend` to run on, left open (several
            sweeps can share one process pool or one Dask client); ``workers`` and
            ``scheduler`` are then ignored.

    Returns:
        The :class:`SweepResult`. An interruption (KeyboardInterrupt) still writes the summary
        of the rows done, then propagates.

    Raises:
        SweepError: On a bad sweep or another sweep's folder, before anything is written.
        SchedulerError: If the scheduler cannot be reached (before anything is written).
        SweepAbortedError: If a worker process of the local pool dies, or the scheduler is lost;
            rerunning resumes.
    """
    spec = spec if isinstance(spec, SweepSpec) else load_sweep(spec)
    directory = Path(out)
    clear = _check_directory(directory, spec, overwrite)
    swept = spec.swept_keys
    columns = table_columns(swept, spec.timing)
    owned = backend is None
    if backend is None:
        backend = make_backend(scheduler, workers)  # an unreachable scheduler fails here, before any file
    with backend if owned else contextlib.nullcontext(backend):
        if clear:
            remove_entries(directory, _OWN)
        directory.mkdir(parents=True, exist_ok=True)
        identity = {"jobs": len(spec), "fingerprint": spec.fingerprint(), "versions": versions()}
        write_json(directory / SPEC_FILE, {**spec.to_dict(), **identity})
        runs_dir = str(directory / RUNS_DIR) if keep_runs else None
        keep = keep_runs if callable(keep_runs) else None
        total = len(spec)
        tic = time.perf_counter()
        computed = 0
        jobs = {job.job_id for job in spec.jobs()}  # a damaged row's id is not one of them
        # the folder's sweep.json has this sweep's fingerprint and versions: another header is damage
        with ResultTable(
            directory, columns, analysis=spec.analysis is not None, jobs=jobs, repair_header=True
        ) as table:
            reused = len(table.done)
            if progress is not None:
                progress(reused, total)
            todo = (
                job if keep is None else job._replace(keep_run=bool(keep(job)))
                for job in spec.jobs()
                if job.job_id not in table.done
            )
            try:
                said: set[str] = set()
                for outcome in backend.run(todo, runs_dir):
                    table.append(outcome.row, outcome.error, outcome.analysis)
                    for category, message in outcome.warnings:  # once each, naming the job
                        if message not in said:
                            said.add(message)
                            job = f"job {outcome.row.get('job_id')} ({outcome.row.get('controller')})"
                            warnings.warn(category(f"{job}: {message}"), stacklevel=2)
                    computed += 1
                    if progress is not None:
                        progress(reused + computed, total)
            finally:
                from elbowsat.sweep.summary import summarize

                wall = time.perf_counter() - tic
                extra = {
                    "versions": _versions(isinstance(backend, DaskBackend)),
                    "backend": backend.description,
                    "this_run": {
                        "computed": computed,
                        "wall_time_s": wall,
                        "jobs_per_s": computed / wall if wall > 0 else None,
                    },
                }
                summary = summarize(
                    directory, swept, jobs=total, reused=reused, extra=extra, controllers=spec.controllers
                )
                write_json(directory / SUMMARY_FILE, summary)
    drawn: list[Path] = []
    if figures:
        from elbowsat.sweep.figures import save_sweep_figures

        drawn = save_sweep_figures(directory, spec)
    return SweepResult(directory, summary, drawn)


def _versions(dask: bool) -> dict[str, str]:
    found = versions()
    if dask:
        import distributed

        found["distributed"] = str(distributed.__version__)
    return found
