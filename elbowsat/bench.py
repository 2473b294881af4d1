r"""Micro-benchmark: the controller's cost per sample against one Pinocchio regressor call.

For each robot, in one process and on the states of a short run of the robot's default scenario
(:func:`elbowsat.load_scenario`), it measures

- the median time of one ``pinocchio.computeJointTorqueRegressor(model, data, q, v, a)`` call,
- the median time of one :meth:`AdaptiveSaturatedController.update` (default gains, default
  regressor), replayed from reset along the recorded states (the controller's state only depends
  on its inputs, so the replay reproduces the run),
- their ratio, against the target ``update ≤ 12 × regressor`` on Panda (:data:`TARGET_RATIO`),
- two parts of update(), each timed alone on the recorded signals: the Slotine–Li regressor Y of
  (8) (two Pinocchio regressor calls) and the model reference (16) (Coriolis matrix and ABA);
  update() skips (16) while η = 0 and δ = 0, that is until the bounds first bind,
- the simulator's real-time factor (simulated seconds per wall second) on the default scenario.

Each time is the median over ``repeats`` batches of the mean time per call in the batch, after
an untimed warm-up pass, with the garbage collector paused. The four timings take their batches
in turn, so a change of machine load shifts them alike and their ratios hold. Nothing here
asserts a time: the numbers depend on the machine. Run it with ``elbowsat bench`` or
``python benchmarks/bench.py``.
"""

from __future__ import annotations

import gc
import platform
import statistics
import time
from collections.abc import Callable, Iterable, Sequence
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from elbowsat.controllers.adaptive_saturated import AdaptiveSaturatedController
from elbowsat.controllers.sliding import sliding_errors
from elbowsat.result import SimulationResult
from elbowsat.robots import Robot
from elbowsat.scenario import Scenario, load_scenario, versions
from elbowsat.simulation import simulate

__all__ = ["DEFAULT_ROBOTS", "TARGET_RATIO", "BenchmarkRecord", "environment", "format_table", "run_benchmark"]

#: Robots benchmarked by default.
DEFAULT_ROBOTS = ("planar_elbow", "ur5", "panda")
#: Target: one update() costs at most this many regressor calls, on Panda.
TARGET_RATIO = 12.0
#: Robot on which :data:`TARGET_RATIO` is reported.
TARGET_ROBOT = "panda"


class BenchmarkRecord(NamedTuple):
    """Timings of one robot. Times are medians per call, in µs.

    Attributes:
        robot: Robot name or URDF path.
        nv: Number of actuated joints.
        n_params: Number ℓ of parameters of the controller's regressor.
        regressor_us: One ``pinocchio.computeJointTorqueRegressor`` call.
        update_us: One :meth:`AdaptiveSaturatedController.update` call.
        update_ratio: ``update_us / regressor_us``.
        sim_real_time_factor: Simulated seconds per wall second of the default scenario (controller,
            plant and logging), median of ``sim_runs`` runs.
        slotine_li_us: One call of the controller's regressor Y(q, q̇, ω, ω̇) of (8), part of update().
        model_reference_us: One ``ModelReference.derivative`` (η̇ of (16)); update() runs it only
            once the bounds have bound (η ≠ 0 or δ ≠ 0).
        samples: Number of recorded states the timings cycle through.
        saturated_fraction: Fraction of those states in which some |v_i| > ū_i (the bounds bind).
        sim_seconds: Simulated time of each real-time-factor run, in s.
        scenario: ``"default"`` (the robot's default scenario) or ``"binding"`` (its
            ``<robot>_binding`` scenario, where the bounds bind and ``proposed`` solves its loop).
    """

    robot: str
    nv: int
    n_params: int
    regressor_us: float
    update_us: float
    update_ratio: float
    sim_real_time_factor: float
    slotine_li_us: float
    model_reference_us: float
    samples: int
    saturated_fraction: float
    sim_seconds: float
    scenario: str = "default"


def run_benchmark(
    robots: Iterable[str] = DEFAULT_ROBOTS,
    repeats: int = 400,
    *,
    batch: int = 50,
    record_seconds: float = 2.0,
    sim_seconds: float = 2.0,
    sim_runs: int = 3,
    progress: Callable[[str], None] | None = None,
    binding: bool = False,
) -> list[BenchmarkRecord]:
    """Benchmark each robot of ``robots`` on its default scenario.

    Args:
        robots: Registered robot names or URDF paths.
        repeats: Number of timed batches per figure; the figure is their median.
        batch: Calls per timed batch.
        record_seconds: Simulated time of the run whose states are replayed, in s.
        sim_seconds: Simulated time of each run that gives the real-time factor, in s.
        sim_runs: Number of those runs; the real-time factor is their median.
        progress: Called with a one-line message (``"panda: update"``) before each stage.
        binding: Record the robot's ``<robot>_binding`` scenario instead of its default one.

    Returns:
        One :class:`BenchmarkRecord` per robot, in the order given.

    Raises:
        ValueError: If ``repeats``, ``batch``, ``sim_runs`` or a duration is not positive.
        elbowsat.ElbowsatError: If a robot or its default scenario cannot be built.
    """
    if repeats < 1 or batch < 1 or sim_runs < 1:
        raise ValueError(
            f"repeats, batch and sim_runs must be positive, got repeats={repeats}, batch={batch}, sim_runs={sim_runs}"
        )
    if not (record_seconds > 0 and sim_seconds > 0):
        raise ValueError(f"record_seconds and sim_seconds must be positive, got {record_seconds}, {sim_seconds}")
    say = progress if progress is not None else (lambda message: None)
    return [_bench_robot(name, repeats, batch, record_seconds, sim_seconds, sim_runs, say, binding) for name in robots]


