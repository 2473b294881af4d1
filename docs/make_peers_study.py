"""Regenerate docs/peers-study.md: ``proposed`` against the peers a practitioner would pick, under binding bounds.

Run from the repository root (no install needed; the repository is put on ``sys.path``):

    python docs/make_peers_study.py

It needs a Crocoddyl that matches the installed Pinocchio (``elbowsat[mpc]``). With two worker
processes it runs, with every controller's defaults:

1. the binding elbow family: ``planar_elbow_binding`` with t_d in {0.4, 0.5, 0.6, 0.7} s and
   Ψ = ψ I, ψ in {0.8, 1.3}, for ``proposed``, ``pid-antiwindup``, ``mpc``, the ``oracle`` and the
   offline optimum ``optimal``;
2. the shipped binding moves of UR5 and Panda (``ur5_binding``, ``panda_binding``) and the elbow's
   (``planar_elbow_binding``), for the same controllers and ``mpc-oracle``.

It rewrites the part of ``docs/peers-study.md`` between the ``peers:begin`` and ``peers:end``
markers; the discussion outside them is written by hand. Every run uses the scenario's seed.
Compute is reported in ms per control sample (the controller's own ``update``, plant excluded) and
as a multiple of one ``pinocchio.rnea`` call on the same robot in the same process.
"""

from __future__ import annotations

import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
if str(ROOT) not in sys.path:  # run from a checkout without installing the package
    sys.path.insert(0, str(ROOT))

from elbowsat.sim import Scenario, load_scenario, versions  # noqa: E402

BEGIN, END = "<!-- peers:begin -->", "<!-- peers:end -->"
PAGE = DOCS / "peers-study.md"
WORKERS = 2
FAMILY_TDS = (0.4, 0.5, 0.6, 0.7)
FAMILY_PSIS = (0.8, 1.3)
BUILDABLE = ("proposed", "pid-antiwindup", "mpc")
FAMILY = (*BUILDABLE, "oracle", "optimal")
ARMS = ("planar_elbow_binding", "ur5_binding", "panda_binding")
ARM_CONTROLLERS = (*BUILDABLE, "oracle", "mpc-oracle", "optimal")


class _Timed:
    """Wraps a controller's ``update`` to add up its time, and that of one ``pinocchio.rnea`` after each.

    Timing both in the same instants makes their ratio robust to the machine's load, which changes
    during a run; the plant's step is not counted.
    """

    def __init__(self, controller: Any, model: pin.Model) -> None:
        self.seconds, self.rnea_seconds, self.calls = 0.0, 0.0, 0
        inner = controller.update
        data = model.createData()
        q, zero = pin.neutral(model), np.zeros(model.nv)

        def update(*args: Any) -> Any:
            tic = time.perf_counter()
            out = inner(*args)
            toc = time.perf_counter()
            pin.rnea(model, data, q, zero, zero)
            self.rnea_seconds += time.perf_counter() - toc
            self.seconds += toc - tic
            self.calls += 1
            return out

        controller.update = update


def _stack() -> str:
    """The versions of elbowsat, Pinocchio and NumPy, and of the solver stack the page was made with."""
    from importlib import metadata

    found = dict(versions())
    for name in ("crocoddyl", "numba"):
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = "absent"
    return ", ".join(f"{name} {version}" for name, version in found.items())


def _job(data: dict[str, Any], name: str) -> dict[str, Any]:
    scenario = Scenario.from_dict(data, controller=name)
    setup = scenario.build()
    timer = _Timed(setup.controller, setup.robot.model)
    result = scenario.run(setup=setup)
    row = result.metrics()
    row["ms_per_sample"] = 1e3 * timer.seconds / max(timer.calls, 1)
    row["rnea_ratio"] = timer.seconds / max(timer.rnea_seconds, 1e-12)
    return row


def _family_scenario(td: float, psi: float) -> dict[str, Any]:
    data = load_scenario("planar_elbow_binding").to_dict()
    data["trajectory"]["td"] = td
    data["plant"]["input_scaling"] = psi
    return data


def _f(value: float) -> str:
    return f"{value:.3g}"


def _cell(row: dict[str, Any], bound: float | None) -> str:
    if row.get("diverged"):
        return "diverged"
    rms = row["rms_tracking_error"]
    return f"{_f(rms)} ({rms / bound:.1f}×)" if bound else _f(rms)


