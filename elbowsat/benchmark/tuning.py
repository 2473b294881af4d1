"""Tuning: every controller's gains searched by optuna with the same budget, on one robot's training tasks.

One study per robot, controller and tuning seed, stored in ``DIR/studies/<robot>/<controller>.journal``
(optuna's journal storage), so an interrupted tuning resumes. The study's name holds the tuning seed
and the fingerprint of the controller's resolved defaults (:mod:`~elbowsat.benchmark.sweeps`), so a
changed default starts a new study instead of resuming one that started from the old defaults.

**Pruning over tasks.** The training tasks are taken in chunks of ``prune_every``, in the same order
for every trial and controller. After each chunk a trial reports its running objective (the geometric
mean over the tasks done so far) as step c (``trial.report``), and optuna's
:class:`~optuna.pruners.MedianPruner` decides whether it stops there (``trial.should_prune``, then
``study.tell(..., state=PRUNED)``): a pruned trial's remaining tasks are not run. The pruner counts
only complete trials, and none before :data:`STARTUP_TRIALS` of them are complete, so the defaults
(trial 0) and the first random draws always run every task; after them a trial may stop as early as
its first step (:data:`WARMUP_STEPS` is 0: on the shipped spec's planar elbow a warm-up of one step
let 95 % of the training tasks run; the same trials' values, replayed without it, 55–77 %).

**The studies advance together.** Chunk c of trial n of every controller still running that trial is
one sweep (``DIR/tuning/<robot>/seed-S/trial-NNN/tasks-CC``, on the shared backend), so the workers
stay busy. Every decision depends only on the journal: the trials before and this trial's chunks
done, so a resumed tuning makes the decisions, and runs the sweeps, that an uninterrupted one would.

Trial 0 of every study is the controller's shipped defaults
(:meth:`~elbowsat.controllers.tunable.Tunable.start`, clipped into the range), so that tuning
starts where a user would. Trial n ≥ 1's sampler is a TPE sampler seeded from the benchmark's seed,
the robot, the tuning seed and n (not the controller: every controller draws from the same stream),
built afresh for that trial: the suggestions depend only on the seeds and the trials before. A trial
left running by an interrupt is finished with the parameters it was given. The objective is
:func:`~elbowsat.benchmark.objective.geometric_mean` of :func:`~elbowsat.benchmark.objective.task_cost`
over the training tasks.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import math
import signal
import threading
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from elbowsat.benchmark.objective import PENALTY, geometric_mean, task_cost
from elbowsat.controllers.tunable import Tunable
from elbowsat.sweep import SweepSpec

__all__ = ["STARTUP_TRIALS", "WARMUP_STEPS", "Searched", "Study", "chunks", "objective", "tune"]

#: Trials before TPE models the results: the defaults (trial 0), then random draws. A constant, not a
#: share of the budget, so that a study's first n trials are the same whatever its budget. The
#: median pruner waits for as many complete trials, so none of these is pruned.
STARTUP_TRIALS = 4
#: Pruning steps (chunks of ``prune_every`` tasks) a trial always runs before the pruner may stop it.
WARMUP_STEPS = 0

#: Runs one sweep into a folder and gives its rows (:class:`~elbowsat.benchmark.sweeps.Sweeper`).
SweepRunner = Callable[[SweepSpec, Path], list[dict[str, Any]]]


@dataclass(frozen=True)
class Searched:
    """What one controller's search is over on one robot.

    Attributes:
        controller: The controller's name.
        tunables: Its gains and ranges.
        defaults: The default rule's value of each relative gain on this robot.
        start: The searched numbers of the shipped defaults (trial 0); a gain left out is drawn.
        identity: The fingerprint of the controller's resolved defaults on the robot (in the study's name).
    """

    controller: str
    tunables: tuple[Tunable, ...]
    defaults: dict[str, Any]
    start: dict[str, float] = field(default_factory=dict)
    identity: str = ""

    def gains(self, params: Mapping[str, float]) -> dict[str, Any]:
        """The ``[controller]`` keys for the searched numbers."""
        return {t.name: t.value(params[t.name], self.defaults.get(t.name)) for t in self.tunables}


@dataclass(frozen=True)
class Study:
    """One finished study: every trial in order.

    Attributes:
        controller: The controller's name.
        tuning_seed: The study's tuning seed.
        params: Each trial's searched numbers.
        gains: Each trial's ``[controller]`` keys.
        values: Each trial's objective in rad: the geometric mean over every training task for a
            complete trial, over the tasks it ran for a pruned one.
        pruned: Whether each trial was pruned.
    """

    controller: str
    tuning_seed: int
    params: list[dict[str, float]]
    gains: list[dict[str, Any]]
    values: list[float]
    pruned: list[bool]

    def complete(self) -> list[int]:
        """The numbers of the complete trials, best (lowest objective) first; ties by number."""
        done = [n for n, pruned in enumerate(self.pruned) if not pruned and math.isfinite(self.values[n])]
        return sorted(done, key=lambda n: (self.values[n], n))

    def to_dict(self) -> dict[str, Any]:
        """The study as plain values (for ``results.json``)."""
        return dataclasses.asdict(self)


def _seed(seed: int, robot: str, tuning_seed: int, number: int) -> int:
    """The sampler's seed of trial ``number``: the same for every controller (common random numbers).

    The controller's name is not in it, so two controllers with the same gains and ranges draw the
    same trials, and a renamed copy of a controller is tuned to the same gains, trial by trial: a
    gap between two controllers is then theirs, not the tuner's draw (issue 28's A/A check).
    """
    text = f"{seed}/{robot}/{tuning_seed}/{number}"
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "little")


#: The signals a journal write holds back until it is done.
HELD_SIGNALS = frozenset({signal.SIGINT, signal.SIGTERM})


@contextlib.contextmanager
def journal_write() -> Iterator[None]:
    """SIGINT and SIGTERM wait until the optuna journal call inside is done, then arrive as usual.

    optuna's file lock (``JournalFileSymlinkLock.release``, optuna 5.1) renames the lock file and
    then unlinks the new name; a ``KeyboardInterrupt`` raised between the two steps makes its
    clean-up unlink a file that was never renamed, which turns the interrupt into a
    ``FileNotFoundError`` and leaves the lock behind. Inside this block the two signals are only
    noted; on leaving it the previous handlers are back and the first signal noted is raised again
    (``signal.raise_signal``), so an interrupted benchmark still ends with exit 130 and resumes.
    Outside the main thread, where Python runs no handler, it does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    noted: list[int] = []

    def note(signum: int, frame: Any) -> None:
        noted.append(signum)

    previous = {signum: signal.signal(signum, note) for signum in HELD_SIGNALS}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        if noted:
            signal.raise_signal(noted[0])


