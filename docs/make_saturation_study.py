"""Regenerate the numerical saturation study: docs/saturation-study.md and docs/figures/study/.

Run from the repository root (no install needed; the repository is put on ``sys.path``):

    python docs/make_saturation_study.py          # --fresh: recompute every run instead of resuming

It simulates the planar elbow of the paper's Section 4 under bounds that bind, and UR5 and Panda,
and measures:

1. where ``literal`` (the printed law, Φ from the previous sample, η̈ by backward difference)
   diverges, with the loop gain of its sampled map Φ_k → Φ_{k+1} measured along the run and
   compared with the prediction b ζ̂ ‖D0⁻¹Ψ0‖ (1 + ‖η‖/Δt); and that ``proposed`` does not;
2. ``proposed`` over a grid of t_d, ū, Ψ and the control period, against ``slotine-li``,
   ``sadegh-horowitz`` and the ``oracle`` (a reference);
3. r, η and z = r − η while the bounds bind and after, and θ̂ of ``proposed`` against ``slotine-li``;
4. Lemma 1's bound as it holds for every K ≻ 0 (ERRATA 14), ‖η(t)‖ ≤ α sup‖δ‖, along every binding
   run of ``proposed``;
5. the recovery after the bounds release (ṗ = −Λp + r) and the comparison again with Λ = 5 I;
6. UR5 and Panda: the shipped binding scenarios with t_d, the bounds and the payload varied;
7. a wider elbow set (three final configurations) at Λ = I and 5 I, and the RMS of ``proposed``
   against Λ.

The runs go through the sweep engine (:mod:`elbowsat.sweep`): one sweep per part where the
controllers differ (:mod:`studies.saturation.parts`), all on one pool of two worker processes;
each sweep's ``analysis`` (:mod:`studies.saturation.measure`) measures its runs in the workers,
and the runs drawn in the figures are kept (``keep_runs``). The sweeps' folders are
``build/studies/saturation/`` (not committed); a rerun resumes them. The figures go into
``docs/figures/study/`` and the generated part of ``docs/saturation-study.md`` (between the
``study:begin`` and ``study:end`` markers) is rewritten; the hand-written text outside the markers
is kept. Every run uses a fixed seed, so the output is reproducible.
"""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path
from typing import Any

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
for _path in (ROOT, DOCS):  # run from a checkout without installing the package; the studies package
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

from studies.saturation.config import BASE_DT, BEGIN, END, FIGURES, LITERAL_SHOWN, PAGE, SHOWN, WORKERS  # noqa: E402
from studies.saturation.figures import (  # noqa: E402
    figure_eta,
    figure_grid,
    figure_lemma,
    figure_literal,
    figure_recovery,
    figure_theta,
)
from studies.saturation.parts import parts, records  # noqa: E402
from studies.saturation.report_arms import section_arms, section_wide  # noqa: E402
from studies.saturation.report_loop import section_eta, section_grid, section_literal  # noqa: E402
from studies.saturation.report_recovery import section_lemma, section_recovery  # noqa: E402

from elbowsat.sim import versions  # noqa: E402
from elbowsat.sweep import ProcessPoolBackend, run_sweep  # noqa: E402

#: The sweeps' folders (not committed); a rerun resumes them, ``--fresh`` starts again.
BUILD = ROOT / "build" / "studies" / "saturation"


def run_all() -> tuple[list[dict[str, Any]], int]:
    """Run (or resume) every part's sweep on one pool of :data:`WORKERS` processes.

    Returns:
        All the records, and how many of the runs were reused from an earlier run of the study.
    """
    results: list[dict[str, Any]] = []
    reused = 0
    with ProcessPoolBackend(WORKERS) as backend:
        for part in parts():
            folder = BUILD / part.name
            keep = part.keep if part.keep is not None else False
            done = run_sweep(part.sweep, folder, backend=backend, keep_runs=keep, figures=False).summary
            print(f"{folder.relative_to(ROOT)}: {done['jobs']} jobs, {done['reused']} reused", flush=True)
            results += records(part, folder)
            reused += done["reused"]
    return results, reused


def main() -> None:
    """Run the study, write the figures and rewrite the generated part of docs/saturation-study.md."""
    tic = time.perf_counter()
    if "--fresh" in sys.argv[1:]:
        shutil.rmtree(BUILD, ignore_errors=True)
    results, reused = run_all()
    grid = {
        (r["td"], r["scale"], r["psi"], r["dt"], r["controller"], r["Lambda"]): r
        for r in results
        if r["part"] == "grid"
    }
    literal = {r["td"]: r for r in results if r["part"] == "literal" and r["controller"] == "literal"}
    proposed = {r["td"]: r for r in results if r["part"] == "literal" and r["controller"] == "proposed"}
    shown = proposed[LITERAL_SHOWN]
    FIGURES.mkdir(parents=True, exist_ok=True)
    fig_literal = figure_literal(literal[LITERAL_SHOWN], shown)
    fig_grid = figure_grid(grid)
    main_run = grid[(*SHOWN, BASE_DT, "proposed", None)]
    fig_eta = figure_eta(main_run)
    fig_theta = figure_theta(main_run, grid[(*SHOWN, BASE_DT, "slotine-li", None)])
    fig_lemma = figure_lemma(main_run)
    fig_recovery = figure_recovery(grid)
    wall = time.perf_counter() - tic
    lines = [
        BEGIN,
        "",
        f"Generated by `python docs/make_saturation_study.py` ({len(results)} runs in {len(parts())} sweeps of the"
        f" sweep engine, {len(results) - reused} computed and {reused} reused, {WORKERS} workers, {wall:.0f} s)"
        f" with {versions()}.",
        "",
    ]
    lines += section_literal(literal, proposed, fig_literal)
    grid_lines, stats = section_grid(grid, fig_grid)
    lines += grid_lines
    lines += section_eta(grid, (fig_eta, fig_theta))
    lines += section_lemma(grid, proposed, fig_lemma)
    lines += section_recovery(grid, stats, fig_recovery)
    arms = {
        (r["scenario"], r["td"], r["bound"], r["payload"], r["controller"]): r for r in results if r["part"] == "arms"
    }
    lines += section_arms(arms)
    wide = {
        (r["td"], r["scale"], r["psi"], r["qf"], r["controller"], r["Lambda"]): r
        for r in results
        if r["part"] == "wide"
    }
    lines += section_wide(wide)
    lines.append(END)
    text = PAGE.read_text(encoding="utf-8") if PAGE.exists() else f"# Saturation study\n\n{BEGIN}\n{END}\n"
    head, _, rest = text.partition(BEGIN)
    _, _, tail = rest.partition(END)
    PAGE.write_text(head + "\n".join(lines) + tail, encoding="utf-8")
    print(f"wrote {PAGE} and {len(list(FIGURES.glob('*.png')))} figures in {wall:.0f} s")


if __name__ == "__main__":
    main()
