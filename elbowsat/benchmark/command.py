"""The ``elbowsat benchmark`` command: a benchmark file run with a progress bar, resumable."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from elbowsat.exceptions import OptionError

__all__ = ["benchmark_command"]


def benchmark_command(args: argparse.Namespace) -> int:
    """``elbowsat benchmark``: run the benchmark, print where the report is; the exit status.

    Exit status: 0 when done, 1 when a worker process died or the scheduler was lost, 2 on bad
    input, 130 on SIGINT or SIGTERM (for 1 and 130, rerun the same command to resume: nothing done
    is run again). The runs' warnings are not repeated (:func:`~elbowsat.benchmark.run_benchmark`).
    """
    import signal

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from elbowsat._terminal import EXIT_DIVERGED, EXIT_OK
    from elbowsat._terminal import console as _console
    from elbowsat.benchmark import load_benchmark, run_benchmark
    from elbowsat.exceptions import SweepAbortedError

    if args.workers is not None and args.workers < 1:
        raise OptionError(f"--workers must be at least 1, got {args.workers}")
    spec = load_benchmark(args.spec_file)
    out = args.out if args.out is not None else Path("runs") / f"benchmark-{args.spec_file.stem}"
    console = _console()

    def stop(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, stop)
    bar = Progress(
        TextColumn("benchmark"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=console,
        transient=True,
        disable=not console.is_terminal,
    )
    task = bar.add_task("benchmark", total=None)
    tic = time.perf_counter()

    def progress(done: int, total: int) -> None:
        bar.update(task, completed=done, total=total)

    try:
        with bar:
            result = run_benchmark(
                spec,
                out,
                workers=args.workers,
                scheduler=args.scheduler,
                overwrite=args.overwrite,
                figures=not args.no_figures,
                progress=progress,
            )
    except KeyboardInterrupt:
        print(
            f"elbowsat: interrupted; what is done is kept in {out}: rerun the same command to resume",
            file=sys.stderr,
        )
        return 130
    except SweepAbortedError as exc:
        print(
            f"elbowsat: error: {exc}; what is done is kept in {out}: rerun the same command to resume", file=sys.stderr
        )
        return EXIT_DIVERGED
    finally:
        signal.signal(signal.SIGTERM, previous)
    console.print(
        f"benchmark: {result.computed + result.reused} jobs: {result.computed} computed, {result.reused} reused,"
        f" in {time.perf_counter() - tic:.1f} s"
    )
    for note in result.results["notes"]:
        console.print(f"note: {note}")
    console.print(f"wrote {result.report} and {out}/results.json; tuned gains in {out}/tuned/")
    return EXIT_OK
