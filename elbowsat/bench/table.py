"""The micro-benchmark's plain-text tables (ratios, breakdown, the simulator step) and its targets on Panda."""

from __future__ import annotations

import math
from collections.abc import Sequence

from elbowsat.bench.record import BenchmarkRecord
from elbowsat.bench.sim_step import step_table

__all__ = ["TARGETS", "TARGET_ROBOT", "format_table"]

#: Targets on Panda (ratio to one regressor call): (scenario, regime) → bound.
TARGETS = {("default", "update"): 3.0, ("binding", "binding"): 6.0, ("binding", "recovery"): 6.0}
TARGETS.update({("default", "sim_step"): 12.0, ("binding", "sim_step"): 12.0})
#: Robot on which :data:`TARGETS` are reported.
TARGET_ROBOT = "panda"


def _fmt(value: float, digits: int = 2, suffix: str = "") -> str:
    return "–" if not math.isfinite(value) else f"{value:.{digits}f}{suffix}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    widths = [max(len(row[i]) for row in (header, *rows)) for i in range(len(header))]

    def line(cells: Sequence[str]) -> str:
        padded = (c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths, strict=True)))
        return "  ".join(padded)

    return [line(header), "  ".join("-" * w for w in widths), *(line(row) for row in rows)]


def format_table(records: Sequence[BenchmarkRecord]) -> str:
    """Two plain-text tables of ``records`` (ratios; breakdown) and a line per Panda target.

    Args:
        records: Output of :func:`~elbowsat.bench.run.run_benchmark`.

    Returns:
        The tables, lines joined by newlines (no trailing newline).
    """
    header: tuple[str, ...] = ("robot", "scenario", "nv", "ℓ", "regressor µs", "update µs", "update", "shortcut")
    header += ("binding", "recovery", "full path %", "Y µs", "(16) µs", "sim RTF", "sim step")
    rows = [
        (
            r.robot,
            r.scenario,
            str(r.nv),
            str(r.n_params),
            _fmt(r.regressor_us),
            _fmt(r.update_us),
            *(_fmt(r.ratio(regime), 1, "×") for regime in ("update", "shortcut", "binding", "recovery")),
            _fmt(100 * r.full_path_fraction, 0),
            _fmt(r.slotine_li_us),
            _fmt(r.model_reference_us),
            _fmt(r.sim_real_time_factor, 1),
            _fmt(r.ratio("sim_step"), 1, "×"),
        )
        for r in records
    ]
    lines = [f"kernel: {records[0].kernel if records else '?'}", *_table(header, rows), ""]
    parts = ("pinocchio_us", "loop_solve_us", "implicit_step_us", "rest_us")
    header2 = ("robot", "scenario", "path", "Pinocchio µs", "loop solve µs", "implicit step µs", "rest µs")
    rows2 = [(r.robot, r.scenario, r.breakdown_path, *(_fmt(getattr(r, key)) for key in parts)) for r in records]
    lines += ["One sample broken down, in µs (the full-path samples where there are some; compiled kernel only):"]
    lines += _table(header2, rows2)
    lines += ["", "The simulator step, in µs (medians, but the mean step; ratios to the regressor):"]
    lines += _table(*step_table(records, _fmt))
    lines += [
        "Medians per call. regressor: pinocchio.computeJointTorqueRegressor; update: the controller's update(),",
        "as a ratio to it over all samples, on the shortcut, where a bound binds, and after the first binding",
        "where none binds (recovery); full path %: samples that solve (16) and the loop; Y: the Slotine–Li",
        "regressor (8); (16): the model reference alone; sim RTF: simulated s per wall s of the scenario;",
        "sim step: one simulator step (controller, plant, loop), the median of the steps as a ratio to the",
        "regressor call timed alongside each run; plant: plant.step (actuators and RK4); loop: the step less",
        "its update() and plant.step.",
    ]
    for r in records:
        for (scenario, regime), bound in TARGETS.items():
            if r.robot == TARGET_ROBOT and r.scenario == scenario:
                ratio = r.ratio(regime)
                verdict = "met" if ratio <= bound else "not met"
                lines.append(
                    f"target {regime} ≤ {bound:g}× regressor on {TARGET_ROBOT} ({scenario}): {verdict} ({ratio:.1f}×)"
                )
    return "\n".join(lines)
