"""``elbowsat sweep`` on the local process pool: expansion, determinism, failures, resuming, bad input.

Every sweep here is tiny (the elbow, 0.15 s of simulated time, tens of jobs). The interrupted
sweep is a real ``python -m elbowsat sweep`` process started by the test, stopped with SIGINT and
then SIGTERM once rows appear in its table, and rerun to completion.
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
from conftest import child_env, without_timing

import elbowsat
from elbowsat.cli import main
from elbowsat.exceptions import SweepError
from elbowsat.sim import Scenario, default_scenario, scenario_keys
from elbowsat.sweep import load_sweep, load_table, run_job, run_sweep, table_columns
from elbowsat.sweep.table import RESULTS_FILE, metric_keys

#: A small sweep over the paper's elbow with every axis of the format.
SWEEP = {
    "base": {"robot": "planar_elbow", "duration": 0.15, "trajectory": {"td": 1.0}},
    "controllers": ["proposed", "slotine-li", "sadegh-horowitz"],
    "seeds": [0, 1],
    "grid": {"trajectory.td": [0.8, 1.0], "plant.input_scaling": [1.3]},
    "random": {
        "n": 2,
        "seed": 7,
        "plant.payload": {"uniform": [0.0, 2.0]},
        "trajectory.qf": {"uniform": [[0.5, 1.5], [1.0, 2.0]]},
    },
}


def _without_wall(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows sorted by job_id, without the columns that depend on the machine's load (and on a worker's first job)."""
    return sorted(map(without_timing, rows), key=lambda r: r["job_id"])


def _csv_rows(directory: Path) -> list[list[str]]:
    with (directory / RESULTS_FILE).open(newline="") as handle:
        return list(csv.reader(handle))


# --- the file and its jobs ---------------------------------------------------------------------


def test_scenario_keys_cover_every_key_of_a_scenario_and_every_controller_option() -> None:
    keys = scenario_keys()
    data = default_scenario("planar_elbow").data
    for key, value in data.items():
        if isinstance(value, dict) and key != "controller_options":
            assert all(f"{key}.{sub}" in keys for sub in value), key
        elif key != "controller_options":
            assert key in keys
    for cls in elbowsat.CONTROLLERS.values():
        assert all(f"controller.{option}" in keys for option in cls.options)


def test_jobs_expand_grid_draws_seeds_and_controllers_with_stable_ids() -> None:
    spec = load_sweep(SWEEP)
    jobs = list(spec.jobs())
    assert len(jobs) == len(spec) == 2 * 1 * 2 * 2 * 3
    assert len({job.job_id for job in jobs}) == len(jobs)
    assert [job.job_id for job in load_sweep(SWEEP).jobs()] == [job.job_id for job in jobs]
    # the draws: key after key in the file's order, from default_rng([random].seed) alone
    rng = np.random.default_rng(7)
    payloads = rng.uniform(0.0, 2.0, size=2)
    qfs = rng.uniform([0.5, 1.5], [1.0, 2.0], size=(2, 2))
    for job in jobs:
        assert job.scenario["seed"] == job.seed and job.scenario["controller"] == job.controller
        assert job.scenario["trajectory"]["td"] == job.swept["trajectory.td"]
        assert job.scenario["plant"]["input_scaling"] == job.swept["plant.input_scaling"]
        assert job.scenario["plant"]["payload"] == job.swept["plant.payload"]
        assert job.swept["plant.payload"] in payloads.tolist()
        assert job.swept["trajectory.qf"] in qfs.tolist()
        assert job.scenario["trajectory"]["q0"] == [0.0, 0.0]  # the base's own keys stay
        Scenario.from_dict(job.scenario)  # every job's scenario is valid as it is
    assert table_columns(spec.swept_keys)[:7] == [
        "job_id",
        "controller",
        "seed",
        "trajectory.td",
        "plant.input_scaling",
        "plant.payload",
        "trajectory.qf",
    ]
    assert table_columns(spec.swept_keys)[-2:] == ["status", "wall_time_s"]


