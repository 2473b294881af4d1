"""The ``elbowsat`` command line: simulate, compare, replay, robots, bench, sweep and benchmark.

User errors print one line, ``elbowsat: error: ...``, and exit with status 2; a run that diverged
is saved, reported in one line, and exits with status 1. SIGINT and SIGTERM during a run save the
samples done so far (status ``interrupted``) and exit with 130 and 143. This module parses the
arguments; each command's handler lives beside what it drives (:mod:`elbowsat.sim.commands`,
:mod:`elbowsat.viz.command`, :mod:`elbowsat.sweep.command`, :mod:`elbowsat.benchmark.command`),
imported only when it runs.
"""

from __future__ import annotations

import argparse
import logging
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from elbowsat._terminal import EXIT_OK, EXIT_USAGE
from elbowsat.exceptions import ElbowsatError

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default: ``sys.argv[1:]``) and return the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return EXIT_USAGE
    notices = _print_notices()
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
    except KeyboardInterrupt as exc:  # a second signal (AbortRequested), or Ctrl-C outside a run
        signum = getattr(exc, "signum", 2)
        print("elbowsat: interrupted: nothing more was saved", file=sys.stderr)
        return 128 + int(signum)
    finally:
        logging.getLogger("elbowsat").removeHandler(notices)


def _print_notices() -> logging.Handler:
    """Print the ``elbowsat`` logger's INFO records (the numba compile notice) as ``elbowsat: ...`` lines."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("elbowsat: %(message)s"))
    logger = logging.getLogger("elbowsat")
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    return handler


def _warn_one_line(message: Warning | str, category: type[Warning], *args: Any, **kwargs: Any) -> None:
    """Print a warning as one line, ``elbowsat: warning: ...``, with no source line."""
    text = str(message).strip().splitlines()
    print(f"elbowsat: warning: {text[0] if text else category.__name__}", file=sys.stderr)


def _catalogue() -> str:
    """The controllers and the shipped scenarios, for the epilog of ``simulate`` and ``compare``."""
    from elbowsat.controllers import CONTROLLERS
    from elbowsat.sim.loading import shipped_scenarios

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
    simulate.add_argument("--gains", type=Path, metavar="FILE", help=_GAINS_HELP + " (its controller runs)")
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
    compare.add_argument("--gains", type=Path, metavar="FILE", help=_GAINS_HELP + " (for its controller only)")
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
        choices=("auto", "visual", "collision", "none"),
        default="auto",
        help="draw the URDF's visual meshes, its collision meshes (lighter pages), or none; default auto:"
        " visual for a run, collision for a comparison",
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
    _add_engine_options(sweep, "sweep")
    sweep.add_argument("--keep-runs", action="store_true", help="also keep each job's run in DIR/runs/<job_id>/")
    sweep.add_argument(
        "--gains", type=Path, metavar="FILE", action="append", help=_GAINS_HELP + " (repeatable, one per controller)"
    )
    sweep.set_defaults(handler=_sweep)

    benchmark = commands.add_parser(
        "benchmark",
        help="tune every controller with the same budget on training moves, score on held-out ones vs the optimum",
        description="Draw random moves and plants, tune each controller with optuna (the same trials for all) on"
        " the training tasks, score defaults and tuned gains on the held-out tasks against the optimum, and write"
        " DIR/report.md, DIR/results.json and DIR/tuned/<robot>/<controller>.toml (see docs/benchmark.md);"
        " rerunning the same command in the same folder resumes.",
    )
    benchmark.add_argument("spec_file", type=Path, metavar="SPEC.toml", help="the benchmark file")
    _add_engine_options(benchmark, "benchmark")
    benchmark.set_defaults(handler=_benchmark)
    return parser


def _add_engine_options(parser: argparse.ArgumentParser, kind: str) -> None:
    """The options of a command that runs on the sweep engine (``sweep``, ``benchmark``): its folder and workers."""
    parser.add_argument("--out", type=Path, metavar="DIR", help=f"output folder (default: runs/{kind}-<file name>)")
    parser.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: the CPU count)")
    parser.add_argument(
        "--scheduler", metavar="ADDRESS", help="a Dask scheduler (tcp://HOST:PORT), or 'local' for a LocalCluster"
    )
    parser.add_argument("--overwrite", action="store_true", help=f"replace a folder that holds another {kind}")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")


#: The help of ``--gains``, shared by simulate, compare and sweep.
_GAINS_HELP = (
    "a tuned gain file of `elbowsat benchmark` (DIR/tuned/<robot>/<controller>.toml); refused for another robot"
    " or controller"
)


def _robots(args: argparse.Namespace) -> int:
    from elbowsat.models.robots import ROBOTS

    for name, spec in ROBOTS.items():
        locked = f", locked: {', '.join(spec.locked_joints)}" if spec.locked_joints else ""
        print(f"{name:14s} {spec.source}: {spec.urdf}{locked}")
    return EXIT_OK


def _bench(args: argparse.Namespace) -> int:
    from elbowsat import bench
    from elbowsat._io import output_file, write_json

    if args.json is not None:
        output_file(args.json)  # a device or a folder is refused before the benchmark, not after
    robots = tuple(args.robot) if args.robot else ("planar_elbow", "ur5", "panda")
    report: Callable[[str], None] = lambda text: print(text, file=sys.stderr)  # noqa: E731
    binding = True if args.binding else (False if args.default_only else None)
    records = bench.run_benchmark(robots=robots, progress=report, binding=binding, kernel=args.kernel)
    print(bench.format_table(records))
    scaling = []
    if args.scaling:
        kernels = None if args.kernel in (None, "auto") else (args.kernel,)
        scaling = bench.run_scaling(kernels=kernels, progress=report)
        print()
        print(bench.format_scaling(scaling))
    if args.json is not None:
        content: Any = [r._asdict() for r in records]
        if args.scaling:
            content = {"records": content, "scaling": [r._asdict() for r in scaling]}
        write_json(args.json, content)
    return EXIT_OK


def _simulate(args: argparse.Namespace) -> int:
    from elbowsat.sim.commands import simulate_command

    return simulate_command(args)


def _compare(args: argparse.Namespace) -> int:
    from elbowsat.compare.command import compare_command

    return compare_command(args)


def _replay(args: argparse.Namespace) -> int:
    from elbowsat.viz.command import replay_command

    return replay_command(args)


def _sweep(args: argparse.Namespace) -> int:
    from elbowsat.sweep.command import sweep_command

    return sweep_command(args)


def _benchmark(args: argparse.Namespace) -> int:
    from elbowsat.benchmark.command import benchmark_command

    return benchmark_command(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
