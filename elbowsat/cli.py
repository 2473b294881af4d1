"""The ``elbowsat`` command line: ``simulate``, ``compare``, ``replay``, ``robots`` and ``bench``.

User errors print one line, ``elbowsat: error: ...``, and exit with status 2; a run that diverged
is saved, reported in one line, and exits with status 1. SIGINT and SIGTERM during a run save the
samples done so far (status ``interrupted``) and exit with 130 and 143.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from elbowsat.exceptions import ElbowsatError, OptionError

__all__ = ["main"]

EXIT_OK, EXIT_DIVERGED, EXIT_USAGE = 0, 1, 2


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default: ``sys.argv[1:]``) and return the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _warn_one_line
            return int(args.handler(args))
    except ElbowsatError as exc:
        print(f"elbowsat: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        where = f"cannot write {exc.filename}: " if exc.filename else ""
        print(f"elbowsat: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("elbowsat: interrupted", file=sys.stderr)
        return 130


def _warn_one_line(message: Warning | str, category: type[Warning], *args: Any, **kwargs: Any) -> None:
    """Print a warning as one line, ``elbowsat: warning: ...``, with no source line."""
    text = str(message).strip().splitlines()
    print(f"elbowsat: warning: {text[0] if text else category.__name__}", file=sys.stderr)


def _catalogue() -> str:
    """The controllers and the shipped scenarios, for the epilog of ``simulate`` and ``compare``."""
    from elbowsat.controllers import CONTROLLERS
    from elbowsat.scenario import shipped_scenarios

    lines = ["controllers (--controller, --controllers):"]
    for name, cls in CONTROLLERS.items():
        summary = (cls.__doc__ or "").strip().splitlines()[0].split("; see ")[0].rstrip(".") if cls.__doc__ else ""
        lines.append(f"  {name:16s} {summary}")
    lines.append("shipped scenarios (give the name instead of a file):")
    lines.append("  " + ", ".join(shipped_scenarios()))
    lines.append("exit status: 0 done, 1 diverged, 2 user error, 130 SIGINT, 143 SIGTERM (samples so far saved)")
    return "\n".join(lines)


def _parser() -> argparse.ArgumentParser:
    from elbowsat._version import __version__

    parser = argparse.ArgumentParser(
        prog="elbowsat",
        description="Adaptive bounded control of torque-limited arms (Tran, Ge and He 2016).",
    )
    parser.add_argument("--version", action="version", version=f"elbowsat {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    catalogue = _catalogue()

    simulate = commands.add_parser(
        "simulate",
        help="run a scenario (default: the paper's Section 4) and write metrics, the run and figures",
        description="Run a scenario and write metrics.json, run.npz, scenario.json and Figs 2–6 into a folder.",
        epilog=catalogue,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    simulate.add_argument("scenario", nargs="?", type=Path, help="scenario TOML file (default: the robot's default)")
    simulate.add_argument("--robot", help="registered robot name or path to a URDF")
    simulate.add_argument("--controller", help="controller name (default: the scenario's)")
    simulate.add_argument("--out", type=Path, help="output folder (default: a fresh folder under ./runs)")
    simulate.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    simulate.add_argument(
        "--overwrite", action="store_true", help="replace a non-empty --out folder as a whole (default: refuse)"
    )
    simulate.set_defaults(handler=_simulate)

    compare = commands.add_parser(
        "compare",
        help="run several controllers on one plant, seed and bounds, and compare them",
        description="Run controllers in parallel on the same scenario; write one run folder per controller,"
        " comparison.json and overlay figures.",
        epilog=catalogue,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    compare.add_argument("scenario", nargs="?", type=Path, help="scenario TOML (default: the robot's comparison)")
    compare.add_argument("--robot", help="registered robot name or path to a URDF")
    compare.add_argument("--controllers", help="comma-separated controller names (default: all)")
    compare.add_argument("--out", type=Path, help="output folder (default: a fresh folder under ./runs)")
    compare.add_argument("--workers", type=int, help="worker processes, ≥ 1 (default: the number of CPUs)")
    compare.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    compare.add_argument(
        "--overwrite", action="store_true", help="replace a non-empty --out folder as a whole (default: refuse)"
    )
    compare.set_defaults(handler=_compare)

    replay = commands.add_parser(
        "replay",
        help="replay a run or a comparison in meshcat, live or as a self-contained HTML page",
        description="Replay a run folder (elbowsat simulate) or a comparison folder (elbowsat compare) in meshcat:"
        " live on localhost until Ctrl-C, or with --html as one page that works offline.",
    )
    replay.add_argument("run", type=Path, metavar="RUN_DIR", help="run folder or comparison folder")
    replay.add_argument("--html", type=Path, metavar="FILE", help="write a self-contained page instead of serving live")
    replay.add_argument("--speed", type=float, default=1.0, metavar="X", help="playback speed (default: 1, real time)")
    replay.add_argument("--loop", action="store_true", help="play the run again and again")
    replay.add_argument(
        "--mesh",
        choices=("visual", "collision", "none"),
        default="visual",
        help="draw the URDF's visual meshes (default), its collision meshes (lighter pages), or none",
    )
    replay.add_argument(
        "--host",
        default="127.0.0.1",
        metavar="ADDRESS",
        help="live only: address of the page server (default: 127.0.0.1; another shares the replay, with a warning)",
    )
    replay.set_defaults(handler=_replay)

    robots = commands.add_parser("robots", help="list the registered robots")
    robots.set_defaults(handler=_robots)

    bench = commands.add_parser("bench", help="time update() against a regressor call, and the simulator")
    bench.add_argument("--robot", action="append", help="robot to benchmark (repeatable; default: all three)")
    bench.add_argument("--json", type=Path, help="also write the records as JSON")
    bench.add_argument(
        "--binding", action="store_true", help="replay only each robot's <robot>_binding scenario (default: both)"
    )
    bench.add_argument("--default-only", action="store_true", help="replay only the default scenarios")
    bench.add_argument("--kernel", choices=("auto", "numba", "numpy"), help="proposed's kernel (default: auto)")
    bench.add_argument(
        "--scaling", action="store_true", help="also time generated serial chains of 2-30 joints (overhead vs nv)"
    )
    bench.set_defaults(handler=_bench)

    sweep = commands.add_parser(
        "sweep",
        help="run a grid or Monte-Carlo study on local processes or a Dask cluster, resumable, into one table",
        description="Run every job of a sweep file (see docs/sweep.md) and write results.csv, summary.json and"
        " figures into a folder; rerunning the same command in the same folder computes only the missing jobs.",
    )
    sweep.add_argument("sweep_file", type=Path, metavar="SWEEP.toml", help="the sweep file")
    sweep.add_argument("--out", type=Path, metavar="DIR", help="output folder (default: runs/sweep-<file name>)")
    sweep.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: the CPU count)")
    sweep.add_argument(
        "--scheduler", metavar="ADDRESS", help="a Dask scheduler (tcp://HOST:PORT), or 'local' for a LocalCluster"
    )
    sweep.add_argument("--overwrite", action="store_true", help="replace a folder that holds another sweep")
    sweep.add_argument("--keep-runs", action="store_true", help="also keep each job's run in DIR/runs/<job_id>/")
    sweep.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    sweep.set_defaults(handler=_sweep)
    return parser


def _fresh_folder(robot: str, controller: str) -> Path:
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{Path(robot).stem}-{controller}-{stamp}"
    folder, n = base, 1
    while folder.exists():
        n += 1
        folder = base.with_name(f"{base.name}-{n}")
    return folder


class _LazyProgress:
    """A progress bar that appears only once a run has taken more than ``delay`` seconds."""

    def __init__(self, label: str, delay: float = 1.0) -> None:
        self.label, self.delay = label, delay
        self.start = time.perf_counter()
        self.bar: Any = None
        self.task: Any = None

    def __call__(self, step: int, total: int) -> None:
        if self.bar is None:
            if time.perf_counter() - self.start < self.delay or step >= total:
                return
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                TextColumn("{task.percentage:>3.0f}%"),
                TimeRemainingColumn(),
                transient=True,
            )
            self.bar.start()
            self.task = self.bar.add_task(self.label, total=total)
        self.bar.update(self.task, completed=step)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def _simulate(args: argparse.Namespace) -> int:
    from elbowsat._signals import StopOnSignal
    from elbowsat.io import RunFolder, write_json
    from elbowsat.scenario import load_scenario

    scenario = load_scenario(args.scenario, robot=args.robot, controller=args.controller)
    setup = scenario.build()  # a bad scenario fails here, before any folder is made
    out = args.out if args.out is not None else _fresh_folder(scenario.robot, scenario.controller)
    with RunFolder(out, overwrite=args.overwrite) as folder, StopOnSignal() as stop:  # checked before the run
        progress = _LazyProgress(f"{Path(scenario.robot).stem} / {scenario.controller}")
        try:
            result = scenario.run(progress=progress, setup=setup, stop=stop)
        finally:
            progress.close()
        if result.meta.get("interrupted"):
            result.meta["signal"] = stop.name
        result.save(folder.path)
        write_json(folder.path / "scenario.json", result.meta["scenario"])
        complete = not result.meta.get("interrupted")
        figures = [] if args.no_figures or not complete or stop() else _figures(result, folder.path)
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
            hold, path = _vector(feasibility["hold_margin"]), _vector(feasibility["path_margin"])
            margins = f"; hold margin {hold} N·m, path margin {path} N·m"
        print(
            f"elbowsat: warning: not settled: final ‖p‖ = {metrics['final_tracking_error']:.3g} rad >"
            f" settle_tolerance = {metrics['settle_tolerance']:g} rad; largest saturated fraction {worst:.2f}{margins}",
            file=sys.stderr,
        )
    return EXIT_OK


#: Figures of longer runs are drawn from every m-th sample, m chosen to keep at most this many.
FIGURE_SAMPLES = 20_000


def _figures(result: Any, out: Path) -> list[Path]:
    from elbowsat.plotting import save_figures
    from elbowsat.result import SimulationResult

    stride = -(-result.steps // FIGURE_SAMPLES)
    if stride > 1:  # a view, not a copy: matplotlib would hold several copies of every point
        result = SimulationResult({name: array[::stride] for name, array in result.series.items()}, result.meta)
    try:
        return save_figures(result, out)
    except (ValueError, OverflowError) as exc:  # a diverged run can hold values matplotlib cannot draw
        print(f"elbowsat: warning: figures skipped ({exc})", file=sys.stderr)
        return []


def _vector(values: list[float]) -> str:
    return ", ".join(f"{x:.3g}" for x in values)


def _print_summary(metrics: dict[str, Any], out: Path, figures: list[Path]) -> None:
    from rich.table import Table

    vector = _vector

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
        ("wall time", f"{metrics['wall_time_s']:.2f} s"),
        ("status", metrics["status"]),
    ]
    for name, value in rows:
        table.add_row(name, value)
    console = _console()
    console.print(table)
    console.print(
        f"wrote {out}/: metrics.json, run.npz, scenario.json" + (f" and {len(figures)} figures" if figures else "")
    )


def _compare(args: argparse.Namespace) -> int:
    from rich.markup import escape
    from rich.progress import BarColumn, Progress, TextColumn
    from rich.table import Table

    from elbowsat._signals import StopOnSignal
    from elbowsat.compare import compare, default_controllers, parse_controllers, scenario_label
    from elbowsat.io import RunFolder
    from elbowsat.scenario import load_comparison_scenario

    names = parse_controllers(args.controllers)
    if args.workers is not None and args.workers < 1:
        raise OptionError(f"--workers must be a positive integer, got {args.workers}: give 1 or more, or leave it out")
    if args.controllers is None:  # say which controllers the default list leaves out, and why
        for name, reason in default_controllers()[1].items():
            print(f"elbowsat: warning: {name} left out: {reason}", file=sys.stderr)
    scenario = load_comparison_scenario(args.scenario, robot=args.robot)
    scenario_name = scenario_label(args.scenario, args.robot)
    out = args.out if args.out is not None else _fresh_folder(scenario.robot, "compare")
    figures: list[Path] = []
    with RunFolder(out, overwrite=args.overwrite) as folder, StopOnSignal() as stop:  # checked before the runs
        with Progress(
            TextColumn("{task.description:<16}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"), transient=True
        ) as bar:
            tasks = {name: bar.add_task(name, total=1.0) for name in names}

            def progress(name: str, step: int, total: int) -> None:
                bar.update(tasks[name], completed=1.0 if step < 0 else step / max(total, 1))

            result = compare(
                scenario, names, folder.path, workers=args.workers, progress=progress, stop=stop, label=scenario_name
            )
        interrupted = stop() or any(row.get("interrupted") for row in result.rows)
        runs = result.results()
        if runs and not args.no_figures and not interrupted:
            from elbowsat.plotting import save_comparison_figures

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
            "ok",
        )
    console = _console()
    console.print(table)
    console.print(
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


def _console() -> Any:
    """A rich console; 120 columns when the output is not a terminal (a log or a pipe)."""
    from rich.console import Console

    return Console(width=None if sys.stdout.isatty() else 120)


def _replay(args: argparse.Namespace) -> int:
    import signal
    import warnings

    from elbowsat.replay import replay

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("ignore")
        warnings.simplefilter("always", UserWarning)
        if args.html is not None:
            page = replay(args.run, html=args.html, speed=args.speed, loop=args.loop, mesh=args.mesh)
        else:
            live = replay(args.run, speed=args.speed, loop=args.loop, block=False, mesh=args.mesh, host=args.host)
    for warning in caught:  # missing meshes, a truncated run: one line each
        print(f"elbowsat: warning: {str(warning.message).splitlines()[0]}", file=sys.stderr)
    if args.html is not None:
        size = page.stat().st_size / 1e6
        print(f"wrote {page} ({size:.1f} MB, self-contained): open it in a browser; add #t=2.5 to hold t = 2.5 s")
        return EXIT_OK

    def stop(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)  # `kill` stops the server too, as Ctrl-C does
    try:  # Ctrl-C or kill at any point of the live phase ends it normally, the server stopped
        with live:
            print(f"meshcat: open {live.url} in a browser to watch the replay (Ctrl-C to stop)", flush=True)
            live.wait()
    except KeyboardInterrupt:
        pass
    finally:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut the clean-up short
        try:
            live.close()
        finally:
            signal.signal(signal.SIGINT, previous)
    return EXIT_OK


def _robots(args: argparse.Namespace) -> int:
    from elbowsat.robots import ROBOTS

    for name, spec in ROBOTS.items():
        locked = f", locked: {', '.join(spec.locked_joints)}" if spec.locked_joints else ""
        print(f"{name:14s} {spec.source}: {spec.urdf}{locked}")
    return EXIT_OK


def _bench(args: argparse.Namespace) -> int:
    from elbowsat import bench
    from elbowsat.io import write_json

    robots = tuple(args.robot) if args.robot else ("planar_elbow", "ur5", "panda")
    report: Callable[[str], None] = lambda text: print(text, file=sys.stderr)  # noqa: E731
    binding = True if args.binding else (False if args.default_only else None)
    records = bench.run_benchmark(robots=robots, progress=report, binding=binding, kernel=args.kernel)
    print(bench.format_table(records))
    scaling = []
    if args.scaling:
        from elbowsat import bench_scaling

        kernels = None if args.kernel in (None, "auto") else (args.kernel,)
        scaling = bench_scaling.run_scaling(kernels=kernels, progress=report)
        print()
        print(bench_scaling.format_scaling(scaling))
    if args.json is not None:
        content: Any = [r._asdict() for r in records]
        if args.scaling:
            content = {"records": content, "scaling": [r._asdict() for r in scaling]}
        write_json(args.json, content)
    return EXIT_OK


def _sweep(args: argparse.Namespace) -> int:
    from elbowsat.sweep.command import sweep_command

    return sweep_command(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
