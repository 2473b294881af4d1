"""Tuning: every controller's gains searched by optuna with the same budget, on one robot's training tasks.

One study per robot and controller, stored in ``DIR/studies/<robot>/<controller>.journal``
(optuna's journal storage), so an interrupted tuning resumes. The studies advance together: trial
n of every tuned controller runs as one sweep of the training tasks (``DIR/tuning/<robot>/
trial-NNN``, through :func:`elbowsat.sweep.run_sweep` on the shared backend), so the workers stay
busy and a trial interrupted half way resumes with the rows it has.

Trial 0 of every study is the controller's shipped defaults
(:meth:`~elbowsat.controllers.tunable.Tunable.start`, clipped into the range), so that tuning
starts where a user would, and the tuned gains do no worse than the defaults on the training
tasks. Trial n ≥ 1's sampler is a TPE sampler seeded from the benchmark's seed, the robot, the
controller and n, built afresh for that trial: the suggestions depend only on the seed and the trials before, so a
resumed tuning draws what an uninterrupted one would have. A trial left running by an interrupt is
finished with the parameters it was given. The objective is
:func:`~elbowsat.benchmark.objective.geometric_mean` of
:func:`~elbowsat.benchmark.objective.task_cost` over the training tasks.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import signal
import threading
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from elbowsat.benchmark.objective import PENALTY, geometric_mean, task_cost
from elbowsat.controllers.tunable import Tunable
from elbowsat.sweep import Backend, SweepSpec, load_table, run_sweep

__all__ = ["Searched", "objective", "tune"]

#: Trials before TPE models the results: the defaults (trial 0), then random draws. A constant, not a
#: share of the budget, so that a study's first n trials are the same whatever its budget.
STARTUP_TRIALS = 4


@dataclass(frozen=True)
class Searched:
    """What one controller's search is over on one robot.

    Attributes:
        controller: The controller's name.
        tunables: Its gains and ranges.
        defaults: The default rule's value of each relative gain on this robot.
        start: The searched numbers of the shipped defaults (trial 0); a gain left out is drawn.
    """

    controller: str
    tunables: tuple[Tunable, ...]
    defaults: dict[str, Any]
    start: dict[str, float] = field(default_factory=dict)

    def gains(self, params: Mapping[str, float]) -> dict[str, Any]:
        """The ``[controller]`` keys for the searched numbers."""
        return {t.name: t.value(params[t.name], self.defaults.get(t.name)) for t in self.tunables}


def _seed(seed: int, robot: str, controller: str, number: int) -> int:
    text = f"{seed}/{robot}/{controller}/{number}"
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
    return optuna.create_study(storage=storage, study_name=name, direction="minimize", load_if_exists=True)


def _distributions(searched: Searched) -> dict[str, Any]:
    from optuna.distributions import FloatDistribution

    return {t.name: FloatDistribution(t.low, t.high, log=t.log) for t in searched.tunables}


def _params(study: Any, number: int, searched: Searched, seed: int, robot: str) -> tuple[dict, bool]:
    """Trial ``number``'s parameters, and whether it still needs its value (asked now if absent)."""
    import optuna

    trials = study.get_trials(deepcopy=False)
    if number < len(trials):
        trial = trials[number]
        return dict(trial.params), trial.state == optuna.trial.TrialState.RUNNING
    if number == 0 and searched.start:
        study.enqueue_trial(searched.start)
    study.sampler = optuna.samplers.TPESampler(
        seed=_seed(seed, robot, searched.controller, number),
        n_startup_trials=STARTUP_TRIALS,
    )
    trial = study.ask(_distributions(searched))
    if trial.number != number:  # pragma: no cover - the studies advance one trial at a time
        raise RuntimeError(f"study {study.study_name}: asked trial {trial.number}, expected {number}")
    return dict(trial.params), True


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
    backend: Backend,
    progress: Callable[[], Callable[[int, int], None]] | None = None,
) -> dict[str, Any]:
    """Run (or resume) every controller's study on ``robot`` up to ``budget`` trials.

    Args:
        robot: The robot (its folder name is used in paths).
        searched: The tuned controllers and their gains.
        train: The sweep of the training tasks (its controllers and gains are replaced per trial).
        out: The benchmark's folder.
        budget: Trials per controller.
        seed: The benchmark's seed.
        backend: The sweep backend, shared and left open.
        progress: Gives, for each trial's sweep, the ``progress(done, total)`` that sweep calls.

    Returns:
        Controller → its best trial as ``{"number", "value", "params", "gains", "values"}``, the
        ``values`` being every trial's objective in order.
    """
    from elbowsat.benchmark.tasks import robot_key

    key = robot_key(robot)
    with journal_write():
        studies = {
            s.controller: _study(out / "studies" / key / f"{s.controller}.journal", f"{key}/{s.controller}")
            for s in searched
        }
    tasks = list(train.cases)
    for number in range(budget):
        params: dict[str, dict[str, float]] = {}
        pending: list[str] = []
        for s in searched:
            with journal_write():
                params[s.controller], needed = _params(studies[s.controller], number, s, seed, robot)
            if needed:
                pending.append(s.controller)
        gains = {s.controller: s.gains(params[s.controller]) for s in searched}
        spec = dataclasses.replace(train, controllers=tuple(gains), gains=gains)
        folder = out / "tuning" / key / f"trial-{number:03d}"
        run_sweep(spec, folder, backend=backend, figures=False, progress=None if progress is None else progress())
        if pending:
            rows = load_table(folder)
            for name in pending:
                value = objective(rows, name, tasks)
                with journal_write():
                    studies[name].tell(number, value)
    best: dict[str, Any] = {}
    for s in searched:
        study = studies[s.controller]
        with journal_write():
            trial, trials = study.best_trial, study.get_trials(deepcopy=False)
        best[s.controller] = {
            "number": trial.number,
            "value": trial.value,
            "params": dict(trial.params),
            "gains": s.gains(trial.params),
            "values": [t.value for t in trials][:budget],
        }
    return best
