"""The sweep file: parsing, validation, and its expansion into jobs with stable ids.

A sweep is a base scenario, the controllers, the seeds, a ``[grid]`` of dotted scenario keys
(every combination) and an optional ``[random]`` table of ``n`` draws on top of the grid::

    base = "planar_elbow_binding"      # a shipped scenario name, a path, or a [base] table
    controllers = ["proposed", "slotine-li", "sadegh-horowitz", "oracle"]
    seeds = [0, 1, 2]
    timeout = 60                       # optional, s per job

    [grid]
    "trajectory.td" = [0.4, 0.55, 0.7]

    [random]
    n = 20
    seed = 7
    "plant.payload" = { uniform = [0.0, 2.0] }

    [cases."friction 10 %"]            # optional: named sets of keys varied together
    "plant.coulomb_friction" = [1.3, 0.4]

``[gains.<controller>]`` tables (optional) give one controller its own ``[controller]`` keys, as
``--gains FILE`` does with a tuned gain file of ``elbowsat benchmark``; and, before the tables,
``analysis = "mystudy:measure"`` (optional: a function of each run, called in the worker) and
``timing = true`` (optional: each row gets the controller's compute per sample and its ratio to
``pinocchio.rnea``, :mod:`~elbowsat.sweep.timing`). The jobs are (case × grid point × draw) ×
seeds × controllers; the ``n`` draws are the same for every grid point
(:mod:`~elbowsat.sweep.cases`, :mod:`~elbowsat.sweep.analysis`). Each override is applied onto
the base scenario's keys and the result is validated by :meth:`Scenario.from_dict`; the job's
scenario ``seed`` is the job's seed. A controller
takes the ``[controller]`` keys it knows, as ``elbowsat compare`` does.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import itertools
import json
import math
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from elbowsat._toml import read_toml_file
from elbowsat._validation import format_choices
from elbowsat.controllers import CONTROLLERS
from elbowsat.exceptions import ScenarioError, SweepError
from elbowsat.sim import Scenario, scenario_keys, shipped_scenarios
from elbowsat.sweep.analysis import resolve_analysis
from elbowsat.sweep.cases import CASE_COLUMN, parse_cases
from elbowsat.sweep.draws import Distribution, check_jobs, parse_distribution
from elbowsat.sweep.jobs import Job

__all__ = ["SWEEP_KEYS", "SweepSpec", "job_id", "load_sweep"]

#: Top-level keys of a sweep file.
SWEEP_KEYS = ("base", "controllers", "seeds", "timeout", "grid", "random", "cases", "analysis", "gains", "timing")
#: Scenario keys that are axes of their own (``controllers``, ``seeds``), not dotted keys.
_AXES = {"controller": "controllers = [...]", "seed": "seeds = [...]"}


def job_id(
    scenario: Mapping[str, Any], controller: str, seed: int, draw: int | None = None, case: str | None = None
) -> str:
    """Stable id of a job: the first 16 hex digits of the SHA-256 of its canonical JSON.

    Args:
        scenario: The resolved scenario, with every ``[controller]`` key of the sweep (before
            each controller takes the keys it knows, so that a key a controller ignores still
            tells two jobs apart).
        controller: Controller name.
        seed: The scenario's seed.
        draw: Index of the ``[random]`` draw, or None without ``[random]`` (two equal draws,
            from a ``choice`` for instance, stay two jobs).
        case: The name of the job's ``[cases]`` entry, or None without ``[cases]``.
    """
    content: dict[str, Any] = {"scenario": scenario, "controller": controller, "seed": seed}
    if draw is not None:
        content["draw"] = draw
    if case is not None:
        content["case"] = case
    text = json.dumps(content, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _apply(raw: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``raw`` with each dotted key set (``controller.K`` goes into the ``[controller]`` table)."""
    data = copy.deepcopy(dict(raw))
    for key, value in overrides.items():
        head, _, sub = key.partition(".")
        if not sub:
            data[key] = value
            continue
        table = "controller_options" if head == "controller" else head
        data[table] = {**data.get(table, {}), sub: value}
    return data


