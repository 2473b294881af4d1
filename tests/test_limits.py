"""Inputs that used to hang or exhaust the machine end in one line and exit 2, or stop on a signal (issue 21).

The limits are :data:`elbowsat.plants.base.MAX_SUBSTEPS` (RK4 sub-steps in one control period) and
:data:`~elbowsat.plants.base.MAX_DELAY` (``plant.delay``); a Dask address where something else than a
scheduler listens is refused after the connection timeout. A run whose periods are long (friction's
stiffness) is stopped inside a period by SIGINT and SIGTERM sent to a real process, and a second signal
aborts without saving.
"""

from __future__ import annotations

import contextlib
import gc
import http.server
import json
import re
import signal
import socketserver
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from conftest import child_env
from test_signals import _start_and_signal

import elbowsat
from elbowsat._signals import AbortRequested, PeriodInterrupted, StopOnSignal
from elbowsat.cli import main
from elbowsat.plants.base import MAX_DELAY, MAX_SUBSTEPS


def _one_line_exit_2(args: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    assert main(args) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("elbowsat: error: ")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


REFUSED = {
    "coulomb_width_1e-300": ("[plant]\ncoulomb_friction = 1.0\ncoulomb_width = 1e-300\n", "above the limit of"),
    "coulomb_overflow": ("[plant]\ncoulomb_friction = 1e300\ncoulomb_width = 1e-300\n", "coulomb_width"),
    "delay_1e8": ("[plant]\ndelay = 100000000\n", f"between 0 and {MAX_DELAY}"),
    "substeps_2e40": ("[plant]\nsubsteps = 1099511627776\n", f"between 1 and {MAX_SUBSTEPS}"),
    # a number that would overflow: a ZeroDivisionError in the reference, an OverflowError in ω_n²
    "td_1e-300": ("[trajectory]\ntd = 1e-300\n", "td must be a positive duration of at least"),
    "omega_n_1e200": ('[controller]\nname = "computed-torque"\nomega_n = 1e200\n', "omega_n must be at most"),
    "oracle_omega_n_1e200": ('[controller]\nname = "oracle"\nomega_n = 1e200\n', "omega_n must be at most"),
}


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_a_run_that_would_not_end_or_would_overflow_is_refused_before_it_starts(name, tmp_path, capsys):
    text, expected = REFUSED[name]
    scenario = tmp_path / "s.toml"
    scenario.write_text("duration = 0.5\n" + text, encoding="utf-8")
    line = _one_line_exit_2(["simulate", str(scenario), "--no-figures", "--out", str(tmp_path / "o")], capsys)
    assert expected in line
    assert not (tmp_path / "o").exists()
    assert not list(tmp_path.glob(".o.*"))


def test_a_stiff_but_feasible_run_says_its_cost_before_it_starts(tmp_path, capsys):
    """coulomb_width = 1e-6 needs about 2·10⁴ sub-steps a period: announced with its count and wall time."""
    robot = elbowsat.load_robot("planar_elbow")
    plant = elbowsat.PinocchioPlant(robot, coulomb_friction=1.0, coulomb_width=1e-6)
    with pytest.warns(elbowsat.ElbowsatWarning, match="RK4 sub-steps per control period"):
        substeps = plant.check_cost(np.zeros(2), 0.001, 500)
    assert 1_000 < substeps <= MAX_SUBSTEPS


def test_a_stop_request_is_seen_inside_a_long_period():
    robot = elbowsat.load_robot("planar_elbow")
    plant = elbowsat.PinocchioPlant(robot, coulomb_friction=1.0, coulomb_width=1e-6)
    asked = []
    plant.stop = lambda: asked.append(1) or len(asked) > 2
    with pytest.raises(PeriodInterrupted):
        plant.step(np.zeros(2), np.zeros(2), np.zeros(2), 0.001)
    assert len(asked) == 3  # three looks, 256 sub-steps apart, then the period is dropped


def test_a_second_signal_aborts_and_is_not_taken_for_a_stop():
    with StopOnSignal() as stop:
        stop._handle(signal.SIGTERM, None)
        assert stop()
        with pytest.raises(AbortRequested) as info:
            stop._handle(signal.SIGTERM, None)
    assert info.value.signum == signal.SIGTERM


def test_the_simulator_lets_an_abort_through(elbow):
    """A stop request ends the run with what was done; an abort (second signal) is not swallowed."""
    scenario = elbowsat.Scenario.from_dict({"duration": 0.02})
    setup = scenario.build()

    def abort() -> bool:
        raise AbortRequested(signal.SIGINT)

    with pytest.raises(AbortRequested):
        scenario.run(setup=setup, stop=abort)


STIFF = "duration = 0.5\n[plant]\ncoulomb_friction = 1.0\ncoulomb_width = 1e-6\n"


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_stops_a_run_inside_its_long_periods(tmp_path, signum, status):
    """Each period takes a fraction of a second; the signal is seen inside one, not at its end."""
    scenario = tmp_path / "stiff.toml"
    scenario.write_text(STIFF, encoding="utf-8")
    out = tmp_path / "R"
    code, err = _start_and_signal(
        ["simulate", str(scenario), "--no-figures", "--out", str(out)], tmp_path, out, signum, 2.0
    )
    assert code == status, err
    assert "Traceback" not in err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "interrupted" and metrics["steps"] < 500


class _Http(http.server.BaseHTTPRequestHandler):
    def log_message(self, *args: object) -> None:  # quiet
        pass


class _Silent(socketserver.BaseRequestHandler):
    def handle(self) -> None:  # accepts, then says nothing until the client gives up
        self.request.settimeout(30)
        with contextlib.suppress(OSError):
            while self.request.recv(4096):
                pass


class _Garbage(socketserver.BaseRequestHandler):
    def handle(self) -> None:  # answers with bytes that are no Dask frame, and keeps the connection open
        with contextlib.suppress(OSError):
            self.request.sendall(b"\xff" * 64 + b"hello\r\n")
            self.request.settimeout(30)
            while self.request.recv(4096):
                pass


class _Threaded(socketserver.ThreadingTCPServer):
    daemon_threads = True
    block_on_close = False


PEERS = {
    "http": lambda: http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Http),
    "silent": lambda: _Threaded(("127.0.0.1", 0), _Silent),
    "garbage": lambda: _Threaded(("127.0.0.1", 0), _Garbage),
}


