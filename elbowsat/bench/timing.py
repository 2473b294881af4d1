"""Timing helpers of :mod:`elbowsat.bench`: per-call clocks, the path of each sample, the kernel's breakdown."""

from __future__ import annotations

import functools
import gc
import math
import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any
from unittest import mock

import numpy as np
import pinocchio as pin

from elbowsat.controllers.adaptive_saturated import AdaptiveSaturatedController
from elbowsat.models.regressor import SlotineLiRegressor

__all__ = ["Timing", "clock_overhead_ns", "kernel_breakdown", "per_call_ns", "replay_paths"]

#: Recorded (q, v, q_d, v_d, a_d) of one sample.
State = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def clock_overhead_ns(samples: int = 2000) -> float:
    """Median cost of two back-to-back ``perf_counter_ns`` calls, subtracted from every timed call."""
    clock = time.perf_counter_ns
    spans = []
    for _ in range(samples):
        tic = clock()
        spans.append(clock() - tic)
    return float(statistics.median(spans))


def per_call_ns(calls: Sequence[Callable[[], Any]], overhead: float) -> np.ndarray:
    """The time of each call in ns, in order, less ``overhead``, with the garbage collector paused."""
    clock = time.perf_counter_ns
    out = np.empty(len(calls))
    enabled = gc.isenabled()
    gc.disable()
    try:
        for k, call in enumerate(calls):
            tic = clock()
            call()
            out[k] = clock() - tic
    finally:
        if enabled:
            gc.enable()
    return out - overhead


class Timing:
    """Per-call times of named workloads, pass after pass.

    Args:
        overhead: The clock's own cost in ns (already subtracted by :func:`per_call_ns`).
    """

    def __init__(self, overhead: float) -> None:
        self.overhead = overhead
        self.passes: dict[str, list[np.ndarray]] = {}

    def add(self, name: str, times: np.ndarray) -> None:
        """Record one pass of ``name``."""
        self.passes.setdefault(name, []).append(times)

    def per_sample_us(self, name: str) -> np.ndarray:
        """Median over the passes of each sample's time, in µs, shape (samples,)."""
        return np.median(np.vstack(self.passes[name]), axis=0) / 1e3

    def median_us(self, name: str) -> float:
        """Median over every call of every pass, in µs."""
        return float(np.median(np.concatenate(self.passes[name]))) / 1e3


def replay_paths(controller: AdaptiveSaturatedController, states: Sequence[State]) -> tuple[np.ndarray, np.ndarray]:
    """Replay ``states`` from reset; per sample, whether the full path ran and whether a bound bound (δ ≠ 0)."""
    controller.reset()
    full, binds = np.zeros(len(states), dtype=bool), np.zeros(len(states), dtype=bool)
    for k, state in enumerate(states):
        at_rest = controller._reference_at_rest
        controller.update(*state)
        binds[k] = bool(np.any(controller.state.delta != 0.0))
        full[k] = binds[k] or not at_rest
    return full, binds


def _pinocchio_calls(
    controller: AdaptiveSaturatedController, states: Sequence[State], full: bool
) -> list[Callable[[], Any]]:
    """The Pinocchio calls of one sample per state: the regressor's two, and D0⁻¹ and C0 on the full path."""
    regressor, reference = controller.regressor, controller.model_reference
    nominal, data = reference.nominal, reference.nominal.createData()
    calls: list[Callable[[], Any]] = []
    for q, v, q_d, v_d, a_d in states:
        p = controller.tracking_error(q, q_d)
        omega, omega_dot = v_d - controller.Lambda * p, a_d - controller.Lambda * (v - v_d)
        half_sum = 0.5 * (v + omega)
        half_diff, zero = half_sum - omega, np.zeros(controller.nv)
        if isinstance(regressor, SlotineLiRegressor):
            m, d, m0, d0 = regressor.model, regressor._data, regressor.model_no_gravity, regressor._data_no_gravity

            def both(q=q, hs=half_sum, hd=half_diff, wd=omega_dot, m=m, d=d, m0=m0, d0=d0, zero=zero) -> None:
                pin.computeJointTorqueRegressor(m, d, q, hs, wd)
                pin.computeJointTorqueRegressor(m0, d0, q, hd, zero)

            regressors: Callable[[], Any] = both
        else:
            regressors = functools.partial(regressor, q, v, omega, omega_dot)
        if full:

            def sample(call=regressors, q=q, v=v) -> None:
                call()
                pin.computeMinverse(nominal, data, q)
                pin.computeCoriolisMatrix(nominal, data, q, v)

            calls.append(sample)
        else:
            calls.append(regressors)
    return calls


def kernel_breakdown(
    controller: AdaptiveSaturatedController,
    states: Sequence[State],
    mask: np.ndarray,
    full_path: bool,
    repeats: int,
    overhead: float,
) -> dict[str, float]:
    """Median µs of the Pinocchio calls, the loop solve and the implicit step on the samples of ``mask``.

    The loop solve and the implicit step are timed inside the compiled kernel, from its arguments as
    recorded during a replay, with the kernel stopped before the loop, after it, or run whole; with
    the numpy kernel they are NaN. On the shortcut (``full_path`` False) both are 0.
    """
    chosen = [state for state, keep in zip(states, mask, strict=True) if keep]
    pinocchio = _pinocchio_calls(controller, chosen, full=full_path)
    captured = _captured_kernel_calls(controller, states, mask) if full_path and controller._compiled else []
    times: dict[str, list[np.ndarray]] = {"pin": [], "maps": [], "loop": [], "whole": []}
    for _ in range(repeats):
        times["pin"].append(per_call_ns(pinocchio, overhead))
        for name, stop in (("maps", 16), ("loop", 8), ("whole", 0)) if captured else ():
            calls = [lambda f=f, a=a, stop=stop: f(*a[:-1], a[-1] | stop) for f, a in captured]
            times[name].append(per_call_ns(calls, overhead))
    median = {name: float(np.median(np.concatenate(t))) / 1e3 if t else math.nan for name, t in times.items()}
    if not full_path:
        loop, implicit = 0.0, 0.0
    else:  # NaN without the compiled kernel
        loop, implicit = median["loop"] - median["maps"], median["whole"] - median["loop"]
    return {"pinocchio_us": median["pin"], "loop_solve_us": loop, "implicit_step_us": implicit}


def _captured_kernel_calls(
    controller: AdaptiveSaturatedController, states: Sequence[State], mask: np.ndarray
) -> list[tuple[Callable[..., Any], tuple[Any, ...]]]:
    """The full-path kernel calls (``_law`` with its maps) of the samples in ``mask``, with copied arguments."""
    from elbowsat.controllers import compiled_sample

    law = compiled_sample._law
    calls: list[tuple[Callable[..., Any], tuple[Any, ...]]] = []
    current = {"keep": False}

    def recorder(*args: Any) -> Any:
        flags = args[-1]
        if current["keep"] and flags & 2:
            copied = tuple(np.array(a, copy=True) if isinstance(a, np.ndarray) else a for a in args)
            calls.append((law, copied))
        return law(*args)

    controller.reset()
    with mock.patch.object(compiled_sample, "_law", recorder):
        update = controller._compiled.update if controller._compiled is not None else controller.update
        for state, keep in zip(states, mask, strict=True):
            current["keep"] = bool(keep)
            update(*state)
    return calls