def _study(path: Path, name: str) -> Any:
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    path.parent.mkdir(parents=True, exist_ok=True)
    storage = JournalStorage(JournalFileBackend(str(path)))
    pruner = optuna.pruners.MedianPruner(n_startup_trials=STARTUP_TRIALS, n_warmup_steps=WARMUP_STEPS)
    return optuna.create_study(
        storage=storage, study_name=name, direction="minimize", pruner=pruner, load_if_exists=True
    )


def _distributions(searched: Searched) -> dict[str, Any]:
    from optuna.distributions import FloatDistribution

    return {t.name: FloatDistribution(t.low, t.high, log=t.log) for t in searched.tunables}


def _trial(study: Any, number: int, searched: Searched, seed: int, robot: str, tuning_seed: int) -> Any:
    """Trial ``number`` of the study: its frozen record if it is finished, else a live trial (asked if absent)."""
    import optuna

    trials = study.get_trials(deepcopy=False)
    if number < len(trials) and trials[number].state != optuna.trial.TrialState.WAITING:
        frozen = trials[number]
        if frozen.state.is_finished():
            return frozen
        return optuna.trial.Trial(study, frozen._trial_id)  # resumed: the trial left running
    if number == 0 and searched.start and not trials:
        study.enqueue_trial(searched.start)
    study.sampler = optuna.samplers.TPESampler(
        seed=_seed(seed, robot, tuning_seed, number), n_startup_trials=STARTUP_TRIALS
    )
    trial = study.ask(_distributions(searched))
    if trial.number != number:  # pragma: no cover - the studies advance one trial at a time
        raise RuntimeError(f"study {study.study_name}: asked trial {trial.number}, expected {number}")
    return trial


def _steps(trial: Any) -> dict[int, float]:
    """The steps a live trial has reported (in the journal)."""
    return dict(trial.study.get_trials(deepcopy=False)[trial.number].intermediate_values)


def _runs(trial: Any, step: int) -> bool:
    """Whether the trial runs chunk ``step``: a live one until it is pruned, a pruned one up to its last step."""
    import optuna

    if not isinstance(trial, optuna.trial.FrozenTrial) or trial.state == optuna.trial.TrialState.COMPLETE:
        return True
    return trial.last_step is not None and step <= trial.last_step


def _pruned(trial: Any) -> bool:
    import optuna

    return isinstance(trial, optuna.trial.FrozenTrial) and trial.state == optuna.trial.TrialState.PRUNED


