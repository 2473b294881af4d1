"""``elbowsat sweep`` on Dask: a ``LocalCluster``, and a real scheduler and worker on localhost.

The scheduler and the worker are real processes started by the fixture ``dask_cluster``
(``tests/dask_processes.py``): ``dask scheduler --host 127.0.0.1 --port 0 --scheduler-file F`` and
``dask worker --scheduler-file F --nworkers 1 --nthreads 1``, with this checkout on their
``PYTHONPATH``; the fixture stops both (SIGTERM, then SIGKILL) when the module ends. The sweep
is sent to them by the command line (``elbowsat sweep --scheduler ADDRESS``, its ``main`` called
in this process). Both Dask tables must equal the local process pool's, row for row (all columns
but ``wall_time_s``).
"""

from __future__ import annotations

import json
import socket
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from conftest import without_timing
from dask_processes import DaskProcesses

from elbowsat.cli import main
from elbowsat.sweep import load_table, run_sweep

pytest.importorskip("distributed", reason="the sweep extra: pip install 'elbowsat[sweep]'")

SWEEP = {
    "base": {"robot": "planar_elbow", "duration": 0.15, "trajectory": {"td": 1.0}},
    "controllers": ["proposed", "slotine-li", "sadegh-horowitz"],
    "seeds": [0, 1],
    "grid": {"plant.input_scaling": [1.3]},
    "random": {"n": 2, "seed": 3, "plant.payload": {"uniform": [0.0, 1.0]}},
}


def _without_wall(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return sorted(map(without_timing, rows), key=lambda r: r["job_id"])


@pytest.fixture(scope="module")
def pool_rows(tmp_path_factory: pytest.TempPathFactory) -> list[dict[str, Any]]:
    out = tmp_path_factory.mktemp("pool") / "sweep"
    run_sweep(SWEEP, out, workers=1, figures=False)
    return _without_wall(load_table(out))


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A real ``dask scheduler`` and ``dask worker`` on localhost; yields the scheduler's address."""
    cluster = DaskProcesses(tmp_path_factory.mktemp("dask"))
    try:
        yield cluster.address
    finally:
        cluster.close()


@pytest.mark.slow
def test_a_local_cluster_of_two_workers_gives_the_pool_s_table(pool_rows: list[dict[str, Any]], tmp_path: Path) -> None:
    result = run_sweep(SWEEP, tmp_path / "local", workers=2, scheduler="local", figures=False)
    assert result.summary["backend"] == "dask LocalCluster, 2 workers"
    assert result.summary["done"] == len(pool_rows) == 12
    assert _without_wall(load_table(result.directory)) == pool_rows


@pytest.mark.slow
def test_a_running_scheduler_and_worker_give_the_pool_s_table(
    pool_rows: list[dict[str, Any]], dask_cluster: str, tmp_path: Path
) -> None:
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        'controllers = ["proposed", "slotine-li", "sadegh-horowitz"]\nseeds = [0, 1]\n'
        '[base]\nrobot = "planar_elbow"\nduration = 0.15\n[base.trajectory]\ntd = 1.0\n'
        '[grid]\n"plant.input_scaling" = [1.3]\n'
        '[random]\nn = 2\nseed = 3\n"plant.payload" = { uniform = [0.0, 1.0] }\n'
    )
    out = tmp_path / "cluster"
    assert main(["sweep", str(sweep), "--out", str(out), "--scheduler", dask_cluster]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["backend"] == f"dask scheduler {dask_cluster}" and "distributed" in summary["versions"]
    assert _without_wall(load_table(out)) == pool_rows


@pytest.mark.slow
def test_an_unreachable_scheduler_is_one_line_exit_2_and_no_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with socket.socket() as probe:  # a port nobody listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('controllers = ["oracle"]\n[base]\nduration = 0.05\n')
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--scheduler", f"tcp://127.0.0.1:{port}"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot reach the Dask scheduler" in err and "dask scheduler" in err
    assert not out.exists()
