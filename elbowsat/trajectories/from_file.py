"""A trajectory from a planner's file: CSV or NPZ of t and q, optionally q̇ and q̈, interpolated at each sample."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from elbowsat.exceptions import TrajectoryError
from elbowsat.trajectories.spline import Spline

__all__ = ["FileTrajectory", "read_samples"]

Samples = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.float64] | None]


def read_samples(path: str | os.PathLike[str], nq: int, nv: int) -> Samples:
    """``(t, q, v, a)`` read from ``path``; ``v`` and ``a`` are None where the file does not give them.

    A ``.npz`` holds arrays ``t`` (n,), ``q`` (n, nq) and optionally ``v``, ``a`` (n, nv). Any other
    file is CSV: one row per sample, the columns t, then nq positions, then optionally nv velocities
    and nv accelerations; a first line that is not numbers (a header) and lines starting with ``#``
    are skipped.

    Raises:
        TrajectoryError: For a missing or unreadable file, a missing array, or a wrong number of columns.
    """
    file = Path(path)
    if not file.is_file():
        raise TrajectoryError(
            f"trajectory file not found: {file} (a relative path is taken from the scenario's folder)"
        )
    if file.suffix.lower() == ".npz":
        try:
            with np.load(file, allow_pickle=False) as data:
                arrays = {key: np.asarray(data[key], dtype=float) for key in data.files}
        except (OSError, ValueError) as exc:
            raise TrajectoryError(f"cannot read {file} as NPZ: {exc}") from exc
        for key in ("t", "q"):
            if key not in arrays:
                raise TrajectoryError(
                    f"{file.name} has no array {key!r} (it has {sorted(arrays)}): give t (n,), q (n, nq = {nq})"
                    f" and optionally v, a (n, nv = {nv})"
                )
        q = arrays["q"].reshape(len(arrays["q"]), -1) if arrays["q"].ndim == 1 else arrays["q"]
        return arrays["t"], q, arrays.get("v"), arrays.get("a")
    table = _read_csv(file)
    widths = {1 + nq: 0, 1 + nq + nv: 1, 1 + nq + 2 * nv: 2}
    if table.shape[1] not in widths:
        raise TrajectoryError(
            f"{file.name} has {table.shape[1]} columns: give t, then nq = {nq} positions, optionally nv = {nv}"
            f" velocities and nv accelerations ({', '.join(map(str, sorted(widths)))} columns)"
        )
    given = widths[table.shape[1]]
    v = table[:, 1 + nq : 1 + nq + nv] if given >= 1 else None
    a = table[:, 1 + nq + nv :] if given == 2 else None
    return table[:, 0], table[:, 1 : 1 + nq], v, a


def _read_csv(file: Path) -> NDArray[np.float64]:
    try:
        lines = [line for line in file.read_text(encoding="utf-8").splitlines() if line.strip()]
    except (OSError, UnicodeDecodeError) as exc:
        raise TrajectoryError(f"cannot read {file} as CSV text: {exc}") from exc
    lines = [line for line in lines if not line.lstrip().startswith("#")]
    rows = []
    for number, line in enumerate(lines):
        try:
            rows.append([float(x) for x in line.split(",")])
        except ValueError as exc:
            if number == 0:  # a header
                continue
            raise TrajectoryError(
                f"{file.name}: row {number + 1} is not numbers separated by commas: {line!r}"
            ) from exc
    widths = {len(row) for row in rows}
    if len(widths) > 1:
        raise TrajectoryError(f"{file.name}: the rows have different numbers of columns {sorted(widths)}")
    if not rows:
        raise TrajectoryError(f"{file.name} holds no samples: give rows of t, q[, v, a]")
    return np.array(rows, dtype=float)


class FileTrajectory(Spline):
    r"""A planner's samples of t and q (and q̇, q̈ when given), interpolated at every control period.

    Where the file gives only q, q̇_d and q̈_d are the derivatives of a C² cubic spline through the
    samples ("not-a-knot" ends: the file's own motion, not forced to rest); with q̇ the interpolant
    is the cubic Hermite through (q, q̇), and with q̇ and q̈ the quintic Hermite through all three,
    so the given values are met at every sample. The simulator evaluates it at t_k = k dt, whatever
    the file's own rate. After the last sample it holds the last point at rest.

    Args:
        model: The robot's model.
        path: The ``.csv`` or ``.npz`` file (see :func:`read_samples`).

    Raises:
        TrajectoryError: As :func:`read_samples` and :class:`~elbowsat.trajectories.spline.Spline`,
            naming the file.
    """

    kind = "file"

    def __init__(self, model: pin.Model, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        t, q, v, a = read_samples(self.path, model.nq, model.nv)
        super().__init__(model, t, q, v, a, clamped=False, where=self.path.name)
