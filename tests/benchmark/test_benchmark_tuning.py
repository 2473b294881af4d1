"""Tuning and the report's statistics against known truths: a planted optimum, a known geometric mean.

The planted-optimum tests run the real tuning loop (optuna's journal storage, the seeded TPE
sampler, the median pruner, the sweeps and their tables) on a backend that, instead of simulating,
returns an RMS with a known minimum in the searched gains (scaled per task).
"""

from __future__ import annotations

import math
import os
import signal
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from elbowsat.benchmark.stats import compare_paired, geometric_mean_ci, quantiles
from elbowsat.benchmark.sweeps import Sweeper
from elbowsat.benchmark.tuning import STARTUP_TRIALS, WARMUP_STEPS, Searched, Study, journal_write, tune
from elbowsat.controllers import CONTROLLERS
from elbowsat.sweep import Backend, Job, JobOutcome, load_sweep

#: The planted optimum of pd-gravity's gains: Λ = 8 /s and K = 2 × the default rule's value.
PLANTED = {"Lambda": 8.0, "K": 2.0}
DEFAULT_K = [10.0, 3.0]


class PlantedBackend(Backend):
    """Answers each job with RMS = 1 mrad · (1 + task index) · exp(Σ ln²(gain / planted)), without simulating.

    Args:
        stop_after: Raise KeyboardInterrupt before the job of this number (counted over the backend's life).
    """

    description = "planted"

    def __init__(self, stop_after: int | None = None) -> None:
        self.jobs: list[tuple[str, float, str]] = []  # (controller, Lambda, task) of each job run
        self.stop_after = stop_after

    def run(self, jobs: Iterable[Job], runs_dir: str | None, live: Any = None) -> Iterator[JobOutcome]:
        for job in jobs:
            if self.stop_after is not None and len(self.jobs) == self.stop_after:
                raise KeyboardInterrupt
            options = job.scenario["controller_options"]
            self.jobs.append((job.controller, options["Lambda"], job.swept["case"]))
            distance = math.log(options["Lambda"] / PLANTED["Lambda"]) ** 2
            distance += math.log(options["K"][0] / DEFAULT_K[0] / PLANTED["K"]) ** 2
            scale = 1 + int(job.swept["case"].rpartition("-")[2])
            row = {
                "job_id": job.job_id,
                "controller": job.controller,
                "seed": job.seed,
                **job.swept,
                "status": "settled",
                "rms_tracking_error": 1e-3 * scale * math.exp(distance),
                "limit_violations": 0,
            }
            yield JobOutcome(row)


def _searched() -> Searched:
    tunables = CONTROLLERS["pd-gravity"].tunables
    return Searched("pd-gravity", tunables, {"K": DEFAULT_K}, {"Lambda": 5.0, "K": 1.0})


def _train(tasks: int = 1) -> Any:
    cases = {f"train-{i:03d}": {"trajectory.td": 0.5 + 0.01 * i} for i in range(tasks)}
    return load_sweep({"controllers": ["pd-gravity"], "cases": cases})


def _tune(out: Path, budget: int, backend: Backend, tasks: int = 1, prune_every: int | None = None) -> Study:
    studies = tune(
        "planar_elbow",
        [_searched()],
        _train(tasks),
        out,
        budget=budget,
        seed=3,
        sweep=Sweeper(backend, {}),
        prune_every=prune_every,
    )
    return studies["pd-gravity"]


def test_tuning_finds_a_planted_optimum_and_starts_from_the_defaults(tmp_path: Path) -> None:
    backend = PlantedBackend()
    study = _tune(tmp_path, 40, backend)
    assert len(backend.jobs) == 40 and not any(study.pruned)
    best = study.complete()[0]
    assert study.gains[best]["Lambda"] == pytest.approx(PLANTED["Lambda"], rel=0.35)
    assert study.gains[best]["K"][0] / DEFAULT_K[0] == pytest.approx(PLANTED["K"], rel=0.35)
    assert (
        study.values[best] < study.values[0] == pytest.approx(1e-3 * math.exp(math.log(5 / 8) ** 2 + math.log(2) ** 2))
    )


def test_a_resumed_tuning_reruns_nothing_and_draws_what_an_uninterrupted_one_would(tmp_path: Path) -> None:
    whole = _tune(tmp_path / "whole", 12, PlantedBackend())
    backend = PlantedBackend()
    _tune(tmp_path / "cut", 5, backend)
    again = _tune(tmp_path / "cut", 5, backend)  # all done: nothing runs
    assert len(backend.jobs) == 5 and again.values == whole.values[:5]
    resumed = _tune(tmp_path / "cut", 12, backend)
    assert len(backend.jobs) == 12
    assert resumed == whole