def test_a_controller_takes_the_controller_keys_it_knows() -> None:
    spec = load_sweep({"controllers": ["proposed", "oracle"], "grid": {"controller.K": [[15.0, 3.0], [20.0, 3.0]]}})
    jobs = list(spec.jobs())
    assert [j.scenario["controller_options"] for j in jobs] == [
        {"K": [15.0, 3.0]},
        {},
        {"K": [20.0, 3.0]},
        {},
    ]
    assert len({j.job_id for j in jobs}) == 4  # a key the oracle ignores still tells its jobs apart


def test_a_later_controller_keeps_the_keys_the_first_one_does_not_know() -> None:
    """The point is validated as run by the first controller, but each takes its keys from the whole table.

    Before this was fixed, ``pd-gravity`` first dropped ``Gamma`` for ``proposed`` too.
    """
    base = {"controller": {"K": [30.0, 6.0], "Gamma": 0.5}}
    spec = load_sweep({"base": base, "controllers": ["pd-gravity", "proposed"]})
    options = {j.controller: j.scenario["controller_options"] for j in spec.jobs()}
    assert options == {"pd-gravity": {"K": [30.0, 6.0]}, "proposed": {"K": [30.0, 6.0], "Gamma": 0.5}}
    reordered = load_sweep({"base": base, "controllers": ["proposed", "pd-gravity"]})
    assert {j.controller: j.job_id for j in reordered.jobs()} == {j.controller: j.job_id for j in spec.jobs()}
    assert spec.to_dict()["base_resolved"]["controller_options"] == base["controller"]


# --- runs ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def two_workers(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sweep") / "two"
    run_sweep(SWEEP, out, workers=2)
    return out


@pytest.mark.slow
def test_rows_are_the_runs_themselves_and_do_not_depend_on_the_worker_count(two_workers: Path, tmp_path: Path) -> None:
    one = run_sweep(SWEEP, tmp_path / "one", workers=1, figures=False)
    rows1, rows2 = load_table(one.directory), load_table(two_workers)
    assert len(rows1) == len(load_sweep(SWEEP)) and _without_wall(rows1) == _without_wall(rows2)
    header = _csv_rows(two_workers)[0]
    assert header == table_columns(load_sweep(SWEEP).swept_keys)
    assert set(metric_keys()) <= set(header)
    # independent truth: the same scenario run in this process gives the same metrics
    jobs = {job.job_id: job for job in load_sweep(SWEEP).jobs()}
    for row in rows1[:3]:
        metrics = Scenario.from_dict(jobs[row["job_id"]].scenario).run().metrics()
        for key in ("rms_tracking_error", "max_abs_torque", "steps", "status", "saturated_fraction"):
            assert row[key] == metrics[key], key
    assert one.summary["jobs"] == one.summary["done"] == 24 and one.summary["failed"] == one.summary["reused"] == 0


