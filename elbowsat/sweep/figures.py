"""The sweep's figures: ρ per controller as a box plot, and ρ against one swept key.

ρ is the RMS ratio to the better baseline of :mod:`elbowsat.sweep.summary`. matplotlib is
imported only here, when the figures are drawn.
"""

from __future__ import annotations

import io
import math
import os
from collections import defaultdict
from pathlib import Path
from typing import Any

from elbowsat._io import atomic_write
from elbowsat.sweep.spec import SweepSpec
from elbowsat.sweep.summary import Ratio, rms_ratios

__all__ = ["BOX_FIGURE", "KEY_FIGURE", "figure_key", "save_sweep_figures"]

BOX_FIGURE = "sweep_ratio_box.png"
KEY_FIGURE = "sweep_ratio_vs_key.png"


def figure_key(spec: SweepSpec) -> str | None:
    """The swept key drawn against ρ: the first one whose values are numbers, else None."""
    for key in spec.grid:
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in spec.grid[key]):
            return key
    for key, dist in spec.random.items():
        if dist.kind != "choice" and all(not getattr(p, "shape", ()) for p in dist.params):
            return key
    return None


def _save(figure: Any, path: Path) -> Path:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=90)
    return atomic_write(path, lambda handle: handle.write(buffer.getvalue()))


def save_sweep_figures(directory: str | os.PathLike[str], spec: SweepSpec) -> list[Path]:
    """Draw the two figures into ``directory`` from its table; none when no ρ can be computed.

    Returns:
        The paths written: ``sweep_ratio_box.png`` and, when a swept key is numeric,
        ``sweep_ratio_vs_key.png``.
    """
    from matplotlib.figure import Figure

    folder = Path(directory)
    ratios = rms_ratios(folder, spec.swept_keys)
    by_controller: dict[str, list[Ratio]] = defaultdict(list)
    for ratio in ratios:
        by_controller[ratio.controller].append(ratio)
    if not by_controller:
        return []
    names = [name for name in spec.controllers if name in by_controller]
    written = []

    figure = Figure(figsize=(1.6 + 1.3 * len(names), 3.6), layout="constrained")
    axes = figure.add_subplot()
    finite = [[r.value for r in by_controller[name] if math.isfinite(r.value)] for name in names]
    labels = []
    for name, values in zip(names, finite, strict=True):
        lost = len(by_controller[name]) - len(values)
        labels.append(f"{name}\n({lost} diverged)" if lost else name)
    axes.boxplot([values or [math.nan] for values in finite], tick_labels=labels)
    axes.axhline(1.0, color="0.5", linewidth=0.8, linestyle="--")
    axes.set_yscale("log")
    axes.set_ylabel("RMS ‖p‖ / the better of\nslotine-li and sadegh-horowitz")  # two lines: 3.6 in hold them
    axes.set_title(f"{len(ratios) // max(len(names), 1)} scenarios × seeds")
    written.append(_save(figure, folder / BOX_FIGURE))

    key = figure_key(spec)
    if key is not None:
        figure = Figure(figsize=(6.0, 3.6), layout="constrained")
        axes = figure.add_subplot()
        for name in names:
            points = [(r.swept[key], r.value) for r in by_controller[name] if math.isfinite(r.value)]
            if points:
                x, y = zip(*points, strict=True)
                axes.plot(x, y, "o", markersize=3, alpha=0.6, label=name)
        axes.axhline(1.0, color="0.5", linewidth=0.8, linestyle="--")
        axes.set_yscale("log")
        axes.set_xlabel(key)
        axes.set_ylabel("RMS ratio to the better baseline")
        axes.legend(fontsize="small")
        written.append(_save(figure, folder / KEY_FIGURE))
    return written
