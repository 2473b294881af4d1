"""Regenerate the realism study: docs/realism.md and docs/figures/realism/.

Run from the repository root (no install needed; the repository is put on ``sys.path``; MuJoCo must
be installed, ``pip install 'elbowsat[mujoco]'``):

    python docs/make_realism.py            # --fresh: recompute every run instead of resuming

Every controller (and ``proposed`` without its robust term, an ablation) runs on the binding
scenarios of the elbow, UR5 and Panda, shortened to :data:`DURATIONS`, under one unmodelled effect
at a time — friction, sensing, delay — then all of them together on both engines. The runs go
through the sweep engine (:mod:`elbowsat.sweep`): one sweep per robot with the conditions as its
``[cases]``, and one per robot for the ablation (:mod:`studies.realism`), on one pool of two worker
processes; the sweeps' folders are ``build/studies/realism/`` (not committed), which a rerun
resumes. Every run uses the scenario's fixed seed, so the tables are reproducible to the last
digit (the timing section is not).

The generated part of ``docs/realism.md`` (between the ``realism:begin`` and ``realism:end``
markers) is rewritten; the hand-written text outside the markers is kept. The timing is the only
part that is not reproducible; ``python docs/make_realism.py --timing`` re-measures it alone
(a minute) and rewrites its section.
"""

from __future__ import annotations

import copy
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
for _path in (ROOT, DOCS):  # run from a checkout without installing the package; the studies package
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

from studies.realism import CONDITIONS, CONTROLLERS, DURATIONS, ROBOTS, sweep  # noqa: E402

from elbowsat.sim import Scenario, load_scenario, versions  # noqa: E402
from elbowsat.sweep import ProcessPoolBackend, load_analysis, load_table, run_sweep  # noqa: E402

BEGIN, END = "<!-- realism:begin -->", "<!-- realism:end -->"
TIMING_BEGIN, TIMING_END = "<!-- timing:begin -->", "<!-- timing:end -->"
PAGE = DOCS / "realism.md"
FIGURES = DOCS / "figures" / "realism"
BUILD = ROOT / "build" / "studies" / "realism"
WORKERS = 2
DPI = 90


def run_all(backend: ProcessPoolBackend) -> tuple[list[dict[str, Any]], int]:
    """Run (or resume) the six sweeps.

    Returns:
        One record per (robot, condition, controller), and how many runs were reused from an
        earlier run of the study.
    """
    rows, reused = [], 0
    for robot in ROBOTS:
        for no_robust in (False, True):
            folder = BUILD / f"{robot}{'-no-robust' if no_robust else ''}"
            result = run_sweep(sweep(robot, no_robust), folder, backend=backend, figures=False)
            print(f"{folder.relative_to(ROOT)}: {result.summary['done']} done, {result.summary['reused']} reused")
            reused += result.summary["reused"]
            analysis = load_analysis(folder)
            for row in load_table(folder):
                rows.append(
                    {
                        "robot": robot,
                        "condition": row["case"],
                        "controller": "proposed/no-robust" if no_robust else row["controller"],
                        "rms": row["rms_tracking_error"],
                        "final": row["final_tracking_error"],
                        "status": row["status"],
                        "saturated": float(np.max(row["saturated_fraction"])) if row["saturated_fraction"] else 0.0,
                        **analysis[row["job_id"]],
                    }
                )
    return rows, reused


def timing(repeats: int = 1000, blocks: int = 9, runs: int = 3) -> dict[str, float]:
    """Real-time factors of both engines on Panda, and the plant step against one regressor call.

    The closed loops run ``runs`` times each, alternating engines, and the best real-time factor of
    each is kept. The plant steps, MuJoCo's bare ``mj_step`` and ``mj_forward`` and the regressor
    are timed in interleaved blocks of ``repeats`` calls, and the fastest block of each is kept (the
    machine is shared: the minimum is the least disturbed).
    """
    import mujoco
    import pinocchio as pin

    base = load_scenario("panda").to_dict()
    base["duration"] = 1.0
    setups, rtf = {}, {}
    for engine in ("pinocchio", "mujoco"):
        data = copy.deepcopy(base)
        data["plant"]["engine"] = engine
        scenario = Scenario.from_dict(data)
        setups[engine] = (scenario, scenario.build())
        rtf[engine] = 0.0
    for _ in range(runs):
        for engine, (scenario, setup) in setups.items():
            result = scenario.run(setup=setup)
            rtf[engine] = max(rtf[engine], float(result.info.real_time_factor))
    setup = setups["mujoco"][1]
    model = setup.robot.model
    reg = model.createData()
    q, v = setup.trajectory.q0, np.zeros(model.nv)
    mj = setup.plant
    m, d = mj.mj_model, mj.mj_data  # type: ignore[attr-defined]
    m.opt.timestep = 0.001

    def bare(function: Any) -> Any:
        def call() -> None:
            d.qpos[:], d.qvel[:] = q, v
            function(m, d)

        return call

    calls = {
        "pinocchio": lambda: setups["pinocchio"][1].plant.step(q, v, v, 0.001),
        "mujoco": lambda: mj.step(q, v, v, 0.001),
        "mj_step": bare(mujoco.mj_step),
        "mj_forward": bare(mujoco.mj_forward),
        "regressor": lambda: pin.computeJointTorqueRegressor(model, reg, q, v, v),
    }
    times: dict[str, list[float]] = {name: [] for name in calls}
    for _ in range(blocks):
        for name, call in calls.items():
            tic = time.perf_counter()
            for _ in range(repeats):
                call()
            times[name].append((time.perf_counter() - tic) / repeats * 1e6)
    out = {f"rtf_{engine}": value for engine, value in rtf.items()}
    out.update({f"{name}_us": min(values) for name, values in times.items()})
    return out


