"""Validation: each controller's defaults against its best trials, on tasks neither tuning nor scoring sees.

After tuning, every tuned controller runs on the robot's validation tasks at its defaults and at the
:data:`CANDIDATES` best complete trials (by training objective) of each of its studies, trial 0 left
out (trial 0 is the defaults, in their range, which run by themselves). A study's *pick* is its
candidate with the lowest validation objective (the geometric mean of the task costs, as in
training; a tie goes to the better training objective). The controller's tuned gains are the pick
of the study whose pick validates best, and they are *adopted* only if they beat the defaults on
validation strictly: otherwise the tuned variant is the defaults, and
``tuned/<robot>/<controller>.toml`` says so in its note and holds no gains (so ``--gains`` with it
runs the defaults).

The sweeps: ``DIR/validation/<robot>/defaults`` (every tuned controller at its defaults), and
``DIR/validation/<robot>/seed-S/rank-R`` (every tuned controller at the R-th best trial of its study
S, where it has one).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from elbowsat.benchmark.tuning import Study, SweepRunner, objective
from elbowsat.sim.gains_file import GainsFile
from elbowsat.sweep import SweepSpec

__all__ = ["CANDIDATES", "Adoption", "Candidate", "most_runs_per_task", "runs_per_task", "validate"]

#: Complete trials of each study that run on the validation tasks, best training objective first.
CANDIDATES = 3


@dataclass(frozen=True)
class Candidate:
    """One candidate of a controller on the validation tasks.

    Attributes:
        seed: The tuning seed of its study, or None for the defaults.
        trial: Its trial number, or None for the defaults.
        training: Its training objective in rad, or None for the defaults.
        validation: Its validation objective in rad (the geometric mean of the task costs).
        gains: Its ``[controller]`` keys (none for the defaults).
    """

    seed: int | None
    trial: int | None
    training: float | None
    validation: float
    gains: dict[str, Any]

    @property
    def label(self) -> str:
        """``defaults``, or ``seed S, trial N``."""
        return "defaults" if self.trial is None else f"seed {self.seed}, trial {self.trial}"


@dataclass(frozen=True)
class Adoption:
    """What validation chose for one controller.

    Attributes:
        controller: The controller's name.
        candidates: Every candidate, the defaults first, then each study's in training order.
        picks: Each study's pick (its best candidate on validation), by tuning seed.
        preferred: The tuning seed whose pick validates best (the tuned gains), or None without studies.
        adopted: Whether that pick beat the defaults on validation (else the tuned variant is the defaults).
    """

    controller: str
    candidates: list[Candidate]
    picks: dict[int, Candidate]
    preferred: int | None
    adopted: bool

    @property
    def defaults(self) -> Candidate:
        """The defaults' candidate."""
        return self.candidates[0]

    @property
    def chosen(self) -> Candidate:
        """The preferred study's pick if it was adopted, else the defaults."""
        return self.picks[self.preferred] if self.adopted and self.preferred is not None else self.defaults

    def gains_file(self, robot: str, origin: str) -> GainsFile:
        """The ``tuned/<robot>/<controller>.toml`` of the choice: the adopted gains, or none, with a note saying which.

        Args:
            robot: The robot, as the spec names it.
            origin: The note's first words (what tuned the gains).
        """
        defaults = self.defaults.validation
        if not self.adopted:
            best = (
                "no tuned trial" if self.preferred is None else f"{self.picks[self.preferred].validation:.4g} rad tuned"
            )
            note = (
                f"{origin}: not adopted: the defaults won on validation ({defaults:.4g} rad against {best});"
                " the tuned variant is the defaults, so this file sets no gain"
            )
            return GainsFile(robot, self.controller, {}, note)
        chosen = self.chosen
        note = (
            f"{origin}: trial {chosen.trial} of tuning seed {chosen.seed}, training objective"
            f" {chosen.training:.4g} rad; adopted on validation, {chosen.validation:.4g} rad against the"
            f" defaults' {defaults:.4g}"
        )
        return GainsFile(robot, self.controller, chosen.gains, note)

    def to_dict(self) -> dict[str, Any]:
        """The choice as plain values (for ``results.json``)."""
        return {
            "adopted": self.adopted,
            "seed": self.preferred,
            "candidates": [{"label": c.label, **dataclasses.asdict(c)} for c in self.candidates],
            "picks": {str(seed): c.trial for seed, c in self.picks.items()},
        }


def _ranked(study: Study) -> list[int]:
    """The study's :data:`CANDIDATES` best complete trials after trial 0."""
    return [n for n in study.complete() if n != 0][:CANDIDATES]


def most_runs_per_task(seeds: int, trials: int) -> int:
    """The validation runs per task and controller at most: the defaults, and the candidates of ``seeds`` studies."""
    return 1 + seeds * min(CANDIDATES, max(trials - 1, 0))


def runs_per_task(studies: Mapping[str, list[Study]]) -> int:
    """The validation runs per task: each controller's defaults, and each of its studies' candidates."""
    return sum(1 + sum(len(_ranked(study)) for study in found) for found in studies.values())


def validate(
    validation: SweepSpec, studies: Mapping[str, list[Study]], out: Path, key: str, sweep: SweepRunner
) -> dict[str, Adoption]:
    """Run the candidates on the validation tasks and choose, per controller.

    Args:
        validation: The sweep of the validation tasks (its controllers and gains are replaced).
        studies: Controller → its studies, one per tuning seed, in seed order.
        out: The benchmark's folder.
        key: The robot's folder name.
        sweep: Runs one sweep into a folder and gives its rows.

    Returns:
        Controller → its :class:`Adoption`.
    """
    tasks = list(validation.cases)
    names = list(studies)
    folder = out / "validation" / key
    rows = sweep(dataclasses.replace(validation, controllers=tuple(names), gains={}), folder / "defaults")
    candidates = {name: [Candidate(None, None, None, objective(rows, name, tasks), {})] for name in names}
    seeds = sorted({study.tuning_seed for found in studies.values() for study in found})
    picks: dict[str, dict[int, Candidate]] = {name: {} for name in names}
    for seed in seeds:
        by_name = {name: next(s for s in found if s.tuning_seed == seed) for name, found in studies.items()}
        ranked = {name: _ranked(study) for name, study in by_name.items()}
        for rank in range(CANDIDATES):
            trials = {name: numbers[rank] for name, numbers in ranked.items() if rank < len(numbers)}
            if not trials:
                break
            gains = {name: by_name[name].gains[number] for name, number in trials.items()}
            spec = dataclasses.replace(validation, controllers=tuple(trials), gains=gains)
            rows = sweep(spec, folder / f"seed-{seed}" / f"rank-{rank + 1}")
            for name, number in trials.items():
                training = by_name[name].values[number]
                candidates[name].append(Candidate(seed, number, training, objective(rows, name, tasks), gains[name]))
        for name in names:
            mine = [c for c in candidates[name] if c.seed == seed]
            if mine:
                picks[name][seed] = min(mine, key=lambda c: (c.validation, c.training or 0.0))
    out_: dict[str, Adoption] = {}
    for name in names:
        found = picks[name]
        preferred = min(found, key=lambda seed: (found[seed].validation, seed)) if found else None
        adopted = preferred is not None and found[preferred].validation < candidates[name][0].validation
        out_[name] = Adoption(name, candidates[name], found, preferred, adopted)
    return out_
