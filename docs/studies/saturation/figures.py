"""The saturation study's figures, drawn from its records (kept runs' series and measurements)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from studies.saturation.config import (
    BASE_DT,
    BASELINES,
    DPI,
    FAST_LAMBDA,
    FIGURES,
    GRID_DTS,
    GRID_DURATION,
    GRID_PSIS,
    GRID_SCALES,
    GRID_TDS,
    SHOWN,
)
from studies.saturation.measure import at_bound, norms


def _save(figure: Figure, name: str) -> str:
    """Write the figure as a PNG in FIGURES and return its path relative to docs/."""
    path = FIGURES / name
    figure.savefig(path, dpi=DPI)
    return f"figures/study/{name}"


def _saturated_spans(ax: Any, t: np.ndarray, sat: np.ndarray, label: bool = True) -> None:
    """Shade the intervals where some joint is at its bound."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], sat.astype(int), [0]])))
    dt = t[1] - t[0] if t.size > 1 else 0.0
    for i, (start, stop) in enumerate(zip(edges[::2], edges[1::2], strict=True)):
        ax.axvspan(
            t[start],
            t[stop - 1] + dt,
            color="tab:red",
            alpha=0.08,
            lw=0,
            label="saturated" if label and i == 0 else None,
        )


def figure_literal(literal: dict[str, Any], proposed: dict[str, Any]) -> str:
    """Φ, ‖δ‖ and the loop gain against time (log–log) for ``literal`` and ``proposed``."""
    figure = Figure(figsize=(7.0, 7.2), layout="constrained")
    axs = figure.subplots(3, 1, sharex=True)
    td = literal["td"]
    figure.suptitle(f"Elbow, t_d = {td:g} s: the printed law (literal) against the solved loop (proposed)")
    t_div = literal["metrics"]["diverged_at_s"]
    for run, style in (
        (proposed, {"color": "tab:blue", "label": "proposed"}),
        (literal, {"color": "tab:red", "label": "literal"}),
    ):
        s = run["series"]
        t = s["t"] + s["t"][1]  # shift by one period so that t = 0 shows on a log axis
        axs[0].plot(t, np.where(s["Phi"] > 0, s["Phi"], np.nan), **style)
        axs[1].plot(t, np.where(norms(s["delta"]) > 0, norms(s["delta"]), np.nan), **style)
    rows = literal["literal"]["rows"]
    dt = literal["series"]["t"][1]
    tk = np.array([row["t"] for row in rows]) + dt
    axs[2].plot(
        tk,
        [row["J"] if row["J"] > 0 else np.nan for row in rows],
        "o-",
        color="tab:red",
        ms=3,
        label="literal: measured ∂Φ_{k+1}/∂Φ_k",
    )
    axs[2].plot(
        tk,
        [row["P"] if row["P"] > 0 else np.nan for row in rows],
        "x--",
        color="tab:orange",
        ms=4,
        label="literal: predicted b ζ̂ ‖D0⁻¹Ψ0‖ (1 + ‖η‖/Δt)",
    )
    axs[2].plot(
        tk,
        [row["P_plus"] if row["P_plus"] > 0 else np.nan for row in rows],
        "+:",
        color="tab:brown",
        ms=4,
        label="literal: bound P⁺ of the full linearisation",
    )
    gains = proposed["proposed"]["gain_trace"]
    if gains is not None:
        axs[2].plot(gains[0] + dt, gains[1], ".", color="tab:blue", ms=2, label="proposed: in-sample loop gain")
    axs[2].axhline(1.0, color="k", lw=0.8, ls=":")
    axs[2].axhline(0.5, color="tab:blue", lw=0.8, ls=":", label="proposed's bound 0.5")
    cap = 1e16
    for ax, label, bottom in zip(axs, ("Φ of (24)", "‖δ‖ [N·m]", "loop gain"), (1e-2, 1e-2, 1e-4), strict=True):
        ax.set_yscale("log")
        ax.set_ylabel(label)
        ax.axvline(t_div + dt, color="tab:red", lw=0.8, ls="--")
        ax.set_ylim(bottom, cap)
        ax.grid(True, which="major", alpha=0.3)
    axs[0].text(
        t_div + dt,
        1e-1,
        " literal diverges (its values run off the axis, past 1e30)",
        color="tab:red",
        fontsize="small",
    )
    axs[2].set_xscale("log")
    axs[2].set_xlim(dt, 2.0)
    axs[2].set_xlabel("t + Δt [s] (log scale)")
    axs[0].legend(fontsize="small", loc="upper right")
    axs[2].legend(fontsize="x-small", loc="upper right")
    return _save(figure, "literal_vs_proposed.png")