def test_pruned_trials_stop_and_the_defaults_and_first_trials_run_every_task(tmp_path: Path) -> None:
    """8 tasks in steps of 2: the median pruner stops poor trials; their remaining tasks are not run."""
    backend = PlantedBackend()
    study = _tune(tmp_path, 24, backend, tasks=8, prune_every=2)
    assert not any(study.pruned[:STARTUP_TRIALS]) and sum(study.pruned) >= 3
    runs = {}
    for _, lam, task in backend.jobs:
        runs.setdefault(lam, []).append(task)
    tasks = [f"train-{i:03d}" for i in range(8)]
    for number, pruned in enumerate(study.pruned):
        ran = runs[study.gains[number]["Lambda"]]
        if pruned:  # stopped after a whole number of steps, past the warm-up, in the tasks' order
            assert len(ran) in range(2 * (WARMUP_STEPS + 1), 8, 2) and ran == tasks[: len(ran)]
            planted = 1e-3 * math.exp(_distance(study.gains[number]))  # on task 0; task i is (1 + i) × that
            assert study.values[number] == pytest.approx(planted * math.prod(range(1, len(ran) + 1)) ** (1 / len(ran)))
        else:
            assert ran == tasks
    assert len(backend.jobs) == sum(len(v) for v in runs.values()) < 24 * 8


def _distance(gains: dict[str, Any]) -> float:
    return (
        math.log(gains["Lambda"] / PLANTED["Lambda"]) ** 2 + math.log(gains["K"][0] / DEFAULT_K[0] / PLANTED["K"]) ** 2
    )


@pytest.mark.parametrize("stop_after", [5, 23, 45])
def test_an_interrupted_pruned_tuning_resumes_to_what_an_uninterrupted_one_gives(
    tmp_path: Path, stop_after: int
) -> None:
    """Interrupted inside a step (5: trial 0; 23: trial 3's last job; 45: trial 10, after its steps 0 and 1 were
    reported and judged), resumed: the same trials, values and prunes, and no job run twice."""
    whole_backend = PlantedBackend()
    whole = _tune(tmp_path / "whole", 16, whole_backend, tasks=6, prune_every=2)
    backend = PlantedBackend(stop_after)
    with pytest.raises(KeyboardInterrupt):
        _tune(tmp_path / "cut", 16, backend, tasks=6, prune_every=2)
    backend.stop_after = None
    resumed = _tune(tmp_path / "cut", 16, backend, tasks=6, prune_every=2)
    assert resumed == whole and any(whole.pruned)
    assert backend.jobs == whole_backend.jobs


# --- statistics ---------------------------------------------------------------------------------


def test_the_bootstrap_interval_covers_the_geometric_mean_at_about_its_level() -> None:
    """Log-normal samples of n = 30 with geometric mean e^μ: the 95 % BCa interval covers it ~95 % of the time."""
    rng = np.random.default_rng(11)
    mu, sigma, n, repeats = 0.7, 0.8, 30, 200
    covered = 0
    for k in range(repeats):
        sample = np.exp(rng.normal(mu, sigma, n))
        gm = geometric_mean_ci(sample, seed=k)
        assert gm.low is not None and gm.high is not None and gm.low < gm.value < gm.high
        covered += gm.low <= math.exp(mu) <= gm.high
    assert 0.88 <= covered / repeats <= 0.99


def test_statistics_of_degenerate_samples() -> None:
    assert geometric_mean_ci([2.0, 8.0]).value == pytest.approx(4.0)
    assert geometric_mean_ci([2.0, 8.0]).low is None  # too few for an interval
    assert geometric_mean_ci([3.0] * 5).high is None  # no spread
    assert quantiles([1.0, 2.0, 3.0, 4.0]) == {"median": 2.5, "p90": pytest.approx(3.7), "worst": 4.0}
    with pytest.raises(ValueError, match="finite and positive"):
        geometric_mean_ci([1.0, 0.0, 2.0])


def test_paired_comparison_counts_wins_and_tests_the_paired_logs() -> None:
    rng = np.random.default_rng(5)
    b = np.exp(rng.normal(0.0, 1.0, 40))
    better = compare_paired(b * 0.5 * np.exp(rng.normal(0.0, 0.1, 40)), b)
    assert better.improvement == 1.0 and better.p_value is not None and better.p_value < 1e-6 and better.n == 40
    assert better.ratio_high is not None and better.ratio_high < 1.0
    same = compare_paired(b, b)
    assert same.improvement == 0.5 and same.p_value is None and same.ratio == 1.0
    noise = compare_paired(b * np.exp(rng.normal(0.0, 0.1, 40)), b)
    assert noise.p_value is not None and noise.p_value > 0.01


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
def test_a_signal_during_a_journal_write_arrives_right_after_it(signum: int) -> None:
    """A real signal sent to this process inside ``journal_write`` is held until the block is done, then raised.

    Inside optuna's file lock an interrupt would turn into a FileNotFoundError and leave the lock
    (tuning.journal_write's docstring); held, it arrives after the write, as the command expects.
    """
    arrived: list[str] = []

    def handler(number: int, frame: Any) -> None:
        arrived.append("signal")
        raise KeyboardInterrupt

    previous = signal.signal(signum, handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            with journal_write():
                os.kill(os.getpid(), signum)
                time.sleep(0.05)  # delivered to Python now, but only noted
                arrived.append("write done")
        assert arrived == ["write done", "signal"]
        assert signal.getsignal(signum) is handler  # the handler is back
    finally:
        signal.signal(signum, previous)