@pytest.mark.slow
@pytest.mark.parametrize("peer", sorted(PEERS))
def test_a_port_that_is_not_a_dask_scheduler_is_one_line_exit_2(peer, tmp_path):
    """A plain HTTP server on the port: Client() alone waited past 60 s, then printed a folder and a traceback."""
    pytest.importorskip("distributed")
    server = PEERS[peer]()
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        sweep = tmp_path / "sweep.toml"
        sweep.write_text('controllers = ["oracle"]\n[base]\nduration = 0.05\n')
        address = f"tcp://127.0.0.1:{server.server_address[1]}"
        command = ["sweep", str(sweep), "--out", str(tmp_path / "o"), "--scheduler", address]
        proc = subprocess.run(
            [sys.executable, "-m", "elbowsat", *command], capture_output=True, text=True, env=child_env(), timeout=120
        )
    finally:
        server.shutdown()
        server.server_close()
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "Dask scheduler" in proc.stderr and "--scheduler local" in proc.stderr, proc.stderr
    assert proc.stdout == "" and not Path(tmp_path / "o").exists()  # no folder named, none made


SWEEPS_REFUSED = {
    "random_n_1e12": ("[random]\nn = 1000000000000\n", "above the limit of 1,000,000"),
    "random_seed_-1": ("[random]\nn = 2\nseed = -1\n", "[random] seed must be an integer in [0, 2**63)"),
    "seeds_count_1e12": ("seeds = 1000000000000\n[random]\nn = 1\n", "above the limit"),
    "seeds_negative": ("seeds = [0, -3]\n[random]\nn = 1\n", "'seeds' must be a list of integers in [0, 2**63)"),
    "grid_times_draws_1.1e6": (
        "[random]\nn = 100000\n[grid]\n" + '"plant.disturbance" = [' + ", ".join(f"{i}.0" for i in range(11)) + "]\n",
        "above the limit",
    ),
}


