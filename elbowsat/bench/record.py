"""What the micro-benchmark records: one robot's timings on one scenario, and the machine they were taken on."""

from __future__ import annotations

import math
import platform
import time
from typing import Any, NamedTuple

from elbowsat._version import versions

__all__ = ["BenchmarkRecord", "environment"]


class BenchmarkRecord(NamedTuple):
    """Timings of one robot on one scenario. Times are medians per call, in µs; NaN where a regime is absent.

    Attributes:
        robot: Robot name or URDF path.
        nv: Number of actuated joints.
        n_params: Number ℓ of parameters of the controller's regressor.
        regressor_us: One ``pinocchio.computeJointTorqueRegressor`` call.
        update_us: One :meth:`AdaptiveSaturatedController.update`, over all recorded samples.
        update_ratio: ``update_us / regressor_us``.
        sim_real_time_factor: Simulated seconds per wall second of the scenario (median of ``sim_runs``).
        slotine_li_us: One call of the controller's regressor Y(q, q̇, ω, ω̇) of (8).
        model_reference_us: One ``ModelReference.derivative`` (η̇ of (16)).
        samples: Number of recorded states.
        saturated_fraction: Fraction of samples in which a bound binds (δ ≠ 0).
        sim_seconds: Simulated time of each real-time-factor run, in s.
        scenario: ``"default"`` or ``"binding"`` (the robot's ``<robot>_binding`` scenario).
        kernel: ``"numba"`` or ``"numpy"`` (:mod:`elbowsat.kernels`).
        full_path_fraction: Fraction of samples on the full path (model reference (16) and loop solve).
        shortcut_us: update() on the samples that take the shortcut.
        binding_us: update() on the samples where a bound binds.
        recovery_us: update() after the first binding, on the samples where no bound binds.
        pinocchio_us: Pinocchio's calls in one sample of the path broken down (2 regressors; + D0⁻¹, C0).
        loop_solve_us: The fixed point of the loop (24)–(26)–(15)–(16), compiled kernel only: its
            stage ``kernel.fixed_point`` called alone on recorded inputs, less the call's own cost.
        implicit_step_us: The implicit step of (16) and (27), compiled kernel only: ``kernel.implicit_step``
            timed the same way.
        rest_us: The rest of update(): Python, checks, Y of (8) from the two calls, the maps of (16).
        breakdown_path: ``"full"`` (the full-path samples) or ``"shortcut"``: the path broken down.
        sim_step_us: One step of the simulator (controller, plant, loop), the median over the steps of
            ``sim_runs`` runs of ``sim_seconds``, each timed as the loop runs (:mod:`elbowsat.bench.sim_step`).
        sim_step_mean_us: The mean of those steps (``dt / sim_real_time_factor`` up to the timing's own cost).
        sim_update_us: Median of the controller's update() inside the simulator.
        sim_plant_us: Median of the plant's period (``plant.step``: actuators and RK4).
        sim_loop_us: Median of the loop's own work (a step less its update() and plant.step).
        sim_step_ratio: The step's median over a regressor call timed alongside each run (the median
            over the runs): the figure of the ``sim_step`` targets (:data:`~elbowsat.bench.table.TARGETS`),
            steadier than ``sim_step_us / regressor_us`` on a loaded machine.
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
    kernel: str = "numba"
    full_path_fraction: float = math.nan
    shortcut_us: float = math.nan
    binding_us: float = math.nan
    recovery_us: float = math.nan
    pinocchio_us: float = math.nan
    loop_solve_us: float = math.nan
    implicit_step_us: float = math.nan
    rest_us: float = math.nan
    breakdown_path: str = "shortcut"
    sim_step_us: float = math.nan
    sim_step_mean_us: float = math.nan
    sim_update_us: float = math.nan
    sim_plant_us: float = math.nan
    sim_loop_us: float = math.nan
    sim_step_ratio: float = math.nan

    def ratio(self, regime: str) -> float:
        """``<regime>_us / regressor_us``; ``regime`` is update, shortcut, binding, recovery or sim_step.

        For ``sim_step`` it is :attr:`sim_step_ratio`, where measured (each run against its own regressor pass).
        """
        if regime == "sim_step" and math.isfinite(self.sim_step_ratio):
            return self.sim_step_ratio
        return float(getattr(self, f"{regime}_us")) / self.regressor_us


def environment() -> dict[str, Any]:
    """Versions and machine of the benchmark, for its JSON output."""
    return {
        **versions(),
        "python": platform.python_version(),
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
        "clock": "time.perf_counter_ns per call, less its own cost",
        "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