def _scenario(name: str, duration: float, binding: bool) -> Scenario:
    """The robot's default scenario, or its ``_binding`` one, cut to ``duration`` seconds."""
    if not binding:
        return Scenario.from_dict({"robot": name, "duration": duration})
    data = load_scenario(f"{name}_binding").to_dict()
    data["duration"] = duration
    return Scenario.from_dict(data)


def _bench_robot(
    name: str,
    repeats: int,
    batch: int,
    record_seconds: float,
    sim_seconds: float,
    sim_runs: int,
    say: Callable[[str], None],
    binding: bool = False,
) -> BenchmarkRecord:
    """All the figures of one robot."""
    kind = "binding" if binding else "default"
    say(f"{name}: recording {record_seconds:g} s of its {kind} scenario")
    scenario = _scenario(name, record_seconds, binding)
    setup = scenario.build()
    controller = setup.controller
    if not isinstance(controller, AdaptiveSaturatedController):
        # A scenario naming another controller: benchmark the paper's controller anyway.
        controller = AdaptiveSaturatedController(setup.robot, dt=scenario.dt)
    result = simulate(controller, setup.plant, setup.trajectory, scenario.duration)
    n = result.steps
    workloads = _workloads(setup.robot, controller, result, max(1, min(batch, n)))

    say(f"{name}: timing the regressor, update(), Y of (8) and (16) on {n} recorded states")
    regressor_us, update_us, slotine_li_us, model_reference_us = _time_interleaved(workloads, repeats)

    say(f"{name}: simulating {sim_runs} × {sim_seconds:g} s for the real-time factor")
    rtf = _real_time_factor(name, sim_seconds, sim_runs, binding)

    v_cmd = np.asarray(result.series["v_cmd"])
    saturated = float(np.mean(np.any(np.abs(v_cmd) > controller.torque_limit, axis=1))) if n else 0.0
    return BenchmarkRecord(
        robot=str(name),
        nv=int(setup.robot.nv),
        n_params=int(controller.regressor.count),
        regressor_us=regressor_us,
        update_us=update_us,
        update_ratio=update_us / regressor_us,
        sim_real_time_factor=rtf,
        slotine_li_us=slotine_li_us,
        model_reference_us=model_reference_us,
        samples=n,
        saturated_fraction=saturated,
        sim_seconds=float(sim_seconds),
        scenario=kind,
    )


#: Recorded (q, v, q_d, v_d, a_d) of one sample.
_State = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


class _Workload:
    """Calls to time: consecutive batches of recorded arguments, run by ``run(batch)``.

    Args:
        run: Makes one call per item of the batch it is given.
        items: Arguments of the calls, in recorded order.
        batch: Calls per timed batch; a shorter tail is dropped.
        reset: Called (untimed) before each pass over ``items``, for a stateful callee.
    """

    def __init__(
        self,
        run: Callable[[Sequence[Any]], None],
        items: Sequence[Any],
        batch: int,
        reset: Callable[[], None] | None = None,
    ) -> None:
        self.run = run
        self.chunks = [items[i : i + batch] for i in range(0, len(items) - batch + 1, batch)]
        if not self.chunks:
            raise ValueError("nothing to time: the recorded run has no sample")
        self.reset = reset if reset is not None else (lambda: None)
        self.per_call_ns: list[float] = []
        self._next = 0

    def warm_up(self) -> None:
        """One untimed pass."""
        self.reset()
        for chunk in self.chunks:
            self.run(chunk)
        self._next = len(self.chunks)

    def time_batch(self) -> None:
        """Time the next batch and record its mean time per call."""
        if self._next == len(self.chunks):
            self.reset()
            self._next = 0
        chunk = self.chunks[self._next]
        self._next += 1
        tic = time.perf_counter_ns()
        self.run(chunk)
        self.per_call_ns.append((time.perf_counter_ns() - tic) / len(chunk))

    @property
    def median_us(self) -> float:
        """Median of the recorded times per call, in µs."""
        return statistics.median(self.per_call_ns) / 1e3  # [ns] → [µs]


def _time_interleaved(workloads: Sequence[_Workload], repeats: int) -> list[float]:
    """Median time per call of each workload in µs, batches taken in turn (round-robin).

    Interleaving makes a change of machine load shift every figure alike, so the ratios hold.
    The garbage collector is paused while timing.
    """
    for workload in workloads:
        workload.warm_up()
    enabled = gc.isenabled()
    gc.disable()
    try:
        for _ in range(repeats):
            for workload in workloads:
                workload.time_batch()
    finally:
        if enabled:
            gc.enable()
    return [workload.median_us for workload in workloads]


