"""Parts 6–7 of the saturation study's page: UR5 and Panda, and the wider elbow set."""

from __future__ import annotations

from elbowsat.controllers.sampling import GAMMA, LAMBDA_BINDING, LAMBDA_FREE
from studies.saturation.config import (
    ARM_CONTROLLERS,
    ARM_DURATION,
    BASELINES,
    GRID_DURATION,
    SWEEP_LAMBDAS,
    TARGET_EACH,
    WIDE_LAMBDAS,
    WIDE_QFS,
)
from studies.saturation.report import cell_text, fmt, geomean, spread


def section_arms(arms: dict[tuple, dict]) -> list[str]:
    """Part 6: UR5 and Panda, the shipped binding scenarios with t_d, the bounds and the payload varied."""
    lines = ["### 6. UR5 and Panda", ""]
    lines += [
        f"The shipped `ur5_binding` and `panda_binding` scenarios (unknown payload at the tool, Ψ ≠ I, w̄ = 0.01 N·m, "
        f"seed 0, default gains: Λ from each move's torque demand, {LAMBDA_BINDING:g}–{LAMBDA_FREE:g} s⁻¹, "
        f"Γ = {GAMMA:g} I, K from the sampling rule) with t_d, the bounds "
        "(× the shipped ū) and the payload varied, "
        f"{ARM_DURATION:g} s runs. Hold = max_i |G_i(q_f)| / (ψ_i ū_i) on the true plant with the payload: "
        "above 1 no controller can hold the final pose. RMS ‖p‖ [rad]; ratio against the better of "
        "`slotine-li` and `sadegh-horowitz`.",
        "",
        "| scenario | t_d [s] | ū × | payload [kg] | hold | saturated [s] | proposed | slotine-li | sadegh-horowitz "
        "| oracle (reference) | final ‖p‖ proposed [rad] | max \\|u\\|/ū | Lemma 1 ratio | ratio | oracle ratio |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    ratios, oracle_ratios, nonfinite, unsettled, over = [], [], 0, [], []
    cells = sorted({key[:4] for key in arms})
    for cell in cells:
        runs = {name: arms[(*cell, name)] for name in ARM_CONTROLLERS}
        prop = runs["proposed"]
        rms = {n: r["metrics"]["rms_tracking_error"] for n, r in runs.items()}
        best = min(rms[n] for n in BASELINES)
        feasible = prop["hold_ratio"] < 1.0
        nonfinite += int(not prop["finite"] or prop["metrics"]["diverged"])
        over.append(prop["u_ratio_max"])
        if feasible:
            ratios.append((rms["proposed"] / best, cell))
            oracle_ratios.append((rms["oracle"] / best, cell))
            if prop["metrics"]["final_tracking_error"] > 0.05:
                unsettled.append(cell)
        lines.append(
            f"| {cell[0]} | {cell[1]:g} | {cell[2]:g} | {cell[3]:g} | {prop['hold_ratio']:.2f} "
            f"| {prop['metrics']['saturated_time_s']:.2f} | "
            + " | ".join(fmt(rms[n]) for n in ARM_CONTROLLERS)
            + f" | {prop['metrics']['final_tracking_error']:.2g} | {prop['u_ratio_max']:.3f} "
            f"| {fmt(prop.get('proposed', {}).get('lemma_ratio'))} "
            f"| {rms['proposed'] / best:.2f}{'' if feasible else ' (infeasible)'} | {rms['oracle'] / best:.2f} |"
        )
    g, w, wc = spread(ratios)
    go, wo, _ = spread(oracle_ratios)
    mild = [(r, c) for r, c in ratios if r > TARGET_EACH]
    lines += [
        "",
        f"- `proposed` produced a non-finite value or diverged in {nonfinite} of {len(cells)} runs, the infeasible "
        f"ones included; max_i max_t |u_i|/ū_i = {max(over):.3f}.",
        f"- Final ‖p‖ above 0.05 rad where the pose can be held: {len(unsettled)} of {len(ratios)} runs.",
        f"- Ratio of `proposed` where the pose can be held: geometric mean **{g:.2f}**, worst **{w:.2f}** "
        f"({wc[0]}, t_d = {wc[1]:g} s, ū × {wc[2]:g}, {wc[3]:g} kg); the oracle's: geometric mean {go:.2f}, "
        f"worst {wo:.2f}.",
        f"- Above {TARGET_EACH:g}: "
        + (
            "; ".join(
                f"{c[0]} t_d = {c[1]:g} s, ū × {c[2]:g}, {c[3]:g} kg ({r:.2f}, saturated "
                f"{arms[(*c, 'proposed')]['metrics']['saturated_time_s']:.2f} s)"
                for r, c in mild
            )
            if mild
            else "none"
        )
        + ".",
        "",
    ]
    return lines


def section_wide(wide: dict[tuple, dict]) -> list[str]:
    """Part 7: the wider elbow set at Λ = I and Λ = 5 I, and the RMS of ``proposed`` against Λ."""
    lines = ["### 7. A wider elbow set, and Λ", ""]
    lines += [
        f"The grid of part 2 with three final configurations q_f ∈ {{{', '.join(str(q) for q in WIDE_QFS)}}} "
        f"from (0, 0), {GRID_DURATION:g} s, Δt = 1 ms. Λ is given to `proposed`, `slotine-li` and "
        "`sadegh-horowitz` alike (the oracle has none). RMS ‖p‖ [rad].",
        "",
        "| t_d [s] | ū scale | ψ | q_f [rad] | oracle | "
        + " | ".join(f"proposed, SL, SH at Λ = {lam:g} I | ratio" for lam in WIDE_LAMBDAS)
        + " |",
        "|---:|---:|---:|---|---:|" + "---|---:|" * len(WIDE_LAMBDAS),
    ]
    cells = sorted({key[:4] for key in wide})
    ratios: dict[float, list[tuple[float, tuple]]] = {lam: [] for lam in WIDE_LAMBDAS}
    oracle: dict[float, list[float]] = {lam: [] for lam in WIDE_LAMBDAS}
    for cell in cells:
        rms = {key[4:]: run["metrics"]["rms_tracking_error"] for key, run in wide.items() if key[:4] == cell}
        row = f"| {cell[0]:g} | {cell[1]:g} | {cell[2]:g} | {cell[3]} | {fmt(rms[('oracle', None)])} |"
        for lam in WIDE_LAMBDAS:
            best = min(rms[(c, lam)] for c in BASELINES)
            ratio = rms[("proposed", lam)] / best
            ratios[lam].append((ratio, cell))
            oracle[lam].append(rms[("oracle", None)] / best)
            row += f" {', '.join(fmt(rms[(c, lam)]) for c in ('proposed', *BASELINES))} | {ratio:.2f} |"
        lines.append(row)
    lines += [""]
    for lam in WIDE_LAMBDAS:
        g, w, wc = spread(ratios[lam])
        above = [c for r, c in ratios[lam] if r > TARGET_EACH]
        lines.append(
            f"- Λ = {lam:g} I: ratio of `proposed` geometric mean **{g:.2f}**, worst **{w:.2f}** ({cell_text(wc[:3])}, "
            f"q_f = {wc[3]}), above {TARGET_EACH:g} in {len(above)} of {len(cells)}"
            + (f" (all at t_d = {above[0][0]:g} s)" if above and len({c[0] for c in above}) == 1 else "")
            + f"; the oracle's ratio: geometric mean {geomean(oracle[lam]):.2f}, worst {max(oracle[lam]):.2f}."
        )
    sweep = {
        lam: geomean([wide[(*c, "proposed", lam)]["metrics"]["rms_tracking_error"] for c in cells])
        for lam in SWEEP_LAMBDAS
    }
    reference = geomean([wide[(*c, "oracle", None)]["metrics"]["rms_tracking_error"] for c in cells])
    lines += [
        "- Geometric-mean RMS of `proposed` against Λ: "
        + ", ".join(f"{sweep[lam]:.3f} rad (Λ = {lam:g})" for lam in SWEEP_LAMBDAS)
        + f"; the oracle's {reference:.3f} rad.",
        "",
    ]
    return lines
