"""The evidence a change of the default gain rule needs: `proposed` at its defaults on three families.

Usage (from the repository root; about 2 minutes on 2 cores)::

    PYTHONPATH=. python benchmarks/defaults_check.py [--seeds 2026 7] [--chains 48] [--json FILE]
    PYTHONPATH=. python benchmarks/defaults_check.py --rule COUPLED_MARGIN=1.0 --rule LAMBDA_FREE=25

Issue 20's rule, for instance, is ``--rule COUPLED_MARGIN=1 --rule INERTIA_SAMPLES=64 --rule
USEFUL_BANDWIDTH=0.1 --rule LAMBDA_FREE=25 --rule LAMBDA_BINDING=25`` (Λ = 25 on every move).

``--rule NAME=VALUE`` sets a constant of :mod:`elbowsat.controllers.sampling` in every worker before
anything is built, so that a candidate rule can be measured against the shipped one on the same runs;
``--against FILE`` divides by the RMS of an earlier ``--json`` output, task by task. The families:

1. the binding elbow family of docs/peers-study.md (``planar_elbow_binding``, t_d in 0.4–0.7 s,
   ψ in {0.8, 1.3}), the paper's own regime;
2. the held-out (test) tasks of examples/benchmark.toml, 8 per robot and regime, at each seed: the
   benchmark's moves at the defaults, with no tuning (``--settle-time`` replaces the spec's);
3. random serial chains with a light wrist (:func:`elbowsat.models.random_chain.random_chain_urdf`,
   seeds 1000, 1001, …), on their default 2-s move, 6 s in all: each must settle.

It prints, per family and group, the geometric mean of the cost (RMS ‖p‖, × 2 for a run that did not
settle, 1000 rad for one that failed: :func:`elbowsat.benchmark.objective.task_cost`) and the runs
that did not settle. Nothing is asserted; the figures go in the issue note and CHANGELOG.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import tempfile
import warnings
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
FAMILY_TDS = (0.4, 0.5, 0.6, 0.7)
FAMILY_PSIS = (0.8, 1.3)


def _cases(
    seeds: list[int], chains: int, folder: Path, settle_time: float | None
) -> list[tuple[str, str, dict[str, Any]]]:
    """(group, name, scenario data) of every run."""
    from elbowsat.benchmark.spec import load_benchmark
    from elbowsat.benchmark.tasks import base_scenario, draw_tasks
    from elbowsat.models.random_chain import random_chain_urdf
    from elbowsat.sim import Scenario, load_scenario
    from elbowsat.sweep.spec import _apply

    out = []
    for td in FAMILY_TDS:
        for psi in FAMILY_PSIS:
            data = load_scenario("planar_elbow_binding").to_dict()
            data.pop("controller", None)
            data["trajectory"]["td"], data["plant"]["input_scaling"] = td, psi
            out.append(("elbow family", f"t_d {td} ψ {psi}", data))
    spec = load_benchmark(ROOT / "examples" / "benchmark.toml")
    for seed in seeds:
        seeded = dataclasses.replace(spec, seed=seed, test=16)
        if settle_time is not None:
            seeded = dataclasses.replace(seeded, settle_time=settle_time)
        for robot in seeded.robots:
            base = base_scenario(seeded, robot)
            model = Scenario.from_dict(base, controller="pd-gravity").build().robot.model
            for task in draw_tasks(seeded, robot, "test", base, model):
                out.append((f"benchmark {seed} {robot} {task.regime}", task.name, _apply(base, task.overrides)))
    for k in range(chains):
        path = folder / f"random_chain_{1000 + k}.urdf"
        path.write_text(random_chain_urdf(1000 + k), encoding="utf-8")
        out.append(("random chains", path.stem, {"robot": str(path), "duration": 6.0}))
    return out


def _run(job: tuple[dict[str, float | int], str, str, dict[str, Any]]) -> dict[str, Any]:
    rule, group, name, data = job
    from threadpoolctl import threadpool_limits

    from elbowsat.controllers import sampling

    for key, value in rule.items():
        setattr(sampling, key, value)
    import elbowsat
    from elbowsat.benchmark.objective import task_cost

    warnings.simplefilter("ignore")
    with threadpool_limits(limits=1):
        metrics = elbowsat.Scenario.from_dict({**data, "controller": "proposed"}).run().metrics()
    return {
        "group": group,
        "name": name,
        "status": metrics["status"],
        "rms": metrics["rms_tracking_error"],
        "cost": task_cost(metrics),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[2026, 7], help="benchmark seeds (2026 7)")
    parser.add_argument("--chains", type=int, default=48, help="random chains (48)")
    parser.add_argument("--rule", action="append", default=[], metavar="NAME=VALUE", help="a constant of the rule")
    parser.add_argument("--json", type=Path, metavar="FILE", help="write every run's row")
    parser.add_argument("--against", type=Path, metavar="FILE", help="divide by an earlier --json, task by task")
    parser.add_argument("--settle-time", type=float, help="s after t_d on the benchmark's tasks (the spec's)")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    rule = {key: int(v) if v.isdigit() else float(v) for key, _, v in (item.partition("=") for item in args.rule)}
    with tempfile.TemporaryDirectory() as tmp:
        cases = _cases(args.seeds, args.chains, Path(tmp), args.settle_time)
        with ProcessPoolExecutor(args.workers) as pool:
            rows = list(pool.map(_run, [(rule, *case) for case in cases]))
    base = {}
    if args.against is not None:
        base = {(r["group"], r["name"]): r["cost"] for r in json.loads(args.against.read_text(encoding="utf-8"))}
    groups: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        groups[row["group"]].append(row)
    what = "geometric mean of the cost over the --against run's" if base else "geometric mean of the cost [rad]"
    print(f"proposed at the defaults{' with ' + str(rule) if rule else ''}; {what}")
    for group, members in groups.items():
        paired = [r for r in members if (group, r["name"]) in base] if base else members
        logs = [math.log(r["cost"] / base.get((group, r["name"]), 1.0)) for r in paired] or [math.nan]
        unsettled = [r["name"] for r in members if r["status"] != "settled"]
        print(
            f"  {group:34s} n={len(members):2d} (paired {len(paired)})  {math.exp(sum(logs) / len(logs)):.4g}"
            f"  not settled: {unsettled}"
        )
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
