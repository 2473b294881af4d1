"""Regenerate docs/benchmark.md and docs/benchmark/: the shipped benchmark, examples/benchmark.toml.

Run from the repository root (no install needed; the repository is put on ``sys.path``)::

    python docs/make_benchmark.py            # into runs/docs-benchmark, resumable
    python docs/make_benchmark.py --workers 2 --out runs/docs-benchmark

It needs optuna (``elbowsat[benchmark]``) and a Crocoddyl that matches the installed Pinocchio
(``elbowsat[mpc]``) for ``mpc`` and the ``optimal`` reference. It runs ``elbowsat benchmark``'s
:func:`~elbowsat.benchmark.run_benchmark` on the spec (an interrupted run resumes where it
stopped), then writes:

- ``docs/benchmark.md``: the size, the fairness statement (the same trials, tasks and seeds; the
  ranges and where they come from; what each controller knows), and the report;
- ``docs/benchmark/figures/``: the report's figures;
- ``docs/benchmark/tuned/<robot>/<controller>.toml``: the tuned gains, for ``--gains FILE``.

Every number on the page is read from the run's ``results.json``; none is typed in.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
if str(ROOT) not in sys.path:  # run from a checkout without installing the package
    sys.path.insert(0, str(ROOT))

from elbowsat._io import atomic_write  # noqa: E402
from elbowsat.benchmark import load_benchmark, run_benchmark  # noqa: E402
from elbowsat.benchmark.objective import NOT_SETTLED_FACTOR, PENALTY  # noqa: E402
from elbowsat.benchmark.report import render_report  # noqa: E402
from elbowsat.benchmark.spec import BenchmarkSpec  # noqa: E402
from elbowsat.controllers import CONTROLLERS  # noqa: E402

SPEC = ROOT / "examples" / "benchmark.toml"
PAGE = DOCS / "benchmark.md"
ASSETS = DOCS / "benchmark"

#: What each controller is allowed to know, in one line (the model, Ψ, the payload, q_d's future).
KNOWS = {
    "proposed": "the nominal model (URDF inertias × 0.75 as θ̂(0)); adapts θ and ζ; not Ψ, the payload or the"
    " disturbance; q_d, q̇_d, q̈_d now",
    "sadegh-horowitz": "the nominal model as θ̂(0), adapted; not Ψ, the payload or the disturbance; q_d now",
    "slotine-li": "the nominal model as θ̂(0), adapted; not Ψ, the payload or the disturbance; q_d now",
    "pd-gravity": "the nominal gravity G_0 (inertias × 0.75); nothing adapted; q_d now",
    "computed-torque": "the nominal model (inertias × 0.75); nothing adapted; q_d now",
    "pid-antiwindup": "the nominal gravity G_0 (inertias × 0.75) and the integral; q_d now",
    "mpc": "the nominal model (inertias × 0.75) and the bounds ū; not Ψ; q_d over its horizon (the future)",
    "oracle": "reference: the true plant (model, payload, Ψ) and the bounds; q_d now",
    "mpc-oracle": "reference: the true plant and the bounds; q_d over its horizon",
    "optimal": "reference: the true plant, the bounds and the whole of q_d, solved offline",
}


def _dist(table: Mapping[str, Any]) -> str:
    """A distribution of the spec as words: ``uniform on [0.4, 1.2]``, ``one of cubic, quintic``."""
    (kind, value), *_ = table.items()
    if kind == "choice":
        return "one of " + ", ".join(str(x) for x in value)
    return f"{kind} on {value}"


def _ranges(spec: BenchmarkSpec) -> list[str]:
    lines = ["| controller | gain | range | search | where the range comes from |", "|---|---|---|---|---|"]
    for name in spec.tuned:
        for t in spec.tunables(name):
            what = f"{t.low:g} to {t.high:g}" + (" × the default rule's value" if t.relative else "")
            lines.append(f"| {name} | {t.name} | {what} | {'log-uniform' if t.log else 'uniform'} | {t.source} |")
    return lines


def _knows(results: Mapping[str, Any]) -> list[str]:
    lines = ["| controller | tuned | knows |", "|---|---|---|"]
    for name in results["scored_controllers"]:
        tuned = "yes" if name in results["tuned"] else ("reference" if CONTROLLERS[name].is_reference else "no")
        lines.append(f"| {name} | {tuned} | {KNOWS.get(name, (CONTROLLERS[name].__doc__ or '').splitlines()[0])} |")
    return lines


def _jobs(spec: BenchmarkSpec, results: Mapping[str, Any]) -> int:
    scored, tuned = len(results["scored_controllers"]), len(results["tuned"])
    return len(spec.robots) * (spec.trials * spec.train * tuned + spec.test * (scored + tuned))


def _page(spec: BenchmarkSpec, results: Mapping[str, Any], figures: Mapping[str, list[str]], wall: str) -> str:
    report = render_report(results, figures).splitlines()
    body = [("#" + line if line.startswith("#") else line) for line in report[1:]]  # one level down
    plants = ", ".join(f"`{key}` {_dist(dist)}" for key, dist in results["spec"]["plants"].items())
    share = (
        f"a share {spec.binding_share:g} of each set binding"
        if spec.binding_share is not None
        else "the regimes as they are drawn"
    )
    moves = results["spec"]["moves"]
    lines = [
        "# Benchmark: every controller tuned with the same budget, scored on held-out moves against the optimum",
        "",
        "<!-- generated by docs/make_benchmark.py from examples/benchmark.toml; edit those, not this page -->",
        "",
        "Rerun it, or run it on your own distribution of moves:",
        "",
        "```bash",
        "elbowsat benchmark examples/benchmark.toml --out runs/benchmark --workers 2",
        "elbowsat simulate --gains docs/benchmark/tuned/ur5/proposed.toml --robot ur5",
        "```",
        "",
        "## Size",
        "",
        f"- {len(spec.robots)} robots ({', '.join(spec.robots)}), {len(results['scored_controllers'])} controllers"
        f" of which {len(results['tuned'])} tuned, {spec.trials} tuning trials per robot and controller,"
        f" {spec.train} training and {spec.test} held-out tasks per robot, {share}:"
        f" {_jobs(spec, results)} simulated runs of t_d + {spec.settle_time:g} s.",
        f"- {wall}",
        f"- The intervals are wide: with about {spec.test // 2} tasks per regime and robot, a factor of 2 between"
        " two controllers is often within them. The paired ratios, probabilities of improvement and Wilcoxon p"
        " values compare controllers on the same tasks, and a cell names a winner only where they show it against"
        " every other buildable controller (the report's first section says what that needs at these sizes);"
        " examples/benchmark_dask.toml is a larger spec for a cluster (docs/sweep.md).",
        "",
        "## Fairness",
        "",
        f"- **The same trials, tasks and seeds for every controller.** Each tuned controller gets {spec.trials}"
        " optuna trials on each robot (trial 0 is its shipped defaults; then random draws, then TPE, each seeded"
        " by the spec's seed, the robot, the controller and the trial number), on the same training tasks. Every"
        " controller, tuned or not, is then scored on the same held-out tasks with the same simulation seed."
        " The training and test sets come from separate streams of the seed and share no task.",
        f"- **The tasks.** Moves start and end {moves['margin']:g} rad inside every joint limit, move each joint"
        f" by at most {moves['max_step']:g} rad, with t_d {_dist(moves['td'])} s and the trajectory kind"
        f" {_dist(moves['kind'])};"
        f" the plants draw {plants} over each robot's binding scenario. A task is *binding* when the desired"
        " motion needs more than ψ·ū on some joint (the pre-run feasibility check), else *free*.",
        f"- **The objective** is the geometric mean of RMS ‖p‖ over the training tasks; a run that failed,"
        f" diverged, went past a bound or is not finite counts {PENALTY:g} rad, one that did not settle"
        f" {NOT_SETTLED_FACTOR:g} × its RMS. The tuned gains are the best trial's on the training tasks; the"
        " test set never chooses between defaults and tuned gains.",
        "- **The ranges**, declared by each controller in its own module next to its defaults (a gain that"
        " scales with the robot is searched as a factor of the default rule's value):",
        "",
        *_ranges(spec),
        "",
        "- **What each controller knows:**",
        "",
        *_knows(results),
        "",
        "- **The reference.** Each task's ratio divides by the `optimal` reference's RMS on the same task (the"
        " true-plant optimum, solved once per task and cached in the run folder). Where it could not be solved,"
        " or returned a run worse than the oracle's (which no optimum can be), the oracle stands in, and each"
        " table says on how many tasks. The reference's own ratio is exactly 1 on every task it is the reference"
        " of. On free tasks the optimum tracks to micro-radians, so ratios there are large for every controller"
        " and say more about the order than about the size of the gap; the free tables add each run's cost over"
        " the oracle's RMS, and say what the optimum knows that no controller does.",
        "",
        *body,
        "",
        "## Tuned gains",
        "",
        "Each file is the best trial of one controller on one robot, for `--gains FILE` of `elbowsat simulate`,"
        " `compare` and `sweep`:",
        "",
    ]
    for entry in results["robots"].values():
        for name in entry.get("tuning", {}):
            path = f"benchmark/tuned/{entry['key']}/{name}.toml"
            lines.append(f"- [`{path}`]({path})")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    """Run (or resume) the shipped benchmark and rewrite docs/benchmark.md and docs/benchmark/."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "docs-benchmark")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--spec", type=Path, default=SPEC)
    args = parser.parse_args(argv)
    spec = load_benchmark(args.spec)
    tic = time.perf_counter()
    shown: list[int] = [-1]

    def progress(done: int, total: int) -> None:  # a line every 2 % for a log
        if done * 50 // total > shown[0]:
            shown[0] = done * 50 // total
            print(f"{done}/{total} jobs, {(time.perf_counter() - tic) / 60:.1f} min", flush=True)

    result = run_benchmark(spec, args.out, workers=args.workers, progress=progress)
    minutes = (time.perf_counter() - tic) / 60
    results = result.results
    wall = (
        f"This run computed {result.computed} of them in {minutes:.1f} min on {args.workers} worker processes"
        f" ({result.reused} found done in the folder), with "
        + ", ".join(f"{name} {version}" for name, version in results["versions"].items())
        + "."
    )
    figures: dict[str, list[str]] = {}
    for robot, entry in results["robots"].items():
        figures[robot] = []
        for stale in (ASSETS / "figures").glob(f"{entry['key']}_*.png"):  # figures of an earlier run, renamed since
            stale.unlink()
        for source in sorted((args.out / "figures").glob(f"{entry['key']}_*.png")):
            target = ASSETS / "figures" / source.name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, target)
            figures[robot].append(f"benchmark/figures/{source.name}")
        for name in entry.get("tuning", {}):
            source = args.out / "tuned" / entry["key"] / f"{name}.toml"
            target = ASSETS / "tuned" / entry["key"] / f"{name}.toml"
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, target)
    text = _page(spec, results, figures, wall).encode()
    atomic_write(PAGE, lambda handle: handle.write(text))
    print(f"wrote {PAGE} and {ASSETS}/ ({minutes:.1f} min)")


if __name__ == "__main__":
    main()
