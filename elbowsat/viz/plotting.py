"""Figures of a run, matching the paper's Figs 2–6. Imports matplotlib; ``import elbowsat`` does not.

Each ``plot_*`` function takes a :class:`~elbowsat.sim.result.SimulationResult`, draws on the given
axes (one per joint) or on a new figure, and returns the figure and its axes. No pyplot state is
used, so the functions work headless.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from elbowsat._io import atomic_write
from elbowsat.sim.result import SimulationResult

__all__ = [
    "COMPARISON_FIGURES",
    "FIGURES",
    "plot_comparison_error",
    "plot_comparison_positions",
    "plot_comparison_torques",
    "plot_controls",
    "plot_estimates",
    "plot_filtered_error",
    "plot_positions",
    "plot_velocities",
    "save_comparison_figures",
    "save_figures",
]


def _joint_axes(nv: int, axes: Sequence[Axes] | None, title: str) -> tuple[Figure, list[Axes]]:
    if axes is not None:
        if len(axes) != nv:
            raise ValueError(f"need {nv} axes, one per joint, got {len(axes)}")
        figure = axes[0].figure
        return figure, list(axes)  # type: ignore[return-value]
    cols = 1 if nv <= 3 else 2
    rows = math.ceil(nv / cols)
    figure = Figure(figsize=(7.5 * cols, 2.4 * rows + 0.9), layout="constrained")
    grid = figure.subplots(rows, cols, sharex=True, squeeze=False)
    flat = list(grid.ravel())
    for extra in flat[nv:]:
        extra.set_visible(False)
    figure.suptitle(title)
    for ax in flat[max(nv - cols, 0) : nv]:
        ax.set_xlabel("t [s]")
    return figure, flat[:nv]


def _transient(result: SimulationResult) -> float | None:
    """End of the move's transient in s of run time (1.5 × the time q_d stops moving), if it is short.

    None when the move fills more than half the run: the whole axis shows it well enough.
    """
    t, q_d = result.t, result.q_d
    if len(t) < 3:
        return None
    moving = np.nonzero(np.abs(np.diff(q_d, axis=0)).max(axis=1) > 1e-9)[0]
    if not len(moving):
        return None
    end = 1.5 * float(t[moving[-1] + 1] - t[0])
    return end if end < 0.5 * float(t[-1] - t[0]) else None


def _inset(ax: Axes, result: SimulationResult, draw: Callable[[Axes, slice], None]) -> Axes | None:
    """An inset over the move's transient (see :func:`_transient`), drawn by ``draw(inset, samples)``."""
    end = _transient(result)
    if end is None:
        return None
    t = result.t
    samples = slice(0, int(np.searchsorted(t - t[0], end)) + 1)
    inset = ax.inset_axes((0.56, 0.1, 0.42, 0.55))
    draw(inset, samples)
    inset.set_xlim(float(t[0]), float(t[0]) + end)
    inset.tick_params(labelsize="x-small")
    inset.set_title(f"the move, 0–{end:.2g} s", fontsize="x-small")
    return inset


def _names(result: SimulationResult) -> list[str]:
    names = result.info.joint_names
    nv = result.v.shape[1]
    return list(names) if names and len(names) == nv else [f"joint {i + 1}" for i in range(nv)]


def plot_positions(result: SimulationResult, axes: Sequence[Axes] | None = None) -> tuple[Figure, list[Axes]]:
    """Fig. 2: positions q_i against the desired q_d,i (tracking error p_i when nq ≠ nv)."""
    t, q, q_d = result.t, result.q, result.q_d
    same = q.shape[1] == result.v.shape[1]
    figure, axs = _joint_axes(result.v.shape[1], axes, "Positions" if same else "Tracking error p")
    for i, (ax, name) in enumerate(zip(axs, _names(result), strict=True)):
        if same:
            ax.plot(t, q_d[:, i], "--", color="0.4", label="desired")
            ax.plot(t, q[:, i], label="actual")
            ax.set_ylabel(f"q{i + 1} [rad]")

            def inset(a: Axes, k: slice, i: int = i) -> None:
                a.plot(t[k], q_d[k, i], "--", color="0.4")
                a.plot(t[k], q[k, i])

            _inset(ax, result, inset)
        else:
            ax.plot(t, result.p[:, i])
            ax.set_ylabel(f"p{i + 1} [rad]")
        ax.set_title(name, fontsize="small")
    if same:
        axs[0].legend(fontsize="small")
    return figure, axs


