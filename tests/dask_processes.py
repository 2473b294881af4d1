"""A real ``dask scheduler`` and ``dask worker`` on localhost, started as processes by the sweep tests.

``dask scheduler --host 127.0.0.1 --port 0 --scheduler-file F --no-dashboard`` writes its address
into ``F``; ``dask worker --scheduler-file F --nworkers 1 --nthreads 1`` joins it. Both get this
checkout and ``tests/`` on their ``PYTHONPATH`` (``tests/sweep_helpers.py`` holds the analyses the
workers import). :class:`DaskProcesses` stops what it started (SIGTERM, then SIGKILL).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from conftest import child_env

DASK = str(Path(sys.executable).with_name("dask"))


def stop(process: subprocess.Popen[bytes]) -> None:
    """SIGTERM, then SIGKILL after 10 s."""
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


class DaskProcesses:
    """A scheduler and one single-threaded worker in ``folder``; ``address`` once both are up.

    Args:
        folder: Where the scheduler file and the logs go.
        env: Extra environment of both processes (``DASK_DISTRIBUTED__...`` settings).
    """

    def __init__(self, folder: Path, **env: str) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        self.folder, self.file = folder, folder / "scheduler.json"
        self.env = child_env(**env)
        self.logs = [(folder / "scheduler.log").open("wb"), (folder / "worker.log").open("wb")]
        self.scheduler = self._start(
            ["scheduler", "--host", "127.0.0.1", "--port", "0", "--scheduler-file", str(self.file)], 0
        )
        self.worker: subprocess.Popen[bytes] | None = None
        try:
            deadline = time.monotonic() + 60
            while not self.file.exists() and time.monotonic() < deadline and self.scheduler.poll() is None:
                time.sleep(0.05)
            assert self.file.exists(), (folder / "scheduler.log").read_text()
            self.address = str(json.loads(self.file.read_text())["address"])
            self.worker = self._start(
                ["worker", "--scheduler-file", str(self.file), "--nworkers", "1", "--nthreads", "1"], 1
            )
            from dask.distributed import Client

            with Client(self.address, timeout=30) as client:
                client.wait_for_workers(1, timeout=60)
        except BaseException:
            self.close()
            raise

    def _start(self, arguments: list[str], log: int) -> subprocess.Popen[bytes]:
        return subprocess.Popen(
            [DASK, *arguments, "--no-dashboard"],
            env=self.env,
            stdout=self.logs[log],
            stderr=subprocess.STDOUT,
            cwd=self.folder,
        )

    def close(self) -> None:
        """Stop the worker, then the scheduler."""
        for process in (self.worker, self.scheduler):
            if process is not None:
                stop(process)
        for log in self.logs:
            log.close()