def _normalized(raw: Mapping[str, Any]) -> dict[str, Any]:
    """Scenario keys with the TOML ``[controller]`` table under ``controller_options``."""
    data = dict(raw)
    if isinstance(data.get("controller"), dict):
        options = dict(data.pop("controller"))
        name = options.pop("name", None)
        if name is not None:
            data["controller"] = name
        data["controller_options"] = {**data.get("controller_options", {}), **options}
    data.setdefault("controller_options", {})
    return data


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep. Build it with :func:`load_sweep`.

    Attributes:
        base: The base scenario's keys as given (``[controller]`` under ``controller_options``).
        controllers: Controller names, in order.
        seeds: Scenario seeds, in order.
        grid: Dotted key → its values (every combination is run).
        random: Dotted key → its :class:`~elbowsat.sweep.draws.Distribution`.
        n_random: Number of draws (1 with no ``[random]``: the grid alone).
        random_seed: Seed of the draws (``[random].seed``, default 0).
        timeout: Per-job wall-time limit in s, or None.
        cases: Case name → its dotted keys and values (empty: no ``[cases]``).
        analysis: The per-job analysis as ``module:function``, or None.
        gains: Controller name → its own ``[controller]`` keys, over the base's (empty: none).
        timing: Time each job's controller against ``pinocchio.rnea`` (:mod:`~elbowsat.sweep.timing`).
    """

    base: dict[str, Any]
    controllers: tuple[str, ...]
    seeds: tuple[int, ...]
    grid: dict[str, tuple[Any, ...]]
    random: dict[str, Distribution]
    n_random: int = 1
    random_seed: int = 0
    timeout: float | None = None
    cases: dict[str, dict[str, Any]] = field(default_factory=dict)
    analysis: str | None = None
    gains: dict[str, dict[str, Any]] = field(default_factory=dict)
    timing: bool = False

    @property
    def swept_keys(self) -> list[str]:
        """The columns of what the sweep varies: ``case`` with ``[cases]``, the grid's keys, the random ones."""
        return [*([CASE_COLUMN] if self.cases else []), *self.grid, *self.random]

    @property
    def points(self) -> int:
        """Number of scenarios (cases × grid combinations × draws)."""
        return max(len(self.cases), 1) * math.prod(len(v) for v in self.grid.values()) * self.n_random

    def __len__(self) -> int:
        """Number of jobs."""
        return self.points * len(self.seeds) * len(self.controllers)

    def draws(self) -> list[dict[str, Any]]:
        """The ``n`` random overrides, from ``[random].seed`` alone (``[{}]`` with no ``[random]``)."""
        if not self.random:
            return [{}]
        rng = np.random.default_rng(self.random_seed)
        columns = {key: dist.draw(rng, self.n_random) for key, dist in self.random.items()}
        return [{key: columns[key][i] for key in columns} for i in range(self.n_random)]

    def overrides(self) -> Iterator[tuple[int | None, str | None, dict[str, Any]]]:
        """Every point: the draw's index, the case and the overrides by dotted key.

        The index is None without ``[random]``, the case None without ``[cases]``. Case after
        case, then the grid combinations in the order of the file (the last key varies fastest),
        each with every draw.
        """
        draws = self.draws()
        cases: dict[str | None, dict[str, Any]] = {None: {}}
        if self.cases:
            cases = {name: keys for name, keys in self.cases.items()}
        for case, fixed in cases.items():
            for combo in itertools.product(*self.grid.values()):
                for index, draw in enumerate(draws):
                    point = {**fixed, **dict(zip(self.grid, combo, strict=True)), **draw}
                    yield (index if self.random else None), case, point

    def jobs(self) -> Iterator[Job]:
        """Every job, point after point, then seed after seed, then controller after controller."""
        for index, case, overrides in self.overrides():
            raw = _apply(self.base, overrides)
            swept = {key: overrides[key] for key in [*self.grid, *self.random]}
            if case is not None:
                swept = {CASE_COLUMN: case, **swept}
            try:
                data: dict[str, Any] | None = Scenario.from_dict(raw, controller=self.controllers[0]).data
                invalid = None
            except ScenarioError as exc:  # a combination that fails validation fails as jobs
                data, invalid = None, f"ScenarioError: {exc}"
            for seed in self.seeds:
                for name in self.controllers:
                    scenario = {**(data if data is not None else raw), "controller": name, "seed": seed}
                    if name in self.gains:
                        scenario["controller_options"] = {**scenario["controller_options"], **self.gains[name]}
                    identity = job_id(scenario, name, seed, index, case)
                    accepted = CONTROLLERS[name].options
                    options = scenario.get("controller_options", {})
                    scenario["controller_options"] = {k: v for k, v in options.items() if k in accepted}
                    yield Job(
                        identity, name, seed, swept, scenario, self.timeout, invalid, self.analysis, timed=self.timing
                    )

    def to_dict(self) -> dict[str, Any]:
        """The sweep as plain values (for ``sweep.json``), the base resolved with its defaults."""
        return {
            "base": self.base,
            "base_resolved": Scenario.from_dict(self.base, controller=self.controllers[0]).data,
            "controllers": list(self.controllers),
            "seeds": list(self.seeds),
            "grid": {key: list(values) for key, values in self.grid.items()},
            "random": {
                "n": self.n_random if self.random else 0,
                "seed": self.random_seed,
                **{key: dist.to_dict() for key, dist in self.random.items()},
            },
            "timeout": self.timeout,
            **({"cases": self.cases} if self.cases else {}),
            **({"analysis": self.analysis} if self.analysis else {}),
            **({"gains": self.gains} if self.gains else {}),
            **({"timing": True} if self.timing else {}),
        }

    def fingerprint(self) -> str:
        """Identity of the sweep (everything but ``timeout``): a folder resumes only the same sweep."""
        content = {key: value for key, value in self.to_dict().items() if key != "timeout"}
        return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()[:16]


