r"""The micro-benchmark's run: the controller's cost per sample against one Pinocchio regressor call.

For each robot and scenario (its default one, where the bounds never bind, and its ``_binding``
one, where they bind during the motion and then recover), in one process, on the states of a
short recorded run, it measures

- the median time of one ``pinocchio.computeJointTorqueRegressor(model, data, q, v, a)`` call;
- the time of every :meth:`AdaptiveSaturatedController.update` (default gains and regressor), replayed
  from reset along the recorded states (the controller's state depends only on its inputs, so the
  replay reproduces the run), and its median over all samples and per regime: the samples on the
  shortcut, those where a bound binds, and those after the first binding where none binds (the
  loop that recovers), with the fraction of samples on the full path;
- the cost of one full-path sample broken down (compiled kernel only) into the Pinocchio calls, the
  loop solve, the implicit step and the rest (Python, the maps of (16), Y of (8), dispatch);
- two parts timed alone: the Slotine–Li Y of (8) and the model reference (16);
- the simulator's real-time factor (simulated seconds per wall second), and its step timed sample
  by sample as the loop runs, broken down into the controller's update(), the plant's period and
  the loop's own work (:mod:`elbowsat.bench.sim_step`).

Each call is timed alone (``perf_counter_ns``, less the clock's own cost); a sample's time is the
median over ``repeats`` passes, taken in turn with the regressor's pass so that a change of machine
load shifts both alike. The garbage collector is paused while timing. Nothing here asserts a time.
Run it with ``elbowsat bench`` or ``python benchmarks/bench.py``; :mod:`elbowsat.bench.table` prints
the records, and :mod:`elbowsat.bench.scaling` adds generated chains of 2–30 joints.
"""

from __future__ import annotations

import functools
import gc
import math
import os
import statistics
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager

import numpy as np
import pinocchio as pin

from elbowsat.bench.record import BenchmarkRecord
from elbowsat.bench.sim_step import time_steps
from elbowsat.controllers.adaptive.law import AdaptiveSaturatedController
from elbowsat.controllers.adaptive.sliding import sliding_errors
from elbowsat.kernels import KERNEL_VARIABLE
from elbowsat.sim import Scenario, load_scenario
from elbowsat.sim.simulation import simulate

__all__ = ["DEFAULT_ROBOTS", "run_benchmark"]

#: Robots benchmarked by default.
DEFAULT_ROBOTS = ("planar_elbow", "ur5", "panda")


def run_benchmark(
    robots: Iterable[str] = DEFAULT_ROBOTS,
    repeats: int = 15,
    *,
    batch: int = 50,
    record_seconds: float = 2.0,
    sim_seconds: float = 2.0,
    sim_runs: int = 3,
    progress: Callable[[str], None] | None = None,
    binding: bool | None = None,
    kernel: str | None = None,
) -> list[BenchmarkRecord]:
    """Benchmark each robot of ``robots``.

    Args:
        robots: Registered robot names or URDF paths.
        repeats: Timed passes over the recorded samples; each figure is a median over them.
        batch: Calls per timed batch of Y of (8) and of (16).
        record_seconds: Simulated time of the run whose states are replayed, in s.
        sim_seconds: Simulated time of each run that gives the real-time factor, in s.
        sim_runs: Number of those runs; the real-time factor is their median.
        progress: Called with a one-line message (``"panda: update"``) before each stage.
        binding: True: only the ``<robot>_binding`` scenarios; False: only the default ones;
            None (default): both, default first.
        kernel: The controller's kernel (``"numba"``, ``"numpy"``, ``"auto"``); None: ``$ELBOWSAT_KERNEL``.

    Returns:
        One :class:`BenchmarkRecord` per robot and scenario, in the order given.

    Raises:
        ValueError: If ``repeats``, ``batch``, ``sim_runs`` or a duration is not positive.
        elbowsat.ElbowsatError: If a robot or its scenario cannot be built.
    """
    if repeats < 1 or batch < 1 or sim_runs < 1:
        raise ValueError(
            f"repeats, batch and sim_runs must be positive, got repeats={repeats}, batch={batch}, sim_runs={sim_runs}"
        )
    if not (record_seconds > 0 and sim_seconds > 0):
        raise ValueError(f"record_seconds and sim_seconds must be positive, got {record_seconds}, {sim_seconds}")
    say = progress if progress is not None else (lambda message: None)
    kinds = (False, True) if binding is None else (bool(binding),)
    settings = (repeats, batch, record_seconds, sim_seconds, sim_runs, say, kernel)
    return [_bench_robot(name, kind, *settings) for name in robots for kind in kinds]


def _scenario(name: str, duration: float, binding: bool) -> Scenario:
    """The robot's default scenario, or its ``_binding`` one, cut to ``duration`` seconds."""
    data = (load_scenario(robot=name) if not binding else load_scenario(f"{name}_binding")).to_dict()
    data["duration"] = duration
    return Scenario.from_dict(data)


@contextmanager
def _kernel_variable(kernel: str | None) -> Iterator[None]:
    """``$ELBOWSAT_KERNEL`` set to ``kernel`` inside the block (for the simulator's own controller)."""
    if kernel is None:
        yield
        return
    before = os.environ.get(KERNEL_VARIABLE)
    os.environ[KERNEL_VARIABLE] = kernel
    try:
        yield
    finally:
        if before is None:
            del os.environ[KERNEL_VARIABLE]
        else:
            os.environ[KERNEL_VARIABLE] = before


