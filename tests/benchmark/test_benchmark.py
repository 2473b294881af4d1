"""``elbowsat benchmark`` end to end: a tiny spec on 2 real workers with real optuna, interrupted and resumed.

The tiny spec uses the oracle as its reference, so that it needs no Crocoddyl; the optimum's cache
and its fallback are tested in tests/benchmark/test_benchmark_scoring.py.
"""

from __future__ import annotations

import csv
import json
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import pytest
from conftest import child_env

from elbowsat.benchmark import load_benchmark, run_benchmark
from elbowsat.benchmark.run import RESULTS_FILE
from elbowsat.benchmark.sweeps import DEFAULTS_KEY
from elbowsat.benchmark.tasks import SPLITS, base_scenario, draw_tasks
from elbowsat.cli import main
from elbowsat.exceptions import ElbowsatWarning
from elbowsat.sim import Scenario
from elbowsat.sim.gains_file import load_gains
from elbowsat.sweep import load_sweep

TINY = """
seed = 7
robots = ["planar_elbow"]
controllers = ["proposed", "pd-gravity"]
reference = "oracle"
trials = 3
train = 2
validation = 2
test = 2
settle_time = 0.2

[moves]
max_step = 0.5
td = { uniform = [0.2, 0.3] }

[plants]
"plant.payload" = { uniform = [0.0, 0.3] }
"""
#: Jobs of the tiny spec: 3 trials × 2 tasks × 2 tuned (one pruning step: none pruned); 2 validation tasks × 2 tuned
#: × (the defaults + trials 1 and 2); 2 test tasks × (2 + oracle) at the defaults and × 2 tuned.
TINY_JOBS = 3 * 2 * 2 + 2 * 2 * 3 + 2 * 3 + 2 * 2


def _rows(folder: Path) -> int:
    return sum(len(list(csv.DictReader(path.open()))) for path in folder.rglob("results.csv"))


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The tiny benchmark, interrupted after 5 jobs of this call, then resumed to the end."""
    root = tmp_path_factory.mktemp("benchmark")
    spec = root / "tiny.toml"
    spec.write_text(TINY)
    out = root / "out"
    seen: list[int] = []

    def interrupt(done: int, total: int) -> None:
        seen.append(done)
        if len(seen) > 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_benchmark(spec, out, workers=2, figures=False, progress=interrupt)
    done_before = _rows(out)
    result = run_benchmark(spec, out, workers=2)
    return {"spec": spec, "out": out, "done_before": done_before, "result": result}


@pytest.mark.slow
def test_an_interrupted_benchmark_resumes_and_reruns_nothing_done(tiny: dict[str, Any]) -> None:
    result = tiny["result"]
    assert 0 < tiny["done_before"] < TINY_JOBS
    assert result.reused == tiny["done_before"]
    assert result.computed == TINY_JOBS - tiny["done_before"]
    assert _rows(tiny["out"]) == TINY_JOBS  # no job ran twice
    # a third call finds everything done, through the CLI
    assert main(["benchmark", str(tiny["spec"]), "--out", str(tiny["out"]), "--workers", "2", "--no-figures"]) == 0


@pytest.mark.slow
def test_the_runs_warnings_are_not_repeated(tmp_path: Path) -> None:
    """The tiny spec's runs warn (a tuned K over the sampling margin, binding paths); their rows keep the facts."""
    spec = tmp_path / "tiny.toml"
    spec.write_text(TINY)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_benchmark(spec, tmp_path / "out", workers=2, figures=False)
    assert not [w for w in caught if issubclass(w.category, ElbowsatWarning)], [str(w.message) for w in caught]


