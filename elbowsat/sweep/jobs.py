"""One job of a sweep: a resolved scenario run by one controller with one seed, in a worker.

:func:`run_job` never raises: a job that raises, or runs past its ``timeout``, comes back as a
row whose ``status`` says so (``error``, ``timeout``), with the message apart. A run that
diverges is a normal row with the run's own status, ``diverged``.

A job may also run *live* (``elbowsat compare``): it puts its progress on a queue the parent reads,
and sees the parent's stop request through the flag its worker was given (:func:`attach`): its
run then ends at its next sample, saved with status ``interrupted``.
"""

from __future__ import annotations

import time
import traceback
import warnings
from pathlib import Path
from typing import Any, NamedTuple, Protocol

from elbowsat.exceptions import ElbowsatError

__all__ = ["FAILED_STATUSES", "Job", "JobOutcome", "JobTimeoutError", "attach", "run_job"]

#: Statuses of a job that produced no run: it raised, or ran past the sweep's ``timeout``.
FAILED_STATUSES = ("error", "timeout", "crashed")


class Job(NamedTuple):
    """A job, as sent to a worker (small and picklable).

    Attributes:
        job_id: Stable hash of the resolved scenario, the controller and the seed (16 hex digits).
        controller: Controller name.
        seed: The scenario's ``seed`` for this job.
        swept: The swept values by dotted key, as in the sweep file.
        scenario: The resolved scenario (``Scenario.data``), or the raw keys when ``invalid``.
        timeout: Wall-time limit in s, or None.
        invalid: Why the scenario failed validation (the job then fails at once), or None.
        analysis: The sweep's per-job analysis as ``module:function``
            (:mod:`~elbowsat.sweep.analysis`), or None.
        keep_run: Whether the run is saved when the sweep keeps runs (``keep_runs``).
        timed: Time the controller against ``pinocchio.rnea`` and add the
            :data:`~elbowsat.sweep.timing.TIMING_COLUMNS` to the row.
        folder: The kept run's folder under the runs' folder (None: the job id).
    """

    job_id: str
    controller: str
    seed: int
    swept: dict[str, Any]
    scenario: dict[str, Any]
    timeout: float | None = None
    invalid: str | None = None
    analysis: str | None = None
    keep_run: bool = True
    timed: bool = False
    folder: str | None = None


class JobOutcome(NamedTuple):
    """What a worker returns: the table row, a failed job's message, the analysis' line of JSON."""

    row: dict[str, Any]
    #: A failed job's line for ``errors.jsonl``: ``"<status>: <reason>"``, the reason led by the
    #: exception's type when it is one of elbowsat's own.
    error: str | None = None
    analysis: str | None = None
    #: The warnings the job raised, as (category, message), each once; the parent says them.
    warnings: tuple[tuple[type[Warning], str], ...] = ()
    #: A failed job's reason as a user reads it: the exception's own one-line message.
    reason: str | None = None


class JobTimeoutError(ElbowsatError, TimeoutError):
    """A job ran past the sweep's per-job ``timeout``."""


class _AnalysisError(Exception):
    """The sweep's analysis raised on a run (the job's row is then ``error``)."""


class _Flag(Protocol):
    value: int


class _Queue(Protocol):
    def put(self, obj: Any) -> None: ...


#: This worker's stop flag (:func:`attach`): a live run stops once its value is not 0.
_STOP: _Flag | None = None


def attach(stop: _Flag | None) -> None:
    """Give this worker process the pool's stop flag (the pool's initializer calls it).

    The flag is a lock-free ``multiprocessing`` shared value, given when the worker starts: cheap
    to read before every sample, and a worker terminated while it reads holds no lock that the
    others would then wait on forever (an ``Event`` would).
    """
    global _STOP
    _STOP = stop


def _stop_requested() -> bool:
    return _STOP is not None and _STOP.value != 0


_THREADS_LIMITED = False


def _limit_threads() -> None:
    """One BLAS thread per worker: the workers are the parallelism, and results stay bit for bit."""
    global _THREADS_LIMITED
    if not _THREADS_LIMITED:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
        _THREADS_LIMITED = True


def _head(job: Job) -> dict[str, Any]:
    return {"job_id": job.job_id, "controller": job.controller, "seed": job.seed, **job.swept}


