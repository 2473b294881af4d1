"""Regenerate docs/robots.md: every URDF of example-robot-data, and random serial chains, on the default settings.

Run from the repository root (about 10 minutes on 2 cores)::

    python docs/make_robots.py [--workers N] [--only NAME ...]

For each URDF that ``elbowsat.load_robot`` accepts, it runs the generic default scenario (the move
of ``elbowsat/trajectories/default_move.py: default_move`` in 2 s, 6 s in all, dt = 1 ms, the default gains and
disturbance), and records the outcome and the feasibility said before the run. The registered
robots (planar_elbow, ur5, panda) run their shipped default scenarios. URDFs that ``load_robot``
refuses are listed with the reason. The random serial chains (:data:`CHAIN_SEEDS`, 3–8 joints,
masses over two decades, a light wrist: ``elbowsat.models.random_chain.random_chain_urdf``) are
written to a temporary folder and run the same way.
"""

from __future__ import annotations

import argparse
import ast
import math
import multiprocessing
import re
import sys
import tempfile
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))

PAGE = DOCS / "robots.md"
#: Seeds of the random serial chains of the zoo.
CHAIN_SEEDS = range(1000, 1024)
#: The mimic-joint refusal of load_robot, whose list the zoo locks to run the arm anyway.
_MIMIC = re.compile(r"has mimic joints (\[[^\]]*\])")


def _urdfs(chains: Path) -> list[str]:
    from elbowsat.models.random_chain import random_chain_urdf
    from elbowsat.models.robots import ROBOTS, example_robot_data_dir

    share = example_robot_data_dir()
    found = sorted(str(p) for p in (share / "example-robot-data" / "robots").rglob("*.urdf"))
    written = []
    for seed in CHAIN_SEEDS:
        path = chains / f"random_chain_{seed}.urdf"
        path.write_text(random_chain_urdf(seed), encoding="utf-8")
        written.append(str(path))
    return [*ROBOTS, *found, *written]


def _label(robot: str) -> str:
    path = Path(robot)
    if path.stem.startswith("random_chain_"):
        return path.stem
    return robot if path.suffix != ".urdf" else f"{path.parent.parent.name}/{path.stem}"


def _run(robot: str) -> dict[str, Any]:
    """One robot's row (in a worker)."""
    from threadpoolctl import threadpool_limits

    import elbowsat
    from elbowsat.exceptions import ElbowsatError

    row: dict[str, Any] = {"robot": robot, "label": _label(robot)}
    locked: list[str] = []
    try:
        loaded = elbowsat.load_robot(robot, mimic="refuse")  # the zoo says which it locked
    except ElbowsatError as exc:
        mimic = _MIMIC.search(str(exc))
        if mimic is None:
            return {**row, "refused": str(exc)}
        locked = ast.literal_eval(mimic.group(1))  # what the message says to do: lock them
        row["label"] += f" (its {len(locked)} mimic joints locked)"
        try:
            loaded = elbowsat.load_robot(robot, locked_joints=locked)
        except ElbowsatError as again:
            return {**row, "refused": str(again)}
    tic = time.perf_counter()
    try:
        with warnings.catch_warnings(record=True) as caught, threadpool_limits(limits=1):
            warnings.simplefilter("always")
            values: dict[str, Any] = {"robot": robot, **({"locked_joints": locked} if locked else {})}
            scenario = elbowsat.load_scenario(robot=robot) if not locked else elbowsat.Scenario.from_dict(values)
            setup = scenario.build()
            result = scenario.run(setup=setup)
    except ElbowsatError as exc:
        return {**row, "nq": loaded.nq, "nv": loaded.nv, "error": str(exc)}
    metrics = result.metrics()
    feasibility = metrics["feasibility"]
    flagged = [str(w.message) for w in caught if issubclass(w.category, elbowsat.FeasibilityWarning)]
    return {
        **row,
        "nq": loaded.nq,
        "nv": loaded.nv,
        "params": setup.controller.regressor.count,
        "status": metrics["status"],
        "final": metrics["final_tracking_error"],
        "rms": metrics["rms_tracking_error"],
        "saturated": max(metrics["saturated_fraction"], default=0.0),
        "hold": feasibility["hold_feasible"],
        "path": feasibility["path_feasible"],
        "hold_ratio": max(h / c for h, c in zip(feasibility["hold_torque"], feasibility["capacity"], strict=True)),
        "flagged": flagged,
        "Gamma": float(max(setup.controller.Gamma)),
        "K_range": (float(min(setup.controller.K)), float(max(setup.controller.K))),
        "disturbance": setup.plant.disturbance,
        "wall": time.perf_counter() - tic,
    }


