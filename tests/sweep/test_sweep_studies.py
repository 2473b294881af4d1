"""What the docs' studies need from ``elbowsat sweep``: ``[cases]``, a per-job ``analysis``, runs kept
by a predicate, and several sweeps on one process pool.

The sweeps are tiny (the elbow, 0.15 s of simulated time, eight jobs) and run on a real spawn pool
of two processes shared by the sweeps of a test. The analysis functions are in
``tests/sweep_helpers.py``, which the pool's workers import by name.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import without_timing

from elbowsat.cli import main
from elbowsat.exceptions import SweepError
from elbowsat.sim.result import load_result
from elbowsat.sweep import ProcessPoolBackend, load_analysis, load_sweep, load_table, run_sweep, table_columns
from elbowsat.sweep.analysis import ANALYSIS_FILE

BASE = {"robot": "planar_elbow", "duration": 0.15, "trajectory": {"td": 1.0}}
#: Two cases: the base itself, and t_d and Ψ changed together.
SWEEP: dict[str, Any] = {
    "base": BASE,
    "controllers": ["proposed", "oracle"],
    "grid": {"plant.payload": [0.0, 1.0]},
    "cases": {"base": {}, "slow": {"trajectory.td": 1.2, "plant.input_scaling": 1.3}},
    "analysis": "sweep_helpers:peaks",
}
#: Without the job id and case, which name the job, and the timing, which depends on the machine.
_MACHINE = ("job_id", "case")


def _metrics(row: dict[str, Any]) -> dict[str, Any]:
    return {key: value for key, value in without_timing(row).items() if key not in _MACHINE}


def _by(rows: list[dict[str, Any]]) -> dict[tuple[Any, ...], dict[str, Any]]:
    return {(row.get("case"), row["controller"], row["plant.payload"]): row for row in rows}


@pytest.mark.slow
def test_cases_analysis_and_kept_runs_on_one_shared_pool(tmp_path: Path) -> None:
    """A case is its keys set on the base; the analysis sees the run the row reports; only the chosen runs are kept."""
    spec = load_sweep(SWEEP)
    assert len(spec) == 8 and spec.swept_keys == ["case", "plant.payload"]
    assert table_columns(spec.swept_keys)[:5] == ["job_id", "controller", "seed", "case", "plant.payload"]
    # the same scenario in two cases stays two jobs
    assert len({job.job_id for job in spec.jobs()}) == 8

    def keep(job: Any) -> bool:
        return bool(job.swept["case"] == "slow" and job.controller == "oracle")

    plain = {"base": BASE, "controllers": ["proposed", "oracle"], "grid": {"plant.payload": [0.0, 1.0]}}
    by_hand = {**plain, "grid": {**plain["grid"], "trajectory.td": [1.2], "plant.input_scaling": [1.3]}}
    with ProcessPoolBackend(2) as pool:
        result = run_sweep(SWEEP, tmp_path / "cases", backend=pool, keep_runs=keep, figures=False)
        base = run_sweep(plain, tmp_path / "plain", backend=pool, figures=False)
        slow = run_sweep(by_hand, tmp_path / "by-hand", backend=pool, figures=False)
        again = run_sweep(SWEEP, tmp_path / "cases", backend=pool, keep_runs=keep, figures=False)
    assert result.summary["done"] == 8 and result.summary["backend"] == "process pool, 2 workers"
    assert again.summary["reused"] == 8 and again.summary["this_run"]["computed"] == 0
    rows = _by(load_table(result.directory))
    # the case "base" gives the base's runs; "slow" the runs with its two keys set by hand
    for (name, payload), want in {(k[1], k[2]): r for k, r in _by(load_table(base.directory)).items()}.items():
        assert _metrics(rows[("base", name, payload)]) == _metrics(want)
    for (_, name, payload), want in _by(load_table(slow.directory)).items():
        got = {k: v for k, v in _metrics(rows[("slow", name, payload)]).items() if k in want}
        assert got == {k: v for k, v in _metrics(want).items() if k not in ("trajectory.td", "plant.input_scaling")}
    # the analysis ran in the worker on the row's own run: |u_i| ≤ ū_i, and ‖p(T)‖ is the metric
    analysis = load_analysis(result.directory)
    assert set(analysis) == {row["job_id"] for row in rows.values()}
    for row in rows.values():
        found = analysis[row["job_id"]]
        assert found["payload"] == row["plant.payload"]
        assert found["final_p"] == row["final_tracking_error"] and found["samples"] == 150
        assert np.all(np.asarray(found["u_peak"]) <= np.asarray([13.0, 4.0]) + 1e-12)
    # the kept runs are the predicate's, and their series are the analysis' run
    kept = {path.name for path in (result.directory / "runs").iterdir()}
    assert kept == {row["job_id"] for key, row in rows.items() if key[0] == "slow" and key[1] == "oracle"}
    for job_id in kept:
        series = load_result(result.directory / "runs" / job_id).arrays()
        assert np.abs(series["u"]).max(axis=0).tolist() == analysis[job_id]["u_peak"]


@pytest.mark.slow
def test_an_analysis_line_cut_short_is_dropped_and_a_failing_analysis_is_a_row(tmp_path: Path) -> None:
    sweep = {"base": {"duration": 0.05}, "controllers": ["oracle"], "grid": {"plant.payload": [0.0, 0.5]}}
    out = tmp_path / "out"
    pool = ProcessPoolBackend(1)
    run_sweep({**sweep, "analysis": "sweep_helpers:peaks"}, out, backend=pool, figures=False)
    journal = out / ANALYSIS_FILE
    lines = journal.read_text().splitlines(keepends=True)
    table = (out / "results.csv").read_text().splitlines(keepends=True)
    # a process killed after the analysis line began and before the row: both cut, that job rerun
    journal.write_text(lines[0] + lines[1][:20])
    (out / "results.csv").write_text("".join(table[:2]))
    rerun = run_sweep({**sweep, "analysis": "sweep_helpers:peaks"}, out, backend=pool, figures=False)
    assert rerun.summary["reused"] == 1 and rerun.summary["this_run"]["computed"] == 1
    assert len(load_analysis(out)) == 2 and all(json.loads(line) for line in journal.read_text().splitlines())

    with pool:
        failing = run_sweep(
            {**sweep, "analysis": "sweep_helpers:fails"}, tmp_path / "fails", backend=pool, figures=False
        )
    assert failing.summary["failed"] == 2 and failing.summary["done"] == 0
    errors = (tmp_path / "fails" / "errors.jsonl").read_text()
    assert errors.count("sweep_helpers:fails raised ZeroDivisionError: the analysis divided by zero") == 2


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ({"cases": {"a": {"plant.payloads": 1.0}}}, "unknown dotted key 'plant.payloads'"),
        ({"cases": {"a": {"plant.payload": "heavy"}}}, "case 'a': 'plant.payload' = 'heavy'"),
        ({"cases": {"a": 1.0}}, "case 'a' must be a table of dotted keys"),
        ({"cases": {"a": {"plant.payload": 1.0}}, "grid": {"plant.payload": [0.0]}}, "also in [grid]"),
        ({"analysis": "no_such_module_here:f"}, "cannot import 'no_such_module_here'"),
        ({"analysis": "sweep_helpers:nothing"}, "has no function 'nothing'"),
        ({"analysis": "sweep_helpers"}, "'module:function'"),
    ],
)
def test_bad_cases_and_analysis_are_one_line(extra: dict[str, Any], message: str) -> None:
    with pytest.raises(SweepError) as caught:
        load_sweep({"base": {"duration": 0.05}, "controllers": ["oracle"], **extra})
    assert message in str(caught.value) and "\n" not in str(caught.value)


@pytest.mark.slow
def test_the_cli_reads_cases_and_analysis_from_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        'controllers = ["oracle"]\nanalysis = "sweep_helpers:peaks"\n[base]\nduration = 0.05\n'
        '[cases.light]\n[cases.heavy]\n"plant.payload" = 1.0\n'
    )
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--workers", "1", "--no-figures"]) == 0
    rows = {row["case"]: row for row in load_table(tmp_path / "out")}
    analysis = load_analysis(tmp_path / "out")
    assert [analysis[rows[name]["job_id"]]["payload"] for name in ("light", "heavy")] == [0.0, 1.0]
    capsys.readouterr()  # the first sweep's output (its jobs' warnings)
    bad = tmp_path / "bad.toml"
    bad.write_text('analysis = "nowhere:f"\n[base]\nduration = 0.05\n')
    assert main(["sweep", str(bad), "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot import 'nowhere'" in err and not (tmp_path / "bad").exists()


def test_the_docs_studies_are_valid_sweeps_of_their_documented_sizes(monkeypatch: pytest.MonkeyPatch) -> None:
    """docs/make_saturation_study.py runs 540 jobs in 10 sweeps, docs/make_realism.py 252 in 6 (docs/sweep.md)."""
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[2] / "docs"))
    from studies import realism
    from studies.saturation.parts import parts

    saturation = [load_sweep(part.sweep) for part in parts()]
    assert len(saturation) == 10 and sum(len(spec) for spec in saturation) == 540
    assert len({spec.fingerprint() for spec in saturation}) == 10
    assert all(spec.analysis and spec.analysis.startswith("studies.saturation.measure:") for spec in saturation)
    sweeps = [load_sweep(realism.sweep(robot, flag)) for robot in realism.ROBOTS for flag in (False, True)]
    assert sum(len(spec) for spec in sweeps) == 252
    assert all(list(spec.cases) == list(realism.CONDITIONS) for spec in sweeps)
