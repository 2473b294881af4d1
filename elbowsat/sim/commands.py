"""The ``elbowsat simulate`` command: run, save, summarise in a table.

The CLI (:mod:`elbowsat.cli`) parses the arguments and calls the handler, which returns the exit
status (:data:`~elbowsat._terminal.EXIT_OK`, ``EXIT_DIVERGED``, or the signal's 130/143).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from elbowsat._terminal import EXIT_DIVERGED, EXIT_OK, LazyProgress, console, fresh_folder, vector

__all__ = ["FIGURE_SAMPLES", "draw_figures", "gains_file", "simulate_command"]


def simulate_command(args: argparse.Namespace) -> int:
    """``elbowsat simulate``: one scenario, saved in a run folder, with a summary table."""
    from elbowsat._io import RunFolder, write_json
    from elbowsat._signals import StopOnSignal
    from elbowsat.sim.loading import load_scenario

    gains = gains_file(args)
    controller = args.controller if args.controller is not None or gains is None else gains.controller
    scenario = load_scenario(args.scenario, robot=args.robot, controller=controller)
    if gains is not None:
        from elbowsat.sim.gains_file import with_gains

        scenario = with_gains(scenario, gains)
    setup = scenario.build()  # a bad scenario fails here, before any folder is made
    out = args.out if args.out is not None else fresh_folder(scenario.robot, scenario.controller)
    with RunFolder(out, overwrite=args.overwrite) as folder, StopOnSignal() as stop:  # checked before the run
        progress = LazyProgress(f"{Path(scenario.robot).stem} / {scenario.controller}")
        try:
            result = scenario.run(progress=progress, setup=setup, stop=stop)
        finally:
            progress.close()
        if result.info.interrupted:
            result = replace(result, info=replace(result.info, signal=stop.name))
        result.save(folder.path)
        write_json(folder.path / "scenario.json", result.info.scenario)
        complete = not result.info.interrupted
        figures = [] if args.no_figures or not complete else draw_figures(result, folder.path)
        figures = [out / path.name for path in figures]
        folder.commit()
    metrics = result.metrics()
    _print_summary(metrics, out, figures)
    if stop():
        if complete:
            print(f"elbowsat: {stop.name} after the run had ended: its files are saved in {out}", file=sys.stderr)
        else:
            print(
                f"elbowsat: interrupted by {stop.name} at t = {result.info.interrupted_at_s:.3f} s (step"
                f" {result.info.interrupted_at_step} of {result.info.planned_steps}): the samples done so far"
                f" are saved in {out} with status interrupted, without figures",
                file=sys.stderr,
            )
        return stop.exit_status
    if result.diverged:
        print(
            f"elbowsat: the run diverged at t = {result.info.diverged_at_s:.3f} s ({metrics['divergence_reason']});"
            f" its {metrics['steps']} samples are saved in {out}"
        )
        return EXIT_DIVERGED
    if metrics["status"] == "not_settled":
        worst = max(metrics["saturated_fraction"], default=0.0)
        feasibility = metrics.get("feasibility") or {}
        margins = ""
        if feasibility:
            hold, path = vector(feasibility["hold_margin"]), vector(feasibility["path_margin"])
            margins = f"; hold margin {hold} N·m, path margin {path} N·m"
        print(
            f"elbowsat: warning: not settled: final ‖p‖ = {metrics['final_tracking_error']:.3g} rad >"
            f" settle_tolerance = {metrics['settle_tolerance']:g} rad; largest saturated fraction {worst:.2f}{margins}",
            file=sys.stderr,
        )
    return EXIT_OK


def gains_file(args: argparse.Namespace) -> Any:
    """The ``--gains`` file, read (None without the option)."""
    if getattr(args, "gains", None) is None:
        return None
    from elbowsat.sim.gains_file import load_gains

    return load_gains(args.gains)


#: Figures of longer runs are drawn from every m-th sample, m chosen to keep at most this many.
FIGURE_SAMPLES = 20_000


def draw_figures(result: Any, out: Path) -> list[Path]:
    """Figs 2–6 of ``result`` into ``out``, drawn from every m-th sample past :data:`FIGURE_SAMPLES`."""
    from elbowsat.sim.result import SimulationResult
    from elbowsat.viz.plotting import save_figures

    print("elbowsat: drawing Figs 2–6 (a few seconds; --no-figures skips them)", flush=True)  # a word while it works
    stride = -(-result.steps // FIGURE_SAMPLES)
    if stride > 1:  # a view, not a copy: matplotlib would hold several copies of every point
        result = SimulationResult.from_arrays({name: a[::stride] for name, a in result.arrays().items()}, result.info)
    try:
        return save_figures(result, out)
    except (ValueError, OverflowError) as exc:  # a diverged run can hold values matplotlib cannot draw
        print(f"elbowsat: warning: figures skipped ({exc})", file=sys.stderr)
        return []


def _print_summary(metrics: dict[str, Any], out: Path, figures: list[Path]) -> None:
    from rich.table import Table

    table = Table(title=f"{metrics['robot']} · {metrics['controller']}", show_header=False)
    table.add_column("metric", style="bold")
    table.add_column("value")
    rows: list[tuple[str, str]] = [
        ("steps", f"{metrics['steps']} ({metrics['duration']:.3f} s)"),
        ("RMS ‖p‖", f"{metrics['rms_tracking_error']:.4g} rad"),
        ("max ‖p‖", f"{metrics['max_tracking_error']:.4g} rad"),
        ("final ‖p‖", f"{metrics['final_tracking_error']:.4g} rad"),
        ("max |u|", f"{vector(metrics['max_abs_torque'])} N·m"),
        ("bound ū", f"{vector(metrics['torque_limit'])} N·m"),
        ("limit violations", str(metrics["limit_violations"])),
        ("saturated fraction", vector(metrics["saturated_fraction"])),
        ("diverged", "yes" if metrics["diverged"] else "no"),
        ("wall time", f"{metrics['wall_time_s']:.2f} s" + _compile_note(metrics.get("compile_time_s", 0.0))),
        ("status", metrics["status"]),
    ]
    for name, value in rows:
        table.add_row(name, value)
    terminal = console()
    terminal.print(table)
    terminal.print(
        f"wrote {out}/: metrics.json, run.npz, scenario.json" + (f" and {len(figures)} figures" if figures else "")
    )


def _compile_note(seconds: float) -> str:
    """`` (+ 19.3 s compiling the kernel)`` when compiling took long enough to matter, else ``""``."""
    return f" (+ {seconds:.1f} s compiling the kernel, once)" if seconds >= 0.5 else ""
