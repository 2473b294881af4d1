"""Per-job analyses for the sweep tests, imported by the sweep's worker processes by name; a serial backend.

A sweep names them as ``analysis = "sweep_helpers:<function>"``: the pool's workers find this
module because they inherit the test process's ``sys.path`` (which pytest gave ``tests/``); the
``dask worker`` processes the tests start get ``tests/`` on their ``PYTHONPATH``.
:class:`SerialBackend` runs the jobs in the test's own process, so that what a test monkeypatches
is what the jobs see.
"""

from __future__ import annotations

import collections
import os
import signal
from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np

from elbowsat.sim import Scenario
from elbowsat.sim.result import SimulationResult
from elbowsat.sweep import Backend, Job, JobOutcome, run_job

#: A job whose payload is at least this kills its own worker process (SIGKILL), as a crash would.
CRASH_PAYLOAD = 1.5


def peaks(scenario: Scenario, result: SimulationResult) -> dict[str, Any]:
    """The peak |u_i| per joint, ‖p‖ at the last sample and the sample count, from the series."""
    u, p = result.u, result.p
    return {
        "u_peak": np.abs(u).max(axis=0),
        "final_p": float(np.linalg.norm(p[-1])),
        "samples": int(result.t.size),
        "payload": scenario.data["plant"]["payload"],
    }


def crash_on_heavy_payload(scenario: Scenario, result: SimulationResult) -> dict[str, Any]:
    """:func:`peaks`, except that a job with payload ≥ :data:`CRASH_PAYLOAD` kills its process."""
    if scenario.data["plant"]["payload"] >= CRASH_PAYLOAD:
        os.kill(os.getpid(), signal.SIGKILL)
    return peaks(scenario, result)


def fails(scenario: Scenario, result: SimulationResult) -> dict[str, Any]:
    """An analysis with a bug."""
    raise ZeroDivisionError("the analysis divided by zero")


class SerialBackend(Backend):
    """Runs each job in this process, one after the other, and counts the jobs of each controller."""

    description = "serial, in the test's process"

    def __init__(self) -> None:
        self.ran: collections.Counter[str] = collections.Counter()

    def run(self, jobs: Iterable[Job], runs_dir: str | None, live: Any = None) -> Iterator[JobOutcome]:
        for job in jobs:
            self.ran[job.controller] += 1
            yield run_job(job, runs_dir)