def failed_outcome(
    job: Job, status: str, message: str, wall: float = float("nan"), kind: str | None = None
) -> JobOutcome:
    """The row of a job that produced no run; ``kind`` is the exception's type, named in the error line."""
    line = f"{status}: {kind}: {message}" if kind else f"{status}: {message}"
    return JobOutcome({**_head(job), "status": status, "wall_time_s": wall}, line, reason=message)


def run_job(job: Job, runs_dir: str | None = None, progress: _Queue | None = None) -> JobOutcome:
    """Run one job, with its warnings caught and handed back in :attr:`JobOutcome.warnings`.

    See :func:`_run_job` for the arguments and the row.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        outcome = _run_job(job, runs_dir, progress)
    found = tuple(dict.fromkeys((record.category, str(record.message)) for record in caught))
    return outcome._replace(warnings=found) if found else outcome


def _run_job(job: Job, runs_dir: str | None = None, progress: _Queue | None = None) -> JobOutcome:
    """Run one job and return its row; never raises.

    The ``timeout`` is checked after the build and then at every 1 % of the simulated run (the
    simulator's progress calls), so a job stops within 1 % of its run after the limit.

    Args:
        job: The job.
        runs_dir: When given (and ``job.keep_run``), the run is saved into
            ``runs_dir/<job.folder or job_id>/`` (``run.npz``, ``metrics.json``, ``scenario.json``).
        progress: A live job's queue: ``(job_id, step, total)`` goes there every 1 % of the run,
            and the run stops (saved, ``interrupted``) once the worker's stop flag is set.

    Returns:
        The row: ``job_id``, ``controller``, ``seed``, the swept keys, every key of
        ``metrics.json`` (and the timing columns of a ``timed`` job), ``status`` and
        ``wall_time_s`` (the job's whole wall time: build, run and metrics).
    """
    tic = time.perf_counter()
    if job.invalid is not None:
        return failed_outcome(job, "error", job.invalid, 0.0)
    _limit_threads()

    def check(step: int = 0, total: int = 0) -> None:
        if job.timeout is not None and time.perf_counter() - tic > job.timeout:
            raise JobTimeoutError(f"ran past the sweep's timeout of {job.timeout:g} s")
        if progress is not None and total:
            progress.put((job.job_id, step, total))

    try:
        from elbowsat._io import write_json
        from elbowsat.sim import Scenario

        scenario = Scenario.from_dict(job.scenario)
        setup = scenario.build()
        timer = None
        if job.timed:
            from elbowsat.sweep.timing import ControllerTimer

            timer = ControllerTimer(setup.controller, setup.robot.model)
        check()
        result = scenario.run(progress=check, setup=setup, stop=None if progress is None else _stop_requested)
        if runs_dir is not None and job.keep_run:
            folder = Path(runs_dir) / (job.folder or job.job_id)
            result.save(folder)
            write_json(folder / "scenario.json", result.info.scenario)
        metrics = result.metrics()
        line = None
        if job.analysis is not None:
            from elbowsat.sweep.analysis import analysis_line, resolve_analysis

            try:
                line = analysis_line(job.job_id, resolve_analysis(job.analysis)(scenario, result))
            except Exception as exc:
                detail = traceback.format_exception_only(type(exc), exc)[-1].strip()
                raise _AnalysisError(f"analysis {job.analysis} raised {detail}") from exc
    except JobTimeoutError as exc:
        return failed_outcome(job, "timeout", str(exc), time.perf_counter() - tic)
    except _AnalysisError as exc:
        return failed_outcome(job, "error", str(exc), time.perf_counter() - tic)
    except ElbowsatError as exc:
        return failed_outcome(job, "error", str(exc), time.perf_counter() - tic, kind=type(exc).__name__)
    except Exception as exc:  # a bug in one job must not stop the sweep
        detail = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return failed_outcome(job, "error", f"unexpected {detail}", time.perf_counter() - tic)
    row = _head(job)
    row.update({key: value for key, value in metrics.items() if key not in row})
    if timer is not None:
        row.update(timer.row())
    row["status"] = metrics["status"]
    row["wall_time_s"] = time.perf_counter() - tic
    return JobOutcome(row, None, line)
