"""Run a benchmark into a folder: draw the tasks, tune, validate, score, report; every step resumes.

The folder holds ``benchmark.json`` (the spec as run, its fingerprint, the fingerprints of the
controllers' resolved defaults and the versions), ``tasks.json`` (every task drawn), ``studies/``
(optuna's journals), ``tuning/<robot>/seed-S/trial-NNN/tasks-CC/`` (each pruning step's sweep of the
training tasks), ``validation/<robot>/`` (the candidates' sweeps of the validation tasks),
``tuned/<robot>/<controller>.toml`` (the adopted gains), ``score/<robot>/defaults/`` and
``score/<robot>/tuned/seed-S/`` (the test tasks' sweeps, one per tuning seed; the reference's rows
are the per-task cache of the optimum), ``results.json``, ``report.md`` and ``figures/``. Every job
runs through :func:`elbowsat.sweep.run_sweep` on one backend (the process pool or Dask), so
rerunning the same command computes only what is missing, and a job's id includes its
controller's resolved defaults (:mod:`~elbowsat.benchmark.sweeps`), so a changed default
recomputes that controller's rows.

The number of runs a spec costs is in docs/benchmark-spec.md (:func:`planned_jobs` is its upper bound).
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib.util
import json
import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from elbowsat._io import remove_entries, write_json
from elbowsat._version import versions
from elbowsat.benchmark.adoption import Adoption, most_runs_per_task, runs_per_task, validate
from elbowsat.benchmark.convergence import tuning_entry
from elbowsat.benchmark.report import FIGURES_DIR, REPORT_FILE, write_report
from elbowsat.benchmark.scoring import score_tasks, summarize_scores
from elbowsat.benchmark.spec import BenchmarkSpec, load_benchmark
from elbowsat.benchmark.sweeps import Progress, Sweeper, defaults_fingerprint
from elbowsat.benchmark.tasks import SPLITS, Task, base_scenario, draw_tasks, robot_key
from elbowsat.benchmark.tuning import Searched, Study, tune
from elbowsat.controllers import CONTROLLERS
from elbowsat.controllers.tunable import default_value
from elbowsat.exceptions import BenchmarkError, ElbowsatError
from elbowsat.sim.gains_file import save_gains
from elbowsat.sweep import Backend, SweepSpec, load_sweep, make_backend

__all__ = ["SPEC_FILE", "BenchmarkResult", "planned_jobs", "run_benchmark"]

SPEC_FILE = "benchmark.json"
TASKS_FILE = "tasks.json"
RESULTS_FILE = "results.json"
#: Everything a benchmark writes in its folder (``--overwrite`` removes these, and only these).
_OWN = (
    SPEC_FILE, TASKS_FILE, RESULTS_FILE, REPORT_FILE, FIGURES_DIR, "studies", "tuning", "validation", "tuned", "score",
)  # fmt: skip


@dataclass(frozen=True)
class BenchmarkResult:
    """The outcome of :func:`run_benchmark`.

    Attributes:
        directory: The benchmark's folder.
        results: The content of ``results.json``.
        report: ``report.md``.
        computed: Jobs run by this call.
        reused: Jobs found done in the folder.
    """

    directory: Path
    results: dict[str, Any]
    report: Path
    computed: int
    reused: int


@dataclass(frozen=True)
class _Plan:
    """One robot's part: its base scenario, tasks, sweeps and searches."""

    robot: str
    key: str
    tasks: dict[str, list[Task]]
    train: SweepSpec
    validation: SweepSpec
    test: SweepSpec
    searched: list[Searched] = field(default_factory=list)
    fingerprints: dict[str, str] = field(default_factory=dict)


def planned_jobs(spec: BenchmarkSpec, scored: int, robot: str) -> int:
    """The jobs of one robot if no trial is pruned and every study has its candidates (an upper bound).

    Args:
        spec: The benchmark.
        scored: The controllers of the defaults sweep (the spec's and the references).
        robot: One of ``spec.robots``.
    """
    tuned, seeds = len(spec.tuned), spec.seeds(robot)
    training = seeds * spec.trials * spec.train * tuned
    validation = spec.validation * tuned * most_runs_per_task(seeds, spec.trials)
    return training + validation + spec.test * (scored + tuned * seeds)


def _sweep(
    base: dict[str, Any], controllers: list[str], tasks: list[Task], spec: BenchmarkSpec, *, timing: bool = False
) -> SweepSpec:
    data: dict[str, Any] = {
        "base": base,
        "controllers": controllers,
        "seeds": [spec.seed],
        "cases": {task.name: task.overrides for task in tasks},
        "timing": timing,  # the scored runs time their controller against rnea (elbowsat.sweep.timing)
    }
    if spec.timeout is not None:
        data["timeout"] = spec.timeout
    try:
        return load_sweep(data)
    except ElbowsatError as exc:
        raise BenchmarkError(f"the tasks are not valid scenarios: {exc}") from exc


