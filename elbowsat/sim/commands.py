"""The ``elbowsat simulate`` and ``elbowsat compare`` commands: run, save, summarise in a table.

The CLI (:mod:`elbowsat.cli`) parses the arguments and calls these handlers; each returns the exit
status (:data:`~elbowsat._terminal.EXIT_OK`, ``EXIT_DIVERGED``, or the signal's 130/143).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from elbowsat._terminal import EXIT_DIVERGED, EXIT_OK, LazyProgress, console, fresh_folder, vector
from elbowsat.exceptions import OptionError

__all__ = ["FIGURE_SAMPLES", "compare_command", "draw_figures", "simulate_command"]


def simulate_command(args: argparse.Namespace) -> int:
    """``elbowsat simulate``: one scenario, saved in a run folder, with a summary table."""
    from elbowsat._io import RunFolder, write_json
    from elbowsat._signals import StopOnSignal
    from elbowsat.sim.loading import load_scenario

    gains = _gains_file(args)
    controller = args.controller if args.controller is not None or gains is None else gains.controller
    scenario = load_scenario(args.scenario, robot=args.robot, controller=controller)
    if gains is not None:
        from elbowsat.benchmark.gains_file import with_gains

        scenario = with_gains(scenario, gains)
    setup = scenario.build()  # a bad scenario fails here, before any folder is made
    out = args.out if args.out is not None else fresh_folder(scenario.robot, scenario.controller)
    with RunFolder(out, overwrite=args.overwrite) as folder, StopOnSignal() as stop:  # checked before the run
        progress = LazyProgress(f"{Path(scenario.robot).stem} / {scenario.controller}")
        try:
            result = scenario.run(progress=progress, setup=setup, stop=stop)
        finally:
            progress.close()
        if result.meta.get("interrupted"):
            result.meta["signal"] = stop.name
        result.save(folder.path)
        write_json(folder.path / "scenario.json", result.meta["scenario"])
        complete = not result.meta.get("interrupted")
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
                f"elbowsat: interrupted by {stop.name} at t = {result.meta['interrupted_at_s']:.3f} s (step"
                f" {result.meta['interrupted_at_step']} of {result.meta['planned_steps']}): the samples done so far"
                f" are saved in {out} with status interrupted, without figures",
                file=sys.stderr,
            )
        return stop.exit_status
    if result.diverged:
        print(
            f"elbowsat: the run diverged at t = {result.meta['diverged_at_s']:.3f} s ({metrics['divergence_reason']});"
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


def _gains_file(args: argparse.Namespace) -> Any:
    """The ``--gains`` file, read (None without the option)."""
    if getattr(args, "gains", None) is None:
        return None
    from elbowsat.benchmark.gains_file import load_gains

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
        result = SimulationResult({name: array[::stride] for name, array in result.series.items()}, result.meta)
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


def compare_command(args: argparse.Namespace) -> int:
    """``elbowsat compare``: several controllers on one scenario, in worker processes, with a table."""
    from rich.markup import escape
    from rich.progress import BarColumn, Progress, TextColumn
    from rich.table import Table

    from elbowsat._io import RunFolder
    from elbowsat._signals import StopOnSignal
    from elbowsat.compare import compare, default_controllers, parse_controllers, scenario_label
    from elbowsat.sim.loading import load_comparison_scenario

    names = parse_controllers(args.controllers)
    if args.workers is not None and args.workers < 1:
        raise OptionError(f"--workers must be a positive integer, got {args.workers}: give 1 or more, or leave it out")
    if args.controllers is None:  # say which controllers the default list leaves out, and why
        for name, reason in default_controllers()[1].items():
            print(f"elbowsat: warning: {name} left out: {reason}", file=sys.stderr)
    scenario = load_comparison_scenario(args.scenario, robot=args.robot)
    gains = _gains_file(args)
    if gains is not None:
        gains.check_among(scenario.robot, names)
    scenario_name = scenario_label(args.scenario, args.robot)
    out = args.out if args.out is not None else fresh_folder(scenario.robot, "compare")
    figures: list[Path] = []
    with RunFolder(out, overwrite=args.overwrite) as folder, StopOnSignal() as stop:  # checked before the runs
        with Progress(
            TextColumn("{task.description:<16}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"), transient=True
        ) as bar:
            tasks = {name: bar.add_task(name, total=1.0) for name in names}

            def progress(name: str, step: int, total: int) -> None:
                bar.update(tasks[name], completed=1.0 if step < 0 else step / max(total, 1))

            result = compare(
                scenario,
                names,
                folder.path,
                workers=args.workers,
                progress=progress,
                stop=stop,
                label=scenario_name,
                gains=None if gains is None else {gains.controller: gains.gains},
            )
        interrupted = any(row.get("interrupted") for row in result.rows)  # a signal after the runs: figures
        runs = result.results()
        if runs and not args.no_figures and not interrupted:
            from elbowsat.viz.plotting import save_comparison_figures

            try:
                figures = [out / path.name for path in save_comparison_figures(runs, folder.path)]
            except (ValueError, OverflowError) as exc:
                print(f"elbowsat: warning: figures skipped ({exc})", file=sys.stderr)
        folder.commit()
    table = Table(title=f"scenario {scenario_name} · {Path(scenario.robot).stem} (‖p‖ in rad)")
    ratio = any("rms_ratio_to_optimal" in row for row in result.rows)  # the optimum ran: RMS ÷ its RMS
    columns = ("controller", "RMS", *(("RMS/opt.",) if ratio else ()), "max", "final", "sat. [s]", "viol.", "status")
    for column in columns:  # sat.: time at a bound
        table.add_column(
            escape(column), justify="left" if column in ("controller", "status") else "right", no_wrap=True
        )
    for row in result.rows:
        label = f"{row['controller']} (ref.)" if row.get("reference") else row["controller"]
        extra = ("–",) if ratio else ()
        if "error" in row:
            table.add_row(label, "–", *extra, "–", "–", "–", "–", f"failed: {row['error']}")
            continue
        if row.get("interrupted"):
            table.add_row(
                label, "–", *extra, "–", "–", "–", str(row["limit_violations"]), f"interrupted {row['duration']:.3f} s"
            )
            continue
        if row["diverged"]:  # errors over a truncated run would mislead
            diverged = f"diverged {row['diverged_at_s']:.3f} s"
            table.add_row(label, "–", *extra, "–", "–", "–", str(row["limit_violations"]), diverged)
            continue
        if ratio:
            extra = (f"{row['rms_ratio_to_optimal']:.2f}",)
        table.add_row(
            label,
            f"{row['rms_tracking_error']:.3g}",
            *extra,
            f"{row['max_tracking_error']:.3g}",
            f"{row['final_tracking_error']:.3g}",
            f"{row['saturated_time_s']:.3f}",
            str(row["limit_violations"]),
            str(row["status"]),  # the word of metrics.json: settled or not_settled
        )
    terminal = console()
    terminal.print(table)
    terminal.print(
        f"wrote {out}/: comparison.json, one folder per controller"
        + (f" and {len(figures)} figures" if figures else "")
    )
    if stop():
        print(
            f"elbowsat: interrupted by {stop.name}: the samples done so far are saved in {out} with status"
            " interrupted, without figures",
            file=sys.stderr,
        )
        return stop.exit_status
    return EXIT_OK if all("error" not in row for row in result.rows) else EXIT_DIVERGED
