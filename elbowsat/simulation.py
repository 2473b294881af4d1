"""Sampled-data closed loop: the controller runs every dt, the plant integrates in between."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from elbowsat._validation import as_vector
from elbowsat.controllers.base import Controller
from elbowsat.controllers.sliding import sliding_errors
from elbowsat.exceptions import NonFiniteError
from elbowsat.plant import Plant
from elbowsat.result import SimulationResult
from elbowsat.trajectories.base import Trajectory

__all__ = ["RUNAWAY_VELOCITY", "simulate"]

#: A velocity above this, in rad/s, marks the run as diverged (runaway).
RUNAWAY_VELOCITY = 1.0e3


def simulate(
    controller: Controller,
    plant: Plant,
    trajectory: Trajectory,
    duration: float,
    *,
    q0: NDArray[np.float64] | None = None,
    progress: Callable[[int, int], None] | None = None,
    meta: dict[str, Any] | None = None,
) -> SimulationResult:
    """Run the closed loop for ``duration`` seconds.

    At each sample t_k = k dt the controller reads (q, q̇) and the reference, returns u, and the
    plant integrates (1) over [t_k, t_k + dt] with u held. The run starts at rest at ``q0``
    (default: the trajectory's start). It stops early, marked diverged, on a non-finite or
    runaway state (‖q̇‖∞ > :data:`RUNAWAY_VELOCITY`) or when the controller's own state becomes
    non-finite; what was recorded up to then is kept.

    Args:
        controller: The controller; it is reset first.
        plant: The true robot.
        trajectory: Desired motion.
        duration: Simulated time in s.
        q0: Initial configuration, shape (nq,).
        progress: Called as ``progress(step, total)`` every 1 % of the run.
        meta: Extra metadata stored in the result (the scenario, for instance).

    Returns:
        The :class:`~elbowsat.result.SimulationResult`.
    """
    model = plant.model
    dt = controller.dt
    total = max(round(duration / dt), 1)
    start = trajectory(0.0)
    q = as_vector(start.q if q0 is None else q0, model.nq, "q0")
    v = np.zeros(model.nv)
    Lambda = getattr(controller, "Lambda", 0.0)  # r = ṗ for controllers without a Λ
    controller.reset()
    controller.prepare(trajectory, duration)

    nq, nv = model.nq, model.nv
    n_theta = int(controller.state.theta_hat.size)
    buf = {
        "t": np.empty(total),
        "q": np.empty((total, nq)),
        "v": np.empty((total, nv)),
        "q_d": np.empty((total, nq)),
        "v_d": np.empty((total, nv)),
        "a_d": np.empty((total, nv)),
        "p": np.empty((total, nv)),
        "r": np.empty((total, nv)),
        "u": np.empty((total, nv)),
        "v_cmd": np.empty((total, nv)),
        "delta": np.empty((total, nv)),
        "eta": np.empty((total, nv)),
        "theta_hat": np.empty((total, n_theta)),
        "zeta_hat": np.empty(total),
        "Phi": np.empty(total),
        "w": np.empty((total, nv)),
    }
    violations = 0
    diverged, reason, t_stop = False, None, None
    every = max(total // 100, 1)
    tic = time.perf_counter()
    k = 0
    with np.errstate(over="ignore", invalid="ignore"):  # a diverging law overflows before it is caught
        for k in range(total):
            t = k * dt
            ref = trajectory(t)
            try:
                u = controller.update(q, v, ref.q, ref.v, ref.a)
            except NonFiniteError as exc:
                diverged, reason, t_stop = True, str(exc), t
                break
            state = controller.state
            p = controller.tracking_error(q, ref.q)
            step = plant.step(q, v, u, dt)
            violations += step.violated
            buf["t"][k] = t
            buf["q"][k], buf["v"][k] = q, v
            buf["q_d"][k], buf["v_d"][k], buf["a_d"][k] = ref.q, ref.v, ref.a
            buf["p"][k] = p
            buf["r"][k] = sliding_errors(p, v - ref.v, ref.v, ref.a, Lambda).r  # (5)
            buf["u"][k], buf["v_cmd"][k], buf["delta"][k] = step.u, state.v, state.delta
            buf["eta"][k], buf["theta_hat"][k] = state.eta, state.theta_hat
            buf["zeta_hat"][k], buf["Phi"][k], buf["w"][k] = state.zeta_hat, state.Phi, step.w
            q, v = step.q, step.v
            if not (np.isfinite(q).all() and np.isfinite(v).all()):
                diverged, reason, t_stop = True, "the plant's state is not finite", t + dt
                k += 1
                break
            if np.abs(v).max() > RUNAWAY_VELOCITY:
                diverged, reason, t_stop = True, f"runaway velocity above {RUNAWAY_VELOCITY:g} rad/s", t + dt
                k += 1
                break
            if progress is not None and (k + 1) % every == 0:
                progress(k + 1, total)
        else:
            k = total
    wall = time.perf_counter() - tic
    series = {name: array[:k] for name, array in buf.items()}
    for array in series.values():
        array.setflags(write=False)
    info: dict[str, Any] = {
        "robot": getattr(plant.robot, "name", None),
        "controller": controller.name,
        "dt": dt,
        "torque_limit": plant.torque_limit.tolist(),
        "limit_violations": violations,
        "diverged": diverged,
        "divergence_reason": reason,
        "diverged_at_s": t_stop,
        "wall_time_s": wall,
        "real_time_factor": (k * dt) / wall if wall > 0 else float("nan"),
    }
    statistics = controller.statistics()
    if statistics:
        info["controller_statistics"] = statistics
    if meta:
        info.update(meta)
    if progress is not None:
        progress(total, total)
    return SimulationResult(series=series, meta=info)