def _workloads(
    robot: Robot, controller: AdaptiveSaturatedController, result: SimulationResult, batch: int
) -> list[_Workload]:
    """Pinocchio's regressor, update(), the Slotine–Li Y of (8) and η̇ of (16), on the recorded run."""
    s = result.series
    rows = range(result.steps)
    q, v, q_d, v_d, a_d, p, eta, delta = (
        np.array(s[key], dtype=float) for key in ("q", "v", "q_d", "v_d", "a_d", "p", "eta", "delta")
    )
    _, _, _, omega, omega_dot = sliding_errors(p, v - v_d, v_d, a_d, controller.Lambda)  # (7)
    # Contiguous, writable per-sample vectors, as a simulator or a robot driver passes them.
    states = [(q[k].copy(), v[k].copy(), q_d[k].copy(), v_d[k].copy(), a_d[k].copy()) for k in rows]
    y_args = [(q[k].copy(), v[k].copy(), omega[k].copy(), omega_dot[k].copy()) for k in rows]
    mr_args = [(q[k].copy(), v[k].copy(), eta[k].copy(), delta[k].copy()) for k in rows]

    model = robot.model
    data = model.createData()
    pinocchio_regressor = pin.computeJointTorqueRegressor
    update = controller.update
    regressor = controller.regressor
    derivative = controller.model_reference.derivative

    def run_pinocchio(chunk: Sequence[_State]) -> None:
        for q_k, v_k, _, _, a_k in chunk:
            pinocchio_regressor(model, data, q_k, v_k, a_k)

    def run_update(chunk: Sequence[_State]) -> None:
        for q_k, v_k, q_d_k, v_d_k, a_d_k in chunk:
            update(q_k, v_k, q_d_k, v_d_k, a_d_k)

    def run_y(chunk: Sequence[tuple[np.ndarray, ...]]) -> None:
        for q_k, v_k, omega_k, omega_dot_k in chunk:
            regressor(q_k, v_k, omega_k, omega_dot_k)

    def run_mr(chunk: Sequence[tuple[np.ndarray, ...]]) -> None:
        for q_k, v_k, eta_k, delta_k in chunk:
            derivative(q_k, v_k, eta_k, delta_k)

    return [
        _Workload(run_pinocchio, states, batch),
        _Workload(run_update, states, batch, reset=controller.reset),  # replayed from reset
        _Workload(run_y, y_args, batch),
        _Workload(run_mr, mr_args, batch),
    ]


def _real_time_factor(name: str, sim_seconds: float, runs: int, binding: bool = False) -> float:
    """Median over ``runs`` runs of the simulated s per wall s of the default scenario's loop.

    The simulator's own clock covers its loop only (loading the robot is excluded).
    """
    scenario = _scenario(name, sim_seconds, binding)
    return statistics.median(float(scenario.run().meta["real_time_factor"]) for _ in range(runs))


def environment() -> dict[str, Any]:
    """Versions and machine of the benchmark, for its JSON output."""
    return {
        **versions(),
        "python": platform.python_version(),
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
    }


def format_table(records: Sequence[BenchmarkRecord]) -> str:
    """A plain-text table of ``records`` and a line on the Panda target.

    Args:
        records: Output of :func:`run_benchmark`.

    Returns:
        The table, lines joined by newlines (no trailing newline).
    """
    header = ("robot", "nv", "ℓ", "regressor µs", "update µs", "ratio", "Y µs", "(16) µs", "bind %", "sim RTF")
    rows = [
        (
            r.robot,
            str(r.nv),
            str(r.n_params),
            f"{r.regressor_us:.2f}",
            f"{r.update_us:.2f}",
            f"{r.update_ratio:.1f}×",
            f"{r.slotine_li_us:.2f}",
            f"{r.model_reference_us:.2f}",
            f"{100 * r.saturated_fraction:.0f}",
            f"{r.sim_real_time_factor:.1f}",
        )
        for r in records
    ]
    widths = [max(len(row[i]) for row in (header, *rows)) for i in range(len(header))]

    def line(cells: Sequence[str]) -> str:
        padded = (c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths, strict=True)))
        return "  ".join(padded)

    lines = [line(header), "  ".join("-" * w for w in widths), *(line(row) for row in rows)]
    lines.insert(0, f"scenario: {records[0].scenario if records else 'default'}")
    lines += [
        "Medians per call. regressor: pinocchio.computeJointTorqueRegressor; update: the controller's update();",
        "Y: its Slotine–Li regressor (8); (16): its model reference, skipped by update() until the bounds bind;",
        "bind %: samples with the bounds binding; sim RTF: simulated s per wall s of the default scenario.",
    ]
    target = [r for r in records if r.robot == TARGET_ROBOT]
    for r in target:
        verdict = "met" if r.update_ratio <= TARGET_RATIO else "not met"
        lines.append(
            f"target update ≤ {TARGET_RATIO:g}× regressor on {TARGET_ROBOT}: {verdict} ({r.update_ratio:.1f}×)"
        )
    return "\n".join(lines)
