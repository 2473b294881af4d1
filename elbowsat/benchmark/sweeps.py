"""How the benchmark runs its sweeps: each job identified by its controller's resolved defaults, stale rows reused.

A job's id (:func:`elbowsat.sweep.spec.job_id`) covers its scenario and its ``[controller]`` keys, not
what the controller does with the keys left out: a default changed in the code would keep the id, and
a resumed benchmark would reuse a row computed with the old default. So every sweep of the benchmark
gives each of its controllers one more ``[controller]`` key, :data:`DEFAULTS_KEY`, the fingerprint of
that controller's resolved defaults on the robot (:func:`defaults_fingerprint`: its ``describe()`` at
the defaults on the robot's base scenario, the default rule's Λ over a grid of move demands, and the
versions of elbowsat, Pinocchio and NumPy). The controller does not take the key (it is none of its
options, and a sweep gives each controller only the keys it knows), but the job's id includes it.

A changed default thus changes the ids of that controller's jobs, and the fingerprint of every sweep
it is in. :class:`Sweeper` runs each sweep of the benchmark: where a folder holds another sweep, it
is moved aside to ``<folder>.stale``, the sweep runs into the folder, and a job whose id is in the
stale table gets its row back instead of running; the stale folder goes once the sweep is done. So a
rerun after a default changed recomputes the rows of that controller (its defaults, its studies,
its validation) and reuses the others.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import shutil
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from elbowsat._version import versions
from elbowsat.sweep import Backend, Job, JobOutcome, Live, SweepSpec, load_table, run_sweep
from elbowsat.sweep.run import RESUME_VERSIONS
from elbowsat.sweep.run import SPEC_FILE as SWEEP_FILE
from elbowsat.sweep.table import ERRORS_FILE

__all__ = ["DEFAULTS_KEY", "Progress", "Sweeper", "defaults_fingerprint", "identified"]

#: The ``[controller]`` key that carries the fingerprint of a controller's resolved defaults into its job ids.
DEFAULTS_KEY = "benchmark_defaults"
#: The suffix of a folder moved aside because it holds another sweep.
STALE = ".stale"


def _plain(value: Any) -> Any:
    """A value of ``describe()`` as JSON can write it (arrays as lists, other objects as their text)."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    return str(value)


#: Move demands d (peak torque over ū) at which the fingerprint takes the default rule's Λ.
DEMAND_PROBES = (0.25, 0.5, 1.0, 1.25, 1.5, 2.0, 3.0, 5.0)


def defaults_fingerprint(controller: str, settings: Mapping[str, Any], dt: float = 0.001) -> str:
    """The identity of a controller's resolved defaults on one robot (16 hex digits).

    The default rule's Λ is the one default that depends on the task (on its move's torque demand,
    :func:`elbowsat.controllers.sampling.motion_lambda`), which the base scenario's ``describe()``
    shows at one demand only: the fingerprint also takes it at :data:`DEMAND_PROBES`, so that a
    change of that rule changes the fingerprint of every controller that takes ``Lambda``.

    Args:
        controller: The controller's name.
        settings: Its ``describe()`` built at the defaults on the robot's base scenario.
        dt: The base scenario's control period in s.
    """
    from elbowsat.controllers import CONTROLLERS
    from elbowsat.controllers.sampling import motion_lambda

    current = versions()
    content: dict[str, Any] = {
        "controller": controller,
        "settings": settings,
        "versions": {name: current[name] for name in RESUME_VERSIONS if name in current},
    }
    if controller in CONTROLLERS and "Lambda" in CONTROLLERS[controller].options:
        content["motion_lambda"] = [motion_lambda(d, dt) for d in DEMAND_PROBES]
    text = json.dumps(content, sort_keys=True, default=_plain)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def identified(spec: SweepSpec, fingerprints: Mapping[str, str]) -> SweepSpec:
    """``spec`` with :data:`DEFAULTS_KEY` in the ``[controller]`` keys of each controller that has a fingerprint."""
    gains = {name: dict(spec.gains.get(name, {})) for name in spec.controllers}
    for name in spec.controllers:
        if name in fingerprints:
            gains[name][DEFAULTS_KEY] = fingerprints[name]
    return dataclasses.replace(spec, gains={name: keys for name, keys in gains.items() if keys})


