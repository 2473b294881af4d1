"""A resumed benchmark cannot go stale: a changed default recomputes the rows of its controller, and only those.

The benchmark runs in this process on a serial backend, so that a default monkeypatched here is the
one the jobs see (the process pool's workers would import the package afresh).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import pytest
from sweep_helpers import SerialBackend

from elbowsat.benchmark import run_benchmark
from elbowsat.benchmark.sweeps import DEFAULTS_KEY
from elbowsat.sweep import Backend, Job, JobOutcome

SPEC = {
    "seed": 11,
    "robots": ["planar_elbow"],
    "controllers": ["pd-gravity", "computed-torque"],
    "reference": "oracle",
    "trials": 2,
    "train": 1,
    "validation": 1,
    "test": 1,
    "settle_time": 0.1,
    "moves": {"max_step": 0.3, "td": {"uniform": [0.1, 0.15]}},
}


@pytest.mark.slow
def test_a_changed_default_recomputes_its_controllers_rows_and_reuses_the_others(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    first = SerialBackend()
    before = run_benchmark(SPEC, tmp_path, backend=first, figures=False)
    # per tuned controller: 2 trials × 1 task, 1 validation task × (defaults + trial 1), 1 test task × 2 variants
    assert first.ran == {"pd-gravity": 6, "computed-torque": 6, "oracle": 1}
    assert before.computed == 13 and before.reused == 0
    again = SerialBackend()
    assert run_benchmark(SPEC, tmp_path, backend=again, figures=False).computed == 0 and not again.ran

    # computed torque's default ω_n, which the oracle (computed torque on the true plant) shares: was 10 rad/s
    monkeypatch.setattr("elbowsat.controllers.computed_torque.DEFAULT_NATURAL_FREQUENCY", 7.0)
    changed = SerialBackend()
    after = run_benchmark(SPEC, tmp_path, backend=changed, figures=False)
    # computed torque's trials (trial 0 starts at its defaults), validation and test, and the oracle's test row
    assert changed.ran == {"computed-torque": 6, "oracle": 1}
    assert after.computed == 7 and after.reused == 6  # pd-gravity's rows
    fingerprints = before.results["defaults"]["planar_elbow"], after.results["defaults"]["planar_elbow"]
    assert [name for name in fingerprints[0] if fingerprints[0][name] != fingerprints[1][name]] == [
        "computed-torque",
        "oracle",
    ]
    old, new = (run.results["robots"]["planar_elbow"]["tuning"] for run in (before, after))
    assert old["pd-gravity"]["studies"] == new["pd-gravity"]["studies"]
    assert old["computed-torque"]["studies"][0]["params"][0] == {"omega_n": 10.0}
    assert new["computed-torque"]["studies"][0]["params"][0] == {"omega_n": 7.0}  # trial 0: the new default
    # the folder holds the new identity's rows only
    defaults = json.loads((tmp_path / "score" / "planar_elbow" / "defaults" / "sweep.json").read_text())
    assert defaults["gains"]["computed-torque"][DEFAULTS_KEY] == fingerprints[1]["computed-torque"]
    assert not list(tmp_path.rglob("*.stale"))
    rows = (tmp_path / "score" / "planar_elbow" / "defaults" / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 3  # the header, then pd-gravity, computed-torque and the oracle: no old row


class CountingBackend(Backend):
    """Answers each job with a row (RMS from its case) without simulating; may stop after some jobs."""

    description = "counting"

    def __init__(self, stop_after: int | None = None) -> None:
        self.ran: list[tuple[str, str]] = []
        self.stop_after = stop_after

    def run(self, jobs: Iterable[Job], runs_dir: str | None, live: Any = None) -> Iterator[JobOutcome]:
        for job in jobs:
            if len(self.ran) == self.stop_after:
                raise KeyboardInterrupt
            self.ran.append((job.controller, job.swept["case"]))
            rms = 1e-3 * (1 + len(self.ran))  # differs from run to run: a reused row keeps its value
            row = {"job_id": job.job_id, "controller": job.controller, "seed": job.seed, **job.swept}
            yield JobOutcome({**row, "status": "settled", "rms_tracking_error": rms, "limit_violations": 0})


def test_a_sweep_whose_identity_changed_gives_back_its_rows_by_id_also_after_an_interrupt(tmp_path: Path) -> None:
    from elbowsat.benchmark.sweeps import Progress, Sweeper
    from elbowsat.sweep import load_sweep

    cases = {f"test-{i:03d}": {"trajectory.td": 0.2 + 0.01 * i} for i in range(3)}
    spec = load_sweep({"controllers": ["pd-gravity", "computed-torque"], "cases": cases})
    folder = tmp_path / "sweep"
    old = Sweeper(CountingBackend(), {"pd-gravity": "a", "computed-torque": "b"})(spec, folder)
    cut = CountingBackend(stop_after=1)
    with pytest.raises(KeyboardInterrupt):  # computed torque's defaults changed (b → c); cut after one job
        Sweeper(cut, {"pd-gravity": "a", "computed-torque": "c"})(spec, folder)
    assert (tmp_path / "sweep.stale").is_dir()
    rest, progress = CountingBackend(), Progress(6, None)
    new = Sweeper(rest, {"pd-gravity": "a", "computed-torque": "c"}, progress)(spec, folder)
    assert sorted(cut.ran + rest.ran) == sorted(("computed-torque", case) for case in cases)  # each once
    assert (progress.computed, progress.reused) == (2, 4)  # the stale folder's pd-gravity rows, and the one done
    assert _values(new, "pd-gravity") == _values(old, "pd-gravity") and len(new) == 6
    assert not (tmp_path / "sweep.stale").exists()


def _values(rows: list[dict[str, Any]], controller: str) -> list[tuple[str, float]]:
    return sorted((r["case"], r["rms_tracking_error"]) for r in rows if r["controller"] == controller)


def test_a_change_of_the_lambda_rule_changes_the_fingerprint_of_the_controllers_that_take_lambda(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Λ depends on each task's move, not on the base scenario alone: the fingerprint probes the rule's demands."""
    from elbowsat.benchmark.sweeps import defaults_fingerprint
    from elbowsat.controllers import sampling

    settings = {"gains": {"Lambda": 5.0}}  # the base scenario's describe() need not change
    before = {name: defaults_fingerprint(name, settings) for name in ("proposed", "pid-antiwindup")}
    monkeypatch.setattr(sampling, "LAMBDA_FREE", 20.0)
    after = {name: defaults_fingerprint(name, settings) for name in ("proposed", "pid-antiwindup")}
    assert after["proposed"] != before["proposed"]
    assert after["pid-antiwindup"] == before["pid-antiwindup"]  # it takes no Lambda