def test_summary_ratios_match_the_table(two_workers: Path) -> None:
    summary = json.loads((two_workers / "summary.json").read_text())
    rows = load_table(two_workers)
    swept = load_sweep(SWEEP).swept_keys
    by_point: dict[str, dict[str, float]] = {}
    for row in rows:
        point = json.dumps([row["seed"], *(row[k] for k in swept)])
        by_point.setdefault(point, {})[row["controller"]] = row["rms_tracking_error"]
    assert len(by_point) == 8
    ratios = {
        name: [runs[name] / min(runs["slotine-li"], runs["sadegh-horowitz"]) for runs in by_point.values()]
        for name in SWEEP["controllers"]
    }
    for name, values in ratios.items():
        stats = summary["controllers"][name]
        assert stats["compared"] == 8
        assert math.isclose(stats["median"], float(np.median(values)))
        assert math.isclose(stats["p90"], float(np.quantile(values, 0.9)))
        assert math.isclose(stats["worst"], max(values))
        assert stats["win_rate"] == sum(v < 1 for v in values) / 8
    assert summary["controllers"]["proposed"]["diverged"] == 0
    assert summary["versions"]["elbowsat"] == elbowsat.__version__
    for figure in ("sweep_ratio_box.png", "sweep_ratio_vs_key.png"):
        assert (two_workers / figure).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_failing_jobs_become_rows_and_do_not_stop_the_sweep(tmp_path: Path) -> None:
    sweep = {
        "base": {"duration": 0.1},
        "controllers": ["proposed", "oracle"],
        "grid": {"controller.K": [[15.0, 3.0], [-1.0, 3.0]]},  # K < 0 raises when proposed is built
    }
    result = run_sweep(sweep, tmp_path / "fail", workers=1, keep_runs=True, figures=False)
    rows = {(r["controller"], json.dumps(r["controller.K"])): r for r in load_table(result.directory)}
    assert rows[("proposed", "[-1.0, 3.0]")]["status"] == "error"
    assert rows[("proposed", "[-1.0, 3.0]")]["rms_tracking_error"] is None
    others = [r for key, r in rows.items() if key != ("proposed", "[-1.0, 3.0]")]
    assert len(others) == 3 and all(r["status"] in ("settled", "not_settled") for r in others)
    assert result.summary["failed"] == 1 and result.summary["done"] == 3
    errors = [json.loads(line) for line in (result.directory / "errors.jsonl").read_text().splitlines()]
    assert len(errors) == 1 and "InvalidGainError" in errors[0]["error"] and "K" in errors[0]["error"]
    # --keep-runs: one run folder per job that ran, whose metrics are the row's
    kept = sorted(p.name for p in (result.directory / "runs").iterdir())
    assert kept == sorted(r["job_id"] for r in rows.values() if r["status"] != "error")
    row = rows[("oracle", "[15.0, 3.0]")]
    saved = json.loads((result.directory / "runs" / row["job_id"] / "metrics.json").read_text())
    assert saved["rms_tracking_error"] == row["rms_tracking_error"]

    # a per-job timeout: every job that gets past its build stops at its first check
    outcomes = [run_job(job) for job in load_sweep({**sweep, "timeout": 1e-6}).jobs()]
    assert [o.row["status"] for o in outcomes] == ["timeout", "timeout", "error", "timeout"]
    assert all("timeout of 1e-06 s" in (o.error or "") for o in outcomes if o.row["status"] == "timeout")


