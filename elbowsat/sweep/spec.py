"""The validated sweep, :class:`SweepSpec`, and its expansion into jobs with stable ids.

:func:`~elbowsat.sweep.loading.load_sweep` reads and checks the sweep file into this record. The
jobs are (case × grid point × draw) × seeds × controllers; the ``n`` draws are the same for every
grid point (:mod:`~elbowsat.sweep.cases`, :mod:`~elbowsat.sweep.analysis`). Each override is
applied onto the base scenario's keys and the result is validated by :meth:`Scenario.from_dict`;
the job's scenario ``seed`` is the job's seed. A controller takes the ``[controller]`` keys it
knows, as ``elbowsat compare`` does.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from elbowsat.controllers import CONTROLLERS
from elbowsat.exceptions import ScenarioError
from elbowsat.sim import Scenario
from elbowsat.sweep.cases import CASE_COLUMN
from elbowsat.sweep.draws import Distribution
from elbowsat.sweep.jobs import Job

__all__ = ["SweepSpec", "job_id"]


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


def _resolved(raw: Mapping[str, Any], controller: str) -> dict[str, Any]:
    """``raw`` validated over its robot's defaults, with every one of its ``[controller]`` keys.

    The scenario is validated once for a point, as run by ``controller``; the ``[controller]``
    table stays whole (:meth:`Scenario.from_dict` keeps only the keys of the controller it is
    given), so that each controller of the sweep then takes the keys it knows.
    """
    data = Scenario.from_dict(raw, controller=controller).data
    return {**data, "controller_options": copy.deepcopy(dict(raw.get("controller_options", {})))}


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
                data: dict[str, Any] | None = _resolved(raw, self.controllers[0])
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
            "base_resolved": _resolved(self.base, self.controllers[0]),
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