def _scored(spec: BenchmarkSpec) -> tuple[list[str], list[str]]:
    """The controllers of the defaults sweep (the spec's and the references), and the notes."""
    names, notes = list(spec.controllers), []
    if spec.reference == "optimal":
        reason = CONTROLLERS["optimal"].missing_extra()
        if reason is None:
            names.append("optimal")
        else:
            notes.append(f"the optimum cannot be solved here ({reason}): every task is scored against the oracle")
    else:
        notes.append("the spec asks for the oracle as the reference: the ratios are to the oracle, not the optimum")
    names.append("oracle")
    return list(dict.fromkeys(names)), notes


def _plan(spec: BenchmarkSpec, robot: str, scored: list[str]) -> _Plan:
    from elbowsat.sim import Scenario

    base = base_scenario(spec, robot)
    try:
        setup = Scenario.from_dict(base, controller="pd-gravity").build()
    except ElbowsatError as exc:
        raise BenchmarkError(f"robot {robot!r}: {exc}") from exc
    model = setup.robot.model
    tasks = {split: draw_tasks(spec, robot, split, base, model) for split in SPLITS}
    settings: dict[str, dict[str, Any]] = {}
    for name in scored:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the defaults' own warnings are the runs' to give
                settings[name] = Scenario.from_dict(base, controller=name).build().controller.describe()
        except ElbowsatError as exc:
            raise BenchmarkError(f"{name} on {robot}: {exc}") from exc
    dt = float(base["dt"])
    fingerprints = {name: defaults_fingerprint(name, described, dt) for name, described in settings.items()}
    searched = []
    for name in spec.tuned:
        tunables = spec.tunables(name)
        try:
            defaults = {t.name: default_value(settings[name], t.name) for t in tunables if t.relative}
        except ElbowsatError as exc:
            raise BenchmarkError(f"{name} on {robot}: {exc}") from exc
        start = {t.name: value for t in tunables if (value := t.start(settings[name])) is not None}
        searched.append(Searched(name, tunables, defaults, start, fingerprints[name]))
    first = list(spec.tuned[:1] or spec.controllers[:1])
    return _Plan(
        robot,
        robot_key(robot),
        tasks,
        _sweep(base, first, tasks["train"], spec),
        _sweep(base, first, tasks["validation"], spec),
        _sweep(base, scored, tasks["test"], spec, timing=True),
        searched,
        fingerprints,
    )


def _check_directory(directory: Path, spec: BenchmarkSpec, overwrite: bool) -> bool:
    """Whether ``directory`` must be cleared first; refuses another benchmark's folder without ``overwrite``."""
    if not directory.exists():
        return False
    if not directory.is_dir():
        raise BenchmarkError(f"--out {directory} is a file: choose a folder")
    if not any(directory.iterdir()):
        return False
    try:
        previous = json.loads((directory / SPEC_FILE).read_text(encoding="utf-8")).get("fingerprint")
    except (OSError, ValueError):
        previous = None
    if previous == spec.fingerprint():
        return False
    if overwrite:
        return True
    what = f"another benchmark (fingerprint {previous})" if previous else "files that are not a benchmark"
    raise BenchmarkError(f"{directory} holds {what}: pass --overwrite to replace it, or choose another --out")