def _step(study: Any, trial: Any, step: int, value: float, steps: int) -> Any:
    """Report ``value`` at ``step`` and finish the trial if it is done or pruned; the trial, frozen once finished.

    A step reported before an interrupt is not reported again; one before the last reported was not
    pruned then (the trial went on), and is passed over.
    """
    import optuna

    reported = _steps(trial)
    if step < max(reported, default=-1):
        return trial
    with journal_write():
        if step not in reported:
            trial.report(value, step)
        if step == steps - 1:
            study.tell(trial.number, value)
        elif trial.should_prune():
            study.tell(trial.number, state=optuna.trial.TrialState.PRUNED)
        else:
            return trial
        return study.get_trials(deepcopy=False)[trial.number]


def chunks(tasks: list[str], size: int) -> list[list[str]]:
    """The training tasks in their pruning steps: consecutive chunks of ``size`` (the last may be shorter)."""
    return [tasks[i : i + size] for i in range(0, len(tasks), size)]


def objective(rows: list[dict[str, Any]], controller: str, tasks: list[str]) -> float:
    """The geometric mean of the task costs of ``controller``'s rows (a missing task costs the penalty)."""
    by_case = {row.get("case"): row for row in rows if row.get("controller") == controller}
    return geometric_mean(task_cost(by_case[name]) if name in by_case else PENALTY for name in tasks)


def tune(
    robot: str,
    searched: list[Searched],
    train: SweepSpec,
    out: Path,
    *,
    budget: int,
    seed: int,
    sweep: SweepRunner,
    prune_every: int | None = None,
    tuning_seed: int = 0,
    skipped: Callable[[int], None] | None = None,
) -> dict[str, Study]:
    """Run (or resume) every controller's study on ``robot`` up to ``budget`` trials.

    Args:
        robot: The robot (its folder name is used in paths).
        searched: The tuned controllers and their gains.
        train: The sweep of the training tasks (its controllers, gains and cases are replaced per chunk).
        out: The benchmark's folder.
        budget: Trials per controller.
        seed: The benchmark's seed.
        sweep: Runs one sweep into a folder and gives its rows.
        prune_every: Training tasks per pruning step (None: all of them, no pruning).
        tuning_seed: The studies' tuning seed (another seed, other studies).
        skipped: Called with the number of jobs a pruned trial does not run.

    Returns:
        Controller → its :class:`Study`.
    """
    import optuna

    from elbowsat.benchmark.tasks import robot_key

    key = robot_key(robot)
    with journal_write():
        studies = {
            s.controller: _study(
                out / "studies" / key / f"{s.controller}.journal",
                f"{key}/{s.controller}/seed-{tuning_seed}/{s.identity}",
            )
            for s in searched
        }
    tasks = list(train.cases)
    steps = chunks(tasks, prune_every or len(tasks))
    for number in range(budget):
        trials: dict[str, Any] = {}
        for s in searched:
            with journal_write():
                trials[s.controller] = _trial(studies[s.controller], number, s, seed, robot, tuning_seed)
            if skipped is not None and _pruned(trials[s.controller]):  # pruned before this call
                skipped(len(tasks) - sum(len(chunk) for chunk in steps[: trials[s.controller].last_step + 1]))
        gains = {s.controller: s.gains(trials[s.controller].params) for s in searched}
        rows: list[dict[str, Any]] = []
        for step, chunk in enumerate(steps):
            running = [name for name in gains if _runs(trials[name], step)]
            if not running:
                break
            spec = dataclasses.replace(
                train,
                controllers=tuple(running),
                gains={name: gains[name] for name in running},
                cases={name: train.cases[name] for name in chunk},
            )
            folder = out / "tuning" / key / f"seed-{tuning_seed}" / f"trial-{number:03d}" / f"tasks-{step:02d}"
            rows += sweep(spec, folder)
            done = [name for part in steps[: step + 1] for name in part]
            for name in running:
                if not isinstance(trials[name], optuna.trial.FrozenTrial):
                    trials[name] = _step(studies[name], trials[name], step, objective(rows, name, done), len(steps))
                    if skipped is not None and _pruned(trials[name]):
                        skipped(len(tasks) - len(done))
    out_studies: dict[str, Study] = {}
    for s in searched:
        with journal_write():
            frozen = studies[s.controller].get_trials(deepcopy=False)[:budget]
        out_studies[s.controller] = Study(
            s.controller,
            tuning_seed,
            [dict(t.params) for t in frozen],
            [s.gains(t.params) for t in frozen],
            [float("nan") if t.value is None else float(t.value) for t in frozen],
            [t.state == optuna.trial.TrialState.PRUNED for t in frozen],
        )
    return out_studies
