"""Jobs that kill their worker process, and a Dask scheduler lost in the middle of a sweep.

Every process here is real and started by the test: the sweep's spawn pool (through
``elbowsat.cli.main`` in this process), or ``dask scheduler`` and ``dask worker`` processes
(``tests/dask_processes.py``) and a ``python -m elbowsat sweep --scheduler ADDRESS`` process. A
job "crashes" by running the analysis ``sweep_helpers:crash_on_heavy_payload``, which sends SIGKILL
to its own process when the job's payload is 1.5 kg or more, as a crash in compiled code would.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from conftest import child_env, without_timing
from dask_processes import DaskProcesses
from sweep_helpers import CRASH_PAYLOAD

from elbowsat.cli import main
from elbowsat.sweep import load_analysis, load_sweep, load_table, run_job

SWEEP_TOML = """controllers = ["oracle"]
analysis = "sweep_helpers:crash_on_heavy_payload"
[base]
duration = 0.1
[grid]
"plant.payload" = [0.0, 0.5, {heavy}, 1.0]
"""


def _crash_sweep(tmp_path: Path) -> Path:
    sweep = tmp_path / "crash.toml"
    sweep.write_text(SWEEP_TOML.format(heavy=CRASH_PAYLOAD))
    return sweep


def _check_crashed_rows(sweep: Path, out: Path) -> None:
    """The heavy jobs are ``crashed`` rows; every other row is the job's own run, with its analysis."""
    rows = {row["job_id"]: row for row in load_table(out)}
    jobs = {job.job_id: job for job in load_sweep(sweep).jobs()}
    assert set(rows) == set(jobs)
    crashed = {i for i, row in rows.items() if row["status"] == "crashed"}
    assert crashed == {i for i, job in jobs.items() if job.swept["plant.payload"] >= CRASH_PAYLOAD}
    assert len(crashed) == 1 and all(rows[i]["rms_tracking_error"] is None for i in crashed)
    analysis = load_analysis(out)
    assert set(analysis) == set(rows) - crashed
    for job_id in set(rows) - crashed:  # the rows of the other jobs are their runs, as run in this process
        assert without_timing(rows[job_id]) == without_timing(run_job(jobs[job_id]._replace(analysis=None)).row)
    errors = [json.loads(line) for line in (out / "errors.jsonl").read_text().splitlines()]
    assert {e["job_id"] for e in errors} == crashed and all(e["error"].startswith("crashed: ") for e in errors)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failed"] == 1 and summary["done"] == 3 and summary["missing"] == 0


@pytest.mark.slow
def test_a_job_that_kills_its_pool_worker_is_a_crashed_row_and_the_sweep_goes_on(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Two workers: the pool breaks, the jobs in flight are rerun alone, the one that breaks it alone is ``crashed``."""
    sweep, out = _crash_sweep(tmp_path), tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "2", "--no-figures"]) == 1
    err = capsys.readouterr().err
    assert "1 job failed" in err and "Traceback" not in err
    _check_crashed_rows(sweep, out)


@pytest.fixture
def cluster(tmp_path: Path) -> Any:
    pytest.importorskip("distributed", reason="the sweep extra: pip install 'elbowsat[sweep]'")
    started: list[DaskProcesses] = []

    def start(name: str, **env: str) -> DaskProcesses:
        started.append(DaskProcesses(tmp_path / name, **env))
        return started[-1]

    yield start
    for processes in started:
        processes.close()


@pytest.mark.slow
def test_a_job_that_kills_its_dask_worker_is_a_crashed_row(tmp_path: Path, cluster: Any) -> None:
    """The scheduler gives up on a task after its first worker death (``allowed-failures = 0``)."""
    dask = cluster("dask", DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES="0")
    sweep, out = _crash_sweep(tmp_path), tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--scheduler", dask.address, "--no-figures"]) == 1
    _check_crashed_rows(sweep, out)


@pytest.mark.slow
def test_a_scheduler_lost_mid_run_ends_the_sweep_and_a_new_one_computes_only_the_missing_jobs(
    tmp_path: Path, cluster: Any
) -> None:
    """SIGKILL the scheduler once rows appear: one line, exit 1, rows kept; rerun on a new scheduler."""
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        'controllers = ["oracle", "proposed"]\nseeds = 3\n[base]\nduration = 0.4\n'
        '[grid]\n"trajectory.td" = [0.3, 0.4, 0.5]\n'
    )
    out, total = tmp_path / "out", 18
    first = cluster("first")
    command = [sys.executable, "-m", "elbowsat", "sweep", str(sweep), "--out", str(out), "--no-figures"]
    process = subprocess.Popen(
        [*command, "--scheduler", first.address],
        env=child_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    table = out / "results.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and process.poll() is None:
        if table.exists() and len(table.read_text().splitlines()) - 1 >= 2:
            break
        time.sleep(0.02)
    first.scheduler.send_signal(signal.SIGKILL)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 1, err
    lines = [line for line in err.splitlines() if not line.startswith("elbowsat: warning: job ")]  # jobs' warnings
    assert len(lines) == 1 and lines[0].startswith("elbowsat: error: lost the connection to the Dask scheduler at ")
    assert "the rows done are kept: rerun the same command to resume" in lines[0]
    kept = len(load_table(out))
    assert 2 <= kept < total
    assert json.loads((out / "summary.json").read_text())["missing"] == total - kept

    second = cluster("second")
    done = subprocess.run(
        [*command, "--scheduler", second.address], env=child_env(), capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reused"] == kept and summary["this_run"]["computed"] == total - kept
    assert summary["done"] == total and summary["missing"] == 0
    assert {row["job_id"] for row in load_table(out)} == {job.job_id for job in load_sweep(sweep).jobs()}