def test_the_benchmark_writes_its_report_tuned_gains_and_figures(tiny: dict[str, Any]) -> None:
    out: Path = tiny["out"]
    results = json.loads((out / RESULTS_FILE).read_text())
    assert results["tuned"] == ["proposed", "pd-gravity"]
    assert results["references"] == ["oracle"]
    entry = results["robots"]["planar_elbow"]
    assert entry["tasks"] == {"train": 2, "test": 2, "validation": 2}
    summary = entry["summary"]["all"]
    assert summary["references"] == {"optimal": 0, "oracle": 2}
    for name in ("proposed", "pd-gravity"):
        assert set(summary["controllers"][name]) == {"defaults", "tuned"}
        stats = summary["controllers"][name]["tuned"]
        assert stats["tasks"] == 2 and stats["geometric_mean"]["value"] > 0
        best = entry["tuning"][name]
        assert len(best["values"]) == 3 and best["number"] in (1, 2)  # trial 0 is the defaults' own candidate
        candidates = best["validation"]["candidates"]
        assert candidates[0]["label"] == "defaults"  # then the studies' trials, best training objective first
        assert sorted(c["label"] for c in candidates[1:]) == ["seed 0, trial 1", "seed 0, trial 2"]
        assert [c["training"] for c in candidates[1:]] == sorted(c["training"] for c in candidates[1:])
        pick = next(c for c in candidates if c["trial"] == best["number"])
        assert pick["validation"] == min(c["validation"] for c in candidates[1:])
        assert best["adopted"] == (pick["validation"] < candidates[0]["validation"])
        gains = load_gains(out / "tuned" / "planar_elbow" / f"{name}.toml")
        assert (gains.robot, gains.controller) == ("planar_elbow", name)
        if best["adopted"]:
            assert gains.gains == best["gains"]  # repr round-trips a float exactly
        else:  # the tuned variant is the defaults: the file sets nothing, and its rows are the defaults'
            assert gains.gains == {}
            assert summary["controllers"][name]["tuned"] == summary["controllers"][name]["defaults"]
    for score in entry["scores"]:  # the reference's own ratio: exactly 1, settled or not
        assert score["ratios"]["defaults/oracle"] == 1.0
    assert set(summary["pairs"]) == {"proposed", "pd-gravity"} and summary["decision"]["tasks"] == 2
    assert summary["decision"]["winner"] is None  # 2 tasks cannot show anything: 2/2² = 0.5
    report = (out / "report.md").read_text()
    assert "geometric mean × ref [95 % CI]" in report and "Wilcoxon" in report
    assert "## What these statistics can show" in report and "cannot name a winner" in report
    assert "Validation (2 tasks) chose between each controller's defaults and its best trials" in report
    for name in ("proposed", "pd-gravity"):
        row = next(line for line in report.splitlines() if line.startswith(f"| {name} | ") and "seed 0:" in line)
        assert ("not adopted" in row) != entry["tuning"][name]["adopted"]
    studies = [s for name in ("proposed", "pd-gravity") for s in entry["tuning"][name]["studies"]]
    assert all(len(s["best_so_far"]) == 3 and s["pruned"] == 0 for s in studies)
    assert ("**not converged**" in report) == (not all(s["converged"] for s in studies))
    for figure in ("profile_all", "tuned_vs_defaults", "best_so_far"):
        assert (out / "figures" / f"planar_elbow_{figure}.png").stat().st_size > 0


def _toml(data: dict[str, Any]) -> str:
    """A scenario dict (scalars, lists, one level of tables) as TOML."""

    def value(x: Any) -> str:
        if isinstance(x, str):
            return json.dumps(x)
        if isinstance(x, bool):
            return "true" if x else "false"
        if isinstance(x, list):
            return "[" + ", ".join(value(v) for v in x) + "]"
        return repr(x)

    top = [f"{k} = {value(v)}" for k, v in data.items() if not isinstance(v, dict) and v is not None]
    tables = [
        f"[{k}]\n" + "\n".join(f"{sk} = {value(sv)}" for sk, sv in v.items() if sv is not None)
        for k, v in data.items()
        if isinstance(v, dict) and v
    ]
    return "\n".join(top) + "\n\n" + "\n\n".join(tables) + "\n"


def test_tuned_gains_round_trip_into_simulate(tiny: dict[str, Any], tmp_path: Path) -> None:
    """`elbowsat simulate TASK.toml --gains FILE` reproduces the benchmark's tuned run of that task."""
    out: Path = tiny["out"]
    best = json.loads((out / RESULTS_FILE).read_text())["robots"]["planar_elbow"]["tuning"]["proposed"]
    folder = out / "score" / "planar_elbow" / ("tuned/seed-0" if best["adopted"] else "defaults")
    sweep = json.loads((folder / "sweep.json").read_text())
    for keys in sweep["gains"].values():  # the defaults' fingerprint: in the job ids, not a controller's option
        keys.pop(DEFAULTS_KEY)
    spec = load_sweep({key: sweep[key] for key in ("base", "controllers", "seeds", "cases", "gains")})
    job = next(j for j in spec.jobs() if j.controller == "proposed" and j.swept["case"] == "test-000")
    scenario = {k: v for k, v in job.scenario.items() if k not in ("controller", "controller_options")}
    task = tmp_path / "task.toml"
    task.write_text(_toml(scenario))
    gains = out / "tuned" / "planar_elbow" / "proposed.toml"
    run = tmp_path / "run"
    assert main(["simulate", str(task), "--gains", str(gains), "--out", str(run), "--no-figures"]) == 0
    metrics = json.loads((run / "metrics.json").read_text())
    row = next(
        r
        for r in csv.DictReader((folder / "results.csv").open())
        if (r["controller"], r["case"]) == ("proposed", "test-000")
    )
    assert metrics["controller"] == "proposed"
    assert metrics["rms_tracking_error"] == pytest.approx(float(row["rms_tracking_error"]), rel=1e-12)


