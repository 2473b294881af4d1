"""Where the jobs run: a local process pool, or a Dask cluster.

Both pull jobs from an iterator and keep only a bounded window in flight (a few per worker), so
neither the job list nor the results are ever held whole in memory: each outcome goes to the
table as soon as it arrives. ``dask.distributed`` is imported only by :class:`DaskBackend`.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
from abc import ABC, abstractmethod
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from itertools import islice
from typing import Any

from elbowsat.exceptions import SchedulerError, SweepAbortedError, SweepError
from elbowsat.sweep.jobs import Job, JobOutcome, failed_outcome, run_job

__all__ = ["CONNECT_TIMEOUT", "Backend", "DaskBackend", "ProcessPoolBackend", "make_backend"]

#: Seconds to wait for a Dask scheduler before giving up.
CONNECT_TIMEOUT = 5.0
#: Jobs in flight per worker.
_PER_WORKER = 2


class Backend(ABC):
    """Runs jobs and yields their outcomes as they complete (in any order)."""

    #: What the summary reports as the backend.
    description: str = ""

    @abstractmethod
    def run(self, jobs: Iterable[Job], runs_dir: str | None) -> Iterator[JobOutcome]:
        """Run ``jobs`` and yield each outcome as it completes; stopping the iteration cancels the rest."""

    def close(self) -> None:  # noqa: B027 (nothing to release by default)
        """Release the workers."""

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Feed:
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
        """The jobs to submit now, with ``in_flight`` jobs running."""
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


def _init_worker() -> None:
    """A pool worker leaves Ctrl-C to the parent, which stops the pool."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class ProcessPoolBackend(Backend):
    """Local worker processes (``concurrent.futures`` with the ``spawn`` context).

    The pool is started by the first :meth:`run` and kept for the next ones until :meth:`close`
    (several sweeps can share it). A job that kills its worker process (a crash in compiled
    code, ``os._exit``, the kernel's out-of-memory killer) breaks the whole pool, and with it
    every job in flight: the pool is started again and those jobs are rerun one at a time,
    alone (:class:`_Feed`); the one that breaks the pool alone is a row with status ``crashed``,
    the others get their rows, and the sweep goes on. A worker killed from outside is survived
    the same way.

    Args:
        workers: Number of processes (default: the CPU count).
    """

    def __init__(self, workers: int | None = None) -> None:
        self.workers = max(1, workers or os.cpu_count() or 1)
        self.description = f"process pool, {self.workers} worker{'s' if self.workers != 1 else ''}"
        self._pool: ProcessPoolExecutor | None = None

    def _executor(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                self.workers, mp_context=multiprocessing.get_context("spawn"), initializer=_init_worker
            )
        return self._pool

    def run(self, jobs: Iterable[Job], runs_dir: str | None) -> Iterator[JobOutcome]:  # noqa: D102
        feed = _Feed(jobs, self.workers * _PER_WORKER)
        pending: dict[Future[JobOutcome], Job] = {}
        finished = False
        try:
            while True:
                for job in feed.next(len(pending)):
                    pending[self._executor().submit(run_job, job, runs_dir)] = job
                if not pending:
                    break
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    job = pending.pop(future)
                    try:
                        outcome: JobOutcome | None = future.result()
                    except BrokenProcessPool:  # every job in flight is lost with the pool
                        outcome = feed.lost(job, *pending.values())
                        pending.clear()
                        self._discard()
                        if outcome is None:
                            break
                    except Exception as exc:  # e.g. a job that cannot be pickled
                        outcome = failed_outcome(job, "error", f"unexpected {type(exc).__name__}: {exc}")
                    if outcome is not None:
                        yield outcome
            finished = True
        finally:
            if not finished:  # interrupted: stop now, do not wait for the jobs in flight
                self._discard()

    def _discard(self) -> None:
        """Stop the pool at once (its workers terminated); the next job starts a new one."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()

    def close(self) -> None:  # noqa: D102
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None


class DaskBackend(Backend):
    """A Dask cluster: a running scheduler (``tcp://HOST:PORT``) or a ``LocalCluster`` (``"local"``).

    The scheduler reruns the tasks of a worker that died on the other workers. A task it gives
    up on (``KilledWorker``, after ``distributed.scheduler.allowed-failures`` deaths) may only
    have shared a worker with the job that killed it, so it is rerun once more, alone, as on the
    process pool: lost again alone, it is ``crashed``. A lost scheduler ends the run with
    :class:`SweepAbortedError`.

    Args:
        scheduler: ``"local"``, or the scheduler's address.
        workers: Worker processes of the ``LocalCluster`` (default: the CPU count); ignored for a
            running scheduler, whose workers are its own.
        timeout: Seconds to wait for a running scheduler.

    Raises:
        SweepError: If ``dask.distributed`` is not installed.
        SchedulerError: If the scheduler cannot be reached within ``timeout``.
    """

    def __init__(self, scheduler: str, workers: int | None = None, timeout: float = CONNECT_TIMEOUT) -> None:
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as exc:
            raise SweepError(
                "--scheduler needs dask.distributed, which is not installed: pip install 'elbowsat[sweep]'"
            ) from exc
        self.cluster: Any = None
        self.address = "a LocalCluster"
        self._levels: dict[str, int] = {}
        if scheduler == "local":
            count = max(1, workers or os.cpu_count() or 1)
            self.cluster = LocalCluster(
                n_workers=count,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
            self.client = Client(self.cluster, set_as_default=False)
            self.description = f"dask LocalCluster, {count} workers"
            return
        if "://" not in scheduler:
            raise SweepError(f"--scheduler must be 'local' or an address such as tcp://HOST:8786, got {scheduler!r}")
        self._silence()  # the one-line error says it all: no reconnection tracebacks in the log
        self.address = scheduler
        _probe_scheduler(scheduler, timeout)  # something else on the port would hang Client() past its timeout
        failure = ""
        try:
            self.client = Client(scheduler, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            failure = type(exc).__name__
        if failure:
            _collect_quietly()  # the half-built Client's __del__ would print a TimeoutError at exit
            raise SchedulerError(
                f"cannot reach the Dask scheduler at {scheduler} within {timeout:g} s ({failure}):"
                " start one with `dask scheduler` and give its address, or use --scheduler local"
            )
        self.description = f"dask scheduler {scheduler}"

    def run(self, jobs: Iterable[Job], runs_dir: str | None) -> Iterator[JobOutcome]:  # noqa: D102
        from dask.distributed import as_completed
        from distributed import KilledWorker

        feed = _Feed(jobs, max(4, _PER_WORKER * sum(self.client.nthreads().values())))
        pending: dict[Any, Job] = {}
        attempts: dict[str, int] = {}
        queue = as_completed(loop=self.client.loop)

        def fill() -> None:
            for job in feed.next(len(pending)):
                attempt = attempts[job.job_id] = attempts.get(job.job_id, -1) + 1  # a rerun is a new task
                key = f"elbowsat-job-{job.job_id}" + (f"-{attempt}" if attempt else "")
                future = self.client.submit(run_job, job, runs_dir, key=key, pure=False)
                pending[future.key] = job
                queue.add(future)

        try:
            fill()
            while not queue.is_empty():
                future = next(queue)
                job = pending.pop(future.key)
                try:
                    outcome: JobOutcome | None = future.result()
                except KilledWorker:  # the scheduler gave up on it: its workers died while it ran
                    outcome = feed.lost(job)
                except Exception as exc:
                    detail = " ".join(str(exc).split())  # one line
                    if "connection-lost" in detail or isinstance(exc, OSError):  # CommClosedError too
                        lead = f"lost the connection to the Dask scheduler at {self.address}"
                    else:
                        lead = f"lost the Dask scheduler at {self.address} or its workers"
                    raise SweepAbortedError(
                        f"{lead} ({type(exc).__name__}: {detail}); the rows done are kept:"
                        " rerun the same command to resume"
                    ) from exc
                finally:
                    future.release()
                if outcome is not None:
                    yield outcome
                fill()
        finally:
            for future in list(queue.futures):
                future.cancel()

    def _silence(self) -> None:
        """Quiet every ``distributed`` logger while the backend is open (restored by :meth:`close`)."""
        names = ["distributed", *(n for n in logging.root.manager.loggerDict if n.startswith("distributed."))]
        for name in names:
            logger = logging.getLogger(name)
            self._levels[name] = logger.level
            logger.setLevel(logging.CRITICAL)

    def close(self) -> None:  # noqa: D102
        try:
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        finally:
            for name, level in self._levels.items():
                logging.getLogger(name).setLevel(level)


def _collect_quietly() -> None:
    """Collect garbage with errors of ``__del__`` methods ignored (a Client that never connected)."""
    import gc
    import sys

    hook = sys.unraisablehook
    sys.unraisablehook = lambda unraisable: None
    try:
        gc.collect()
    finally:
        sys.unraisablehook = hook


def _probe_scheduler(address: str, timeout: float) -> None:
    """Ask ``address`` who it is, in ``timeout`` seconds at most: a Dask scheduler answers ``{"type": "Scheduler"}``.

    ``Client(address, timeout=...)`` waits past its timeout when the port answers without speaking
    Dask's protocol (an HTTP server, say); this probe, one connection and one ``identity`` message
    under one deadline, never does.

    Raises:
        SchedulerError: If nothing answers in time, or what answers is not a Dask scheduler.
    """
    import asyncio

    from distributed.comm import connect

    async def identity() -> Any:
        comm = await connect(address, timeout=timeout)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    try:
        reply = asyncio.run(asyncio.wait_for(identity(), timeout))
    except (OSError, TimeoutError, asyncio.TimeoutError, ValueError, TypeError) as exc:
        raise SchedulerError(
            f"cannot reach the Dask scheduler at {address} within {timeout:g} s ({type(exc).__name__}): start one"
            " with `dask scheduler` and give its address, or use --scheduler local"
        ) from None
    except Exception as exc:  # a peer that speaks another protocol: its bytes do not decode
        reply = exc
    if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
        raise SchedulerError(
            f"{address} answered, but not as a Dask scheduler: give the address `dask scheduler` prints"
            " (tcp://HOST:8786), or use --scheduler local"
        )


def make_backend(scheduler: str | None = None, workers: int | None = None) -> Backend:
    """The process pool with no ``scheduler``, else the Dask backend (which connects here)."""
    if scheduler is None:
        return ProcessPoolBackend(workers)
    return DaskBackend(scheduler, workers)
