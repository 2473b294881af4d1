"""The sweep file: reading and validating it into a :class:`~elbowsat.sweep.spec.SweepSpec`.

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
``pinocchio.rnea``, :mod:`~elbowsat.sweep.timing`). Every key, every dotted key and every value is
checked here, before a job runs: each value is applied onto the base scenario's keys and
validated by :meth:`Scenario.from_dict`. The jobs themselves are the record's
(:meth:`~elbowsat.sweep.spec.SweepSpec.jobs`).
"""

from __future__ import annotations

import difflib
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from elbowsat._toml import read_toml_file
from elbowsat._validation import format_choices
from elbowsat.controllers import CONTROLLERS
from elbowsat.exceptions import ScenarioError, SweepError
from elbowsat.sim import Scenario, scenario_keys, shipped_scenarios
from elbowsat.sweep.analysis import resolve_analysis
from elbowsat.sweep.cases import parse_cases
from elbowsat.sweep.draws import Distribution, check_jobs, parse_distribution
from elbowsat.sweep.spec import SweepSpec, _apply

__all__ = ["SWEEP_KEYS", "load_sweep"]

#: Top-level keys of a sweep file.
SWEEP_KEYS = ("base", "controllers", "seeds", "timeout", "grid", "random", "cases", "analysis", "gains", "timing")
#: Scenario keys that are axes of their own (``controllers``, ``seeds``), not dotted keys.
_AXES = {"controller": "controllers = [...]", "seed": "seeds = [...]"}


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
