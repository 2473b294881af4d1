"""Where the jobs run: the base of the backends, and the choice between them.

Every backend pulls jobs from an iterator and keeps only a bounded window in flight (a few per
worker), so neither the job list nor the results are ever held whole in memory: each outcome goes
to the table as soon as it arrives. The backends are the local process pool
(:mod:`~elbowsat.sweep.pool`), the package's one pool, on which sweeps, benchmarks and
``elbowsat compare`` (a sweep along the controllers) run, live or not; and a Dask cluster
(:mod:`~elbowsat.sweep.dask_cluster`, the only module that imports ``dask.distributed``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Iterator
from itertools import islice
from typing import NamedTuple

from elbowsat.sweep.jobs import Job, JobOutcome, failed_outcome

__all__ = ["Backend", "Live", "make_backend"]

#: Jobs in flight per worker.
PER_WORKER = 2


class Live(NamedTuple):
    """What a live run tells, and asks, while its jobs run (:meth:`ProcessPoolBackend.run`).

    Attributes:
        progress: Called in this process as ``progress(job, step, total)`` every 1 % of a job's
            run, and with ``step = -1`` when its outcome has come.
        stop: Asked about ten times a second; once true, every job's run (those not started
            yet too) ends at its next sample and is saved with status ``interrupted``.
    """

    progress: Callable[[Job, int, int], None] | None = None
    stop: Callable[[], bool] | None = None


class Backend(ABC):
    """Runs jobs and yields their outcomes as they complete (in any order)."""

    #: What the summary reports as the backend.
    description: str = ""

    @abstractmethod
    def run(self, jobs: Iterable[Job], runs_dir: str | None, live: Live | None = None) -> Iterator[JobOutcome]:
        """Run ``jobs`` and yield each outcome as it completes; stopping the iteration cancels the rest.

        Args:
            jobs: The jobs.
            runs_dir: The folder of the kept runs, or None.
            live: Report the jobs' progress and take a stop request (the process pool only).

        Raises:
            SweepError: If this backend cannot run ``live``.
        """

    def close(self) -> None:  # noqa: B027 (nothing to release by default)
        """Release the workers."""

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Feed:
    """What to submit next: jobs from the source up to a window, or a lost job rerun alone.

    A job lost with its worker process might be the one that killed it, or only its neighbour.
    Such suspects are rerun one at a time with nothing else in flight; a suspect that is lost
    again while alone killed its worker itself, and is ``crashed``.

    Args:
        jobs: The jobs to run.
        window: Jobs in flight at most.
    """

    def __init__(self, jobs: Iterable[Job], window: int) -> None:
        self.source = iter(jobs)
        self.window = window
        self.suspects: list[Job] = []
        self.alone = False  # the one job in flight is a suspect, alone

    def next(self, in_flight: int) -> list[Job]:
        """The jobs to submit now, with ``in_flight`` jobs running (asked again while they run, when live)."""
        if self.alone and in_flight:
            return []  # a suspect runs alone: nothing beside it
        if self.suspects:
            if in_flight:
                return []  # let the others finish first
            self.alone = True
            return [self.suspects.pop(0)]
        self.alone = False
        return list(islice(self.source, max(0, self.window - in_flight)))

    def lost(self, job: Job, *others: Job) -> JobOutcome | None:
        """``job`` was lost with its worker: its ``crashed`` row if it ran alone, else None (rerun alone later)."""
        if self.alone:
            return failed_outcome(job, "crashed", "the job killed its worker process")
        self.suspects += [job, *others]
        return None


def make_backend(scheduler: str | None = None, workers: int | None = None) -> Backend:
    """The process pool with no ``scheduler``, else the Dask backend (which connects here)."""
    if scheduler is None:
        from elbowsat.sweep.pool import ProcessPoolBackend

        return ProcessPoolBackend(workers)
    from elbowsat.sweep.dask_cluster import DaskBackend

    return DaskBackend(scheduler, workers)