def _bench_robot(
    name: str,
    binding: bool,
    repeats: int,
    batch: int,
    record_seconds: float,
    sim_seconds: float,
    sim_runs: int,
    say: Callable[[str], None],
    kernel: str | None,
) -> BenchmarkRecord:
    """All the figures of one robot on one scenario."""
    from elbowsat.bench.timing import Timing, clock_overhead_ns, kernel_breakdown, per_call_ns, replay_paths

    kind = "binding" if binding else "default"
    say(f"{name}: recording {record_seconds:g} s of its {kind} scenario")
    with _kernel_variable(kernel):
        scenario = _scenario(name, record_seconds, binding)
        setup = scenario.build()
    built = setup.controller
    gains = built.gains if isinstance(built, AdaptiveSaturatedController) else None
    controller = AdaptiveSaturatedController(
        setup.robot,
        dt=scenario.dt,
        torque_limit=built.torque_limit,
        gains=gains,
        regressor=built.regressor if isinstance(built, AdaptiveSaturatedController) else "base",
        kernel=kernel,
    )
    result = simulate(controller, setup.plant, setup.trajectory, scenario.duration)
    n = result.steps
    q, v, q_d, v_d, a_d, p, eta, delta = (
        np.array(series, dtype=float)
        for series in (result.q, result.v, result.q_d, result.v_d, result.a_d, result.p, result.eta, result.delta)
    )
    states = [(q[k].copy(), v[k].copy(), q_d[k].copy(), v_d[k].copy(), a_d[k].copy()) for k in range(n)]
    full, binds = replay_paths(controller, states)
    say(f"{name}: timing the regressor and update() on {n} recorded states, {repeats} passes ({controller.kernel})")
    model = setup.robot.model
    data = model.createData()
    overhead = clock_overhead_ns()
    regressor_calls = [functools.partial(pin.computeJointTorqueRegressor, model, data, *st[:2], st[4]) for st in states]
    timing = Timing(overhead)
    update = controller.update
    update_calls = [functools.partial(update, *state) for state in states]
    for _ in range(repeats):
        timing.add("regressor", per_call_ns(regressor_calls, overhead))
        controller.reset()
        timing.add("update", per_call_ns(update_calls, overhead))
    regressor_us = timing.median_us("regressor")
    per_sample = timing.per_sample_us("update")

    say(f"{name}: Y of (8) and (16) alone")
    _, _, _, omega, omega_dot = sliding_errors(p, v - v_d, v_d, a_d, controller.Lambda)  # (7)
    regressor, derivative = controller.regressor, controller.model_reference.derivative
    y_calls = [lambda k=k: regressor(q[k], v[k], omega[k], omega_dot[k]) for k in range(min(n, batch * 4))]
    mr_calls = [lambda k=k: derivative(q[k], v[k], eta[k], delta[k]) for k in range(min(n, batch * 4))]
    for _ in range(repeats):
        timing.add("y", per_call_ns(y_calls, overhead))
        timing.add("mr", per_call_ns(mr_calls, overhead))

    recovered = np.zeros(n, dtype=bool)
    if binds.any():
        first = int(np.argmax(binds))
        recovered[first:] = ~binds[first:]
    regimes = {
        "shortcut": _median(per_sample[~full]),
        "binding": _median(per_sample[binds]),
        "recovery": _median(per_sample[recovered]),
    }
    path = "full" if full.any() else "shortcut"
    mask = full if full.any() else ~full
    breakdown = kernel_breakdown(controller, states, mask, bool(full.any()), repeats, overhead)
    update_us = _median(per_sample)
    parts = dict(breakdown)
    parts["rest_us"] = _median(per_sample[mask]) - sum(breakdown.values())

    say(f"{name}: simulating {sim_runs} × {sim_seconds:g} s for the real-time factor")
    with _kernel_variable(controller.kernel):
        rtf = _real_time_factor(name, sim_seconds, sim_runs, binding)
        say(f"{name}: timing the simulator's steps ({sim_runs} × {sim_seconds:g} s, twice)")
        regressor_pass = functools.partial(per_call_ns, regressor_calls, overhead)
        steps = time_steps(_scenario(name, sim_seconds, binding), sim_runs, overhead, regressor_pass)
    return BenchmarkRecord(
        robot=str(name),
        nv=int(setup.robot.nv),
        n_params=int(controller.regressor.count),
        regressor_us=regressor_us,
        update_us=update_us,
        update_ratio=update_us / regressor_us,
        sim_real_time_factor=rtf,
        slotine_li_us=timing.median_us("y"),
        model_reference_us=timing.median_us("mr"),
        samples=n,
        saturated_fraction=float(np.mean(binds)) if n else 0.0,
        sim_seconds=float(sim_seconds),
        scenario=kind,
        kernel=controller.kernel,
        full_path_fraction=float(np.mean(full)) if n else 0.0,
        shortcut_us=regimes["shortcut"],
        binding_us=regimes["binding"],
        recovery_us=regimes["recovery"],
        breakdown_path=path,
        sim_step_us=steps.step_median,
        sim_step_mean_us=steps.step_mean,
        sim_update_us=steps.update_median,
        sim_plant_us=steps.plant_median,
        sim_loop_us=steps.loop_median,
        sim_step_ratio=steps.ratio,
        **{key: float(value) for key, value in parts.items()},
    )


def _median(values: np.ndarray) -> float:
    """Median of ``values``, NaN if empty."""
    return float(np.median(values)) if values.size else math.nan


def _real_time_factor(name: str, sim_seconds: float, runs: int, binding: bool = False) -> float:
    """Median over ``runs`` runs of the simulated s per wall s of the scenario's loop.

    The simulator's own clock covers its loop only (loading the robot is excluded).
    """
    scenario = _scenario(name, sim_seconds, binding)
    gc.collect()
    return statistics.median(float(scenario.run().info.real_time_factor) for _ in range(runs))
