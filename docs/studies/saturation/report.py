"""Helpers of the saturation study's markdown: number formats, geometric means, the grid's cells."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from studies.saturation.config import BASE_DT, BASELINES, GRID_PSIS, GRID_SCALES, GRID_TDS


def fmt(x: Any, spec: str = ".3g") -> str:
    """A number for the tables ('–' for None or nan)."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return format(x, spec)


def in_ms(x: float | None) -> str:
    """Seconds shown in ms."""
    return "–" if x is None else f"{x * 1e3:.0f}"


def geomean(values: list[float]) -> float:
    """Geometric mean."""
    return float(np.exp(np.mean(np.log(values)))) if values else float("nan")


def best_baseline(grid: dict[tuple, dict[str, Any]], cell: tuple, Lambda: float | None) -> tuple[str, float]:
    """The baseline with the lower RMS among those that did not diverge, and that RMS."""
    options = []
    for name in BASELINES:
        m = grid[(*cell, BASE_DT, name, Lambda)]["metrics"]
        if not m["diverged"]:
            options.append((m["rms_tracking_error"], name))
    if not options:
        return "none", float("nan")
    rms, name = min(options)
    return name, rms


def grid_cells() -> list[tuple[float, float, float]]:
    """The (t_d, ū scale, ψ) cells of the grid, in table order."""
    return [(td, scale, psi) for td in GRID_TDS for scale in GRID_SCALES for psi in GRID_PSIS]


def grid_rms(grid: dict[tuple, dict], cell: tuple, name: str, Lambda: float | None = None) -> float:
    """RMS ‖p‖ of a grid run at Δt = 1 ms; nan if it diverged."""
    m = grid[(*cell, BASE_DT, name, Lambda)]["metrics"]
    return float("nan") if m["diverged"] else float(m["rms_tracking_error"])


def spread(values: list[tuple[float, tuple]]) -> tuple[float, float, tuple]:
    """Geometric mean, worst (largest) value and the cell of the worst, over the finite values."""
    finite = [(v, c) for v, c in values if math.isfinite(v)]
    worst = max(finite)
    return geomean([v for v, _ in finite]), worst[0], worst[1]


def cell_text(cell: tuple) -> str:
    """A grid cell in words."""
    return f"t_d = {cell[0]:g} s, ū scale {cell[1]:g}, ψ = {cell[2]:g}"