def timing_lines(perf: dict[str, float]) -> list[str]:
    """The timing section of the page, between its own markers."""
    r = perf["regressor_us"]
    return [
        TIMING_BEGIN,
        "### Timing (Panda, `panda.toml`, `proposed`, 1 s, measured in the same process)",
        "",
        f"Best of 3 closed loops per engine; fastest of 9 blocks of 1000 calls for the rest. One"
        f" `pinocchio.computeJointTorqueRegressor` call took {r:.1f} µs. Regenerate this section"
        " alone with `python docs/make_realism.py --timing`.",
        "",
        "| quantity | Pinocchio | MuJoCo |",
        "|---|---:|---:|",
        f"| real-time factor of the closed loop | {perf['rtf_pinocchio']:.2f} | {perf['rtf_mujoco']:.2f} |",
        f"| plant step [µs] | {perf['pinocchio_us']:.1f} | {perf['mujoco_us']:.1f} |",
        f"| plant step / one regressor call | {perf['pinocchio_us'] / r:.2f}× | {perf['mujoco_us'] / r:.2f}× |",
        f"| bare `mj_step` (RK4) / one regressor call | – | {perf['mj_step_us'] / r:.2f}× |",
        f"| one `mj_forward` / one regressor call | – | {perf['mj_forward_us'] / r:.2f}× |",
        TIMING_END,
    ]