def figure_grid(grid: dict[tuple, dict[str, Any]]) -> str:
    """RMS ‖p‖ of every controller per scenario at Δt = 1 ms, and of ``proposed`` against Δt."""
    figure = Figure(figsize=(8.0, 6.4), layout="constrained")
    top, bottom = figure.subplots(2, 1)
    cells = [(td, scale, psi) for td in GRID_TDS for scale in GRID_SCALES for psi in GRID_PSIS]
    x = np.arange(len(cells))
    names = ("proposed", *BASELINES, "oracle")
    width = 0.2
    for i, name in enumerate(names):
        rms = [grid[(*cell, BASE_DT, name, None)]["metrics"]["rms_tracking_error"] for cell in cells]
        top.bar(x + (i - 1.5) * width, rms, width, label=name + (" (reference)" if name == "oracle" else ""))
    top.set_yscale("log")
    top.set_ylabel("RMS ‖p‖ [rad]")
    top.set_xticks(x, [f"{td:g}\n{scale:g}\n{psi:g}" for td, scale, psi in cells], fontsize="x-small")
    top.set_title("Δt = 1 ms, Λ = I (ticks: t_d [s] / ū scale / ψ)", fontsize="small")
    top.legend(fontsize="x-small", ncol=4)
    for cell in cells:
        rms = np.array([grid[(*cell, dt, "proposed", None)]["metrics"]["rms_tracking_error"] for dt in GRID_DTS])
        reference = grid[(*cell, BASE_DT, "proposed", None)]["metrics"]["rms_tracking_error"]
        bottom.plot(
            [dt * 1e3 for dt in GRID_DTS],
            100 * (rms / reference - 1),
            "o-",
            ms=3,
            label=f"{cell[0]:g} / {cell[1]:g} / {cell[2]:g}",
        )
    bottom.set_xscale("log")
    bottom.set_xticks([dt * 1e3 for dt in GRID_DTS], [f"{dt * 1e3:g}" for dt in GRID_DTS])
    bottom.xaxis.set_minor_formatter(NullFormatter())
    bottom.set_xlabel("control period Δt [ms]")
    bottom.set_ylabel("RMS change vs Δt = 1 ms [%]")
    bottom.set_title("proposed against the control period", fontsize="small")
    bottom.grid(True, alpha=0.3)
    bottom.legend(fontsize="xx-small", ncol=3, title="t_d / ū scale / ψ", title_fontsize="xx-small")
    return _save(figure, "grid_rms.png")


def figure_eta(run: dict[str, Any]) -> str:
    """r, η and z = r − η per joint, and δ, for the binding scenario shown."""
    s = run["series"]
    t, sat = s["t"], at_bound(s, s["limit"])
    figure = Figure(figsize=(7.0, 6.6), layout="constrained")
    axs = figure.subplots(3, 1, sharex=True)
    figure.suptitle(f"proposed, t_d = {run['td']:g} s, ū = {run['scale']:g}·(13, 4) N·m, ψ = {run['psi']:g}")
    z = s["r"] - s["eta"]
    for i in range(2):
        ax = axs[i]
        _saturated_spans(ax, t, sat, label=i == 0)
        ax.plot(t, s["r"][:, i], label="r", color="tab:blue")
        ax.plot(t, s["eta"][:, i], label="η", color="tab:orange", ls="--")
        ax.plot(t, z[:, i], label="z = r − η", color="tab:green")
        ax.set_ylabel(f"joint {i + 1} [rad/s]")
        ax.grid(True, alpha=0.3)
    axs[0].legend(fontsize="small", ncol=4)
    _saturated_spans(axs[2], t, sat, label=False)
    for i in range(2):
        axs[2].plot(t, s["delta"][:, i], label=f"δ{i + 1}")
    axs[2].set_ylabel("δ = u − v [N·m]")
    axs[2].legend(fontsize="small")
    axs[2].grid(True, alpha=0.3)
    axs[2].set_xlim(0, 3.0)
    axs[2].set_xlabel("t [s]")
    return _save(figure, "eta_while_saturated.png")


