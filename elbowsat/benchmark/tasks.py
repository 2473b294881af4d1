"""The benchmark's tasks: random moves on random plants, three disjoint sets per robot.

The training set is what tuning sees, the validation set chooses between each controller's
defaults and its best trials, and the test set only scores. Each set is drawn from its own stream
of the spec's seed (``numpy.random.SeedSequence`` keyed by the seed, the robot and the set's index
in :data:`SPLITS`), so no set depends on another's size and no two share a draw. A move starts
and ends inside every joint limit with the spec's margin, moves each joint by at most ``max_step``
rad, and takes t_d drawn from the spec. Each task is tagged by regime before any run, from the
true plant's path demand against ψ ū (:mod:`elbowsat.sim.feasibility`): ``binding`` where the
desired motion needs more than the bounds give on some joint, else ``free``. With ``binding_share``
the draws are kept until each set holds that share of binding tasks.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from elbowsat.benchmark.spec import BenchmarkSpec
from elbowsat.exceptions import BenchmarkError, ElbowsatError

__all__ = ["REGIMES", "SPLITS", "Task", "base_scenario", "draw_move", "draw_tasks", "robot_key"]

#: The regimes a task is tagged with.
REGIMES = ("binding", "free")
#: The three sets, in the order of their streams (``validation`` came last, so the other two kept theirs).
SPLITS = ("train", "test", "validation")
#: Draws tried per task wanted before giving up on a ``binding_share``.
_ATTEMPTS_PER_TASK = 50
#: Joint ranges wider than this (rad) are taken as unbounded: the move is drawn in [−π, π].
_UNBOUNDED = 100.0


@dataclass(frozen=True)
class Task:
    """One task: a move on a plant, as dotted scenario keys over the robot's base scenario.

    Attributes:
        name: ``train-000``, ``validation-003``, ``test-012``: the task's case name in the sweeps.
        split: ``train``, ``validation`` or ``test``.
        regime: ``binding`` or ``free``.
        demand: Largest path demand over capacity, max_i τ_path,i / (ψ_i ū_i) (> 1 when binding).
        overrides: Dotted scenario keys and their values (``trajectory.q0``, ``plant.payload``, ...).
    """

    name: str
    split: str
    regime: str
    demand: float
    overrides: dict[str, Any]

    def __post_init__(self) -> None:
        if self.split not in SPLITS or self.regime not in REGIMES:
            raise BenchmarkError(f"task {self.name}: split {self.split!r} or regime {self.regime!r} is unknown")

    def to_dict(self) -> dict[str, Any]:
        """The task as plain values (for ``tasks.json``)."""
        return {
            "name": self.name,
            "split": self.split,
            "regime": self.regime,
            "demand": self.demand,
            "overrides": self.overrides,
        }


def robot_key(robot: str) -> str:
    """The robot's folder name: a registered name, or a URDF file's stem."""
    return Path(robot).stem if robot.endswith(".urdf") else robot


def base_scenario(spec: BenchmarkSpec, robot: str) -> dict[str, Any]:
    """The robot's base scenario as plain values (``[robot.<name>] base``, else its default scenario).

    Raises:
        BenchmarkError: If the base cannot be loaded.
    """
    from elbowsat.sim import Scenario
    from elbowsat.sim.loading import load_scenario

    try:
        if robot in spec.bases:
            scenario = load_scenario(spec.bases[robot])
            if scenario.robot != robot:
                raise BenchmarkError(f"[robot.{robot}] base {spec.bases[robot]!r} is a scenario of {scenario.robot!r}")
        else:
            scenario = Scenario.from_dict({"robot": robot})
    except BenchmarkError:
        raise
    except ElbowsatError as exc:
        raise BenchmarkError(f"robot {robot!r}: {exc}") from exc
    data = scenario.to_dict()
    data.pop("controller", None)
    data["controller_options"] = {}
    return data


def _stream(spec: BenchmarkSpec, robot: str, split: str) -> np.random.Generator:
    """The generator of one robot's set: its own stream of the spec's seed."""
    digest = hashlib.sha256(robot.encode()).digest()
    key = int.from_bytes(digest[:4], "little")
    return np.random.default_rng(np.random.SeedSequence([spec.seed, key, SPLITS.index(split)]))


def draw_move(
    model: pin.Model, rng: np.random.Generator, margin: float, max_step: float
) -> tuple[list[float], list[float]]:
    """A start and a goal inside the joint limits, ``margin`` rad in, at most ``max_step`` rad apart per joint.

    Args:
        model: The robot's model; revolute and prismatic joints (nq = 1) and continuous ones
            (nq = 2, nv = 1, drawn as an angle in [−π, π]) are supported.
        rng: The set's generator.
        margin: Distance kept from each limit, in rad (m for a prismatic joint).
        max_step: Largest |q_f − q_0| per joint.

    Returns:
        q_0 and q_f as lists, shape (nq,).

    Raises:
        BenchmarkError: If a joint's range is narrower than twice the margin, or a joint has
            another configuration space.
    """
    lower = np.asarray(model.lowerPositionLimit, dtype=float)
    upper = np.asarray(model.upperPositionLimit, dtype=float)
    q0, qf = np.zeros(model.nq), np.zeros(model.nq)
    for joint, name in zip(model.joints[1:], model.names[1:], strict=True):
        i = joint.idx_q
        if joint.nq == 1:
            lo, hi = lower[i], upper[i]
            if not (np.isfinite(lo) and np.isfinite(hi)) or hi - lo > _UNBOUNDED:
                lo, hi = -math.pi, math.pi
            lo, hi = lo + margin, hi - margin
            if not hi > lo:
                raise BenchmarkError(
                    f"cannot draw a move inside the limits of joint {name!r} [{lower[i]:.3g}, {upper[i]:.3g}]"
                    f" with a margin of {margin:g} rad: lower [moves] margin"
                )
            q0[i] = rng.uniform(lo, hi)
            qf[i] = rng.uniform(max(lo, q0[i] - max_step), min(hi, q0[i] + max_step))
        elif joint.nq == 2 and joint.nv == 1:
            a0 = rng.uniform(-math.pi, math.pi)
            af = a0 + rng.uniform(-max_step, max_step)
            q0[i : i + 2] = (math.cos(a0), math.sin(a0))
            qf[i : i + 2] = (math.cos(af), math.sin(af))
        else:
            raise BenchmarkError(
                f"cannot draw a move for joint {name!r} (nq = {joint.nq}, nv = {joint.nv}):"
                " lock it in the base scenario"
            )
    return q0.tolist(), qf.tolist()


def _candidate(spec: BenchmarkSpec, model: pin.Model, rng: np.random.Generator) -> dict[str, Any]:
    q0, qf = draw_move(model, rng, spec.moves.margin, spec.moves.max_step)
    td = float(spec.moves.td.draw(rng, 1)[0])
    if not (math.isfinite(td) and td > 0):
        raise BenchmarkError(f"[moves] td drew {td!r}: give a distribution of positive times")
    overrides: dict[str, Any] = {
        "trajectory.kind": spec.moves.kind.draw(rng, 1)[0],
        "trajectory.q0": q0,
        "trajectory.qf": qf,
        "trajectory.td": td,
        "duration": td + spec.settle_time,
    }
    for key, dist in spec.plants.items():
        overrides[key] = dist.draw(rng, 1)[0]
    return overrides


def _regime(base: dict[str, Any], overrides: dict[str, Any]) -> tuple[str, float]:
    """The task's regime and its largest demand ratio, from the true plant before any run."""
    from elbowsat.sim import Scenario
    from elbowsat.sweep.spec import _apply

    try:
        scenario = Scenario.from_dict(_apply(base, overrides), controller="pd-gravity")
        feasibility = scenario.feasibility(scenario.build())
    except ElbowsatError as exc:
        raise BenchmarkError(
            f"a drawn task is not a valid scenario ({exc}): narrow the [plants] distributions"
        ) from exc
    demand = float(np.max(feasibility.path / feasibility.capacity))
    return ("free" if feasibility.path_feasible else "binding"), demand


