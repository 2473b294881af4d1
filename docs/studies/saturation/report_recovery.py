"""Parts 4–5 of the saturation study's page: Lemma 1 along the runs, and the recovery after the release."""

from __future__ import annotations

from typing import Any

import numpy as np

from studies.saturation.config import BASE_DT, BASELINES, FAST_LAMBDA, GRID_DURATION, P_EARLY, P_LATE, SHOWN
from studies.saturation.report import best_baseline, cell_text, fmt, geomean, grid_cells, grid_rms, spread


def section_lemma(grid: dict[tuple, dict], proposed: dict[float, dict], figure: str) -> list[str]:
    """Part 4: Lemma 1's bound along the binding runs."""
    runs = [
        r
        for r in grid.values()
        if r["controller"] == "proposed" and "proposed" in r and r["metrics"]["saturated_time_s"] > 0
    ]
    runs += [r for r in proposed.values() if "proposed" in r and r["metrics"]["saturated_time_s"] > 0]
    ratios = [r["proposed"]["lemma_ratio"] for r in runs]
    every = [r for r in [*grid.values(), *proposed.values()] if r["controller"] == "proposed"]
    worst = max(runs, key=lambda r: r["proposed"]["lemma_ratio"])
    shown = grid[(*SHOWN, BASE_DT, "proposed", None)]["proposed"]
    d_m = min(r["proposed"]["d_m"] for r in runs)
    d_M = max(r["proposed"]["d_M"] for r in runs)
    lines = ["### 4. Lemma 1's bound (ERRATA 14) along the runs", ""]
    lines += [
        "α = lemma1_gain(d_m, d_M, K, Ψ0) = √(d_M/d_m) λmax(Ψ0)/λmin(K), Lemma 1 as it holds for every K ≻ 0"
        " (ERRATA 14), with d_m, d_M the extreme eigenvalues of D0(q) "
        "(`controller.model_reference.mass_matrix(q)`) over the q each run visits; the ratio is max over samples "
        "k of ‖η_k‖ / (α max_(j<k) ‖δ_j‖) (η_k is built from δ_0 … δ_(k−1)). Per-run values are in the last two "
        "columns of the grid table above.",
        "",
        "| quantity | value |",
        "|---|---:|",
        f"| runs of `proposed` in the study (grid with Λ = I and Λ = {FAST_LAMBDA:g} I, and part 1), and how many "
        f"diverged | {len(every)}, {sum(r['metrics']['diverged'] for r in every)} |",
        f"| binding runs of `proposed` checked (grid with Λ = I, Λ = {FAST_LAMBDA:g} I, and part 1) | {len(runs)} |",
        f"| runs with ratio > 1 | {sum(r > 1.0 for r in ratios)} |",
        f"| largest ratio | {max(ratios):.3f} |",
        f"| smallest ratio | {min(ratios):.3f} |",
        f"| run with the largest ratio (t_d, ū scale, ψ, Δt [ms], Λ) | {worst['td']:g}, {worst.get('scale', 1.0):g}, "
        f"{worst.get('psi', 1.3):g}, {worst['values_dt'] * 1e3:g}, {worst.get('Lambda') or 1:g} |",
        f"| d_m, d_M over all these runs [kg·m²] | {d_m:.4f}, {d_M:.4f} |",
        f"| α of the run shown (d_m = {shown['d_m']:.4f}, d_M = {shown['d_M']:.4f}) | {shown['alpha']:.3f} |",
        f"| its ratio, and when it is reached [s] | {shown['lemma_ratio']:.3f} at {shown['lemma_ratio_at']:.3f} |",
        "",
        f"![Lemma 1 along the run]({figure})",
        "",
    ]
    return lines


