"""The simulator step of :mod:`elbowsat.bench`: the steps of :func:`~elbowsat.sim.simulation.simulate`, broken down.

A step is everything the loop does for one control sample: the controller's update(), the plant's
period (actuators and RK4) and the loop's own work (reference, snapshot, log, checks). Its time is
read between two consecutive calls of the loop's ``stop`` callback, which :func:`simulate` makes
before every sample, so the real loop is timed as it runs, sample by sample. The breakdown comes
from other runs of the same scenario in which ``controller.update`` and ``plant.step`` are wrapped
by a clock (one after each plain run, so that both see the same load): the loop's own work is each
step less those two and less the wrappers' own cost (measured on a call that does nothing). Each
run's median step is divided by the median of a pass of regressor calls timed just before it.
Nothing here asserts a time.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np

from elbowsat.sim.scenario import Scenario
from elbowsat.sim.simulation import simulate

__all__ = ["StepTiming", "step_table", "time_steps"]


class StepTiming(NamedTuple):
    """One simulator step of a scenario, in µs per control sample.

    Attributes:
        step_median: Median of the steps (the loop as it runs, ``stop`` to ``stop``).
        step_mean: Mean of the steps (preemptions and garbage collections included).
        update_median: Median of ``controller.update`` inside the loop.
        plant_median: Median of ``plant.step`` (actuators and the engine's integration).
        loop_median: Median of the loop's own work: each clocked step less its update() and plant.step.
        ratio: Median over the runs of (the run's median step / the regressor call timed just before it).
        regressor_us: Median of those regressor calls.
    """

    step_median: float
    step_mean: float
    update_median: float
    plant_median: float
    loop_median: float
    ratio: float
    regressor_us: float


def _clocked(call: Callable[..., Any], sink: list[int], clock: Callable[[], int]) -> Callable[..., Any]:
    """``call`` with each call's duration in ns appended to ``sink``."""

    def timed(*args: Any) -> Any:
        tic = clock()
        out = call(*args)
        sink.append(clock() - tic)
        return out

    return timed


def _wrapper_cost_ns(clock: Callable[[], int], calls: int = 2000) -> float:
    """Median extra cost in ns of a call through :func:`_clocked` over a bare call, clocks included."""

    def noop(*args: Any) -> None:
        return None

    sink: list[int] = []
    wrapped = _clocked(noop, sink, clock)
    extra = []
    for _ in range(calls):
        tic = clock()
        noop(1)
        bare = clock() - tic
        tic = clock()
        wrapped(1)
        extra.append(clock() - tic - bare)
    return float(np.median(extra))


def _stepping(scenario: Scenario, clock: Callable[[], int], parts: bool) -> tuple[np.ndarray, ...]:
    """One run: the clock at each sample's start (``stop``), and with ``parts`` the update() and plant.step times."""
    setup = scenario.build()
    controller, plant = setup.controller, setup.plant
    marks: list[int] = []
    updates: list[int] = []
    plants: list[int] = []

    def stop() -> bool:
        marks.append(clock())
        return False

    if parts:
        controller.update = _clocked(controller.update, updates, clock)  # type: ignore[method-assign]
        plant.step = _clocked(plant.step, plants, clock)  # type: ignore[method-assign]
    simulate(controller, plant, setup.trajectory, scenario.duration, stop=stop)
    return tuple(np.asarray(x, dtype=float) for x in (marks, updates, plants))


def time_steps(scenario: Scenario, runs: int, overhead_ns: float, regressor: Callable[[], np.ndarray]) -> StepTiming:
    """Time the steps of ``runs`` runs of ``scenario``, each followed by a run with the parts clocked.

    Args:
        scenario: The scenario (its own duration).
        runs: Runs of each kind; the times pool their steps.
        overhead_ns: The clock's own cost (:func:`~elbowsat.bench.timing.clock_overhead_ns`), taken off each time.
        regressor: Times a pass of regressor calls (ns per call); run before each run, so that the
            ratio of each run's median step to the regressor's median is taken under the same load.
    """
    clock = time.perf_counter_ns
    wrapper = _wrapper_cost_ns(clock)
    steps, updates, plants, loops, ratios, regressors = [], [], [], [], [], []
    for _ in range(runs):
        call = float(np.median(regressor()))
        step = np.diff(_stepping(scenario, clock, False)[0]) - overhead_ns
        steps.append(step)
        ratios.append(float(np.median(step)) / call)
        regressors.append(call)
        marks, update, plant = _stepping(scenario, clock, True)
        n = marks.size - 1  # steps bounded by two marks
        updates.append(update[:n] - overhead_ns)
        plants.append(plant[:n] - overhead_ns)
        loops.append(np.diff(marks) - overhead_ns - update[:n] - plant[:n] - 2 * wrapper)
    step_us, update_us, plant_us, loop_us = (np.concatenate(x) / 1e3 for x in (steps, updates, plants, loops))
    return StepTiming(
        step_median=float(np.median(step_us)),
        step_mean=float(step_us.mean()),
        update_median=float(np.median(update_us)),
        plant_median=float(np.median(plant_us)),
        loop_median=float(np.median(loop_us)),
        ratio=float(np.median(ratios)),
        regressor_us=float(np.median(regressors)) / 1e3,
    )


def step_table(records: Sequence[Any], fmt: Callable[..., str]) -> tuple[tuple[str, ...], list[tuple[str, ...]]]:
    """Header and rows of the simulator step's table in :func:`~elbowsat.bench.table.format_table`; ``fmt`` formats."""
    header = ("robot", "scenario", "step median µs", "step mean µs", "update µs", "plant µs", "loop µs")
    keys = ("sim_step_us", "sim_step_mean_us", "sim_update_us", "sim_plant_us", "sim_loop_us")
    rows = [
        (
            r.robot,
            r.scenario,
            *(fmt(getattr(r, key)) for key in keys),
            fmt(r.ratio("sim_step"), 1, "×"),
            fmt(r.sim_step_mean_us / r.sim_step_us * r.ratio("sim_step"), 1, "×"),  # against the same regressor call
            fmt(r.sim_real_time_factor, 1),
        )
        for r in records
    ]
    return (*header, "median", "mean", "RTF"), rows