def _feasibility(row: dict[str, Any]) -> str:
    if row["hold"] and row["path"]:
        return "ok"
    parts = []
    if not row["hold"]:
        parts.append(f"hold infeasible ({row['hold_ratio']:.2f} × ψū)")
    if not row["path"]:
        parts.append("path exceeds ū")
    return ", ".join(parts)


def _page(rows: list[dict[str, Any]], seconds: float) -> str:
    ran = [r for r in rows if "status" in r]
    refused = [r for r in rows if "refused" in r or "error" in r]
    settled = sum(r["status"] == "settled" for r in ran)
    flagged = sum(r["status"] != "settled" and bool(r["flagged"]) for r in ran)
    failed = len(ran) - settled - flagged
    diverged = sum(r["status"] == "diverged" for r in ran)
    lines = [
        "# The robot zoo: every URDF of example-robot-data, and random serial chains, on the default settings",
        "",
        "Generated by `python docs/make_robots.py` (do not edit by hand). Each arm that",
        "`elbowsat.load_robot` accepts runs its default scenario with `proposed` and the default gains of the",
        "sampling-aware rule",
        "([theory.md](theory.md#sampling-aware-default-gains-every-model-the-elbow-included)):",
        "the generic move (from the middle of each joint's range by up to 0.5 rad, inside both ends, in 2 s;",
        "6 s in all), dt = 1 ms, Ψ = I, the default disturbance",
        "([theory.md](theory.md#the-plant)); planar_elbow, ur5 and panda run their shipped scenarios",
        "(Section 4, and the 2-kg payload moves). Multi-legged robots load as fixed trees. `load_robot` locks",
        'a URDF\'s mimic joints by default; the zoo asks it to refuse them (`mimic="refuse"`), so that the',
        "label can say how many it locked, then locks them, as the message says, and runs it.",
        f"The `random_chain_<seed>` rows are {len(CHAIN_SEEDS)} random serial chains"
        " (`elbowsat.models.random_chain.random_chain_urdf`: 3–8 revolute joints, link masses drawn over two",
        "decades, a light wrist of 0.01–0.05 kg, effort limits 2 × the largest gravity torque + 0.5 N·m).",
        "",
        f"**{len(ran)} arms ran: {settled} settled, {flagged} not settled with a pre-run warning that names the"
        f" infeasibility, {failed} failed (not settled and not explained); {diverged} diverged.**"
        f" {len(refused)} URDFs are refused, with the reasons below. The whole table took {seconds / 60:.1f} min.",
        "",
        "| robot | nq | nv | base params | status | final ‖p‖ [rad] | RMS ‖p‖ [rad] | max saturated fraction |"
        " feasibility | Γ | K [N·m·s/rad] | w̄ [N·m] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in ran:
        lines.append(
            f"| {r['label']} | {r['nq']} | {r['nv']} | {r['params']} | {r['status']} | {r['final']:.2e} |"
            f" {r['rms']:.2e} | {r['saturated']:.2f} | {_feasibility(r)} | {r['Gamma']:.3g} |"
            f" {r['K_range'][0]:.2g} … {r['K_range'][1]:.2g} | {r['disturbance']:.2g} |"
        )
    lines += ["", "## Refused", "", "| URDF | reason |", "|---|---|"]
    for r in refused:
        reason = r.get("refused") or r.get("error", "")
        lines.append(f"| {r['label']} | {reason.replace('|', '/')} |")
    lines += [
        "",
        "A URDF without effort limits runs once you give `plant.torque_limit` (the double pendulums,",
        "for instance: `tests/models/test_zoo.py` runs one with ū = 5 N·m).",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the zoo and write docs/robots.md (or print the rows of ``--only``)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--only", nargs="*", help="robot labels or names to run (prints, writes nothing)")
    args = parser.parse_args(argv)
    chains = Path(tempfile.mkdtemp(prefix="elbowsat-zoo-"))
    robots = _urdfs(chains)
    if args.only:
        robots = [r for r in robots if _label(r) in args.only or Path(r).stem in args.only or r in args.only]
    tic = time.perf_counter()
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=args.workers, mp_context=context) as pool:
        rows = list(pool.map(_run, robots))
    seconds = time.perf_counter() - tic
    for r in rows:
        outcome = r.get("status", "refused" if "refused" in r else "error")
        final = r.get("final", math.nan)
        print(f"{r['label']:50s} {outcome:12s} {final:.2e}", flush=True)
    if not args.only:
        PAGE.write_text(_page(rows, seconds), encoding="utf-8")
        print(f"wrote {PAGE}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
