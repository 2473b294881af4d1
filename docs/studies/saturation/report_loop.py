"""Parts 1–3 of the saturation study's page: ``literal``'s divergence, the grid, r, η and z."""

from __future__ import annotations

import math
from typing import Any

from studies.saturation.config import (
    BASE_DT,
    BASELINES,
    ETA_WINDOW,
    GRID_DTS,
    GRID_DURATION,
    LITERAL_TDS,
    SHOWN,
    TARGET_EACH,
)
from studies.saturation.report import best_baseline, cell_text, fmt, grid_cells, grid_rms, in_ms, spread


def section_literal(literal: dict[float, dict], proposed: dict[float, dict], figure: str) -> list[str]:
    """Part 1: where ``literal`` diverges and why, and ``proposed`` on the same scenarios."""
    lines = ["### 1. Where `literal` diverges, and the measured loop gain", ""]
    lines += [
        "Elbow, the paper's Section 4 except t_d (ū = (13, 4) N·m, Ψ = 1.3 I, w̄ = 0.01 N·m, Δt = 1 ms, seed 0).",
        "",
        "| t_d [s] | first saturation [ms] | \\|J\\| ≥ 1 from [ms] | diverged at [ms] "
        "| samples saturation → divergence | J there | P there | J/P up to there "
        "| ‖D0⁻¹Ψ0‖₂ at first saturation | largest finite J |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    mismatch, worst_bound = 0.0, 0.0
    for td in LITERAL_TDS:
        run = literal[td]
        rows = run["literal"]["rows"]
        mismatch = max(mismatch, run["literal"]["replay_mismatch"])
        index = next((i for i, row in enumerate(rows) if abs(row["J"]) >= 1.0), None)
        cross = rows[index] if index is not None else None
        upto = rows[: index + 1] if index is not None else rows
        ratios = [row["J"] / row["P"] for row in upto if row["P"] > 0 and row["J"] > 0]
        first = run["summary"]["first_saturation_s"]
        t_div = run["metrics"]["diverged_at_s"]
        norm_A = next((row["norm_A"] for row in rows if row["t"] >= (first or 0.0)), float("nan"))
        span = (f"{min(ratios):.2f}–{max(ratios):.2f}" if len(ratios) > 1 else f"{ratios[0]:.2f}") if ratios else "–"
        bounded = [abs(row["J"]) / row["P_plus"] for row in rows if row["P_plus"] > 0]
        worst_bound = max(worst_bound, max(bounded) if bounded else 0.0)
        steps = round((t_div - first) / run["values_dt"]) if t_div is not None and first is not None else None
        lines.append(
            f"| {td:g} | {in_ms(first)} | {in_ms(cross['t']) if cross else '–'} | {in_ms(t_div)} | {fmt(steps, 'd')} "
            f"| {fmt(cross['J'] if cross else None)} | {fmt(cross['P'] if cross else None)} | {span} "
            f"| {norm_A:.1f} | {fmt(max(row['J'] for row in rows) if rows else None)} |"
        )
    lines += [
        "",
        "J = ∂Φ_(k+1)/∂Φ_k is the gain of `literal`'s sampled map Φ_k → v_k → δ_k → η̇_k, η̈_k (backward "
        "difference), η_(k+1) → Φ_(k+1), measured by replaying each recorded sample with every other state "
        "held (central difference). P = b ζ̂_k ‖D0⁻¹Ψ0‖₂ (1 + ‖η_k‖/Δt) is the predicted gain, with D0⁻¹Ψ0 = "
        "`controller.model_reference.maps(q, v, eta).A` at the recorded state. P⁺ = b ζ̂_k ‖D0⁻¹Ψ0‖₂ ‖Ψ0⁻¹‖ "
        "(1 + ‖η_(k+1)‖/Δt + Δt‖η̈_k‖) bounds |J| once the Φ-dependence of ‖η_(k+1)‖ and of ε is counted "
        f"(the saturation pattern of the sample held); max |J|/P⁺ over every recorded sample of the four runs: "
        f"{worst_bound:.6f} (1 means attained). The replay reproduces the recorded v_k and Φ_(k+1) to a "
        f"relative {mismatch:.1e}.",
        "",
    ]
    shown = literal[max(LITERAL_TDS)]
    lines += [
        f"Sample by sample for t_d = {shown['td']:g} s, from the sample before the first saturation to the "
        "last recorded one (the next sample is non-finite):",
        "",
    ]
    lines += [
        "| k | t [ms] | ‖η‖ [rad/s] | ζ̂ | Φ | ‖δ‖ [N·m] | ΔΦ_(k+1)/ΔΦ_k | Δ‖δ‖_(k+1)/Δ‖δ‖_k | J | P | P⁺ |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    first = shown["summary"]["first_saturation_s"]
    for row in shown["literal"]["rows"]:
        if row["t"] < first - 1.5e-3:
            continue
        lines.append(
            f"| {row['k']} | {row['t'] * 1e3:.0f} | {row['eta']:.3g} | {row['zeta']:.3g} | {row['Phi']:.3g} "
            f"| {row['delta']:.3g} | {fmt(row['ratio_Phi'])} | {fmt(row['ratio_delta'])} | {row['J']:.3g} "
            f"| {row['P']:.3g} | {row['P_plus']:.3g} |"
        )
    lines += ["", "`proposed` on the same four scenarios (10 s runs):", ""]
    lines += [
        "| t_d [s] | diverged | RMS ‖p‖ [rad] | saturated [s] | max Φ | max ζ̂ | saturated samples with ζ̂ at ζ̄ "
        "| in-sample loop gain, median / max | fixed-point residual |",
        "|---:|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for td in LITERAL_TDS:
        run = proposed[td]
        m, a = run["metrics"], run["proposed"]
        lines.append(
            f"| {td:g} | {str(m['diverged']).lower()} | {m['rms_tracking_error']:.3g} | {m['saturated_time_s']:.3f} "
            f"| {a['Phi_max']:.3g} | {a['zeta_max']:.3g} | {a['zeta_at_bar']} of {a['saturated_samples']} "
            f"| {a['loop_gain_median']:.3f} / {a['loop_gain_max']:.3f} | {a['fixed_point_residual']:.1e} |"
        )
    lines += [
        "",
        "The in-sample loop gain is ∂F/∂Φ at the recorded fixed point of `proposed`'s map F: Φ → v → δ → η̇, "
        "η̈ = Bη̇ → Φ, with ζ̂ projected onto [0, ζ̄] (central difference at each saturated sample); "
        "the fixed-point residual is max |F(Φ_k) − Φ_k| / (1 + Φ_k).",
        "",
        f"![Φ, ‖δ‖ and the loop gain, literal against proposed]({figure})",
        "",
    ]
    return lines


def section_grid(grid: dict[tuple, dict], figure: str) -> tuple[list[str], dict[str, Any]]:
    """Part 2 (with the Lemma 1 column of part 4): ``proposed`` over the grid, and the ratios."""
    lines = ["### 2. `proposed` across t_d, ū, Ψ and the control period", ""]
    lines += [
        f"Elbow, {GRID_DURATION:g} s runs, w̄ = 0.01 N·m, seed 0, Λ = I. ū scale multiplies (13, 4) N·m; "
        "Ψ = ψ I (Ψ0 = I). The last column is part 4's max_t ‖η(t)‖ / (α sup_(s<t) ‖δ(s)‖).",
        "",
        "| t_d [s] | ū scale | ψ | Δt [ms] | RMS ‖p‖ [rad] | final ‖p‖ [rad] | max_i max_t \\|u_i\\|/ū_i "
        "| saturated [s] | diverged | max in-sample loop gain | α | Lemma 1 ratio |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|",
    ]
    stats: dict[str, Any] = {"diverged": 0, "gain": [], "dt_change": []}
    for cell in grid_cells():
        reference = grid[(*cell, BASE_DT, "proposed", None)]["metrics"]["rms_tracking_error"]
        for dt in GRID_DTS:
            run = grid[(*cell, dt, "proposed", None)]
            m = run["metrics"]
            a = run.get("proposed", {})
            stats["diverged"] += int(m["diverged"])
            stats["dt_change"].append(abs(m["rms_tracking_error"] / reference - 1.0))
            if m["saturated_time_s"] > 0 and a:
                stats["gain"].append(a["loop_gain_max"])
            lines.append(
                f"| {cell[0]:g} | {cell[1]:g} | {cell[2]:g} | {dt * 1e3:g} | {m['rms_tracking_error']:.3g} "
                f"| {m['final_tracking_error']:.3g} | {run['u_ratio_max']:.3f} | {m['saturated_time_s']:.3f} "
                f"| {str(m['diverged']).lower()} | {fmt(a.get('loop_gain_max'))} | {fmt(a.get('alpha'))} "
                f"| {fmt(a.get('lemma_ratio'))} |"
            )
    lines += [
        "",
        "Against the baselines at Δt = 1 ms (same plant, seed and bounds). Ratio = RMS ‖p‖ of the "
        "controller / RMS ‖p‖ of the better of `slotine-li` and `sadegh-horowitz`; below 1 is better.",
        "",
    ]
    lines += [
        "The floor is the ratio `proposed` would have if ‖p‖ dropped to 0 at its last saturated sample: "
        "ratio × √(share of Σ‖p‖² up to the release).",
        "",
        "| t_d [s] | ū scale | ψ | proposed | slotine-li | sadegh-horowitz | oracle (reference) | better baseline "
        "| proposed ratio | floor | oracle ratio |",
        "|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|",
    ]
    ratios, oracle_ratios, floors = [], [], []
    for cell in grid_cells():
        best, best_rms = best_baseline(grid, cell, None)
        ratio = grid_rms(grid, cell, "proposed") / best_rms
        oracle_ratio = grid_rms(grid, cell, "oracle") / best_rms
        summary = grid[(*cell, BASE_DT, "proposed", None)]["summary"]
        floor = ratio * math.sqrt(1.0 - summary.get("p_share_after_release", 0.0))
        ratios.append((ratio, cell))
        oracle_ratios.append((oracle_ratio, cell))
        floors.append((floor, cell))
        shown = [
            fmt(grid_rms(grid, cell, name)) if math.isfinite(grid_rms(grid, cell, name)) else "diverged"
            for name in ("proposed", *BASELINES, "oracle")
        ]
        lines.append(
            f"| {cell[0]:g} | {cell[1]:g} | {cell[2]:g} | {' | '.join(shown)} | {best} | {ratio:.2f} "
            f"| {floor:.2f} | {oracle_ratio:.2f} |"
        )
    stats["ratio"], stats["oracle"] = spread(ratios), spread(oracle_ratios)
    above = [(r, c) for r, c in ratios if r > TARGET_EACH]
    stats["above"] = above
    stats["oracle_above"] = [(r, c) for r, c in oracle_ratios if r > TARGET_EACH]
    g, w, wc = stats["ratio"]
    go, wo, woc = stats["oracle"]
    baselines_diverged = sum(
        grid[(*cell, BASE_DT, name, None)]["metrics"]["diverged"]
        for cell in grid_cells()
        for name in (*BASELINES, "oracle")
    )
    lines += [
        "",
        f"- `proposed` diverged in {stats['diverged']} of {len(grid_cells()) * len(GRID_DTS)} grid runs; the "
        f"baselines and the oracle in {baselines_diverged} of {len(grid_cells()) * 3}.",
        f"- Changing Δt from 1 ms to 0.5 or 2 ms changes the RMS of `proposed` by at most "
        f"{100 * max(stats['dt_change']):.2f} %.",
        f"- Ratio of `proposed`: geometric mean **{g:.2f}**, worst **{w:.2f}** ({cell_text(wc)}).",
        f"- Ratio of the oracle (a reference that knows the plant, not a competitor): geometric mean {go:.2f}, "
        f"worst {wo:.2f} ({cell_text(woc)}).",
        f"- Ratio of `proposed` above {TARGET_EACH:g} in {len(above)} of {len(ratios)} scenarios"
        + (": " + "; ".join(f"{cell_text(c)} ({r:.2f})" for r, c in above) if above else "")
        + f". The oracle's ratio is above {TARGET_EACH:g} in {len(stats['oracle_above'])} of them. "
        f"The floor (an instant recovery at the release) is above {TARGET_EACH:g} in "
        f"{sum(f > TARGET_EACH for f, _ in floors)} scenarios and at least {min(f for f, _ in floors):.2f} everywhere.",
        f"- Largest in-sample loop gain of `proposed` over the {len(stats['gain'])} binding grid runs: "
        f"{max(stats['gain']):.3f} (`loop_gain` = 0.5 is the bound the projection of ζ̂ guarantees).",
        "",
        f"![RMS by scenario and against the control period]({figure})",
        "",
    ]
    return lines, stats


def section_eta(grid: dict[tuple, dict], figures: tuple[str, str]) -> list[str]:
    """Part 3: r, η and z while saturated and after; θ̂ of ``proposed`` against the baselines."""
    cell = (*SHOWN, BASE_DT)
    run = grid[(*cell, "proposed", None)]
    a, s = run["proposed"], run["summary"]
    lines = ["### 3. What η does while saturated and after", ""]
    lines += [
        f"Scenario: {cell_text(SHOWN)}, Δt = 1 ms, 8 s. First saturation at {s['first_saturation_s']:.3f} s, last "
        f"saturated sample at {s['release_s']:.3f} s, {run['metrics']['saturated_time_s']:.3f} s saturated in all.",
        "",
        "| quantity | value |",
        "|---|---:|",
        f"| max ‖r‖ while saturated [rad/s] | {a['max_r_sat']:.3g} |",
        f"| max ‖η‖ while saturated [rad/s] | {a['max_eta_sat']:.3g} |",
        f"| max ‖z‖ = ‖r − η‖ while saturated [rad/s] | {a['max_z_sat']:.3g} |",
        f"| max ‖z‖ from the release on [rad/s] | {a['max_z_after']:.3g} |",
        f"| decay rate of ‖η‖ after the release, fitted over [{ETA_WINDOW[0]:g}, {ETA_WINDOW[1]:g}] s [1/s] "
        f"| {a['eta_rate_fitted']:.3g} |",
        f"| slowest / fastest rate of (16) with δ = 0 at the release state, eig(D0⁻¹(C0 + K)) [1/s] "
        f"| {a['eta_rate_predicted']:.3g} / {a['eta_rate_fast']:.3g} |",
        "",
        "Parameter estimates on the same run (base parameters of the true plant; θ̂(0) = 0.5 θ, so "
        "‖θ̂(0) − θ‖/‖θ‖ = 0.5):",
        "",
        "| controller | max_t ‖θ̂(t) − θ̂(0)‖ | max_t ‖θ̂ − θ‖/‖θ‖ | final ‖θ̂ − θ‖/‖θ‖ | RMS ‖p‖ [rad] |",
        "|---|---:|---:|---:|---:|",
    ]
    for name in ("proposed", *BASELINES):
        r = grid[(*cell, name, None)]
        lines.append(
            f"| {name} | {r['theta_drift_max']:.3g} | {r['theta_error_max']:.3g} | {r['theta_error_final']:.3g} "
            f"| {r['metrics']['rms_tracking_error']:.3g} |"
        )
    names = ("proposed", *BASELINES)
    drift = {n: [grid[(*c, BASE_DT, n, None)]["theta_error_max"] for c in grid_cells()] for n in names}
    final = {n: [grid[(*c, BASE_DT, n, None)]["theta_error_final"] for c in grid_cells()] for n in names}
    lines += [
        "",
        f"Over the {len(grid_cells())} grid scenarios at Δt = 1 ms, max_t ‖θ̂ − θ‖/‖θ‖ ranges "
        + ", ".join(f"{min(v):.2f}–{max(v):.2f} for `{k}`" for k, v in drift.items())
        + "; the final ‖θ̂ − θ‖/‖θ‖ ranges "
        + ", ".join(f"{min(v):.2f}–{max(v):.2f} for `{k}`" for k, v in final.items())
        + ".",
        "",
        f"![r, η, z and δ]({figures[0]})",
        "",
        f"![θ̂ of proposed and slotine-li]({figures[1]})",
        "",
    ]
    return lines
