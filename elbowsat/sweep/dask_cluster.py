"""A Dask cluster as a backend: a running scheduler, or a ``LocalCluster`` started here.

``dask.distributed`` is imported here only, when a :class:`DaskBackend` is made.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable, Iterator
from typing import Any

from elbowsat.exceptions import SchedulerError, SweepAbortedError, SweepError
from elbowsat.sweep.backends import PER_WORKER, Backend, Feed, Live
from elbowsat.sweep.jobs import Job, JobOutcome, run_job

__all__ = ["CONNECT_TIMEOUT", "DaskBackend"]

#: Seconds to wait for a Dask scheduler before giving up.
CONNECT_TIMEOUT = 5.0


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

    def run(self, jobs: Iterable[Job], runs_dir: str | None, live: Live | None = None) -> Iterator[JobOutcome]:  # noqa: D102
        if live is not None:
            raise SweepError(
                "a live run (per-job progress and a stop request) needs the local process pool: leave out the scheduler"
            )
        from dask.distributed import as_completed
        from distributed import KilledWorker

        feed = Feed(jobs, max(4, PER_WORKER * sum(self.client.nthreads().values())))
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