@dataclass
class Progress:
    """Jobs done across every sweep of the benchmark, and how many of them this call ran.

    Attributes:
        total: The jobs of the benchmark, less those its pruned trials skip (known as they are pruned).
        callback: Called as ``callback(done, total)``, or None.
        finished: Jobs done so far.
        computed: Jobs run by this call.
        reused: Jobs found done in the folder (or in a stale folder, by id).
    """

    total: int
    callback: Callable[[int, int], None] | None
    finished: int = 0
    computed: int = 0
    reused: int = 0

    def sweep(self) -> Callable[[int, int], None]:
        """The ``progress`` of one :func:`~elbowsat.sweep.run_sweep`: its first call gives the rows reused."""
        start = self.finished
        last: list[int] = []

        def call(done: int, total: int) -> None:
            if not last:
                self.reused += done
            else:
                self.computed += done - last[0]
            last[:] = [done]
            self.finished = start + done
            if self.callback is not None:
                self.callback(self.finished, self.total)

        return call

    def skip(self, jobs: int) -> None:
        """``jobs`` of the total will not run (a pruned trial's remaining tasks)."""
        self.total -= jobs


class _Reusing(Backend):
    """Gives a job whose id is in ``rows`` its row back; runs the others on ``backend``."""

    def __init__(self, backend: Backend, rows: Mapping[str, dict[str, Any]], errors: Mapping[str, str]) -> None:
        self.backend, self.rows, self.errors = backend, rows, errors
        self.description = backend.description
        self.served = 0

    def run(self, jobs: Iterable[Job], runs_dir: str | None, live: Live | None = None) -> Iterator[JobOutcome]:
        todo = []
        for job in jobs:
            if job.job_id in self.rows:
                self.served += 1
                yield JobOutcome(self.rows[job.job_id], self.errors.get(job.job_id))
            else:
                todo.append(job)
        yield from self.backend.run(todo, runs_dir, live)


def _fingerprint(folder: Path) -> str | None:
    try:
        return json.loads((folder / SWEEP_FILE).read_text(encoding="utf-8")).get("fingerprint")
    except (OSError, ValueError):
        return None


def _stale_rows(folder: Path) -> tuple[dict[str, dict[str, Any]], dict[str, str]]:
    """The rows and the failed jobs' messages of a folder, by job id."""
    rows = {str(row["job_id"]): row for row in load_table(folder)}
    errors: dict[str, str] = {}
    with_errors = folder / ERRORS_FILE
    if with_errors.is_file():
        for line in with_errors.read_text(encoding="utf-8").splitlines():
            try:
                entry = json.loads(line)
                errors[str(entry["job_id"])] = str(entry["error"])
            except (ValueError, KeyError, TypeError):
                continue  # a line cut short: that job's row then has no message
    return rows, errors


class Sweeper:
    """Runs one robot's sweeps on the benchmark's backend, each job identified by its controller's defaults.

    Args:
        backend: The benchmark's backend, shared and left open.
        fingerprints: Controller → :func:`defaults_fingerprint` on this robot.
        progress: The benchmark's job counts, or None.
    """

    def __init__(self, backend: Backend, fingerprints: Mapping[str, str], progress: Progress | None = None) -> None:
        self.backend = backend
        self.fingerprints = dict(fingerprints)
        self.progress = progress

    def __call__(self, spec: SweepSpec, folder: Path) -> list[dict[str, Any]]:
        """Run ``spec`` (identified) into ``folder``, reusing by id the rows of another sweep found there; its rows."""
        spec = identified(spec, self.fingerprints)
        stale = folder.with_name(folder.name + STALE)
        rows: dict[str, dict[str, Any]] = {}
        errors: dict[str, str] = {}
        if stale.is_dir():  # left by an interrupted rerun
            rows, errors = _stale_rows(stale)
        if folder.is_dir() and _fingerprint(folder) not in (None, spec.fingerprint()):
            more_rows, more_errors = _stale_rows(folder)
            rows.update(more_rows)
            errors.update(more_errors)
            if stale.exists():
                shutil.rmtree(stale)
            folder.rename(stale)
        backend: Backend = _Reusing(self.backend, rows, errors) if rows else self.backend
        run_sweep(
            spec,
            folder,
            backend=backend,
            figures=False,
            progress=None if self.progress is None else self.progress.sweep(),
        )
        if isinstance(backend, _Reusing) and self.progress is not None:
            self.progress.computed -= backend.served
            self.progress.reused += backend.served
        if stale.exists():
            shutil.rmtree(stale)
        return load_table(folder)

    def skip(self, jobs: int) -> None:
        """``jobs`` of the benchmark will not run (a pruned trial's remaining tasks)."""
        if self.progress is not None:
            self.progress.skip(jobs)
