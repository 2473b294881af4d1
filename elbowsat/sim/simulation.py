"""Sampled-data closed loop: the controller runs every dt, the plant integrates in between."""

from __future__ import annotations

import math
import os
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from elbowsat._signals import AbortRequested
from elbowsat._validation import as_vector
from elbowsat.controllers.adaptive.sliding import sliding_errors
from elbowsat.controllers.base import Controller
from elbowsat.exceptions import ElbowsatWarning, NonFiniteError, OptionError, ResourceError
from elbowsat.plants.base import Plant
from elbowsat.plants.sensor import DelayLine, Sensor
from elbowsat.sim.ranges import outside_range, range_warning
from elbowsat.sim.result import SimulationResult
from elbowsat.sim.run_info import RunInfo
from elbowsat.trajectories.base import Reference, Trajectory

__all__ = ["RUNAWAY_VELOCITY", "available_memory", "check_memory", "log_bytes", "simulate"]

#: A velocity above this, in rad/s, marks the run as diverged (runaway).
RUNAWAY_VELOCITY = 1.0e3


def log_bytes(nq: int, nv: int, n_theta: int, rows: int) -> int:
    """Memory in bytes of the logs of a run of ``rows`` recorded samples (float64, see ``SERIES``).

    Args:
        nq: Configuration size.
        nv: Velocity size.
        n_theta: Number ℓ of estimated parameters.
        rows: Recorded samples.
    """
    per_row = (
        1 + 3 * nq + 11 * nv + n_theta + 2
    )  # t; q, q_meas, q_d; v, v_meas, v_d, a_d, p, r, u, v_cmd, δ, η, w; θ̂; ζ̂, Φ
    return 8 * per_row * rows