def figure_theta(proposed: dict[str, Any], slotine: dict[str, Any]) -> str:
    """θ̂ of ``proposed`` and ``slotine-li`` on the same binding run, one panel per base parameter."""
    names, truth = proposed["names"], np.asarray(proposed["theta_true"])
    n = len(truth)
    cols = 3
    rows = math.ceil(n / cols)
    figure = Figure(figsize=(8.0, 2.2 * rows + 0.6), layout="constrained")
    axs = figure.subplots(rows, cols, sharex=True, squeeze=False).ravel()
    figure.suptitle(f"θ̂ on the binding run (t_d = {proposed['td']:g} s); shaded: saturated (proposed)")
    s = proposed["series"]
    sat = at_bound(s, s["limit"])
    for j in range(n):
        ax = axs[j]
        _saturated_spans(ax, s["t"], sat, label=False)
        ax.plot(slotine["series"]["t"], slotine["series"]["theta_hat"][:, j], color="tab:red", label="slotine-li")
        ax.plot(s["t"], s["theta_hat"][:, j], color="tab:blue", label="proposed")
        ax.axhline(truth[j], color="k", ls=":", lw=1.0, label="true θ")
        ax.set_title(names[j], fontsize="small")
        ax.grid(True, alpha=0.3)
    for ax in axs[n:]:
        ax.set_visible(False)
    for ax in axs[max(n - cols, 0) : n]:
        ax.set_xlabel("t [s]")
    axs[0].legend(fontsize="x-small")
    return _save(figure, "theta_hat_windup.png")


def figure_lemma(run: dict[str, Any]) -> str:
    """‖η(t)‖, its running max and α sup_{s<t}‖δ(s)‖ (Lemma 1's bound) for the run shown."""
    s, alpha = run["series"], run["proposed"]["alpha"]
    t = s["t"]
    eta = norms(s["eta"])
    sup = np.concatenate([[0.0], np.maximum.accumulate(norms(s["delta"]))[:-1]])
    figure = Figure(figsize=(7.0, 5.0), layout="constrained")
    top, bottom = figure.subplots(2, 1, sharex=True)
    figure.suptitle(f"Lemma 1 along the run (t_d = {run['td']:g} s), α = {alpha:.3g}")
    top.plot(t, np.where(sup > 0, alpha * sup, np.nan), color="tab:red", label="α sup_{s<t} ‖δ(s)‖ (bound 19)")
    top.plot(t, np.maximum.accumulate(eta), color="tab:orange", label="sup_{s≤t} ‖η(s)‖")
    top.plot(t, eta, color="tab:blue", lw=0.8, label="‖η(t)‖")
    top.set_yscale("log")
    top.set_ylim(1e-6, 1e3)
    top.set_ylabel("[rad/s]")
    top.legend(fontsize="small")
    top.grid(True, alpha=0.3)
    ok = sup > 0
    bottom.plot(t[ok], eta[ok] / (alpha * sup[ok]), color="tab:blue")
    bottom.axhline(1.0, color="tab:red", ls=":")
    bottom.set_ylabel("‖η‖ / (α sup‖δ‖)")
    bottom.set_xlabel("t [s]")
    bottom.set_xlim(0, 2.0)
    bottom.grid(True, alpha=0.3)
    return _save(figure, "lemma1_bound.png")


def figure_recovery(grid: dict[tuple, dict[str, Any]]) -> str:
    """‖p‖ on a log scale for each controller with Λ = I and Λ = 5 I, and the e^{−Λt} slopes."""
    cell = (*SHOWN, BASE_DT)
    figure = Figure(figsize=(8.0, 3.8), layout="constrained")
    axs = figure.subplots(1, 2, sharey=True)
    colors = {"proposed": "tab:blue", "slotine-li": "tab:red", "sadegh-horowitz": "tab:green", "oracle": "0.3"}
    for ax, Lambda in zip(axs, (None, FAST_LAMBDA), strict=True):
        for name, color in colors.items():
            run = grid.get((*cell, name, Lambda if name != "oracle" else None))
            if run is None or "series" not in run:
                continue
            s = run["series"]
            ax.plot(s["t"], norms(s["p"]), color=color, lw=1.0, label=name + (" (ref.)" if name == "oracle" else ""))
        run = grid[(*cell, "proposed", Lambda)]
        lam = 1.0 if Lambda is None else Lambda
        t_rel = run["summary"]["release_s"]
        p_rel = run["summary"]["p_at_release"]
        tt = np.linspace(t_rel, GRID_DURATION, 50)
        ax.plot(tt, p_rel * np.exp(-lam * (tt - t_rel)), "k:", lw=1.2, label=f"e^(−{lam:g}(t − t_release))")
        ax.set_yscale("log")
        ax.set_ylim(1e-5, 3.0)
        ax.set_title(f"Λ = {lam:g} I (oracle unchanged)", fontsize="small")
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
    axs[0].set_ylabel("‖p‖ [rad]")
    axs[0].legend(fontsize="x-small")
    figure.suptitle(f"Recovery after the bounds release (t_d = {SHOWN[0]:g} s, ū = (13, 4) N·m, ψ = {SHOWN[2]:g})")
    return _save(figure, "recovery.png")


# --------------------------------------------------------------------------------------------