@pytest.mark.parametrize("name", sorted(SWEEPS_REFUSED))
def test_a_sweep_too_large_or_malformed_is_refused_before_any_file(name, tmp_path, capsys):
    """n = 10¹² allocated 7.28 TiB and left results.csv, summary.json and sweep.json; seed = -1 a traceback."""
    text, expected = SWEEPS_REFUSED[name]
    head, _, rest = text.partition("[random]\n")
    random_ = '"plant.payload" = { uniform = [0.0, 1.0] }\n'
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        'controllers = ["oracle"]\n' + head + "[base]\nduration = 0.05\n[random]\n" + random_ + rest,
        encoding="utf-8",
    )
    out = tmp_path / "o"
    line = _one_line_exit_2(["sweep", str(sweep), "--no-figures", "--out", str(out)], capsys)
    assert expected in line
    assert not out.exists()


def test_a_client_that_never_connected_dies_quietly(monkeypatch):
    """Client() timed out; its __del__ then printed a TimeoutError ("Exception ignored in ...") at exit."""
    pytest.importorskip("distributed")
    import dask.distributed

    from elbowsat.exceptions import SchedulerError
    from elbowsat.sweep import dask_cluster

    class Stuck:
        def __init__(self, *args: object, **kwargs: object) -> None:
            self.me = self  # a cycle: only the garbage collector frees it, at an unknown time
            raise TimeoutError("no answer")

        def __del__(self) -> None:
            raise TimeoutError("__del__ of a client that never connected")

    monkeypatch.setattr(dask.distributed, "Client", Stuck)
    monkeypatch.setattr(dask_cluster, "_probe_scheduler", lambda address, timeout: None)
    ignored: list[object] = []
    monkeypatch.setattr(sys, "unraisablehook", ignored.append)  # what Python would print as "Exception ignored"
    with pytest.raises(SchedulerError, match="cannot reach the Dask scheduler"):
        dask_cluster.DaskBackend("tcp://127.0.0.1:1", timeout=0.1)
    gc.collect()
    assert ignored == []


def test_limits_of_1e308_run_without_overflow_warnings(tmp_path, capsys):
    """lower/upper = ±1e308 printed numpy's "overflow encountered in subtract" three times: they are unbounded."""

    from elbowsat.models.robots import robots_dir

    text = (robots_dir() / "planar_elbow.urdf").read_text(encoding="utf-8")
    urdf = tmp_path / "wide.urdf"
    urdf.write_text(re.sub(r'lower="[^"]*" upper="[^"]*"', 'lower="-1e308" upper="1e308"', text), encoding="utf-8")
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'robot = "{urdf}"\nduration = 0.01\n', encoding="utf-8")
    with np.errstate(all="raise"):  # an overflow anywhere is an error here, not a warning
        assert main(["simulate", str(scenario), "--no-figures", "--out", str(tmp_path / "o")]) == 0
    assert "overflow" not in capsys.readouterr().err


def test_a_warning_never_prints_a_300_digit_number(tmp_path, capsys):
    """disturbance = 1e300 printed the hold's ratio to ψ·ū with 300 digits."""
    scenario = tmp_path / "s.toml"
    scenario.write_text("duration = 0.002\n[plant]\ndisturbance = 1e300\n", encoding="utf-8")
    main(["simulate", str(scenario), "--no-figures", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert "1.92e+299 × its ψ·ū" in err
    assert not re.search(r"\d{20}", err), err