def available_memory() -> int | None:
    """Memory in bytes that a new allocation can use without swapping (Linux), else None."""
    try:
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def _format_bytes(size: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if size < 1000 or unit == "PB":
            return f"{size:.3g} {unit}"
        size /= 1000
    return f"{size:.3g} PB"  # pragma: no cover


def check_memory(need: int, samples: int, log_every: int) -> None:
    """Refuse a run whose logs exceed the memory available, and warn above half of it.

    Args:
        need: Bytes of the logs (:func:`log_bytes`).
        samples: Control samples of the run.
        log_every: Decimation of the log.

    Raises:
        ResourceError: If ``need`` exceeds the available memory.
    """
    free = available_memory()
    if free is None:
        return
    hint = max(int(np.ceil(2 * need * log_every / free)), 2 * log_every)
    if need > free:
        raise ResourceError(
            f"this run would log {_format_bytes(need)} ({samples:.3g} samples, one in {log_every} recorded),"
            f" more than the {_format_bytes(free)} of memory available: set [output] log_every = {hint} or more,"
            " or shorten duration"
        )
    if need > free / 2:
        warnings.warn(
            f"this run will hold {_format_bytes(need)} of logs in memory, over half of the"
            f" {_format_bytes(free)} available: [output] log_every = {hint} would keep it under",
            UserWarning,
            stacklevel=3,
        )


#: Samples of the reference computed together, ahead of the loop (:meth:`Trajectory.sample`).
_CHUNK = 1024
#: Below this ‖q̇‖², no velocity exceeds :data:`RUNAWAY_VELOCITY` (the loop's cheap test).
_RUNAWAY_SQUARED = RUNAWAY_VELOCITY**2


def _sample(trajectory: Trajectory, start: int, stop: int, dt: float, buf: dict[str, Any] | None) -> Reference:
    """The reference at samples ``start`` to ``stop`` − 1 (times k dt), into the log's rows when ``buf`` is given."""
    times = np.arange(start, stop, dtype=np.int64).astype(np.float64) * dt  # k * dt, as the loop computes it
    refs = trajectory.sample(times)
    if buf is None:
        return refs
    buf["t"][start:stop] = times
    for name, rows in zip(("q_d", "v_d", "a_d"), refs, strict=True):
        buf[name][start:stop] = rows
    return Reference(buf["q_d"][start:stop], buf["v_d"][start:stop], buf["a_d"][start:stop])


def _derived_rows(buf: dict[str, Any], rows: int, controller: Controller, Lambda: Any, copy_state: bool) -> None:
    """Fill the series that follow from the others, row by row, for the first ``rows`` rows.

    p = q ⊖ q_d of (4) (by the controller's own :meth:`~Controller.tracking_error`, all rows at
    once when that is q − q_d) and r = ṗ + Λp of (5) on the true state; with ``copy_state`` (the
    ideal sensor) the measured state is the true one.
    """
    q, v, q_d, v_d, a_d = (buf[name][:rows] for name in ("q", "v", "q_d", "v_d", "a_d"))
    p = buf["p"][:rows]
    if controller._same_space and type(controller).tracking_error is Controller.tracking_error:
        np.subtract(q, q_d, out=p)  # q − q_d, row by row as tracking_error computes it
    else:
        for k in range(rows):
            p[k] = controller.tracking_error(q[k], q_d[k])
    buf["r"][:rows] = sliding_errors(p, v - v_d, v_d, a_d, Lambda).r  # (5)
    if copy_state:
        buf["q_meas"][:rows], buf["v_meas"][:rows] = q, v


def simulate(
    controller: Controller,
    plant: Plant,
    trajectory: Trajectory,
    duration: float,
    *,
    q0: NDArray[np.float64] | None = None,
    progress: Callable[[int, int], None] | None = None,
    meta: dict[str, Any] | None = None,
    log_every: int = 1,
    stop: Callable[[], bool] | None = None,
) -> SimulationResult:
    """Run the closed loop for ``duration`` seconds.

    At each sample t_k = k dt the controller reads (q, q̇) and the reference, returns u, and the
    plant integrates (1) over [t_k, t_k + dt] with u held. The run starts at rest at ``q0``
    (default: the trajectory's start). It stops early, marked diverged, on a non-finite or
    runaway state (‖q̇‖∞ > :data:`RUNAWAY_VELOCITY`) or when the controller's own state becomes
    non-finite; what was recorded up to then is kept.

    It also stops early, marked ``interrupted`` (``info.interrupted``, with the samples done
    in ``info.interrupted_at_step``), when ``stop()`` returns true (it is asked before every
    sample) or on ``KeyboardInterrupt``; only complete samples are kept.

    The logs are allocated once, before the loop, after an estimate of their size against the
    memory available (:func:`check_memory`). With ``log_every = N`` one sample in N is recorded
    (samples 0, N, 2N, …, and always the last one); the limit violations and the saturated
    samples of the metrics are counted over every sample.

    The controller reads (q, q̇) through the plant's sensor, (q̃, q̃̇) = ``plant.sensor.measure(q, q̇)``,
    and its u reaches the plant through a delay line of ``plant.delay`` periods (zero torque before
    the first command arrives). The log holds the true state and what the controller saw
    (``q_meas``, ``v_meas``); the tracking error p is the true one.

    Args:
        controller: The controller; it is reset first.
        plant: The true robot.
        trajectory: Desired motion.
        duration: Simulated time in s, finite and positive.
        q0: Initial configuration, shape (nq,).
        progress: Called as ``progress(step, total)`` every 1 % of the run.
        meta: Extra metadata stored in the result (the scenario, for instance): each key of
            :class:`~elbowsat.sim.run_info.RunInfo` sets its field, any other lands in ``info.extra``.
        log_every: Record one control sample in ``log_every`` (≥ 1).
        stop: Asked before each sample; true stops the run, marked interrupted.

    Returns:
        The :class:`~elbowsat.sim.result.SimulationResult`.

    Raises:
        ResourceError: If the logs would not fit in the memory available.
        OptionError: On a non-finite or non-positive duration, or ``log_every`` < 1.
    """
    model = plant.model
    dt = controller.dt
    if not (np.isfinite(duration) and duration > 0):
        raise OptionError(f"duration must be a finite positive time in s, got {duration}")
    if isinstance(log_every, bool) or int(log_every) != log_every or log_every < 1:
        raise OptionError(f"log_every must be an integer ≥ 1, got {log_every!r}")
    log_every = int(log_every)
    total = max(round(duration / dt), 1)
    start = trajectory(0.0)
    q = as_vector(start.q if q0 is None else q0, model.nq, "q0")
    v = np.zeros(model.nv)
    Lambda = getattr(controller, "Lambda", 0.0)  # r = ṗ for controllers without a Λ
    warming = time.perf_counter()
    controller.warm_up(q, v, start.q, start.v, start.a)  # a numba kernel compiles here, off the run's clock
    compile_time = time.perf_counter() - warming
    controller.reset()
    sensor = plant.sensor
    sensor.reset(dt)
    delay_line = DelayLine(plant.delay, model.nv)
    controller.prepare(trajectory, duration)
    plant.check_cost(q, dt, total)  # a period that would not end (friction's stiffness) is refused here

    nq, nv = model.nq, model.nv
    n_theta = int(controller.state.theta_hat.size)
    rows = -(-total // log_every) + 1  # samples 0, N, 2N, … and the last one
    check_memory(log_bytes(nq, nv, n_theta, rows), total, log_every)
    shapes = {"t": (rows,), "q": (rows, nq), "q_meas": (rows, nq), "q_d": (rows, nq), "theta_hat": (rows, n_theta)}
    shapes.update({"zeta_hat": (rows,), "Phi": (rows,)})
    names = (
        "t",
        "q",
        "v",
        "q_meas",
        "v_meas",
        "q_d",
        "v_d",
        "a_d",
        "p",
        "r",
        "u",
        "v_cmd",
        "delta",
        "eta",
        "theta_hat",
        "zeta_hat",
    )
    buf = {name: np.empty(shapes.get(name, (rows, nv))) for name in (*names, "Phi", "w")}
    t_log, q_log, v_log, qm_log, vm_log = (buf[name] for name in ("t", "q", "v", "q_meas", "v_meas"))
    qd_log, vd_log, ad_log, u_log, w_log = (buf[name] for name in ("q_d", "v_d", "a_d", "u", "w"))
    vc_log, delta_log, eta_log, th_log = (buf[name] for name in ("v_cmd", "delta", "eta", "theta_hat"))
    zeta_log, phi_log = buf["zeta_hat"], buf["Phi"]
    is_at_bound = plant.actuators.at_bound  # |u_i| at ū_i, the actuators' test (as in SimulationResult.metrics)
    saturated = np.zeros(nv, dtype=np.int64)
    saturated_any = 0
    violations = 0
    diverged, reason, t_stop = False, None, None
    interrupted = False
    every = max(total // 100, 1)
    # Work done once instead of every sample (the results are the same to the last bit):
    dense = log_every == 1  # every sample is a row: t, the reference and the bound counts are filled in bulk
    ideal = sensor.ideal and type(sensor).measure is Sensor.measure  # it returns (q, v) themselves
    measure, update, plant_step, push = sensor.measure, controller.update, plant.step, delay_line.push
    snapshot = "state_view" if type(controller).state is Controller.state else "state"  # no copies
    tic = time.perf_counter()
    done = 0  # samples completed: state advanced and row written
    j = 0  # rows committed; the row being written is buf[·][j]
    pending = False  # buf[·][j] holds a complete sample that is not committed yet
    chunk_start = chunk_end = 0  # the reference is sampled in advance on [chunk_start, chunk_end)
    refs = Reference(qd_log, vd_log, ad_log)
    plant.stop = stop  # asked inside a long period too
    with np.errstate(over="ignore", invalid="ignore"), plant.drawing_ahead():  # a diverging law overflows early
        try:
            for k in range(total):
                if stop is not None and stop():
                    interrupted = True
                    break
                t = k * dt
                if k == chunk_end:
                    chunk_start, chunk_end = k, min(k + _CHUNK, total)
                    refs = _sample(trajectory, chunk_start, chunk_end, dt, buf if dense else None)
                i = k - chunk_start
                q_d, v_d, a_d = refs.q[i], refs.v[i], refs.a[i]
                q_meas, v_meas = (q, v) if ideal else measure(q, v)
                try:
                    u = update(q_meas, v_meas, q_d, v_d, a_d)
                except NonFiniteError as exc:
                    diverged, reason, t_stop = True, str(exc), t
                    break
                state = getattr(controller, snapshot)
                step = plant_step(q, v, push(u), dt)
                pending = False
                if not dense:
                    t_log[j], qd_log[j], vd_log[j], ad_log[j] = t, q_d, v_d, a_d
                if not ideal:
                    qm_log[j], vm_log[j] = q_meas, v_meas
                q_log[j], v_log[j] = q, v
                u_log[j], vc_log[j], delta_log[j] = step.u, state.v, state.delta
                eta_log[j], th_log[j] = state.eta, state.theta_hat
                zeta_log[j], phi_log[j], w_log[j] = state.zeta_hat, state.Phi, step.w
                if not dense:
                    at_bound = is_at_bound(step.u)
                    saturated += at_bound
                    saturated_any += bool(at_bound.any())
                violations += step.violated
                q, v = step.q, step.v
                done = k + 1
                if k % log_every == 0:
                    j += 1
                else:
                    pending = True
                if not (v.dot(v) < _RUNAWAY_SQUARED and math.isfinite(q.dot(q))):  # cheap; the exact tests follow
                    if not (np.isfinite(q).all() and np.isfinite(v).all()):
                        diverged, reason, t_stop = True, "the plant's state is not finite", t + dt
                        break
                    if np.abs(v).max() > RUNAWAY_VELOCITY:
                        diverged, reason, t_stop = True, f"runaway velocity above {RUNAWAY_VELOCITY:g} rad/s", t + dt
                        break
                if progress is not None and (k + 1) % every == 0:
                    progress(k + 1, total)
        except AbortRequested:  # a second signal: the command saves nothing
            raise
        except KeyboardInterrupt:  # Ctrl-C without a handler, or a stop seen inside a period
            interrupted = True
        finally:
            plant.stop = None
        if pending:
            j += 1
        _derived_rows(buf, j, controller, Lambda, copy_state=ideal)
        if dense:
            at_bound = is_at_bound(u_log[:j])
            saturated = at_bound.sum(axis=0)
            saturated_any = int(at_bound.any(axis=1).sum())
    wall = time.perf_counter() - tic
    series = {name: array[:j] for name, array in buf.items()}
    for array in series.values():
        array.setflags(write=False)
    ranges = outside_range(plant.model, series["q"])
    ranges["outside_range_time_s"] = min(ranges["outside_range_samples"] * log_every, done) * dt
    if getattr(plant, "joint_limits", "free") != "stop":
        message = range_warning(ranges, ranges["outside_range_time_s"])
        if message is not None:
            warnings.warn(message, ElbowsatWarning, stacklevel=2)
    info: dict[str, Any] = {
        "robot": getattr(plant.robot, "name", None),
        "controller": controller.name,
        "dt": dt,
        "torque_limit": plant.torque_limit.tolist(),
        "plant": plant.describe(),
        "limit_violations": violations,
        "diverged": diverged,
        "divergence_reason": reason,
        "diverged_at_s": t_stop,
        "wall_time_s": wall,
        "compile_time_s": compile_time,
        "real_time_factor": (done * dt) / wall if wall > 0 else float("nan"),
        "log_every": log_every,
        "simulated_steps": done,
        "planned_steps": total,
        "saturated_samples": saturated.tolist(),
        "saturated_any_samples": saturated_any,
        "interrupted": interrupted,
        "interrupted_at_step": done if interrupted else None,
        "interrupted_at_s": done * dt if interrupted else None,
        **ranges,
    }
    statistics = controller.statistics()
    if statistics:
        info["controller_statistics"] = statistics
    if meta:
        info.update(meta)
    if progress is not None and not interrupted:
        progress(total, total)
    return SimulationResult.from_arrays(series, RunInfo.from_dict(info))