def plot_velocities(result: SimulationResult, axes: Sequence[Axes] | None = None) -> tuple[Figure, list[Axes]]:
    """Fig. 3: velocities q̇_i against the desired q̇_d,i."""
    t, v, v_d = result.t, result.v, result.v_d
    figure, axs = _joint_axes(v.shape[1], axes, "Velocities")
    for i, (ax, name) in enumerate(zip(axs, _names(result), strict=True)):
        ax.plot(t, v_d[:, i], "--", color="0.4", label="desired")
        ax.plot(t, v[:, i], label="actual")
        ax.set_ylabel(f"q̇{i + 1} [rad/s]")
        ax.set_title(name, fontsize="small")
    axs[0].legend(fontsize="small")
    return figure, axs


def plot_controls(result: SimulationResult, axes: Sequence[Axes] | None = None) -> tuple[Figure, list[Axes]]:
    """Fig. 4: controls u_i against their bounds ±ū_i, with the required v_i before saturation."""
    t, u, v_cmd = result.t, result.u, result.v_cmd
    limit = result.torque_limit
    figure, axs = _joint_axes(u.shape[1], axes, "Controls")
    for i, (ax, name) in enumerate(zip(axs, _names(result), strict=True)):
        span = 1.6 * limit[i]
        ax.plot(
            t, np.clip(v_cmd[:, i], -span, span), color="0.7", lw=0.8, label="v (before saturation, clipped at ±1.6ū)"
        )
        ax.plot(t, u[:, i], label="u")
        for sign in (-1, 1):
            ax.axhline(sign * limit[i], color="tab:red", ls="--", lw=1.2, label="±ū" if sign > 0 else None)
        ax.set_ylim(-1.75 * limit[i], 1.75 * limit[i])  # a margin, so that the ±ū lines are not on the frame

        def inset(a: Axes, k: slice, i: int = i, span: float = span) -> None:
            a.plot(t[k], np.clip(v_cmd[k, i], -span, span), color="0.7", lw=0.8)
            a.plot(t[k], u[k, i])
            for sign in (-1, 1):
                a.axhline(sign * limit[i], color="tab:red", ls="--", lw=1.0)
            a.set_ylim(-1.75 * limit[i], 1.75 * limit[i])

        _inset(ax, result, inset)
        ax.set_ylabel(f"u{i + 1} [N·m]")
        ax.set_title(name, fontsize="small")
    if axes is None:  # its own figure: the legend below the plots, where it covers no inset, curve or title
        figure.legend(*axs[0].get_legend_handles_labels(), loc="outside lower center", ncols=3, fontsize="small")
    else:
        axs[0].legend(fontsize="small", loc="upper left")
    return figure, axs


