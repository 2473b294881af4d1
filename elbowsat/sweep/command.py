"""The ``elbowsat sweep`` command: a sweep file run with a progress bar, and its summary printed."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from elbowsat.exceptions import ElbowsatError

__all__ = ["sweep_command"]


def _with_gains(spec: Any, path: Path) -> Any:
    """The sweep with a ``--gains`` file's keys for its controller (refused for another robot or controller)."""
    import dataclasses

    from elbowsat.sim import Scenario
    from elbowsat.sim.gains_file import load_gains

    gains = load_gains(path)
    gains.check_among(Scenario.from_dict(spec.base, controller=spec.controllers[0]).robot, spec.controllers)
    merged = {**spec.gains, gains.controller: {**spec.gains.get(gains.controller, {}), **gains.gains}}
    return dataclasses.replace(spec, gains=merged)


def sweep_command(args: argparse.Namespace) -> int:
    """``elbowsat sweep``: run the sweep file with a progress bar, print the summary; the exit status.

    Exit status: 0 when every job is done, 1 when some failed or the sweep was cut short (rerun it to
    resume), 130 on SIGINT or SIGTERM.
    """
    import signal

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from elbowsat._terminal import EXIT_DIVERGED, EXIT_OK
    from elbowsat._terminal import console as _console
    from elbowsat.exceptions import SweepAbortedError
    from elbowsat.sweep import load_sweep, run_sweep

    if args.workers is not None and args.workers < 1:
        raise ElbowsatError(f"--workers must be at least 1, got {args.workers}")
    spec = load_sweep(args.sweep_file)
    for path in getattr(args, "gains", None) or ():
        spec = _with_gains(spec, path)
    out = args.out if args.out is not None else Path("runs") / f"sweep-{args.sweep_file.stem}"
    console = _console()

    def stop(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, stop)  # `kill` stops the sweep as Ctrl-C does; rerunning resumes
    bar = Progress(
        TextColumn("sweep"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[rate]}"),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=console,
        transient=True,
        disable=not console.is_terminal,
    )
    task = bar.add_task("sweep", total=len(spec), rate="")
    start: list[float] = []

    def progress(done: int, total: int) -> None:
        if not start:
            start.extend([time.perf_counter(), float(done)])
        elapsed = time.perf_counter() - start[0]
        rate = (done - start[1]) / elapsed if elapsed > 0 else 0.0
        bar.update(task, completed=done, rate=f"{rate:.1f} jobs/s")

    try:
        with bar:
            result = run_sweep(
                spec,
                out,
                workers=args.workers,
                scheduler=args.scheduler,
                overwrite=args.overwrite,
                keep_runs=args.keep_runs,
                figures=not args.no_figures,
                progress=progress,
            )
    except KeyboardInterrupt:
        print(
            f"elbowsat: interrupted; the rows done are in {out}/results.csv: rerun the same command to resume",
            file=sys.stderr,
        )
        return 130
    except SweepAbortedError as exc:
        print(f"elbowsat: error: {exc}", file=sys.stderr)
        return EXIT_DIVERGED
    finally:
        signal.signal(signal.SIGTERM, previous)
    summary = result.summary
    run = summary["this_run"]
    rate = f", {run['jobs_per_s']:.2f} jobs/s" if run["jobs_per_s"] else ""
    console.print(
        f"sweep: {summary['jobs']} jobs: {summary['done']} done, {summary['failed']} failed,"
        f" {summary['reused']} reused; computed {run['computed']} in {run['wall_time_s']:.1f} s{rate}"
        f" ({summary['backend']})"
    )
    if summary["controllers"]:
        from rich.table import Table

        table = Table(title="RMS ‖p‖ / better of slotine-li and sadegh-horowitz (same scenario and seed)")
        for column in ("controller", "compared", "median", "p90", "worst", "win rate", "diverged"):
            table.add_column(column, justify="left" if column == "controller" else "right")

        def cell(value: float | None) -> str:
            return "∞" if value is None else f"{value:.3g}"

        for name, stats in summary["controllers"].items():
            table.add_row(
                name,
                str(stats["compared"]),
                cell(stats["median"]),
                cell(stats["p90"]),
                cell(stats["worst"]),
                f"{stats['win_rate']:.0%}",
                str(stats["diverged"]),
            )
        console.print(table)
    if summary["failed"]:
        print(
            f"elbowsat: warning: {summary['failed']} job{'s' if summary['failed'] != 1 else ''} failed;"
            f" their messages are in {out}/errors.jsonl",
            file=sys.stderr,
        )
    figures = f" and {len(result.figures)} figures" if result.figures else ""
    console.print(f"wrote {out}/: results.csv, summary.json, sweep.json{figures}")
    return EXIT_OK if summary["failed"] == 0 else EXIT_DIVERGED
