"""The benchmark file: robots, controllers, the trial budget, the task distributions; parsed and validated.

::

    seed = 0
    robots = ["planar_elbow", "ur5", "panda"]        # registered names or URDF paths
    controllers = ["proposed", "pid-antiwindup", "slotine-li", "mpc"]
    reference = "optimal"                            # or "oracle"
    trials = 20                                      # the same budget for every controller
    train = 6                                        # training tasks per robot (tuning sees them)
    validation = 10                                  # tasks per robot choosing defaults or tuned gains
    test = 30                                        # held-out tasks per robot (only scored)
    prune_every = 4                                  # training tasks per pruning step
    tuning_seeds = 1                                 # studies per robot and controller
    binding_share = 0.5                              # optional: share of binding tasks in each set
    settle_time = 2.0                                # s simulated after t_d
    timeout = 300                                    # optional, s per job

    [moves]
    margin = 0.1                                     # rad inside each joint limit
    max_step = 1.0                                   # rad, |q_f − q_0| per joint at most
    td = { uniform = [0.4, 1.5] }
    kind = { choice = ["cubic", "quintic"] }

    [plants]                                         # dotted scenario keys and their distributions
    "plant.input_scaling" = { uniform = [1.0, 1.5] }
    "plant.payload" = { uniform = [0.0, 0.5] }

    [robot.ur5]                                      # optional: a robot's base scenario
    base = "ur5_binding"
    tuning_seeds = 3                                 # optional: this robot's own number of studies

    [ranges.proposed]                                # optional: narrower ranges than the declared ones
    Lambda = [1.0, 20.0]

The distributions are those of ``elbowsat sweep``'s ``[random]`` table. docs/benchmark-spec.md
documents every key, its default and range, and the number of runs a spec costs.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from elbowsat._toml import read_toml_file
from elbowsat._validation import format_choices
from elbowsat.controllers import CONTROLLERS
from elbowsat.controllers.tunable import Tunable
from elbowsat.exceptions import BenchmarkError, InvalidGainError, SweepError
from elbowsat.sweep.draws import Distribution, parse_distribution

__all__ = ["BENCHMARK_KEYS", "REFERENCES", "BenchmarkSpec", "MoveSpec", "load_benchmark"]

#: Top-level keys of a benchmark file.
BENCHMARK_KEYS = (
    "seed", "robots", "controllers", "reference", "trials", "train", "validation", "test", "prune_every",
    "tuning_seeds", "binding_share", "settle_time", "timeout", "moves", "plants", "robot", "ranges",
)  # fmt: skip
#: Keys of a ``[robot.<name>]`` table.
ROBOT_KEYS = ("base", "tuning_seeds")
#: Keys of ``[moves]``.
MOVE_KEYS = ("margin", "max_step", "td", "kind")
#: The references a task may be scored against, best first.
REFERENCES = ("optimal", "oracle")


@dataclass(frozen=True)
class MoveSpec:
    """How moves are drawn.

    Attributes:
        margin: Distance in rad kept from each joint limit by q_0 and q_f.
        max_step: Largest |q_f − q_0| per joint in rad.
        td: The move time t_d in s.
        kind: The trajectory kind (``cubic``, ``quintic``).
    """

    margin: float = 0.1
    max_step: float = 1.0
    td: Distribution = field(default_factory=lambda: parse_distribution("moves.td", {"uniform": [0.5, 1.5]}))
    kind: Distribution = field(default_factory=lambda: parse_distribution("moves.kind", {"choice": ["cubic"]}))

    def __post_init__(self) -> None:
        if not (math.isfinite(self.margin) and self.margin >= 0):
            raise BenchmarkError(f"[moves] margin must be a non-negative number of rad, got {self.margin!r}")
        if not (math.isfinite(self.max_step) and self.max_step > 0):
            raise BenchmarkError(f"[moves] max_step must be a positive number of rad, got {self.max_step!r}")


@dataclass(frozen=True)
class BenchmarkSpec:
    """A validated benchmark. Build it with :func:`load_benchmark`.

    Attributes:
        robots: Robot names or URDF paths, in order.
        controllers: The controllers compared, in order (references are scored, not tuned).
        reference: What each task's RMS is divided by: ``optimal`` (else ``oracle`` where it fails).
        trials: Tuning trials per robot and controller, the same for all.
        train: Training tasks per robot (tuning sees only these).
        validation: Validation tasks per robot (they choose between the defaults and the best trials).
        test: Held-out tasks per robot (only scored).
        prune_every: Training tasks per pruning step: a trial reports its running objective after each
            such chunk, and optuna's median pruner may stop it there.
        tuning_seeds: Studies per robot and controller, each with its own tuning seed.
        seed: The seed every draw derives from.
        binding_share: Share of binding tasks in each set, or None to take the draws as they come.
        settle_time: Seconds simulated after t_d.
        timeout: Per-job limit in s, or None.
        moves: How moves are drawn.
        plants: Dotted scenario key → its distribution (Ψ, payload, disturbance, friction, sensor).
        bases: Robot → its base scenario (a shipped name or a path); default its default scenario.
        ranges: Controller → gain → (low, high) replacing the declared range.
        robot_seeds: Robot → its own ``tuning_seeds`` (``[robot.<name>] tuning_seeds``).
    """

    robots: tuple[str, ...]
    controllers: tuple[str, ...]
    reference: str = "optimal"
    trials: int = 20
    train: int = 6
    test: int = 30
    validation: int = 10
    prune_every: int = 4
    tuning_seeds: int = 1
    seed: int = 0
    binding_share: float | None = None
    settle_time: float = 2.0
    timeout: float | None = None
    moves: MoveSpec = field(default_factory=MoveSpec)
    plants: dict[str, Distribution] = field(default_factory=dict)
    bases: dict[str, str] = field(default_factory=dict)
    ranges: dict[str, dict[str, tuple[float, float]]] = field(default_factory=dict)
    robot_seeds: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        counts = (
            ("trials", self.trials),
            ("train", self.train),
            ("validation", self.validation),
            ("test", self.test),
            ("prune_every", self.prune_every),
            ("tuning_seeds", self.tuning_seeds),
            *((f"robot.{robot}.tuning_seeds", value) for robot, value in self.robot_seeds.items()),
        )
        for name, value in counts:
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
                raise BenchmarkError(f"benchmark key {name!r} must be a positive integer, got {value!r}")
        if not self.robots:
            raise BenchmarkError("benchmark key 'robots' is empty: give at least one robot name or URDF path")
        if not self.controllers:
            raise BenchmarkError("benchmark key 'controllers' is empty: give at least one controller")
        for name in self.controllers:
            if name not in CONTROLLERS:
                raise BenchmarkError(f"unknown controller {name!r}: choose from {format_choices(list(CONTROLLERS))}")
        if self.reference not in REFERENCES:
            raise BenchmarkError(f"unknown reference {self.reference!r}: choose from {format_choices(REFERENCES)}")
        if self.binding_share is not None and not 0.0 <= self.binding_share <= 1.0:
            raise BenchmarkError(f"binding_share must be between 0 and 1, got {self.binding_share!r}")
        if not (math.isfinite(self.settle_time) and self.settle_time > 0):
            raise BenchmarkError(f"settle_time must be a positive number of seconds, got {self.settle_time!r}")
        if self.timeout is not None and not self.timeout > 0:
            raise BenchmarkError(f"timeout must be a positive number of seconds, got {self.timeout!r}")
        for robot in {**self.bases, **self.robot_seeds}:
            if robot not in self.robots:
                raise BenchmarkError(f"[robot.{robot}] is not one of the robots ({format_choices(self.robots)})")
        for controller, gains in self.ranges.items():
            if controller not in self.tuned:
                raise BenchmarkError(
                    f"[ranges.{controller}]: {controller!r} is not a tuned controller of the benchmark"
                    f" ({format_choices(self.tuned) if self.tuned else 'none'})"
                )
            names = [t.name for t in CONTROLLERS[controller].tunables]
            for gain in gains:
                if gain not in names:
                    raise BenchmarkError(
                        f"unknown gain {gain!r} of {controller!r} in [ranges.{controller}]: its tunable gains are"
                        f" {format_choices(names)}"
                    )
        for controller in self.tuned:
            self.tunables(controller)  # an empty range fails here

    @property
    def tuned(self) -> tuple[str, ...]:
        """The controllers that are tuned: those that declare tunable gains and are not references."""
        return tuple(
            name for name in self.controllers if CONTROLLERS[name].tunables and not CONTROLLERS[name].is_reference
        )

    def seeds(self, robot: str) -> int:
        """The number of tuning seeds (studies per controller) on ``robot``."""
        return self.robot_seeds.get(robot, self.tuning_seeds)

    def tunables(self, controller: str) -> tuple[Tunable, ...]:
        """The gains searched for ``controller``, with the spec's ``[ranges]`` applied.

        Raises:
            BenchmarkError: On an empty range.
        """
        out = []
        for tunable in CONTROLLERS[controller].tunables:
            override = self.ranges.get(controller, {}).get(tunable.name)
            try:
                out.append(tunable if override is None else tunable.with_range(*override))
            except InvalidGainError as exc:
                raise BenchmarkError(f"[ranges.{controller}] {exc}") from exc
        return tuple(out)

    def to_dict(self) -> dict[str, Any]:
        """The benchmark as plain values (for ``benchmark.json``)."""
        return {
            "robots": list(self.robots),
            "controllers": list(self.controllers),
            "reference": self.reference,
            "trials": self.trials,
            "train": self.train,
            "validation": self.validation,
            "test": self.test,
            "prune_every": self.prune_every,
            "tuning_seeds": {robot: self.seeds(robot) for robot in self.robots},
            "seed": self.seed,
            "binding_share": self.binding_share,
            "settle_time": self.settle_time,
            "timeout": self.timeout,
            "moves": {
                "margin": self.moves.margin,
                "max_step": self.moves.max_step,
                "td": self.moves.td.to_dict(),
                "kind": self.moves.kind.to_dict(),
            },
            "plants": {key: dist.to_dict() for key, dist in self.plants.items()},
            "bases": dict(self.bases),
            "tunables": {name: [t.to_dict() for t in self.tunables(name)] for name in self.tuned},
        }

    def fingerprint(self) -> str:
        """Identity of the benchmark (everything but ``timeout``): a folder resumes only the same one."""
        content = {key: value for key, value in self.to_dict().items() if key != "timeout"}
        return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()[:16]


def _number(value: Any, key: str, *, integer: bool = False) -> Any:
    kinds = (int,) if integer else (int, float)
    if not isinstance(value, kinds) or isinstance(value, bool):
        raise BenchmarkError(f"benchmark key {key!r} must be {'an integer' if integer else 'a number'}, got {value!r}")
    return value


def _distribution(key: str, table: Any) -> Distribution:
    try:
        return parse_distribution(key, table)
    except SweepError as exc:
        raise BenchmarkError(str(exc)) from exc


def _unknown(data: Mapping[str, Any], valid: tuple[str, ...], where: str) -> None:
    for key in data:
        if key not in valid:
            close = difflib.get_close_matches(key, valid, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise BenchmarkError(f"unknown {where} key {key!r}{hint}: valid keys are {format_choices(valid)}")


def _moves(table: Any) -> MoveSpec:
    if not isinstance(table, Mapping):
        raise BenchmarkError(f"benchmark key 'moves' must be a table ([moves]), got {table!r}")
    _unknown(table, MOVE_KEYS, "[moves]")
    defaults = MoveSpec()
    kind = _distribution("moves.kind", table["kind"]) if "kind" in table else defaults.kind
    from elbowsat.trajectories import TRAJECTORIES

    kinds = kind.to_dict().get("choice", [])
    for value in kinds if isinstance(kinds, list) else []:
        if value not in TRAJECTORIES:
            raise BenchmarkError(
                f"[moves] kind {value!r} is not a trajectory kind: choose from {format_choices(list(TRAJECTORIES))}"
            )
    return MoveSpec(
        float(_number(table.get("margin", defaults.margin), "moves.margin")),
        float(_number(table.get("max_step", defaults.max_step), "moves.max_step")),
        _distribution("moves.td", table["td"]) if "td" in table else defaults.td,
        kind,
    )


def _plants(table: Any) -> dict[str, Distribution]:
    from elbowsat.sim import scenario_keys

    if not isinstance(table, Mapping):
        raise BenchmarkError(f"benchmark key 'plants' must be a table ([plants]), got {table!r}")
    valid = [key for key in scenario_keys() if key.startswith(("plant.", "sensor."))]
    for key in table:
        if key not in valid:
            close = difflib.get_close_matches(key, valid, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise BenchmarkError(f"unknown [plants] key {key!r}{hint}: valid keys are {', '.join(valid)}")
    return {key: _distribution(key, value) for key, value in table.items()}


def _ranges(table: Any) -> dict[str, dict[str, tuple[float, float]]]:
    if not isinstance(table, Mapping) or not all(isinstance(v, Mapping) for v in table.values()):
        raise BenchmarkError(f"benchmark key 'ranges' must be a table of [ranges.<controller>] tables, got {table!r}")
    out: dict[str, dict[str, tuple[float, float]]] = {}
    for controller, gains in table.items():
        if controller not in CONTROLLERS:
            raise BenchmarkError(
                f"unknown controller {controller!r} in [ranges]: choose from {format_choices(list(CONTROLLERS))}"
            )
        out[controller] = {}
        for gain, pair in gains.items():
            if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(x, (int, float)) for x in pair)):
                raise BenchmarkError(f"[ranges.{controller}] {gain} must be [low, high], got {pair!r}")
            out[controller][gain] = (float(pair[0]), float(pair[1]))
    return out


def load_benchmark(source: str | os.PathLike[str] | Mapping[str, Any]) -> BenchmarkSpec:
    """Read and validate a benchmark file (or a dict with the same keys).

    Raises:
        BenchmarkError: On an unknown key, controller or gain (listing the valid ones), an empty
            range, a zero budget or set size, or an unavailable controller (its extra missing).
    """
    if isinstance(source, Mapping):
        data = dict(source)
    else:
        data = read_toml_file(source, BenchmarkError, "benchmark")
    _unknown(data, BENCHMARK_KEYS, "benchmark")
    robots = data.get("robots", ["planar_elbow"])
    controllers = data.get("controllers", ["proposed"])
    for key, value in (("robots", robots), ("controllers", controllers)):
        if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
            raise BenchmarkError(f"benchmark key {key!r} must be a list of names, got {value!r}")
    for name in controllers:
        if name in CONTROLLERS and (reason := CONTROLLERS[name].missing_extra()) is not None:
            raise BenchmarkError(f"controller {name!r} cannot run here: {reason}")
    table = data.get("robot", {})
    if not isinstance(table, Mapping) or not all(isinstance(v, Mapping) for v in table.values()):
        raise BenchmarkError(f"benchmark key 'robot' must be [robot.<name>] tables, got {table!r}")
    bases: dict[str, str] = {}
    seeds: dict[str, int] = {}
    for robot, entry in table.items():
        _unknown(entry, ROBOT_KEYS, f"[robot.{robot}]")
        if "base" in entry:
            if not isinstance(entry["base"], str):
                raise BenchmarkError(f"[robot.{robot}] base must be a shipped scenario name or a path")
            bases[str(robot)] = entry["base"]
        if "tuning_seeds" in entry:
            seeds[str(robot)] = _number(entry["tuning_seeds"], f"robot.{robot}.tuning_seeds", integer=True)
    share = data.get("binding_share")
    timeout = data.get("timeout")
    return BenchmarkSpec(
        robots=tuple(dict.fromkeys(robots)),
        controllers=tuple(dict.fromkeys(controllers)),
        reference=str(data.get("reference", "optimal")),
        trials=_number(data.get("trials", 20), "trials", integer=True),
        train=_number(data.get("train", 6), "train", integer=True),
        test=_number(data.get("test", 30), "test", integer=True),
        validation=_number(data.get("validation", 10), "validation", integer=True),
        prune_every=_number(data.get("prune_every", 4), "prune_every", integer=True),
        tuning_seeds=_number(data.get("tuning_seeds", 1), "tuning_seeds", integer=True),
        seed=_number(data.get("seed", 0), "seed", integer=True),
        binding_share=None if share is None else float(_number(share, "binding_share")),
        settle_time=float(_number(data.get("settle_time", 2.0), "settle_time")),
        timeout=None if timeout is None else float(_number(timeout, "timeout")),
        moves=_moves(data.get("moves", {})),
        plants=_plants(data.get("plants", {})),
        bases=bases,
        ranges=_ranges(data.get("ranges", {})),
        robot_seeds=seeds,
    )