@pytest.mark.slow
def test_an_interrupted_sweep_resumes_with_only_the_missing_jobs(tmp_path: Path) -> None:
    """Stop a real CLI process with SIGINT; kill its rerun's pool worker (SIGKILL, found in /proc), which
    the sweep survives, then stop that rerun with SIGTERM; cut the last row in half; then rerun to the end."""
    sweep = tmp_path / "long.toml"
    sweep.write_text(
        'controllers = ["proposed", "slotine-li", "oracle"]\nseeds = 3\n[base]\nduration = 0.15\n'
        '[grid]\n"trajectory.td" = [0.6, 0.8, 1.0, 1.2]\n'
    )
    out = tmp_path / "out"
    command = [sys.executable, "-m", "elbowsat", "sweep", str(sweep), "--out", str(out), "--workers", "1"]
    total = 3 * 3 * 4

    def pool_worker(pid: int) -> int:
        """The pool's worker among the children of ``pid`` (not multiprocessing's resource tracker)."""
        for child in Path(f"/proc/{pid}/task/{pid}/children").read_text().split():
            if b"spawn_main" in Path(f"/proc/{child}/cmdline").read_bytes():
                return int(child)
        raise AssertionError("no pool worker found")

    def wait_for(process: subprocess.Popen[str], rows: int) -> None:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and process.poll() is None:
            table = out / RESULTS_FILE
            if table.exists() and len(table.read_text().splitlines()) - 1 >= rows:
                break
            time.sleep(0.01)

    def run_until(rows: int, sig: int, kill_worker: bool = False) -> int:
        process = subprocess.Popen(command, env=child_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_for(process, rows)
        if kill_worker:  # the pool breaks; the jobs in flight are rerun alone, and the sweep goes on
            os.kill(pool_worker(process.pid), signal.SIGKILL)
            wait_for(process, rows + 2)
            assert process.poll() is None
        process.send_signal(sig)
        _, err = process.communicate(timeout=60)
        assert "rerun the same command to resume" in err and "Traceback" not in err
        return process.returncode

    assert run_until(3, signal.SIGINT) == 130
    first = len(_csv_rows(out)) - 1
    assert 3 <= first < total
    assert json.loads((out / "summary.json").read_text())["missing"] == total - first
    assert run_until(first + 3, signal.SIGTERM, kill_worker=Path("/proc/self/task").is_dir()) == 130
    second = len(_csv_rows(out)) - 1
    assert first < second < total
    # a process killed while writing leaves a partial line: it is dropped and that job rerun
    last = (out / RESULTS_FILE).read_text().splitlines()[-1]
    with (out / RESULTS_FILE).open("a") as handle:
        handle.write(last[: len(last) // 2])
    done = subprocess.run(command, env=child_env(), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reused"] == second and summary["this_run"]["computed"] == total - second
    assert summary["jobs"] == summary["done"] == total and summary["missing"] == 0
    ids = [row[0] for row in _csv_rows(out)[1:]]
    assert len(ids) == len(set(ids)) == total
    assert set(ids) == {job.job_id for job in load_sweep(sweep).jobs()}
    assert {row["status"] for row in load_table(out)} <= {"settled", "not_settled"}  # the killed worker's jobs reran


# --- bad input -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            '[grid]\n"plant.payloads" = [0.0, 1.0]\n',
            "unknown dotted key 'plant.payloads' (did you mean 'plant.payload'?)",
        ),
        ('[grid]\n"trajectory.td" = []\n', "zero combinations"),
        ('[random]\nn = 3\n"plant.payload" = { gauss = [0.0, 1.0] }\n', "unknown distribution 'gauss'"),
        ('[random]\nn = 0\n"plant.payload" = { uniform = [0.0, 1.0] }\n', "zero combinations"),
        ("controllers = []\n", "zero combinations"),
        ('[grid]\n"plant.payload" = ["heavy"]\n', "must be a number"),
        ("[grid]\nseed = [1, 2]\n", "use seeds = [...]"),
        ("grid_ = 1\n", "unknown sweep key 'grid_'"),
        ('timing = "yes"\n', "'timing' must be true or false"),
        ('base = "no_such_scenario"\n', "base scenario not found"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_no_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, message: str
) -> None:
    sweep = tmp_path / "bad.toml"
    sweep.write_text(text)
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("elbowsat: error: ") and message in err
    assert not out.exists()


@pytest.mark.slow
def test_a_folder_computed_by_other_versions_is_not_resumed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """sweep.json records the versions; a resume under another Pinocchio would mix two versions' rows."""
    sweep = tmp_path / "a.toml"
    sweep.write_text('controllers = ["oracle"]\n[base]\nduration = 0.05\n[grid]\n"trajectory.td" = [1.0, 0.9]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "1", "--no-figures"]) == 0
    spec_file = out / "sweep.json"
    content = json.loads(spec_file.read_text())
    assert content["versions"]["pinocchio"] == pin.__version__
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "1", "--no-figures"]) == 0  # same: resumes
    assert json.loads((out / "summary.json").read_text())["reused"] == 2
    content["versions"]["pinocchio"] = "0.0.1"
    spec_file.write_text(json.dumps(content))
    before = (out / RESULTS_FILE).read_text()
    capsys.readouterr()
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "1", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert f"pinocchio 0.0.1 → {pin.__version__}" in err and "--overwrite" in err and err.count("\n") == 1
    assert (out / RESULTS_FILE).read_text() == before
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "1", "--no-figures", "--overwrite"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reused"] == 0 and summary["done"] == 2


def test_unknown_dotted_key_lists_the_valid_ones() -> None:
    with pytest.raises(SweepError) as info:
        load_sweep({"grid": {"plant.mass": [1.0]}})
    assert all(key in str(info.value) for key in ("plant.payload", "trajectory.td", "controller.K", "duration"))


@pytest.mark.slow
def test_a_folder_of_another_sweep_is_refused_unless_overwrite(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    first, second = tmp_path / "a.toml", tmp_path / "b.toml"
    first.write_text('controllers = ["oracle"]\n[base]\nduration = 0.05\n[grid]\n"trajectory.td" = [1.0]\n')
    second.write_text('controllers = ["oracle"]\n[base]\nduration = 0.05\n[grid]\n"trajectory.td" = [0.9]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(first), "--out", str(out), "--workers", "1", "--no-figures"]) == 0
    before = (out / RESULTS_FILE).read_text()
    assert main(["sweep", str(second), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert "holds another sweep" in err and "--overwrite" in err and err.count("\n") == 1
    assert (out / RESULTS_FILE).read_text() == before
    assert main(["sweep", str(second), "--out", str(out), "--workers", "1", "--no-figures", "--overwrite"]) == 0
    rows = load_table(out)
    assert [r["trajectory.td"] for r in rows] == [0.9]
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    assert main(["sweep", str(first), "--out", str(tmp_path / "other")]) == 2
    assert "holds no sweep" in capsys.readouterr().err


def test_the_example_sweep_file_is_the_documented_study() -> None:
    spec = load_sweep(Path(__file__).resolve().parents[2] / "examples" / "sweep.toml")
    assert len(spec) == 9 * 20 * 3 * 4 == 2160 and spec.timeout == 300
    first = next(spec.jobs())
    assert first.scenario["plant"]["torque_limit"] == [13.0, 4.0]  # from planar_elbow_binding
    assert 0.5 <= first.swept["trajectory.qf"][0] <= 2.0 and 0.0 <= first.swept["plant.payload"] <= 2.0


@pytest.mark.slow
def test_a_jobs_warnings_come_back_once_and_the_sweep_names_the_job(tmp_path: Path) -> None:
    """The worker hands its warnings back; the parent says each once, one line, naming job and controller."""
    base = {"duration": 0.2, "trajectory": {"td": 0.3}}  # a path the bounds cannot follow: one warning
    spec = load_sweep({"base": base, "controllers": ["pd-gravity"], "seeds": [0]})
    job = next(iter(spec.jobs()))
    outcome = run_job(job)
    messages = [message for _, message in outcome.warnings]
    assert len(messages) == len(set(messages)) and any("the bounds will bind" in m for m in messages), messages
    with pytest.warns(UserWarning) as caught:
        run_sweep(spec, tmp_path / "out", workers=1, figures=False)
    said = [str(w.message) for w in caught if "the bounds will bind" in str(w.message)]
    assert said == [f"job {job.job_id} (pd-gravity): {messages[0]}"]


def test_the_figures_labels_fit_inside_them(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """No label is clipped: the box plot's y-label ran past the top when a tick took two lines (issue 22, item 9)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from elbowsat.sweep import figures
    from elbowsat.sweep.summary import Ratio

    spec = load_sweep(SWEEP)
    key = figures.figure_key(spec)
    ratios = [
        Ratio(name, 0, {key: td}, value)
        for name in spec.controllers
        for td, value in ((0.4, 0.8), (0.7, 1.3), (0.5, math.nan if name == "proposed" else 2.0))  # one diverged
    ]
    monkeypatch.setattr(figures, "rms_ratios", lambda directory, swept: ratios)
    drawn: list[Any] = []
    monkeypatch.setattr(figures, "_save", lambda figure, path: drawn.append(figure) or path)
    figures.save_sweep_figures(tmp_path, spec)
    assert len(drawn) == 2
    for figure in drawn:
        canvas = FigureCanvasAgg(figure)
        figure.set_dpi(90)  # as _save writes it
        canvas.draw()
        frame = figure.bbox
        for label in (figure.axes[0].yaxis.label, figure.axes[0].xaxis.label, figure.axes[0].title):
            if not label.get_text():
                continue
            box = label.get_window_extent(canvas.get_renderer())
            inner = frame.padded(-2)  # 2 px clear of every edge
            assert inner.x0 <= box.x0 and box.x1 <= inner.x1 and inner.y0 <= box.y0 and box.y1 <= inner.y1, (
                label.get_text(),
                box.bounds,
            )