def draw_tasks(spec: BenchmarkSpec, robot: str, split: str, base: dict[str, Any], model: pin.Model) -> list[Task]:
    """One set of ``robot``: ``spec.train``, ``spec.validation`` or ``spec.test`` tasks.

    Args:
        spec: The benchmark.
        robot: One of ``spec.robots``.
        split: One of :data:`SPLITS`.
        base: The robot's base scenario (:func:`base_scenario`).
        model: The robot's model, as the base scenario builds it (locked joints removed).

    Raises:
        BenchmarkError: If a move cannot be drawn, or the ``binding_share`` is not reached
            within 50 draws per task.
    """
    size = {"train": spec.train, "validation": spec.validation, "test": spec.test}[split]
    rng = _stream(spec, robot, split)
    wanted: dict[str, int] | None = None
    if spec.binding_share is not None:
        binding = round(spec.binding_share * size)
        wanted = {"binding": binding, "free": size - binding}
    tasks: list[Task] = []
    for _ in range(_ATTEMPTS_PER_TASK * size):
        if len(tasks) == size:
            break
        overrides = _candidate(spec, model, rng)
        regime, demand = _regime(base, overrides)
        if wanted is not None:
            if wanted[regime] == 0:
                continue
            wanted[regime] -= 1
        tasks.append(Task(f"{split}-{len(tasks):03d}", split, regime, demand, overrides))
    if len(tasks) < size:
        found = {r: sum(t.regime == r for t in tasks) for r in REGIMES}
        raise BenchmarkError(
            f"{robot}: drew only {found['binding']} binding and {found['free']} free {split} tasks in"
            f" {_ATTEMPTS_PER_TASK * size} draws for binding_share = {spec.binding_share}: widen [moves] td"
            " or the [plants] ranges, or change binding_share"
        )
    return tasks
