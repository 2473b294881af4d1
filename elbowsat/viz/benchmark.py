"""The benchmark's figures: performance profiles of the per-task ratios to the reference, and tuned against defaults.

A performance profile [DM02] is, for each controller, the share of tasks whose ratio to the
reference is at most τ, drawn over τ on a log axis: the empirical distribution function of its
ratios, so a curve that is higher at a τ solves more tasks within that factor of the reference, and
its value at τ = 1 is the share of tasks on which it matched the reference.

Both take the scores of :func:`elbowsat.benchmark.scoring.score_tasks` (plain data, as written in
``results.json``), accept ``axes=``, return ``(figure, axes)`` and use no pyplot state. matplotlib
is imported only here, when a figure is drawn.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from elbowsat._io import atomic_write

__all__ = ["plot_performance_profile", "plot_tuned_vs_defaults", "save_figure"]


def _axes(axes: Any) -> tuple[Any, Any]:
    if axes is not None:
        return axes.figure, axes
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.4, 4.0), layout="constrained")
    return figure, figure.add_subplot()


def _ratios(scores: Sequence[Mapping[str, Any]], label: str, regime: str) -> np.ndarray:
    return np.array(
        [s["ratios"][label] for s in scores if label in s["ratios"] and regime in ("all", s["regime"])], dtype=float
    )


def plot_performance_profile(
    scores: Sequence[Mapping[str, Any]],
    labels: Sequence[str],
    *,
    regime: str = "all",
    title: str = "",
    axes: Any = None,
) -> tuple[Any, Any]:
    """The performance profile of each label: the share of its tasks with ratio ≤ τ, over τ on a log axis.

    Args:
        scores: Task scores as plain values (``ratios``: ``"<variant>/<controller>"`` → ratio).
        labels: The ``"<variant>/<controller>"`` curves to draw.
        regime: ``all``, ``binding`` or ``free``.
        title: The axes' title.
        axes: Matplotlib axes to draw into (default: a new figure).
    """
    figure, ax = _axes(axes)
    for label in labels:
        x = np.sort(_ratios(scores, label, regime))
        if x.size == 0:
            continue
        y = np.arange(0, x.size + 1) / x.size  # from 0 at the smallest ratio up to 1
        ax.step(np.r_[x[0], x], y, where="post", label=label, linestyle="--" if label.startswith("defaults/") else "-")
    ax.axvline(1.0, color="0.5", linewidth=0.8)  # τ = 1: as good as the reference
    ax.set_xscale("log")
    ax.set_xlabel("τ: a run's cost over the reference's RMS ‖p‖ on its task (log)")
    ax.set_ylabel("share of tasks with ratio ≤ τ")
    ax.set_ylim(0.0, 1.02)
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(title)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small", loc="lower right")
    return figure, ax


def plot_tuned_vs_defaults(
    scores: Sequence[Mapping[str, Any]], controllers: Sequence[str], *, title: str = "", axes: Any = None
) -> tuple[Any, Any]:
    """Per task, each tuned controller's ratio (y) against its ratio at the defaults (x), log–log.

    Points below the diagonal are tasks that tuning improved.
    """
    figure, ax = _axes(axes)
    low, high = np.inf, 0.0
    for name in controllers:
        pairs = np.array(
            [
                (s["ratios"][f"defaults/{name}"], s["ratios"][f"tuned/{name}"])
                for s in scores
                if f"defaults/{name}" in s["ratios"] and f"tuned/{name}" in s["ratios"]
            ],
            dtype=float,
        )
        if pairs.size == 0:
            continue
        ax.scatter(pairs[:, 0], pairs[:, 1], s=14, label=name)
        low, high = min(low, pairs.min()), max(high, pairs.max())
    if high > 0:
        ax.plot([low, high], [low, high], color="0.5", linewidth=0.8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("ratio at the defaults")
    ax.set_ylabel("ratio at the tuned gains")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(title)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small")
    return figure, ax


def save_figure(figure: Any, path: str | Path) -> Path:
    """Write ``figure`` as a PNG atomically."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=90)
    return atomic_write(Path(path), lambda handle: handle.write(buffer.getvalue()))