def plot_estimates(result: SimulationResult, axes: Sequence[Axes] | None = None) -> tuple[Figure, list[Axes]]:
    """Fig. 5: parameter estimates θ̂ with the plant's true values (above), the robust estimate ζ̂ (below).

    The true base parameters θ (``info.theta_true``, where the run knows them) are dashed lines
    in the colour of their estimate. θ̂ is in SI units: each base parameter is a combination of
    masses (kg), first moments (kg·m) and inertias (kg·m²). When ζ̂ stays constant over the run,
    its panel says so instead of drawing a flat line.
    """
    t, theta, zeta = result.t, result.theta_hat, result.zeta_hat
    if axes is None:
        figure = Figure(figsize=(9.0, 6.0), layout="constrained")
        axs = list(figure.subplots(2, 1, sharex=True, height_ratios=(3, 1)))
        figure.suptitle("Estimates")
    else:
        figure, axs = axes[0].figure, list(axes)  # type: ignore[assignment]
    names = (result.info.controller_settings or {}).get("parameter_names")
    truth = result.info.theta_true if result.info.theta_true is not None else np.zeros(0)
    known = len(truth) == theta.shape[1] > 0
    for j in range(theta.shape[1]):
        label = (names[j] if names and j < len(names) else f"θ{j + 1}") if theta.shape[1] <= 12 else None
        (line,) = axs[0].plot(t, theta[:, j], lw=1.0, label=label)
        if known:
            axs[0].axhline(float(truth[j]), color=line.get_color(), ls="--", lw=0.8)
    axs[0].set_ylabel("θ̂ [SI: kg, kg·m, kg·m²]")
    axs[0].set_title("estimates θ̂ (solid)" + (", true values θ (dashed)" if known else "; true values unknown"),
                     fontsize="small")  # fmt: skip
    if theta.shape[1] and theta.shape[1] <= 12:
        combined = any(str(n).endswith("+…") for n in (names or []))
        axs[0].legend(
            fontsize="x-small",
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            borderaxespad=0.0,
            title="“+…”: plus other\nparameters it absorbs" if combined else None,
            title_fontsize="x-small",
        )
    finite = zeta[np.isfinite(zeta)]
    if finite.size and float(np.ptp(finite)) <= 1e-12 * max(1.0, float(np.abs(finite).max())):
        axs[1].text(
            0.5, 0.5,
            f"ζ̂ of (28) stayed at {float(finite[0]):.3g} over the whole run: the robust term never adapted",
            transform=axs[1].transAxes, ha="center", va="center", fontsize="small",
        )  # fmt: skip
        axs[1].set_yticks([])
    else:
        axs[1].plot(t, zeta, color="tab:purple")
    axs[1].set_ylabel("ζ̂ (robust\nestimate, (28))")
    axs[1].set_xlabel("t [s]")
    return figure, axs


def plot_filtered_error(result: SimulationResult, axes: Sequence[Axes] | None = None) -> tuple[Figure, list[Axes]]:
    """Fig. 6: the filtered error r_i of (5) and the auxiliary state η_i of (16)."""
    t, r, eta = result.t, result.r, result.eta
    figure, axs = _joint_axes(r.shape[1], axes, "Filtered error r and auxiliary state η")
    for i, (ax, name) in enumerate(zip(axs, _names(result), strict=True)):
        ax.plot(t, r[:, i], label="r")
        ax.plot(t, eta[:, i], label="η")
        ax.set_ylabel(f"joint {i + 1} [rad/s]")
        ax.set_title(name, fontsize="small")
    axs[0].legend(fontsize="small")
    return figure, axs


#: File name → plotting function, in the paper's order (Figs 2–6).
FIGURES: dict[str, Callable[[Any], tuple[Figure, Any]]] = {
    "fig2_positions.png": plot_positions,
    "fig3_velocities.png": plot_velocities,
    "fig4_controls.png": plot_controls,
    "fig5_estimates.png": plot_estimates,
    "fig6_r_eta.png": plot_filtered_error,
}


def _writer(content: bytes) -> Callable[[IO[bytes]], object]:
    return lambda handle: handle.write(content)


def _save_all(
    plots: Mapping[str, Callable[[Any], tuple[Figure, Any]]], data: Any, directory: str | os.PathLike[str], dpi: int
) -> list[Path]:
    """Draw each of ``plots`` on ``data`` and write it as PNG into ``directory``, atomically."""
    written = []
    for name, plot in plots.items():
        figure, _ = plot(data)
        buffer = io.BytesIO()
        figure.savefig(buffer, format="png", dpi=dpi)
        written.append(atomic_write(Path(directory) / name, _writer(buffer.getvalue())))
    return written


