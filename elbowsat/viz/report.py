"""The plots of a report page, as data: which curves, on which time grid, against which bounds.

:func:`report_data` turns the runs of a replay into a JSON document that the page's script
(``assets/report.js``) draws with uPlot, every chart on the run's time axis and one time cursor.

A single run gets its positions q with q_d; the tracking error ‖p‖; the torques u_i / ū_i with
the required control v_i / ū_i before saturation, against ±1 (±ū); θ̂ with the plant's true
base parameters (``info.theta_true``) where known; r; and η. A comparison gets one curve per
controller: the position and the torque of the joint chosen on the page, ‖p‖, the relative error
‖θ̂ − θ‖ / ‖θ‖ (‖θ̂‖ when θ is unknown), ‖r‖ and ‖η‖.

Long runs are decimated by min–max buckets: at most :data:`BUCKETS` buckets per run, each drawn
as its smallest and its largest sample, so that saturation and chattering keep their envelope on
a plot a thousand pixels wide.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from elbowsat.sim.result import SimulationResult

__all__ = ["BUCKETS", "COLORS", "report_data"]

#: Buckets of the min–max decimation: each run is drawn with at most twice as many points.
BUCKETS = 800
#: Curve colours, one per joint or per controller (Tableau 10).
COLORS = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
    "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
)  # fmt: skip
_DASH = [6, 4]


def report_data(runs: Sequence[tuple[str, SimulationResult]], title: str, *, speed: float, loop: bool) -> str:
    """The page's plots as a JSON text.

    Args:
        runs: The runs by label, in the order of the robots in the scene.
        title: The page's title.
        speed: Playback speed (1 is real time).
        loop: Whether playback repeats.

    Returns:
        JSON with ``title``, ``speed``, ``loop``, ``end`` (s of run time), ``joints`` (names, for the
        joint chooser of a comparison, else null) and ``charts``: each with ``id``, ``title``,
        ``unit``, ``x`` (s), ``series`` (``label``, ``color``, ``dash``, ``joint``, ``data``),
        ``lines`` (horizontal bounds) and ``range``.
    """
    t = _common_time([run for _, run in runs])
    pick = _buckets(len(t))
    grid: list[NDArray[np.float64]] = []  # every curve, aligned on t, then decimated together
    charts = _single(runs[0][1], t, grid) if len(runs) == 1 else _comparison(runs, t, grid)
    x = t[pick.x] - t[0] if len(t) else t
    arrays = [_decimate(y, pick) for y in grid]
    ends = [float(run.t[-1] - run.t[0]) for _, run in runs if len(run.t)]
    document = {
        "title": title,
        "speed": float(speed),
        "loop": bool(loop),
        "end": max(ends, default=0.0),
        "joints": _joint_names(runs[0][1]) if len(runs) > 1 else None,
        "runs": [label for label, _ in runs],
        "x": "@x@",
        "charts": charts,
    }
    text = json.dumps(document, ensure_ascii=False, allow_nan=False)
    numbers = {"x": _numbers(x, "%.6g"), **{str(k): _numbers(y) for k, y in enumerate(arrays)}}
    return re.sub(r'"@(x|\d+)@"', lambda match: numbers[match.group(1)], text)


# --- single run --------------------------------------------------------------------------------


def _single(run: SimulationResult, t: NDArray[np.float64], grid: list[NDArray[np.float64]]) -> list[dict[str, Any]]:
    names = _joint_names(run)
    charts = []
    nv = run.p.shape[1]
    if nv and run.q.shape[1] == nv == run.q_d.shape[1]:
        series = []
        for i, name in enumerate(names):
            series.append(_curve(grid, f"q{i + 1} {name}", _aligned(run.q[:, i], run, t), COLORS[i % 10]))
            series.append(_curve(grid, f"q_d{i + 1}", _aligned(run.q_d[:, i], run, t), COLORS[i % 10], dash=True))
        charts.append(_chart("positions", "Positions q (solid) and desired q_d (dashed)", "rad", series))
    elif nv:  # nq ≠ nv: the error per joint
        series = [
            _curve(grid, f"p{i + 1} {n}", _aligned(run.p[:, i], run, t), COLORS[i % 10]) for i, n in enumerate(names)
        ]
        charts.append(_chart("positions", "Tracking error p = q ⊖ q_d per joint", "rad", series))
    if nv:
        norm = np.linalg.norm(run.p, axis=1)
        charts.append(
            _chart("error", "Tracking error ‖p‖", "rad", [_curve(grid, "‖p‖", _aligned(norm, run, t), COLORS[0])])
        )
    if run.u.shape[1]:
        charts.append(_torques(run, t, grid, names))
    if run.theta_hat.size:
        charts.append(_estimates(run, t, grid))
    for key, title, unit in (("r", "Filtered error r of (5)", "rad/s"), ("eta", "Auxiliary state η of (16)", "rad/s")):
        values = getattr(run, key)
        if values.size:
            series = [
                _curve(grid, f"{key}{i + 1} {name}", _aligned(values[:, i], run, t), COLORS[i % 10])
                for i, name in enumerate(names)
            ]
            charts.append(_chart(key, title, unit, series))
    return charts


def _torques(run: SimulationResult, t: NDArray[np.float64], grid: list[Any], names: list[str]) -> dict[str, Any]:
    """u_i / ū_i (solid) and v_i / ū_i before saturation (dashed), against ±1."""
    limit = run.torque_limit
    series, peak = [], 1.0
    for i, name in enumerate(names):
        u = run.u[:, i] / limit[i]
        series.append(_curve(grid, f"u{i + 1}/ū{i + 1} {name}", _aligned(u, run, t), COLORS[i % 10], scale=limit[i]))
        peak = max(peak, float(np.nanmax(np.abs(u), initial=0.0)))
        if run.v_cmd.shape[1]:
            v = run.v_cmd[:, i] / limit[i]
            series.append(
                _curve(grid, f"v{i + 1}/ū{i + 1}", _aligned(v, run, t), COLORS[i % 10], dash=True, scale=limit[i])
            )
            finite = v[np.isfinite(v)]
            peak = max(peak, float(np.abs(finite).max(initial=0.0)))
    bound = min(max(1.15, 1.05 * peak), 3.0)  # v beyond 3 ū is clipped, the bounds stay visible
    lines = [{"y": 1.0, "label": "+ū"}, {"y": -1.0, "label": "−ū"}]
    title = "Torques u/ū (solid) and v/ū before saturation (dashed); the bounds ±ū at ±1"
    return _chart("torque", title, "× ū", series, lines=lines, range_=[-bound, bound])


def _estimates(run: SimulationResult, t: NDArray[np.float64], grid: list[Any]) -> dict[str, Any]:
    theta = run.theta_hat
    truth = run.info.theta_true
    names = (run.info.controller_settings or {}).get("parameter_names") or []
    series = []
    for k in range(theta.shape[1]):
        name = str(names[k]) if k < len(names) else f"θ{k + 1}"
        color = COLORS[k % 10]
        series.append(_curve(grid, f"θ̂{k + 1} {name}", _aligned(theta[:, k], run, t), color))
        if truth is not None and len(truth) == theta.shape[1]:
            flat = np.full(len(t), float(truth[k]))
            series.append(_curve(grid, f"θ{k + 1} true", flat, color, dash=True))
    known = "true values dashed" if truth is not None else "true values unknown"
    title = f"Estimates θ̂ of the {theta.shape[1]} base parameters ({known}; SI units: kg, kg·m, kg·m²)"
    return _chart("theta", title, "SI", series)


# --- comparison --------------------------------------------------------------------------------


def _comparison(
    runs: Sequence[tuple[str, SimulationResult]], t: NDArray[np.float64], grid: list[Any]
) -> list[dict[str, Any]]:
    first = runs[0][1]
    names = _joint_names(first)
    nv = len(names)
    positions, torques, errors, thetas, rs, etas = [], [], [], [], [], []
    same = first.q.shape[1] == nv
    for i in range(nv):
        desired = first.q_d[:, i] if same else np.zeros(len(first.t))
        positions.append(
            _curve(grid, f"desired q_d{i + 1}", _aligned(desired, first, t), "#000000", dash=True, joint=i)
        )
    theta_title = "‖θ̂‖"
    for c, (label, run) in enumerate(runs):
        color = COLORS[c % 10]
        limit = run.torque_limit
        for i in range(nv):
            q = run.q[:, i] if same else run.p[:, i]
            positions.append(_curve(grid, label, _aligned(q, run, t), color, joint=i))
            torques.append(
                _curve(grid, label, _aligned(run.u[:, i] / limit[i], run, t), color, joint=i, scale=limit[i])
            )
        errors.append(_curve(grid, label, _aligned(np.linalg.norm(run.p, axis=1), run, t), color))
        if run.theta_hat.size:
            true = run.info.theta_true
            theta = run.theta_hat
            if true is not None and len(true) == theta.shape[1]:
                value = np.linalg.norm(theta - true, axis=1) / max(float(np.linalg.norm(true)), 1e-12)
                theta_title = "Relative parameter error ‖θ̂ − θ‖ / ‖θ‖ (θ: the plant's true base parameters)"
            else:
                value = np.linalg.norm(theta, axis=1)
            thetas.append(_curve(grid, label, _aligned(value, run, t), color))
        if run.r.size:
            rs.append(_curve(grid, label, _aligned(np.linalg.norm(run.r, axis=1), run, t), color))
        if run.eta.size:
            etas.append(_curve(grid, label, _aligned(np.linalg.norm(run.eta, axis=1), run, t), color))
    title = "Position of the chosen joint: q per controller, desired q_d dashed" if same else "Tracking error p"
    charts = [_chart("positions", title, "rad", positions)]
    charts.append(_chart("error", "Tracking error ‖p‖ per controller", "rad", errors))
    bound = [{"y": 1.0, "label": "+ū"}, {"y": -1.0, "label": "−ū"}]
    charts.append(
        _chart("torque", "Torque u/ū of the chosen joint per controller; the bounds ±ū at ±1", "× ū", torques,
               lines=bound, range_=[-1.15, 1.15])
    )  # fmt: skip
    if thetas:
        charts.append(_chart("theta", theta_title, "ratio" if theta_title.startswith("Relative") else "SI", thetas))
    if rs:
        charts.append(_chart("r", "Filtered error ‖r‖ of (5) per controller", "rad/s", rs))
    if etas:
        charts.append(_chart("eta", "Auxiliary state ‖η‖ of (16) per controller", "rad/s", etas))
    return charts


# --- helpers -----------------------------------------------------------------------------------


def _chart(
    id_: str,
    title: str,
    unit: str,
    series: list[dict[str, Any]],
    *,
    lines: list[dict[str, Any]] | None = None,
    range_: list[float] | None = None,
) -> dict[str, Any]:
    return {"id": id_, "title": title, "unit": unit, "series": series, "lines": lines or [], "range": range_}


def _curve(
    grid: list[Any],
    label: str,
    y: NDArray[np.float64],
    color: str,
    *,
    dash: bool = False,
    joint: int | None = None,
    scale: float | None = None,
) -> dict[str, Any]:
    """A curve whose data is placeholder ``@k@`` for the k-th array of ``grid`` (filled in at the end)."""
    grid.append(np.asarray(y, dtype=float))
    curve: dict[str, Any] = {
        "label": label,
        "color": color,
        "dash": _DASH if dash else None,
        "data": f"@{len(grid) - 1}@",
    }
    if joint is not None:
        curve["joint"] = joint
    if scale is not None:  # the legend shows value × scale, in N·m
        curve["scale"] = float(scale)
    return curve


def _joint_names(run: SimulationResult) -> list[str]:
    nv = run.p.shape[1] or run.q.shape[1]
    names = run.info.joint_names
    return [str(n) for n in names] if names and len(names) == nv else [f"joint {i + 1}" for i in range(nv)]


def _common_time(runs: Sequence[SimulationResult]) -> NDArray[np.float64]:
    """The time axis of the page: the samples of the longest run."""
    return np.asarray(max((run.t for run in runs), key=len), dtype=float)


def _aligned(y: NDArray[np.float64], run: SimulationResult, t: NDArray[np.float64]) -> NDArray[np.float64]:
    """``y`` on the page's time axis: as is when the run's samples are its first ones, else interpolated."""
    own = np.asarray(run.t, dtype=float)
    y = np.asarray(y, dtype=float)
    if len(own) <= len(t) and np.allclose(own, t[: len(own)]):
        return np.concatenate([y, np.full(len(t) - len(own), np.nan)])
    finite = np.isfinite(y)
    out = np.interp(t, own[finite], y[finite]) if finite.any() else np.full(len(t), np.nan)
    out[(t < own[0]) | (t > own[finite][-1] if finite.any() else True)] = np.nan
    return out


class _Pick:
    """Where the decimated points come from: their x indices, and the buckets' shape."""

    def __init__(self, n: int, size: int) -> None:
        self.n, self.size = n, size
        buckets = -(-n // size) if n else 0
        starts = np.arange(buckets) * size
        if size == 1:
            self.x = starts
        else:
            self.x = np.stack([starts, np.minimum(starts + size // 2, n - 1)], axis=1).ravel()


def _buckets(n: int) -> _Pick:
    return _Pick(n, 1 if n <= 2 * BUCKETS else -(-n // BUCKETS))


def _decimate(y: NDArray[np.float64], pick: _Pick) -> NDArray[np.float64]:
    """Each bucket's smallest and largest value, in the order they occur (all values if small)."""
    if pick.size == 1:
        return y
    buckets = len(pick.x) // 2
    padded = np.full(buckets * pick.size, np.nan)
    padded[: len(y)] = y
    block = padded.reshape(buckets, pick.size)
    finite = np.isfinite(block)
    low = np.where(finite, block, np.inf).argmin(axis=1)
    high = np.where(finite, block, -np.inf).argmax(axis=1)
    rows = np.arange(buckets)
    first, second = np.minimum(low, high), np.maximum(low, high)
    out = np.stack([block[rows, first], block[rows, second]], axis=1)
    out[~finite.any(axis=1)] = np.nan
    return out.ravel()


def _numbers(y: NDArray[np.float64], fmt: str = "%.5g") -> str:
    """A JSON array of ``y`` with 5 significant digits; NaN and ±inf become null (a gap)."""
    values = np.asarray(y, dtype=float)
    text = np.char.mod(fmt, np.nan_to_num(values, nan=0.0, posinf=0.0, neginf=0.0))
    text[~np.isfinite(values)] = "null"
    return "[" + ",".join(text.tolist()) + "]"