def main() -> None:
    """Run the jobs and rewrite the generated part of docs/peers-study.md."""
    from elbowsat.controllers.ocp import import_crocoddyl

    import_crocoddyl()  # fail in one line before starting the pool
    jobs: dict[tuple[Any, ...], Any] = {}
    tic = time.perf_counter()
    with ProcessPoolExecutor(max_workers=WORKERS) as pool:
        for scenario in ARMS:  # the long optimal solves first
            for name in ("optimal", *[n for n in ARM_CONTROLLERS if n != "optimal"]):
                jobs[("arm", scenario, name)] = pool.submit(_job, load_scenario(scenario).to_dict(), name)
        for td in FAMILY_TDS:
            for psi in FAMILY_PSIS:
                if (td, psi) == (0.5, 1.3):  # planar_elbow_binding itself, run above
                    continue
                for name in ("optimal", *[n for n in FAMILY if n != "optimal"]):
                    jobs[("family", td, psi, name)] = pool.submit(_job, _family_scenario(td, psi), name)
        rows = {key: future.result() for key, future in jobs.items()}
    for name in FAMILY:
        rows[("family", 0.5, 1.3, name)] = rows[("arm", "planar_elbow_binding", name)]
    wall = time.perf_counter() - tic

    lines = [BEGIN, "", f"Generated by `python docs/make_peers_study.py` in {wall / 60:.1f} min with {_stack()}.", ""]
    lines += [
        "### The binding elbow family",
        "",
        "`planar_elbow_binding` with t_d and Ψ = ψ I varied (ū = (13, 4) N·m, 8 s). RMS ‖p‖ in rad, and in",
        "brackets as a multiple of the optimum's. **Bold**: the best of the controllers one can build.",
        "",
        "| t_d [s] | ψ | " + " | ".join(FAMILY) + " | best buildable |",
        "|---:|---:|" + "---:|" * len(FAMILY) + "---|",
    ]
    wins: dict[str, int] = dict.fromkeys(BUILDABLE, 0)
    for td in FAMILY_TDS:
        for psi in FAMILY_PSIS:
            cells = {name: rows[("family", td, psi, name)] for name in FAMILY}
            bound = cells["optimal"]["rms_tracking_error"] if not cells["optimal"]["diverged"] else None
            done = [n for n in BUILDABLE if not cells[n]["diverged"]]
            best = min(done, key=lambda n: cells[n]["rms_tracking_error"]) if done else None
            if best:
                wins[best] += 1
            shown = [f"**{_cell(cells[n], bound)}**" if n == best else _cell(cells[n], bound) for n in FAMILY]
            lines.append(f"| {td} | {psi} | " + " | ".join(shown) + f" | {best} |")
    lines += ["", "Wins among the controllers one can build: " + ", ".join(f"{n} {w}" for n, w in wins.items()), ""]
    lines += [
        "### The shipped binding moves",
        "",
        "RMS ‖p‖ in rad (× the optimum's); final ‖p‖ in rad; samples with a violation of the bound.",
        "",
    ]
    for scenario in ARMS:
        lines += [
            f"`{scenario}`:",
            "",
            "| controller | RMS [rad] | × optimum | final ‖p‖ [rad] | violations | status |",
            "|---|---:|---:|---:|---:|---|",
        ]
        cells = {name: rows[("arm", scenario, name)] for name in ARM_CONTROLLERS}
        bound = cells["optimal"]["rms_tracking_error"]
        for name in ARM_CONTROLLERS:
            row = cells[name]
            label = f"{name} (reference)" if name in ("oracle", "mpc-oracle", "optimal") else name
            rms = row["rms_tracking_error"]
            lines.append(
                f"| {label} | {_f(rms)} | {rms / bound:.2f} |"
                f" {_f(row['final_tracking_error'])} | {row['limit_violations']} | {row['status']} |"
            )
        mpc_oracle, oracle = cells["mpc-oracle"]["rms_tracking_error"], cells["oracle"]["rms_tracking_error"]
        lowest = min(cells[n]["rms_tracking_error"] for n in ARM_CONTROLLERS if n != "optimal")
        lines += [
            "",
            f"- mpc-oracle / oracle = {mpc_oracle / oracle:.2f};"
            f" optimum ≤ every controller: {'yes' if bound <= lowest else 'no'}.",
            "",
        ]
    lines += [
        "### The price: compute per sample",
        "",
        "The controller's own `update` per 1 ms sample, averaged over the run (plant excluded), and as a",
        "multiple of one `pinocchio.rnea` call on the same robot timed after each `update` in the same",
        "process (the ratio is robust to the machine's load; the milliseconds are not). For the MPC:",
        "solves at 100 Hz, the mean and worst ms per solve, the mean solver iterations, the failed solves.",
        "",
        "| scenario | controller | ms / sample | × rnea | ms / solve (mean, max) | iterations / solve | failed |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for scenario in ARMS:
        for name in ARM_CONTROLLERS:
            row = rows[("arm", scenario, name)]
            stats = row.get("controller_statistics") or {}
            ratio = row["rnea_ratio"]
            if "ms_per_solve" in stats:
                solve = f"{stats['ms_per_solve']:.2f}, {stats['max_ms_per_solve']:.1f}"
                extra = f"{stats['iterations_per_solve']:.2f} | {stats['failed_solves']}"
            elif "solve_s" in stats:
                solve = f"one solve of {stats['solve_s']:.1f} s ({stats['knots']} knots)"
                extra = f"{stats['iterations']} | {stats['failed_solves']}"
            else:
                solve, extra = "–", "– | –"
            lines.append(f"| `{scenario}` | {name} | {row['ms_per_sample']:.3f} | {ratio:.0f} | {solve} | {extra} |")
    lines += ["", END]
    text = PAGE.read_text(encoding="utf-8") if PAGE.exists() else f"# Peers study\n\n{BEGIN}\n{END}\n"
    head, _, rest = text.partition(BEGIN)
    _, _, tail = rest.partition(END)
    PAGE.write_text(head + "\n".join(lines) + tail, encoding="utf-8")
    print(f"wrote {PAGE} in {wall / 60:.1f} min")


if __name__ == "__main__":
    main()