def save_figures(result: SimulationResult, directory: str | os.PathLike[str], dpi: int = 150) -> list[Path]:
    """Draw Figs 2–6 of ``result`` and write them as PNG into ``directory``, atomically.

    Returns:
        The paths written, in the order of :data:`FIGURES`.
    """
    return _save_all(FIGURES, result, directory, dpi)


def _style(name: str, reference: bool) -> dict[str, Any]:
    return {"label": f"{name} (reference)" if reference else name, "ls": "--" if reference else "-", "lw": 1.2}


def plot_comparison_error(results: Mapping[str, SimulationResult], ax: Axes | None = None) -> tuple[Figure, Axes]:
    """Tracking-error norm ‖p(t)‖ of each controller, on a log scale."""
    if ax is None:
        figure = Figure(figsize=(7.0, 4.0), layout="constrained")
        ax = figure.subplots()
    else:
        figure = ax.figure  # type: ignore[assignment]
    for name, result in results.items():
        norm = np.linalg.norm(result.p, axis=1)
        ax.semilogy(result.t, np.maximum(norm, 1e-8), **_style(name, bool(result.info.reference)))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("‖p‖ [rad]")
    ax.set_title("Tracking error")
    ax.legend(fontsize="small")
    return figure, ax


def plot_comparison_torques(
    results: Mapping[str, SimulationResult], axes: Sequence[Axes] | None = None
) -> tuple[Figure, list[Axes]]:
    """Each joint's torque u_i(t) for every controller, against its bounds ±ū_i."""
    first = next(iter(results.values()))
    nv = first.u.shape[1]
    figure, axs = _joint_axes(nv, axes, "Torques against their bounds")
    limit = first.torque_limit
    for name, result in results.items():
        for i, ax in enumerate(axs):
            ax.plot(result.t, result.u[:, i], **_style(name, bool(result.info.reference)))
    for i, (ax, joint) in enumerate(zip(axs, _names(first), strict=True)):
        for sign in (-1, 1):
            ax.axhline(sign * limit[i], color="tab:red", ls=":", lw=1.0)
        ax.set_ylabel(f"u{i + 1} [N·m]")
        ax.set_title(joint, fontsize="small")
    axs[0].legend(fontsize="x-small")
    return figure, axs


def plot_comparison_positions(
    results: Mapping[str, SimulationResult], axes: Sequence[Axes] | None = None
) -> tuple[Figure, list[Axes]]:
    """Each joint's position for every controller against the desired one (error p_i when nq ≠ nv)."""
    first = next(iter(results.values()))
    nv = first.v.shape[1]
    same = first.q.shape[1] == nv
    figure, axs = _joint_axes(nv, axes, "Positions" if same else "Tracking error p")
    for i, ax in enumerate(axs):
        if same:
            ax.plot(first.t, first.q_d[:, i], color="0.3", ls=":", lw=1.5, label="desired")
    for name, result in results.items():
        key = "q" if same else "p"
        for i, ax in enumerate(axs):
            ax.plot(result.t, getattr(result, key)[:, i], **_style(name, bool(result.info.reference)))
    for i, (ax, joint) in enumerate(zip(axs, _names(first), strict=True)):
        ax.set_ylabel(f"q{i + 1} [rad]" if same else f"p{i + 1} [rad]")
        ax.set_title(joint, fontsize="small")
    axs[0].legend(fontsize="x-small")
    return figure, axs


#: File name → overlay plotting function, for a comparison folder.
COMPARISON_FIGURES: dict[str, Callable[[Any], tuple[Figure, Any]]] = {
    "compare_tracking_error.png": plot_comparison_error,
    "compare_torques.png": plot_comparison_torques,
    "compare_positions.png": plot_comparison_positions,
}


def save_comparison_figures(
    results: Mapping[str, SimulationResult], directory: str | os.PathLike[str], dpi: int = 120
) -> list[Path]:
    """Draw the overlay figures of a comparison and write them as PNG into ``directory``."""
    return _save_all(COMPARISON_FIGURES, results, directory, dpi)
