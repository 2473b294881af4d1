"""The ``elbowsat compare`` command: several controllers on one scenario, with a table and figures.

The CLI (:mod:`elbowsat.cli`) parses the arguments and calls :func:`compare_command`, which returns the
exit status (:data:`~elbowsat._terminal.EXIT_OK`, ``EXIT_DIVERGED``, or the signal's 130/143).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from elbowsat._terminal import EXIT_DIVERGED, EXIT_OK, console, fresh_folder
from elbowsat.exceptions import OptionError
from elbowsat.sim.commands import gains_file

__all__ = ["compare_command"]


def compare_command(args: argparse.Namespace) -> int:
    """``elbowsat compare``: several controllers on one scenario, in worker processes, with a table."""
    from rich.markup import escape
    from rich.progress import BarColumn, Progress, TextColumn
    from rich.table import Table

    from elbowsat._io import RunFolder
    from elbowsat._signals import StopOnSignal
    from elbowsat.compare.comparison import compare, default_controllers, parse_controllers, scenario_label
    from elbowsat.sim.loading import load_comparison_scenario

    names = parse_controllers(args.controllers)
    if args.workers is not None and args.workers < 1:
        raise OptionError(f"--workers must be a positive integer, got {args.workers}: give 1 or more, or leave it out")
    if args.controllers is None:  # say which controllers the default list leaves out, and why
        for name, reason in default_controllers()[1].items():
            print(f"elbowsat: warning: {name} left out: {reason}", file=sys.stderr)
    scenario = load_comparison_scenario(args.scenario, robot=args.robot)
    gains = gains_file(args)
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