def figure(rows: list[dict[str, Any]]) -> list[str]:
    """RMS tracking error per condition, one panel per robot; returns the figure's file names."""
    from matplotlib.figure import Figure

    FIGURES.mkdir(parents=True, exist_ok=True)
    conditions = list(CONDITIONS)
    fig = Figure(figsize=(11, 9), dpi=DPI)
    axes = fig.subplots(len(ROBOTS), 1, sharex=True)
    for ax, robot in zip(axes, ROBOTS, strict=True):
        for controller in CONTROLLERS:
            by = {(r["condition"], r["controller"]): r["rms"] for r in rows if r["robot"] == robot}
            values = [by[(c, controller)] for c in conditions]
            ax.semilogy(range(len(conditions)), values, marker="o", label=controller)
        ax.set_title(robot)
        ax.set_ylabel("RMS ‖p‖ [rad]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7, ncol=4)
    axes[-1].set_xticks(range(len(conditions)), conditions, rotation=30, ha="right", fontsize=8)
    fig.tight_layout()
    name = "rms_by_condition.png"
    fig.savefig(FIGURES / name)
    return [name]


def _cell(row: dict[str, Any]) -> str:
    mark = {"settled": "", "not_settled": " ◦", "diverged": " ✗", "interrupted": " ?"}[row["status"]]
    return f"{1e3 * row['rms']:.1f} / {1e3 * row['final']:.1f}{mark}"


def tables(rows: list[dict[str, Any]]) -> list[str]:
    """Markdown: one table per robot (RMS in mrad, status mark), then the derived findings."""
    lines: list[str] = []
    by = {(r["robot"], r["condition"], r["controller"]): r for r in rows}
    for robot in ROBOTS:
        lines += [
            f"### {robot} ({ROBOTS[robot]}, {DURATIONS[robot]:g} s)",
            "",
            "RMS / final tracking error ‖p‖ in mrad; ◦ not settled (final ‖p‖ > 10 mrad), ✗ diverged.",
            "",
            "| condition | " + " | ".join(CONTROLLERS) + " |",
            "|---|" + "---:|" * len(CONTROLLERS),
        ]
        for condition in CONDITIONS:
            cells = [_cell(by[(robot, condition, c)]) for c in CONTROLLERS]
            lines.append(f"| {condition} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["### Findings, derived from the tables", ""]
    real = [c for c in CONTROLLERS if c not in ("oracle", "proposed/no-robust")]
    wins, total, lost = 0, 0, []
    for robot in ROBOTS:
        for condition in CONDITIONS:
            best = min(real, key=lambda c: by[(robot, condition, c)]["rms"])
            total += 1
            if best == "proposed":
                wins += 1
            else:
                ratio = by[(robot, condition, "proposed")]["rms"] / by[(robot, condition, best)]["rms"]
                lost.append(f"{robot} / {condition}: `{best}` ({ratio:.2f}× lower RMS than `proposed`)")
    lines.append(
        f"- `proposed` has the lowest RMS among the non-reference controllers in {wins} of {total}"
        " (robot, condition) cells."
    )
    if lost:
        lines.append("- Where a baseline wins: " + "; ".join(lost) + ".")
    for controller in CONTROLLERS:
        mine = [r for r in rows if r["controller"] == controller]
        diverged = [f"{r['robot']} / {r['condition']}" for r in mine if r["status"] == "diverged"]
        settled = sum(r["status"] == "settled" for r in mine)
        text = f"- `{controller}` settles in {settled} of {len(mine)} runs"
        text += "; diverges in " + "; ".join(diverged) + "." if diverged else "; never diverges."
        lines.append(text)
    for robot in ROBOTS:
        ideal = by[(robot, "ideal", "proposed")]["rms"]
        worst = max(CONDITIONS, key=lambda c: by[(robot, c, "proposed")]["rms"])
        lines.append(
            f"- {robot}: `proposed` degrades most under *{worst}*:"
            f" RMS {1e3 * by[(robot, worst, 'proposed')]['rms']:.1f} mrad against {1e3 * ideal:.1f} ideal."
        )
    diffs = [
        (abs(by[(r, c, "proposed")]["rms"] / by[(r, c, "proposed/no-robust")]["rms"] - 1), r, c)
        for r in ROBOTS
        for c in CONDITIONS
    ]
    largest = max(diffs)
    shares = [by[(r, c, "proposed")]["robust_share"] for r in ROBOTS for c in CONDITIONS]
    lines.append(
        f"- The robust term of (26)/(28): removing it changes `proposed`'s RMS by at most"
        f" {100 * largest[0]:.2f} % (at {largest[1]} / {largest[2]}); the mean of ζ̂Φ, an upper bound of"
        f" the term's norm, is at most {100 * max(shares):.3f} % of the mean ‖v‖."
    )
    engines = []
    for robot in ROBOTS:
        for a, b in (("friction 10 %", "friction 10 %, MuJoCo"), ("all (10 %, 17-bit, delay 1)", "all, MuJoCo")):
            ra, rb = by[(robot, a, "proposed")]["rms"], by[(robot, b, "proposed")]["rms"]
            engines.append(f"{robot} {a}: {100 * (rb / ra - 1):+.1f} %")
    lines.append("- MuJoCo against Pinocchio with friction on (`proposed`'s RMS): " + "; ".join(engines) + ".")
    enc = max(r["measure_error"] for r in rows if r["condition"] == "12-bit encoder")
    lines.append(f"- Largest |q̃ − q| seen by a controller under the 12-bit encoder: {1e3 * enc:.2f} mrad.")
    lines.append("")
    return lines


def main() -> None:
    """Measure the timing, run the grid, write the page and the figure (``--timing``: the timing only)."""
    tic = time.perf_counter()
    perf = timing()
    if "--timing" in sys.argv[1:]:
        text = PAGE.read_text(encoding="utf-8")
        head, _, rest = text.partition(TIMING_BEGIN)
        _, _, tail = rest.partition(TIMING_END)
        PAGE.write_text(head + "\n".join(timing_lines(perf)) + tail, encoding="utf-8")
        print(f"wrote the timing of {PAGE} in {time.perf_counter() - tic:.0f} s")
        return
    if "--fresh" in sys.argv[1:]:
        shutil.rmtree(BUILD, ignore_errors=True)
    with ProcessPoolBackend(WORKERS) as backend:
        rows, reused = run_all(backend)
    names = figure(rows)
    elapsed = time.perf_counter() - tic
    lines = [
        BEGIN,
        "",
        f"Generated by `python docs/make_realism.py` in {elapsed:.0f} s ({len(rows)} runs in six sweeps of the"
        f" sweep engine, {len(rows) - reused} computed and {reused} reused, {WORKERS} workers);"
        f" versions {versions()}.",
        "",
        *tables(rows),
        "### Figure",
        "",
        *[f"![RMS tracking error per condition](figures/realism/{n})" for n in names],
        "",
        *timing_lines(perf),
        "",
        END,
    ]
    text = PAGE.read_text(encoding="utf-8") if PAGE.is_file() else f"# Realism study\n\n{BEGIN}\n{END}\n"
    head, _, rest = text.partition(BEGIN)
    _, _, tail = rest.partition(END)
    PAGE.write_text(head + "\n".join(lines) + tail, encoding="utf-8")
    print(f"wrote {PAGE} in {elapsed:.0f} s")


if __name__ == "__main__":
    main()
