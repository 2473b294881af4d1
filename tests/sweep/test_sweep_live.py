"""A live run on the sweep engine's process pool: each job's progress, a stop request, a crash.

``elbowsat compare`` runs its controllers this way (``ProcessPoolBackend.run(..., live=Live(...))``).
The workers are real processes of the pool's spawn context, started by the backend in the test.
A job "crashes" by running the analysis ``sweep_helpers:crash_on_heavy_payload``, which sends
SIGKILL to its own worker (tests/sweep_helpers.py).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import without_timing
from sweep_helpers import CRASH_PAYLOAD

import elbowsat
from elbowsat.exceptions import SweepError
from elbowsat.sweep import Live, ProcessPoolBackend, load_sweep, run_job

SHORT = {
    "base": {"duration": 0.2, "trajectory": {"td": 0.1}},
    "controllers": ["oracle", "pd-gravity", "proposed"],
    "seeds": [0],
}


def _live_run(backend, jobs, runs_dir, stop=None):
    """The outcomes by job id, and every progress call by job id, in order."""
    calls: dict[str, list[tuple[int, int]]] = {}

    def progress(job, step, total):
        calls.setdefault(job.job_id, []).append((step, total))

    outcomes = {o.row["job_id"]: o for o in backend.run(jobs, runs_dir, Live(progress, stop))}
    return outcomes, calls


@pytest.mark.slow
def test_a_live_run_reports_each_job_s_progress_and_gives_the_rows_of_a_quiet_one(tmp_path: Path) -> None:
    jobs = list(load_sweep(SHORT).jobs())
    with ProcessPoolBackend(2) as backend:
        outcomes, calls = _live_run(backend, jobs, None)
        quiet = {o.row["job_id"]: o for o in backend.run(jobs, None)}  # the same pool, not live
    assert set(outcomes) == set(calls) == {job.job_id for job in jobs}
    for job in jobs:
        steps = calls[job.job_id]
        assert steps[-1] == (-1, -1)  # the outcome came, after its last step
        run = [step for step, _ in steps[:-1]]
        assert run == sorted(run) and set(run) == set(range(2, 201, 2))  # every 1 % of 200 samples (the last twice)
        assert {total for _, total in steps[:-1]} == {200}
        assert without_timing(outcomes[job.job_id].row) == without_timing(quiet[job.job_id].row)
        assert without_timing(outcomes[job.job_id].row) == without_timing(run_job(job).row)  # in this process


@pytest.mark.slow
def test_a_stop_request_ends_every_run_at_its_next_sample_saved_and_interrupted(tmp_path: Path) -> None:
    """Three 60 s runs on two workers: the stop comes with the first progress; the third starts after it."""
    jobs = [job._replace(folder=job.controller) for job in load_sweep({**SHORT, "base": {"duration": 60.0}}).jobs()]
    seen: list[int] = []

    def stop() -> bool:
        return bool(seen)

    def progress(job, step, total):
        seen.append(step)

    with ProcessPoolBackend(2) as backend:
        outcomes = list(backend.run(jobs, str(tmp_path), Live(progress, stop)))
    assert sorted(o.row["controller"] for o in outcomes) == sorted(SHORT["controllers"])
    for outcome in outcomes:
        assert outcome.error is None and outcome.row["status"] == "interrupted"
        folder = tmp_path / outcome.row["controller"]  # Job.folder names the kept run's folder
        run = elbowsat.load_result(folder)
        assert run.status == "interrupted" and 0 <= run.steps < 60_000
        assert run.info.interrupted_at_step == run.steps
        assert json.loads((folder / "scenario.json").read_text()) == run.info.scenario


@pytest.mark.slow
def test_a_job_that_kills_its_worker_in_a_live_run_is_a_crashed_row_and_the_others_run(tmp_path: Path) -> None:
    sweep = {
        "base": {"duration": 0.1},
        "controllers": ["oracle"],
        "analysis": "sweep_helpers:crash_on_heavy_payload",
        "grid": {"plant.payload": [0.0, CRASH_PAYLOAD, 1.0]},
    }
    jobs = list(load_sweep(sweep).jobs())
    with ProcessPoolBackend(2) as backend:
        outcomes, calls = _live_run(backend, jobs, None)
    crashed = [o for o in outcomes.values() if o.row["status"] == "crashed"]
    assert len(crashed) == 1 and crashed[0].row["plant.payload"] == CRASH_PAYLOAD
    assert crashed[0].error == "crashed: the job killed its worker process"
    assert all(o.error is None for o in outcomes.values() if o not in crashed)
    assert all(steps[-1] == (-1, -1) for steps in calls.values()) and set(calls) == set(outcomes)


def test_the_dask_backend_refuses_a_live_run() -> None:
    """Checked before any task is sent: the backend is built without a cluster."""
    from elbowsat.sweep import DaskBackend

    backend = DaskBackend.__new__(DaskBackend)  # no cluster: the refusal comes first
    with pytest.raises(SweepError, match="needs the local process pool"):
        next(iter(backend.run([], None, Live())))