def test_gains_for_another_robot_or_controller_are_refused(
    tiny: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gains = str(tiny["out"] / "tuned" / "planar_elbow" / "proposed.toml")
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('controllers = ["slotine-li", "oracle"]\n[base]\nduration = 0.1\n')
    cases = [
        (["simulate", "--robot", "ur5", "--gains", gains], "tuned for robot 'planar_elbow', not 'ur5'"),
        (["simulate", "--controller", "slotine-li", "--gains", gains], "pass --controller proposed"),
        (["compare", "--controllers", "slotine-li,oracle", "--gains", gains], "the controllers are 'slotine-li'"),
        (["sweep", str(sweep), "--gains", gains], "the controllers are 'slotine-li', 'oracle'"),
    ]
    for argv, message in cases:
        assert main([*argv, "--out", str(tmp_path / "never")]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err, err
        assert not (tmp_path / "never").exists()


def test_sweep_gains_apply_to_their_controller_only(tiny: dict[str, Any], tmp_path: Path) -> None:
    from elbowsat.sweep.command import _with_gains

    sweep = tmp_path / "sweep.toml"
    sweep.write_text('controllers = ["proposed", "slotine-li"]\n[base]\nduration = 0.1\n')
    gains = load_gains(tiny["out"] / "tuned" / "planar_elbow" / "proposed.toml")
    spec = _with_gains(load_sweep(sweep), tiny["out"] / "tuned" / "planar_elbow" / "proposed.toml")
    options = {job.controller: job.scenario["controller_options"] for job in spec.jobs()}
    assert {k: options["proposed"][k] for k in gains.gains} == gains.gains
    assert "Gamma" not in options["slotine-li"] or options["slotine-li"]["Gamma"] != gains.gains["Gamma"]


# --- the tasks ---------------------------------------------------------------------------------


def test_the_three_sets_are_drawn_from_the_seed_disjoint_and_none_depends_on_another_size() -> None:
    plants = {"plant.payload": {"uniform": [0.0, 1.0]}}
    spec = load_benchmark({"seed": 3, "train": 2, "validation": 2, "test": 3, "plants": plants})
    bigger = load_benchmark({"seed": 3, "train": 5, "validation": 4, "test": 3, "plants": plants})
    base = base_scenario(spec, "planar_elbow")
    model = Scenario.from_dict(base, controller="pd-gravity").build().robot.model
    sets = {split: draw_tasks(spec, "planar_elbow", split, base, model) for split in SPLITS}
    assert sets["test"] == draw_tasks(spec, "planar_elbow", "test", base, model)
    assert sets["test"] == draw_tasks(bigger, "planar_elbow", "test", base, model)
    assert draw_tasks(bigger, "planar_elbow", "validation", base, model)[:2] == sets["validation"]
    assert [t.name for t in sets["validation"]] == ["validation-000", "validation-001"]
    drawn = [{json.dumps(t.overrides) for t in tasks} for tasks in sets.values()]
    assert sum(len(d) for d in drawn) == len(set().union(*drawn)) == 7  # no task in two sets
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    for task in [t for tasks in sets.values() for t in tasks]:
        for key in ("trajectory.q0", "trajectory.qf"):
            q = task.overrides[key]
            assert all(lo + 0.1 <= x <= hi - 0.1 for x, lo, hi in zip(q, lower, upper, strict=True))
        assert task.regime == ("binding" if task.demand > 1 else "free")


def test_binding_share_is_met() -> None:
    spec = load_benchmark(
        {
            "train": 4,
            "binding_share": 0.5,
            "moves": {"td": {"uniform": [0.15, 1.5]}},
            "plants": {"plant.input_scaling": {"uniform": [0.5, 1.5]}},
        }
    )
    base = base_scenario(spec, "planar_elbow")
    model = Scenario.from_dict(base, controller="pd-gravity").build().robot.model
    tasks = draw_tasks(spec, "planar_elbow", "train", base, model)
    assert sorted(t.regime for t in tasks) == ["binding", "binding", "free", "free"]


# --- bad input ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('controllers = ["proposed", "pid"]\n', "unknown controller 'pid': choose from"),
        ('controllers = ["proposed"]\n[ranges.proposed]\nLamda = [1.0, 2.0]\n', "unknown gain 'Lamda'"),
        ('controllers = ["proposed"]\n[ranges.proposed]\nLambda = [5.0, 5.0]\n', "is empty"),
        ("trials = 0\n", "'trials' must be a positive integer"),
        ("train = 0\n", "'train' must be a positive integer"),
        ("test = 0\n", "'test' must be a positive integer"),
        ("validation = 0\n", "'validation' must be a positive integer"),
        ("prune_every = 0\n", "'prune_every' must be a positive integer"),
        ('robots = ["ur5"]\n[robot.ur5]\ntuning_seeds = 0\n', "'robot.ur5.tuning_seeds' must be a positive integer"),
        ("[robot.ur5]\ntuning_seeds = 2\n", "[robot.ur5] is not one of the robots"),
        ('robots = ["ur5"]\n[robot.ur5]\nseeds = 2\n', "unknown [robot.ur5] key 'seeds'"),
        ("[moves]\nmargin = 4.0\n", "cannot draw a move inside the limits"),
        ("trails = 3\n", "unknown benchmark key 'trails' (did you mean 'trials'?)"),
        ('[plants]\n"plant.payloads" = { uniform = [0.0, 1.0] }\n', "did you mean 'plant.payload'?"),
    ],
)
@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # a third-party import's, shown only under pytest
def test_bad_input_is_one_line_exit_2_and_no_folder(
    text: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "bad.toml"
    spec.write_text(text)
    out = tmp_path / "out"
    assert main(["benchmark", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("elbowsat: error: ") and message in err, err
    assert not out.exists()


@pytest.mark.slow
def test_the_command_stops_on_sigint_and_its_rerun_resumes(tmp_path: Path) -> None:
    """SIGINT to a real `elbowsat benchmark` process: exit 130, then the same command computes only the rest."""
    spec = tmp_path / "tiny.toml"
    spec.write_text(TINY)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "elbowsat", "benchmark", str(spec), "--out", str(out), "--workers", "2"]
    process = subprocess.Popen(command, env=child_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and process.poll() is None and _rows(out) < 3:
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert "rerun the same command to resume" in err and "Traceback" not in err
    done = _rows(out)
    assert 3 <= done < TINY_JOBS
    rerun = subprocess.run([*command, "--no-figures"], env=child_env(), capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{TINY_JOBS} jobs: {TINY_JOBS - done} computed, {done} reused" in " ".join(rerun.stdout.split())
    assert _rows(out) == TINY_JOBS


def test_importing_the_benchmark_imports_neither_matplotlib_nor_optuna() -> None:
    code = (
        "import sys, elbowsat, elbowsat.benchmark, elbowsat.benchmark.run;"
        "print(sorted(m for m in ('matplotlib', 'optuna') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], env=child_env(), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


@pytest.mark.mpc  # the shipped specs score mpc and the optimum: loading them needs Crocoddyl
@pytest.mark.parametrize("name", ["benchmark.toml", "benchmark_dask.toml"])
def test_the_shipped_specs_meet_the_budget_that_converges_and_generalizes(name: str) -> None:
    """At least 48 trials on 16 training tasks, a validation set, 32 test tasks per regime, 3 tuning seeds somewhere."""
    spec = load_benchmark(Path(__file__).resolve().parents[2] / "examples" / name)
    assert spec.trials >= 48 and spec.train >= 16 and spec.validation >= 1 and spec.prune_every < spec.train
    assert spec.binding_share is not None and min(spec.binding_share, 1 - spec.binding_share) * spec.test >= 32
    assert max(spec.seeds(robot) for robot in spec.robots) >= 3 and spec.seeds("planar_elbow") >= 3