def run_benchmark(
    spec: BenchmarkSpec | str | os.PathLike[str] | dict[str, Any],
    out: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    overwrite: bool = False,
    figures: bool = True,
    progress: Callable[[int, int], None] | None = None,
    backend: Backend | None = None,
) -> BenchmarkResult:
    """Run every step of ``spec`` not yet in ``out``, then write ``results.json`` and ``report.md``.

    Args:
        spec: A :class:`BenchmarkSpec`, or what :func:`load_benchmark` reads.
        out: The benchmark's folder; a folder of the same benchmark is resumed.
        workers: Worker processes of the local pool or of ``scheduler="local"``.
        scheduler: None for the local process pool, ``"local"`` or a Dask scheduler's address.
        overwrite: Replace a folder that holds another benchmark (only its own files go).
        figures: Draw the report's figures.
        progress: Called as ``progress(done, total)`` over every job of the benchmark.
        backend: A backend to run on, left open (``workers`` and ``scheduler`` are then ignored).

    The runs' own warnings are not repeated (every row keeps its run's status).

    Raises:
        BenchmarkError: On a bad spec, a task that cannot be drawn, another benchmark's folder, or
            optuna missing, before anything is written.
        KeyboardInterrupt: Propagated after the rows done are saved; rerunning resumes.
    """
    spec = spec if isinstance(spec, BenchmarkSpec) else load_benchmark(spec)
    if spec.tuned and importlib.util.find_spec("optuna") is None:
        raise BenchmarkError("tuning needs optuna, which is not installed: pip install 'elbowsat[benchmark]'")
    directory = Path(out)
    clear = _check_directory(directory, spec, overwrite)
    scored, notes = _scored(spec)
    plans = [_plan(spec, robot, scored) for robot in spec.robots]  # a task that cannot be drawn fails here
    tuned = list(spec.tuned)
    counter = Progress(sum(planned_jobs(spec, len(scored), robot) for robot in spec.robots), progress)
    owned = backend is None
    if backend is None:
        backend = make_backend(scheduler, workers)
    with backend if owned else contextlib.nullcontext(backend):
        if clear:
            remove_entries(directory, _OWN)
        directory.mkdir(parents=True, exist_ok=True)
        defaults = {plan.robot: plan.fingerprints for plan in plans}
        write_json(
            directory / SPEC_FILE,
            {**spec.to_dict(), "fingerprint": spec.fingerprint(), "defaults": defaults, "versions": versions()},
        )
        write_json(
            directory / TASKS_FILE,
            {plan.robot: [t.to_dict() for split in plan.tasks.values() for t in split] for plan in plans},
        )
        robots: dict[str, Any] = {}
        with warnings.catch_warnings():
            # the runs' warnings (which run_sweep repeats here, once per job) are not said: a trial far
            # from the defaults warns on every run, and each row keeps the run's status
            warnings.simplefilter("ignore")
            for plan in plans:
                robots[plan.robot] = _run_robot(
                    spec, plan, scored, directory, Sweeper(backend, plan.fingerprints, counter)
                )
    results = {
        "spec": spec.to_dict(),
        "fingerprint": spec.fingerprint(),
        "defaults": {plan.robot: plan.fingerprints for plan in plans},
        "versions": versions(),
        "tuned": tuned,
        "scored_controllers": scored,
        "references": [name for name in scored if CONTROLLERS[name].is_reference],
        "needs_future": [name for name in scored if CONTROLLERS[name].needs_future],
        "notes": notes,
        "robots": robots,
    }
    write_json(directory / RESULTS_FILE, results)
    report = write_report(results, directory, figures=figures)
    return BenchmarkResult(directory, results, report, counter.computed, counter.reused)


def _run_robot(spec: BenchmarkSpec, plan: _Plan, scored: list[str], directory: Path, sweep: Sweeper) -> dict[str, Any]:
    """Tune, validate, save the adopted gains, score both variants; the robot's entry of ``results.json``."""
    studies: dict[str, list[Study]] = {s.controller: [] for s in plan.searched}
    for seed in range(spec.seeds(plan.robot) if plan.searched else 0):
        found = tune(
            plan.robot,
            plan.searched,
            plan.train,
            directory,
            budget=spec.trials,
            seed=spec.seed,
            sweep=sweep,
            prune_every=spec.prune_every,
            tuning_seed=seed,
            skipped=sweep.skip,
        )
        for name, study in found.items():
            studies[name].append(study)
    choices: dict[str, Adoption] = {}
    if studies:
        most = len(studies) * most_runs_per_task(spec.seeds(plan.robot), spec.trials)
        sweep.skip(spec.validation * (most - runs_per_task(studies)))
        choices = validate(plan.validation, studies, directory, plan.key, sweep)
        for name, choice in choices.items():
            file = choice.gains_file(plan.robot, f"tuned by elbowsat benchmark (fingerprint {spec.fingerprint()})")
            save_gains(directory / "tuned" / plan.key / f"{name}.toml", file)
    rows: dict[str, list[dict[str, Any]]] = {"defaults": sweep(plan.test, directory / "score" / plan.key / "defaults")}
    seeds = sorted({seed for choice in choices.values() for seed in choice.picks})
    for seed in seeds:
        gains = {name: choice.picks[seed].gains for name, choice in choices.items() if seed in choice.picks}
        spec_ = dataclasses.replace(plan.test, controllers=tuple(gains), gains=gains)
        rows[f"seed-{seed}"] = sweep(spec_, directory / "score" / plan.key / "tuned" / f"seed-{seed}")
    sweep.skip(spec.test * sum(spec.seeds(plan.robot) - len(choice.picks) for choice in choices.values()))
    if choices:
        rows["tuned"] = [
            row
            for name, choice in choices.items()
            for row in rows["defaults" if not choice.adopted else f"seed-{choice.preferred}"]
            if row.get("controller") == name
        ]
    scores = score_tasks(
        plan.tasks["test"], {k: v for k, v in rows.items() if k in ("defaults", "tuned")}, spec.reference
    )
    by_seed = score_tasks(plan.tasks["test"], rows, spec.reference)
    summary = summarize_scores(scores, scored, list(choices), seed=spec.seed)
    return {
        "key": plan.key,
        "tasks": {split: len(tasks) for split, tasks in plan.tasks.items()},
        "regimes": {
            split: {r: sum(t.regime == r for t in tasks) for r in ("binding", "free")}
            for split, tasks in plan.tasks.items()
        },
        "tuning": {name: tuning_entry(choice, studies[name], by_seed) for name, choice in choices.items()},
        "summary": summary,
        "scores": [dataclasses.asdict(s) for s in scores],
    }
