"""The local process pool, the package's one: spawned worker processes that run the jobs.

Sweeps, benchmarks and ``elbowsat compare`` run on it. A *live* run (:class:`~elbowsat.sweep.backends.Live`)
reports each job's progress as it goes and can be stopped: every run then ends at its next
sample, saved ``interrupted``.
"""

from __future__ import annotations

import multiprocessing
import os
import queue as queue_module
import signal
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from elbowsat.sweep.backends import PER_WORKER, Backend, Feed, Live
from elbowsat.sweep.jobs import Job, JobOutcome, attach, failed_outcome, run_job

__all__ = ["ProcessPoolBackend"]

#: Seconds between two looks at a live run's stop request and progress.
_LIVE_POLL = 0.1


def _init_worker(stop: Any) -> None:
    """A pool worker leaves Ctrl-C to the parent, which stops the pool, and keeps the stop flag of live runs."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    attach(stop)


class ProcessPoolBackend(Backend):
    """Local worker processes (``concurrent.futures`` with the ``spawn`` context).

    The pool is started by the first :meth:`run` and kept for the next ones until :meth:`close`
    (several sweeps can share it). A job that kills its worker process (a crash in compiled
    code, ``os._exit``, the kernel's out-of-memory killer) breaks the whole pool, and with it
    every job in flight: the pool is started again and those jobs are rerun one at a time,
    alone (:class:`~elbowsat.sweep.backends.Feed`); the one that breaks the pool alone is a row with status ``crashed``,
    the others get their rows, and the sweep goes on. A worker killed from outside is survived
    the same way.

    A live :meth:`run` shares two things with the workers, neither of which a worker killed in
    the middle of a job can leave locked: a lock-free shared flag, given to each worker when it
    starts, that stops the runs; and a queue served by a ``multiprocessing`` manager (a process
    started with the first live run), on which the jobs put their progress.

    Args:
        workers: Number of processes (default: the CPU count).
    """

    def __init__(self, workers: int | None = None) -> None:
        self.workers = max(1, workers or os.cpu_count() or 1)
        self.description = f"process pool, {self.workers} worker{'s' if self.workers != 1 else ''}"
        self._pool: ProcessPoolExecutor | None = None
        self._context = multiprocessing.get_context("spawn")
        self._stop = self._context.RawValue("b", 0)
        self._manager: Any = None
        self._progress: Any = None

    def _executor(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                self.workers, mp_context=self._context, initializer=_init_worker, initargs=(self._stop,)
            )
        return self._pool

    def _progress_queue(self) -> Any:
        """The live runs' progress queue (its manager started on first use)."""
        if self._progress is None:
            self._manager = self._context.Manager()
            self._progress = self._manager.Queue()
        return self._progress

    def run(self, jobs: Iterable[Job], runs_dir: str | None, live: Live | None = None) -> Iterator[JobOutcome]:  # noqa: D102
        feed = Feed(jobs, self.workers * PER_WORKER)
        pending: dict[Future[JobOutcome], Job] = {}
        finished = False
        self._stop.value = 0
        queue = None if live is None else self._progress_queue()
        self._report(live, pending)  # nothing left of an earlier live run
        try:
            while True:
                for job in feed.next(len(pending)):
                    pending[self._executor().submit(run_job, job, runs_dir, queue)] = job
                if not pending:
                    break
                done, _ = wait(pending, timeout=None if live is None else _LIVE_POLL, return_when=FIRST_COMPLETED)
                if live is not None and live.stop is not None and live.stop():
                    self._stop.value = 1
                self._report(live, pending)  # before the outcomes: a job's last step comes first
                for future in done:
                    job = pending.pop(future)
                    try:
                        outcome = future.result()
                    except BrokenProcessPool:  # every job in flight is lost with the pool
                        crashed = feed.lost(job, *pending.values())
                        pending.clear()
                        self._discard()
                        if crashed is None:
                            break  # every lost job is rerun, alone
                        outcome = crashed
                    except Exception as exc:  # e.g. a job that cannot be pickled
                        outcome = failed_outcome(job, "error", f"unexpected {type(exc).__name__}: {exc}")
                    if live is not None and live.progress is not None:
                        live.progress(job, -1, -1)
                    yield outcome
            finished = True
        finally:
            if not finished:  # interrupted: stop now, do not wait for the jobs in flight
                self._discard()

    def _report(self, live: Live | None, pending: dict[Future[JobOutcome], Job]) -> None:
        """Hand the progress messages of the jobs in flight to ``live.progress`` (or drop them)."""
        if self._progress is None:
            return
        running = {job.job_id: job for job in pending.values()}
        while True:
            try:
                job_id, step, total = self._progress.get_nowait()
            except queue_module.Empty:
                return
            if live is not None and live.progress is not None and job_id in running:
                live.progress(running[job_id], step, total)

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
        if self._manager is not None:
            self._manager.shutdown()
            self._manager = self._progress = None
