"""SIGINT and SIGTERM sent to a real running ``python -m elbowsat`` (``elbowsat/_signals.py``, ``cli.py``).

Each test starts the command as a child process on a long run (120 s of the elbow, about a minute
of work), waits until its temporary run folder exists (the run has started), lets it run for about
a second, sends the signal, and then checks the exit status (130 for SIGINT, 143 for SIGTERM) and
what is on disk, file by file: the samples done so far with status ``interrupted``, no figure,
nothing left under a temporary name. The last test sends SIGINT to the test's own process while an
in-process ``main`` draws its figures.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import child_env

import elbowsat

LONG = "duration = 120.0\n"


def _staging(parent: Path, name: str) -> list[Path]:
    return [p for p in parent.iterdir() if p.name.startswith(f".{name}.") and p.name.endswith(".partial")]


def _start_and_signal(args: list[str], cwd: Path, out: Path, signum: int, settle: float) -> tuple[int, str]:
    """Start ``elbowsat ARGS``, wait for its run folder under a temporary name, then ``settle`` s, then signal."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "elbowsat", *args],
        cwd=cwd,
        env=child_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 180
        while not _staging(out.parent, out.name):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the run never started"
            time.sleep(0.05)
        time.sleep(settle)
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return proc.returncode, err


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_simulate_saves_the_samples_done_so_far(tmp_path, signum, status):
    scenario = tmp_path / "long.toml"
    scenario.write_text(LONG, encoding="utf-8")
    out = tmp_path / "R"
    code, err = _start_and_signal(["simulate", str(scenario), "--out", str(out)], tmp_path, out, signum, 1.0)
    name = signal.Signals(signum).name
    assert code == status, err
    assert "Traceback" not in err
    assert f"interrupted by {name}" in err and str(out) in err
    # on disk, file by file: the data files of the run so far, no figure, no temporary folder
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "run.npz", "scenario.json"]
    assert not _staging(tmp_path, "R")
    metrics = json.loads((out / "metrics.json").read_text())
    run = elbowsat.load_result(out)
    scenario_json = json.loads((out / "scenario.json").read_text())
    steps = metrics["steps"]
    assert 0 < steps < 120_000
    assert metrics["status"] == "interrupted" and metrics["interrupted"] is True
    assert metrics["interrupted_at_s"] == pytest.approx(steps * 0.001)
    assert metrics["duration"] == pytest.approx(steps * 0.001)
    assert run.status == "interrupted" and run.steps == steps
    assert run.info.interrupted_at_step == steps and run.info.planned_steps == 120_000
    assert run.info.signal == name
    np.testing.assert_allclose(run.t, np.arange(steps) * 0.001, atol=1e-12)
    assert all(np.isfinite(array).all() for array in run.arrays().values())
    assert scenario_json == run.info.scenario and scenario_json["duration"] == 120.0


@pytest.mark.slow
def test_compare_saves_every_controller_so_far(tmp_path):
    scenario = tmp_path / "long.toml"
    scenario.write_text(LONG, encoding="utf-8")
    out = tmp_path / "C"
    args = ["compare", str(scenario), "--controllers", "proposed,pd-gravity", "--workers", "2", "--out", str(out)]
    code, err = _start_and_signal(args, tmp_path, out, signal.SIGTERM, 3.0)
    assert code == 143, err
    assert "Traceback" not in err and "interrupted by SIGTERM" in err
    assert sorted(p.name for p in out.iterdir()) == ["comparison.json", "pd-gravity", "proposed"]  # no figure
    comparison = json.loads((out / "comparison.json").read_text())
    for row in comparison["controllers"]:
        folder = out / row["controller"]
        assert sorted(p.name for p in folder.iterdir()) == ["metrics.json", "run.npz", "scenario.json"]
        run = elbowsat.load_result(folder)
        assert json.loads((folder / "scenario.json").read_text()) == run.info.scenario
        assert row["status"] == run.status == "interrupted"
        assert row["steps"] == run.steps < 120_000
    assert not _staging(tmp_path, "C")


def test_a_signal_while_the_files_are_written_lets_them_finish(tmp_path, monkeypatch, capsys):
    """SIGINT sent to this process while ``simulate`` draws its figures (in-process ``main``)."""
    from elbowsat import cli
    from elbowsat.sim import commands

    draw = commands.draw_figures

    def figures_then_signal(result, out):
        os.kill(os.getpid(), signal.SIGINT)  # handled by StopOnSignal: a flag, no exception
        return draw(result, out)

    monkeypatch.setattr(commands, "draw_figures", figures_then_signal)
    scenario = tmp_path / "short.toml"
    scenario.write_text("duration = 0.2\n", encoding="utf-8")
    out = tmp_path / "R"
    assert cli.main(["simulate", str(scenario), "--out", str(out)]) == 130
    assert "SIGINT after the run had ended" in capsys.readouterr().err
    from elbowsat.viz.plotting import FIGURES

    assert {p.name for p in out.iterdir()} == {"metrics.json", "run.npz", "scenario.json", *FIGURES}
    assert json.loads((out / "metrics.json").read_text())["status"] != "interrupted"  # the run was complete
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handlers restored


def test_a_signal_after_the_last_sample_still_draws_the_figures(tmp_path, monkeypatch, capsys):
    """SIGINT while run.npz is saved (after the last sample): the docs say the figures are drawn; they were not."""
    from elbowsat import _io as io
    from elbowsat import cli

    write = io.write_json

    def signal_then_write(path, content):
        os.kill(os.getpid(), signal.SIGINT)  # handled by StopOnSignal: a flag, no exception
        return write(path, content)

    monkeypatch.setattr(io, "write_json", signal_then_write)  # scenario.json, written after run.npz
    scenario = tmp_path / "short.toml"
    scenario.write_text("duration = 0.05\n", encoding="utf-8")
    out = tmp_path / "R"
    assert cli.main(["simulate", str(scenario), "--out", str(out)]) == 130
    from elbowsat.viz.plotting import FIGURES

    assert {p.name for p in out.iterdir()} == {"metrics.json", "run.npz", "scenario.json", *FIGURES}
    assert json.loads((out / "metrics.json").read_text())["status"] != "interrupted"


@pytest.mark.slow
def test_a_signal_after_the_last_run_of_a_comparison_still_draws_its_figures(tmp_path, monkeypatch):
    """The same for compare: SIGINT while comparison.json is written, after every run ended."""
    from elbowsat import cli
    from elbowsat.compare import comparison

    write = comparison.write_json

    def signal_then_write(path, content):
        os.kill(os.getpid(), signal.SIGINT)
        return write(path, content)

    monkeypatch.setattr(comparison, "write_json", signal_then_write)
    scenario = tmp_path / "short.toml"
    scenario.write_text("duration = 0.05\n", encoding="utf-8")
    out = tmp_path / "C"
    assert (
        cli.main(["compare", str(scenario), "--controllers", "oracle,pd-gravity", "--workers", "1", "--out", str(out)])
        == 130
    )
    assert any(p.suffix == ".png" for p in out.iterdir())
    rows = json.loads((out / "comparison.json").read_text())["controllers"]
    assert all(row["status"] != "interrupted" for row in rows)
