"""Timing helpers of :mod:`elbowsat.bench`: per-call clocks, the path of each sample, the kernel's breakdown.

The breakdown times the compiled kernel's own stages, :func:`~elbowsat.controllers.adaptive.kernel.fixed_point`
(the loop solve) and :func:`~elbowsat.controllers.adaptive.kernel.implicit_step`, each called alone
on the inputs it had in a replay, less the cost of a call that passes the same arguments and does
nothing (numba's dispatch and unboxing); nothing in the controller's own path is patched or flagged.
"""

from __future__ import annotations

import functools
import gc
import math
import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any, cast

import numpy as np
import pinocchio as pin

from elbowsat.controllers.adaptive.law import AdaptiveSaturatedController
from elbowsat.controllers.adaptive.sliding import sliding_errors
from elbowsat.models.actuators import saturate
from elbowsat.models.regressor import SlotineLiRegressor

__all__ = ["Timing", "clock_overhead_ns", "kernel_breakdown", "per_call_ns", "replay_paths"]

#: The kernel's stages that :func:`kernel_breakdown` times, each with a call that only dispatches.
STAGES = ("loop", "loop_dispatch", "implicit", "implicit_dispatch")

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
        at_rest = controller.reference_at_rest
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
    if isinstance(regressor, SlotineLiRegressor):  # the kernel's own two calls, on their own data
        m, m0 = regressor.model, regressor.model_no_gravity
        d, d0 = m.createData(), m0.createData()
    calls: list[Callable[[], Any]] = []
    for q, v, q_d, v_d, a_d in states:
        p = controller.tracking_error(q, q_d)
        omega, omega_dot = v_d - controller.Lambda * p, a_d - controller.Lambda * (v - v_d)
        half_sum = 0.5 * (v + omega)
        half_diff, zero = half_sum - omega, np.zeros(controller.nv)
        if isinstance(regressor, SlotineLiRegressor):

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

    The loop solve and the implicit step are the compiled kernel's own stages, each called alone on
    its inputs as recorded in a replay (:func:`_stage_calls`), less the median of a call with the
    same arguments that does nothing; with the numpy kernel they are NaN. The loop solve is timed
    on the samples where ζ̂ > 0 (with ζ̂ = 0, Φ follows from δ at once). On the shortcut
    (``full_path`` False) both are 0.
    """
    chosen = [state for state, keep in zip(states, mask, strict=True) if keep]
    pinocchio = _pinocchio_calls(controller, chosen, full=full_path)
    stages = _stage_calls(controller, states, mask) if full_path and controller.kernel == "numba" else {}
    times: dict[str, list[np.ndarray]] = {"pin": [], **{name: [] for name in stages}}
    for _ in range(repeats):
        times["pin"].append(per_call_ns(pinocchio, overhead))
        for name, calls in stages.items():
            times[name].append(per_call_ns(calls, overhead))
    median = {name: float(np.median(np.concatenate(t))) / 1e3 for name, t in times.items() if t and t[0].size}
    if not full_path:
        loop, implicit = 0.0, 0.0
    else:  # NaN without the compiled kernel
        loop = median.get("loop", math.nan) - median.get("loop_dispatch", math.nan)
        implicit = median.get("implicit", math.nan) - median.get("implicit_dispatch", math.nan)
    return {"pinocchio_us": median.get("pin", math.nan), "loop_solve_us": loop, "implicit_step_us": implicit}


def _stage_calls(
    controller: AdaptiveSaturatedController, states: Sequence[State], mask: np.ndarray
) -> dict[str, list[Callable[[], Any]]]:
    """The kernel's stage calls on the full-path samples of ``mask``, with the inputs each had, and their dispatch.

    The controller is replayed from reset; before each sample of ``mask`` its state (η, θ̂, ζ̂ and the
    last Φ) and the sample's (4)–(8), v without its robust term and D0⁻¹, C0 give the inputs of
    :func:`~elbowsat.controllers.adaptive.kernel.reference_maps`, ``zeta_bound``, ``fixed_point``
    and ``implicit_step``, which run once to chain them. Returns the calls of ``fixed_point``
    (``"loop"``) and ``implicit_step`` (``"implicit"``), and of a function that takes the same
    arguments and does nothing (``"loop_dispatch"``, ``"implicit_dispatch"``).
    """
    from elbowsat.controllers.adaptive import kernel
    from elbowsat.controllers.adaptive.compiled import pack

    nothing = _dispatch_only()
    n, ell = controller.nv, controller.regressor.count
    c, _ = kernel.unpack(pack(controller.constants, np.arange(ell)), n, ell)  # as the kernel reads them
    nominal = controller.model_reference.nominal
    data = nominal.createData()
    calls: dict[str, list[Callable[[], Any]]] = {name: [] for name in STAGES}
    controller.reset()
    for state, keep in zip(states, mask, strict=True):
        if keep:
            _record_stages(controller, kernel, nothing, c, nominal, data, state, calls)
        controller.update(*state)
    return calls


def _record_stages(
    controller: AdaptiveSaturatedController,
    kernel: Any,
    nothing: Callable[..., Any],
    c: Any,
    nominal: pin.Model,
    data: pin.Data,
    state: State,
    calls: dict[str, list[Callable[[], Any]]],
) -> None:
    """Append the stage calls of one sample, from the controller's state before it (see :func:`_stage_calls`)."""
    q, v, q_d, v_d, a_d = state
    eta, theta = np.array(controller.eta, dtype=float), np.array(controller.theta_hat, dtype=float)
    e = sliding_errors(controller.tracking_error(q, q_d), v - v_d, v_d, a_d, controller.Lambda)  # (4), (5), (7)
    Y = np.ascontiguousarray(controller.regressor(q, v, e.omega, e.omega_dot), dtype=float)  # (8)
    z = np.ascontiguousarray(e.r - eta)  # (20)
    v_free = np.ascontiguousarray(controller.control(e.r, z, Y, 0.0, 0.0))  # (26) without its robust term
    u_free = saturate(v_free, c.limit)
    Minv = pin.computeMinverse(nominal, data, q).copy()
    C0 = pin.computeCoriolisMatrix(nominal, data, q, v).copy()
    A, B, c_eta = kernel.reference_maps(Minv, C0, c.K, c.Psi0, eta)  # (16)
    eta_norm = kernel.norm(eta)
    zeta_bar = kernel.zeta_bound(A, B, eta_norm, c.b, c.Psi0_inv_max, c.loop_gain)
    zeta = min(zeta_bar, float(controller.zeta_hat))
    v_req, u = v_free.copy(), u_free.copy()
    if zeta != 0.0:
        Phi = float(controller.state_view.Phi)  # where the loop starts
        loop_args: tuple[Any, ...] = (A, B, c_eta, z, v_free, eta_norm, zeta, Phi, c.Psi0_inv, c.limit, c.b, c.k4)
        loop_args += (c.k5, c.tolerance, c.max_iterations, np.empty_like(v_free), np.empty_like(v_free))
        kernel.fixed_point(*loop_args[:-2], v_req, u)
        calls["loop"].append(functools.partial(kernel.fixed_point, *loop_args))
        calls["loop_dispatch"].append(functools.partial(nothing, *loop_args))
    delta = u - v_req  # (17)
    outputs = (np.empty(eta.size), np.empty(theta.size))  # η⁺ and θ̂⁺
    step_args = (A, B, Y, z + eta, eta, theta, delta, c.dt, c.leak, c.dt_Gamma_leak, c.Psi0_inv, *outputs)
    calls["implicit"].append(functools.partial(kernel.implicit_step, *step_args))
    calls["implicit_dispatch"].append(functools.partial(nothing, *step_args))


@functools.cache
def _dispatch_only() -> Callable[..., Any]:
    """A compiled function that takes any arguments and does nothing: what a call to a stage costs by itself."""
    from numba import njit

    def nothing(*args: Any) -> int:  # pragma: no cover  (compiled)
        return 0

    return cast(Callable[..., Any], njit(nothing))