def section_recovery(grid: dict[tuple, dict], stats: dict[str, Any], figure: str) -> list[str]:
    """Part 5: the recovery after the release, ṗ = −Λp + r, and the comparison again with Λ = 5 I."""
    lam = FAST_LAMBDA
    lines = ["### 5. The recovery after the bounds release, and Λ = 5 I", ""]
    lines += [
        f"Rates of ‖p‖ fitted after the last saturated sample, early [{P_EARLY[0]:g}, {P_EARLY[1]:g}] s and late "
        f"[{P_LATE[0]:g}, {P_LATE[1]:g}] s after it, with the median of ‖r‖/(Λ‖p‖) over the same windows "
        "(ṗ = −Λp + r decays like e^(−Λt) when this is small), and the share of Σ‖p‖² (the RMS²) accumulated "
        "after the release. Δt = 1 ms; the oracle has no Λ.",
        "",
        "| t_d [s] | ū scale | ψ | controller | Λ | release [s] | ‖p‖ at release [rad] | rate early [1/s] "
        "| rate late [1/s] | ‖r‖/(Λ‖p‖) early / late | share of RMS² after release | RMS ‖p‖ [rad] |",
        "|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    rates: dict[Any, list[float]] = {None: [], lam: []}
    shares: list[float] = []
    for cell in grid_cells():
        for name, Lambda in (("proposed", None), ("proposed", lam), ("oracle", None)):
            run = grid[(*cell, BASE_DT, name, Lambda)]
            s, m = run["summary"], run["metrics"]
            if "release_s" not in s:
                continue
            if name == "proposed":
                rates[Lambda].append(s.get("p_rate_early", float("nan")))
                if Lambda is None:
                    shares.append(s["p_share_after_release"])
            held = (
                f"{fmt(s.get('r_over_Lambda_p_early'), '.2f')} / {fmt(s.get('r_over_Lambda_p_late'), '.2f')}"
                if name != "oracle"
                else "–"
            )
            lines.append(
                f"| {cell[0]:g} | {cell[1]:g} | {cell[2]:g} | {name} "
                f"| {'–' if name == 'oracle' else fmt(Lambda or 1.0)} "
                f"| {s['release_s']:.3f} | {s['p_at_release']:.3g} | {fmt(s.get('p_rate_early'), '.2f')} "
                f"| {fmt(s.get('p_rate_late'), '.2f')} | {held} | {s['p_share_after_release']:.2f} "
                f"| {m['rms_tracking_error']:.3g} |"
            )
    lines += [
        "",
        f"The comparison again with Λ = {lam:g} I given to `proposed`, `slotine-li` and `sadegh-horowitz` (not to "
        "the oracle). RMS ‖p‖ [rad] at Λ = I → Λ = 5 I; ratio (Λ = 5 I) is against the better baseline at "
        "Λ = 5 I, and the last column against the better of the four baseline runs (either baseline, either Λ):",
        "",
        "| t_d [s] | ū scale | ψ | proposed | slotine-li | sadegh-horowitz | ratio, Λ = I | ratio, Λ = 5 I "
        "| proposed (Λ = 5 I) / best baseline at any Λ |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    fast, fair, gains = [], [], []
    for cell in grid_cells():
        ratio = grid_rms(grid, cell, "proposed") / best_baseline(grid, cell, None)[1]
        best_fast = best_baseline(grid, cell, lam)[1]
        best_any = min(best_baseline(grid, cell, None)[1], best_fast)
        ratio_fast = grid_rms(grid, cell, "proposed", lam) / best_fast
        ratio_fair = grid_rms(grid, cell, "proposed", lam) / best_any
        fast.append((ratio_fast, cell))
        fair.append((ratio_fair, cell))
        gains.append(grid_rms(grid, cell, "proposed", lam) / grid_rms(grid, cell, "proposed"))
        moves = [
            f"{fmt(grid_rms(grid, cell, n))} → {fmt(grid_rms(grid, cell, n, lam))}" for n in ("proposed", *BASELINES)
        ]
        lines.append(
            f"| {cell[0]:g} | {cell[1]:g} | {cell[2]:g} | {' | '.join(moves)} | {ratio:.2f} "
            f"| {ratio_fast:.2f} | {ratio_fair:.2f} |"
        )
    g, w, _ = stats["ratio"]
    gf, wf, wfc = spread(fast)
    ga, wa, wac = spread(fair)
    worse = {n: sum(grid_rms(grid, c, n, lam) > grid_rms(grid, c, n) for c in grid_cells()) for n in BASELINES}

    def stuck(name: str, Lambda: float | None) -> int:  # runs still at a bound in their last second
        return sum(
            grid[(*c, BASE_DT, name, Lambda)]["summary"].get("release_s", 0.0) > GRID_DURATION - 1.0
            for c in grid_cells()
        )

    lines += [
        "",
        f"- Early decay rate of ‖p‖ after the release for `proposed`: {np.nanmin(rates[None]):.2f}–"
        f"{np.nanmax(rates[None]):.2f} s⁻¹ with Λ = I, {np.nanmin(rates[lam]):.2f}–{np.nanmax(rates[lam]):.2f} s⁻¹ "
        f"with Λ = {lam:g} I. Share of RMS² after the release with Λ = I: {min(shares):.2f}–{max(shares):.2f} "
        f"(above one half in {sum(x > 0.5 for x in shares)} of {len(shares)} scenarios).",
        f"- RMS of `proposed` with Λ = {lam:g} I over Λ = I: geometric mean {geomean(gains):.2f}, "
        f"range {min(gains):.2f}–{max(gains):.2f}.",
        f"- Λ = {lam:g} I makes the RMS worse for `slotine-li` in {worse['slotine-li']} and for `sadegh-horowitz` in "
        f"{worse['sadegh-horowitz']} of the {len(grid_cells())} scenarios. Runs still saturated in their last second: "
        + ", ".join(
            f"`{n}` {stuck(n, None)} (Λ = I) and {stuck(n, lam)} (Λ = {lam:g} I)" for n in ("proposed", *BASELINES)
        )
        + ".",
        f"- Ratio of `proposed`: geometric mean {g:.2f} (worst {w:.2f}) with Λ = I; **{gf:.2f}** (worst {wf:.2f}, "
        f"{cell_text(wfc)}) with Λ = {lam:g} I for all three; **{ga:.2f}** (worst {wa:.2f}, {cell_text(wac)})"
        " against the best baseline run at either Λ.",
        "",
        f"![Recovery of ‖p‖ with Λ = I and Λ = 5 I]({figure})",
        "",
    ]
    return lines