def _base(value: Any, folder: Path) -> dict[str, Any]:
    if isinstance(value, Mapping):
        return _normalized(value)
    if not isinstance(value, str):
        raise SweepError(f"sweep key 'base' must be a scenario name, a path or a [base] table, got {value!r}")
    shipped = shipped_scenarios()
    path = Path(value) if Path(value).is_absolute() else folder / value
    if not path.is_file():
        if value not in shipped:
            raise SweepError(
                f"base scenario not found: {value!r} is neither a file nor a shipped scenario"
                f" ({format_choices(list(shipped))})"
            )
        path = shipped[value]
    return _normalized(read_toml_file(path, SweepError, "base scenario"))


def _check_key(key: str, valid: list[str]) -> None:
    if key in _AXES:
        raise SweepError(f"{key!r} cannot be swept as a key: use {_AXES[key]}")
    head = key.partition(".")[0]
    if key not in valid and f"{head}.*" not in valid:
        close = difflib.get_close_matches(key, valid, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise SweepError(f"unknown dotted key {key!r}{hint}: valid keys are {', '.join(valid)}")


def _check_value(base: dict[str, Any], key: str, value: Any, where: str, controller: str) -> None:
    try:
        Scenario.from_dict(_apply(base, {key: value}), controller=controller)
    except ScenarioError as exc:
        raise SweepError(f"{where} {key!r} = {value!r}: {exc}") from exc


def _gains(table: Any, controllers: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """``[gains.<controller>]``: each a controller of the sweep, with only keys that controller takes."""
    if not isinstance(table, Mapping) or not all(isinstance(v, Mapping) for v in table.values()):
        raise SweepError(f"sweep key 'gains' must be a table of [gains.<controller>] tables, got {table!r}")
    for name, options in table.items():
        if name not in controllers:
            raise SweepError(f"[gains.{name}] is not a controller of the sweep ({format_choices(controllers)})")
        unknown = [key for key in options if key not in CONTROLLERS[name].options]
        if unknown:
            raise SweepError(
                f"[gains.{name}] {unknown[0]!r} is not an option of {name!r}:"
                f" valid keys are {format_choices(CONTROLLERS[name].options)}"
            )
    return {str(name): dict(options) for name, options in table.items()}


def _integers(value: Any, key: str) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool) and value >= 0:
        check_jobs(value, f"{key} = {value}")
        return tuple(range(value))  # seeds = N means 0, 1, ..., N-1
    if not isinstance(value, list) or not all(
        isinstance(x, int) and not isinstance(x, bool) and 0 <= x < 2**63 for x in value
    ):
        raise SweepError(
            f"sweep key {key!r} must be a list of integers in [0, 2**63) (or a count N for 0..N-1), got {value!r}"
        )
    return tuple(value)


def load_sweep(
    source: str | os.PathLike[str] | Mapping[str, Any], *, folder: str | os.PathLike[str] | None = None
) -> SweepSpec:
    """Read and validate a sweep file (or a dict with the same keys).

    Args:
        source: Path of a ``sweep.toml``, or its content as a dict.
        folder: Where a relative ``base`` path is looked up (default: the file's folder, or the
            current folder for a dict).

    Raises:
        SweepError: On an unknown sweep key or dotted key (the message lists the valid ones), a
            value the scenario rejects, zero combinations, or an unknown distribution.
    """
    if isinstance(source, Mapping):
        data, where = dict(source), Path(folder) if folder is not None else Path.cwd()
    else:
        path = Path(source)
        data, where = read_toml_file(path, SweepError, "sweep"), Path(folder) if folder is not None else path.parent
    for key in data:
        if key not in SWEEP_KEYS:
            close = difflib.get_close_matches(key, SWEEP_KEYS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise SweepError(f"unknown sweep key {key!r}{hint}: valid keys are {format_choices(SWEEP_KEYS)}")
    base = _base(data.get("base", {}), where)
    try:
        resolved = Scenario.from_dict(base)
    except ScenarioError as exc:
        raise SweepError(f"base scenario: {exc}") from exc
    names = data.get("controllers", [resolved.controller])
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise SweepError(f"sweep key 'controllers' must be a list of controller names, got {names!r}")
    for name in names:
        if name not in CONTROLLERS:
            raise SweepError(f"unknown controller {name!r}: choose from {format_choices(list(CONTROLLERS))}")
    controllers = tuple(dict.fromkeys(names))
    seeds = tuple(dict.fromkeys(_integers(data.get("seeds", [resolved.seed]), "seeds")))
    timeout = data.get("timeout")
    if timeout is not None and not (
        isinstance(timeout, (int, float)) and not isinstance(timeout, bool) and timeout > 0
    ):
        raise SweepError(f"sweep key 'timeout' must be a positive number of seconds, got {timeout!r}")

    valid = scenario_keys()
    grid_table = data.get("grid", {})
    random_table = dict(data.get("random", {}))
    for table, name in ((grid_table, "grid"), (random_table, "random")):
        if not isinstance(table, Mapping):
            raise SweepError(f"sweep key {name!r} must be a table ([{name}]), got {table!r}")
    n_random = random_table.pop("n", 1 if not random_table else None)
    random_seed = random_table.pop("seed", 0)
    grid: dict[str, tuple[Any, ...]] = {}
    first = controllers[0] if controllers else resolved.controller
    for key, values in grid_table.items():
        _check_key(key, valid)
        if not isinstance(values, list):
            raise SweepError(f"grid key {key!r} must be a list of values, got {values!r}")
        repeated = [v for i, v in enumerate(values) if v in values[:i]]
        if repeated:
            raise SweepError(f"grid key {key!r} lists {repeated[0]!r} twice: give each value once")
        for value in values:
            _check_value(base, key, value, "grid", first)
        grid[key] = tuple(values)
    random: dict[str, Distribution] = {}
    for key, table in random_table.items():
        _check_key(key, valid)
        if key in grid:
            raise SweepError(f"key {key!r} is both in [grid] and in [random]: keep it in one")
        random[key] = parse_distribution(key, table)
    if random:
        if not (isinstance(n_random, int) and not isinstance(n_random, bool) and n_random >= 0):
            raise SweepError(f"[random] needs n = <number of draws>, a non-negative integer, got {n_random!r}")
        if not (isinstance(random_seed, int) and not isinstance(random_seed, bool) and 0 <= random_seed < 2**63):
            raise SweepError(f"[random] seed must be an integer in [0, 2**63), got {random_seed!r}")
        points = math.prod(len(v) for v in grid.values()) * len(seeds) * len(controllers)
        check_jobs(n_random * points, f"[random] n = {n_random}")  # before a single draw
        for key, dist in random.items():
            sample = dist.draw(np.random.default_rng(random_seed), 1)
            _check_value(base, key, sample[0], "random", first)
    elif "n" in data.get("random", {}) or "seed" in data.get("random", {}):
        raise SweepError(
            '[random] has n or seed but no random key: add a key such as "plant.payload" = { uniform = [0.0, 2.0] }'
        )
    cases = parse_cases(
        data.get("cases", {}),
        lambda key: _check_key(key, valid),
        lambda key, value, where: _check_value(base, key, value, where, first),
    )
    for name, overrides in cases.items():
        for key in overrides:
            if key in grid or key in random:
                raise SweepError(f"key {key!r} of case {name!r} is also in [grid] or [random]: keep it in one")
    analysis = data.get("analysis")
    if analysis is not None:
        resolve_analysis(analysis)  # the driver checks it imports; each worker imports it again
    keys = [*grid, *random, *(key for overrides in cases.values() for key in overrides)]
    options = [key.partition(".")[2] for key in keys if key.startswith("controller.")]
    for option in options:
        if not any(option in CONTROLLERS[name].options for name in controllers):
            raise SweepError(
                f"controller.{option} is an option of none of the sweep's controllers ({format_choices(controllers)})"
            )
    gains = _gains(data.get("gains", {}), controllers)
    timing = data.get("timing", False)
    if not isinstance(timing, bool):
        raise SweepError(f"sweep key 'timing' must be true or false, got {timing!r}")
    spec = SweepSpec(
        base,
        controllers,
        seeds,
        grid,
        random,
        int(n_random or 0) if random else 1,
        random_seed,
        None if timeout is None else float(timeout),
        cases,
        analysis,
        gains,
        timing,
    )
    check_jobs(len(spec), "the sweep")
    if len(spec) == 0:
        empty = [f"grid key {k!r}" for k, v in grid.items() if not v]
        empty += ["controllers"] if not controllers else []
        empty += ["seeds"] if not seeds else []
        empty += ["[random] n"] if random and not n_random else []
        empty += ["[cases]"] if "cases" in data and not cases else []
        raise SweepError(f"the sweep has zero combinations: {', '.join(empty)} is empty; give it at least one value")
    return spec
