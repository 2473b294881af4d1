"""A piecewise-polynomial motion through timed configurations, in the tangent space of the first one.

The base of :class:`~elbowsat.trajectories.waypoints.Waypoints` (a C² spline through a few points) and
:class:`~elbowsat.trajectories.from_file.FileTrajectory` (a planner's samples). Both check their
samples the same way (:func:`check_samples`) and are evaluated by :class:`Spline`.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import BPoly, CubicSpline, PPoly

from elbowsat.exceptions import TrajectoryError
from elbowsat.trajectories.base import Reference, Trajectory

__all__ = ["Spline", "check_samples"]

#: Points per interval between two samples at which the spline is checked against the joint limits.
LIMIT_CHECKS_PER_INTERVAL = 16


def check_samples(
    model: pin.Model, times: ArrayLike, points: Iterable[ArrayLike], where: str
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``times`` (n,) and ``points`` (n, nq) as arrays, or a one-line :class:`TrajectoryError` naming ``where``.

    The times must be finite, start at 0 s and increase strictly; there must be one point per time,
    nq finite entries each, every one inside the limits of a joint with finite limits.

    Args:
        model: The robot's model (its nq and position limits).
        times: Sample times in s.
        points: Configurations, one row per time.
        where: What the error names: ``trajectory.times``'s table, or the file.
    """
    t = np.asarray(times, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise TrajectoryError(f"{where}: give at least 2 times in one list, got {np.shape(times)}")
    if not np.all(np.isfinite(t)):
        raise TrajectoryError(f"{where}: times[{int(np.argmin(np.isfinite(t)))}] is not finite: give times in s")
    if t[0] != 0.0:
        raise TrajectoryError(f"{where}: the first time must be 0 s (the run starts at the first point), got {t[0]:g}")
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0)) + 1
        raise TrajectoryError(
            f"{where}: times must increase: times[{k}] = {t[k]:g} s follows times[{k - 1}] = {t[k - 1]:g} s;"
            " give each point a later time than the one before"
        )
    rows = [np.asarray(row, dtype=float).ravel() for row in points]
    if len(rows) != t.size:
        raise TrajectoryError(f"{where}: {len(rows)} points for {t.size} times: give one point per time")
    for k, row in enumerate(rows):
        if row.size != model.nq:
            raise TrajectoryError(
                f"{where}: point {k} has {row.size} entries, the robot has nq = {model.nq}:"
                " give one entry per configuration coordinate (a continuous joint takes cos θ, sin θ)"
            )
        if not np.all(np.isfinite(row)):
            raise TrajectoryError(f"{where}: point {k} is not finite ({row.tolist()}): give numbers")
    q = np.array(rows)
    for j, lo, hi, name in _limited_joints(model):
        outside = np.flatnonzero((q[:, j] < lo) | (q[:, j] > hi))
        if outside.size:
            k = int(outside[0])
            raise TrajectoryError(
                f"{where}: point {k} puts joint {name!r} at {q[k, j]:g}, outside its limits [{lo:g}, {hi:g}]:"
                " move it inside, or widen the URDF's <limit>"
            )
    return t, q


def _limited_joints(model: pin.Model) -> list[tuple[int, float, float, str]]:
    """(q index, lower, upper with a little slack, name) of each one-coordinate joint with finite limits."""
    joints = []
    for i in range(1, model.njoints):
        if model.nqs[i] != 1 or model.nvs[i] != 1:
            continue
        k = model.idx_qs[i]
        lo, hi = float(model.lowerPositionLimit[k]), float(model.upperPositionLimit[k])
        if np.isfinite(lo) and np.isfinite(hi) and lo < hi:
            slack = 1e-9 * max(1.0, hi - lo)
            joints.append((k, lo - slack, hi + slack, str(model.names[i])))
    return joints


class Spline(Trajectory):
    r"""q_d(t) = q_0 ⊕ d(t), with d a piecewise polynomial in the tangent space at the first sample.

    ``d`` passes through d_k = Σ_{i≤k} (q_i ⊖ q_{i−1}) at each time (⊕, ⊖ are ``pin.integrate`` and
    ``pin.difference``, so continuous joints unwrap); q̇_d = ḋ and q̈_d = d̈. After the last time
    the motion holds the last point at rest.

    Args:
        model: The robot's model.
        times: Sample times in s, (n,), from 0, increasing.
        points: Configurations (n, nq), checked by :func:`check_samples`.
        velocities: q̇ at each time (n, nv) in rad/s, or None.
        accelerations: q̈ at each time (n, nv) in rad/s², or None (only with ``velocities``).
        clamped: Without velocities, start and end at rest (True) or leave the ends free
            ("not-a-knot", False).
        where: What errors name.

    Raises:
        TrajectoryError: On a bad sample (see :func:`check_samples`), a wrong velocity width, or
            a spline that leaves a joint's limits between the samples.
    """

    def __init__(
        self,
        model: pin.Model,
        times: ArrayLike,
        points: Iterable[ArrayLike],
        velocities: ArrayLike | None = None,
        accelerations: ArrayLike | None = None,
        *,
        clamped: bool = True,
        where: str = "trajectory",
    ) -> None:
        self.model = model
        t, q = check_samples(model, times, points, where)
        self.times, self.q0, self.qf, self.td = t, q[0], q[-1], float(t[-1])
        steps = [np.asarray(pin.difference(model, a, b)) for a, b in itertools.pairwise(q)]
        d = np.vstack([np.zeros(model.nv), np.cumsum(steps, axis=0)])  # [rad], (n, nv)
        if accelerations is not None and velocities is None:
            raise TrajectoryError(f"{where}: accelerations a need velocities v: give v too, or neither")
        derivatives = [d]
        for values, name in ((velocities, "v"), (accelerations, "a")):
            if values is not None:
                derivatives.append(self._rows(values, t.size, where, name))
        if len(derivatives) == 1:
            self._d: PPoly = CubicSpline(t, d, axis=0, bc_type="clamped" if clamped else "not-a-knot")
        else:  # Hermite: cubic through (q, v), quintic through (q, v, a); C¹ and C² at the samples
            per_joint = [
                PPoly.from_bernstein_basis(BPoly.from_derivatives(t, np.stack([x[:, j] for x in derivatives], axis=1)))
                for j in range(model.nv)
            ]
            self._d = PPoly(np.stack([p.c for p in per_joint], axis=-1), t)
        self._v, self._a = self._d.derivative(1), self._d.derivative(2)
        self._check_limits(where)

    def _rows(self, values: ArrayLike, n: int, where: str, name: str) -> NDArray[np.float64]:
        x = np.asarray(values, dtype=float)
        if x.shape != (n, self.model.nv):
            raise TrajectoryError(
                f"{where}: {name} must have one row of nv = {self.model.nv} entries per time, got shape {x.shape}"
            )
        if not np.all(np.isfinite(x)):
            raise TrajectoryError(f"{where}: {name} is not finite at row {int(np.argmin(np.isfinite(x).all(1)))}")
        return x

    def _check_limits(self, where: str) -> None:
        fractions = np.linspace(0.0, 1.0, LIMIT_CHECKS_PER_INTERVAL, endpoint=False)
        grid = (self.times[:-1, None] + np.diff(self.times)[:, None] * fractions).ravel()
        q = self.sample(grid).q
        for j, lo, hi, name in _limited_joints(self.model):
            outside = np.flatnonzero((q[:, j] < lo) | (q[:, j] > hi))
            if outside.size:
                k = int(outside[0])
                raise TrajectoryError(
                    f"{where}: the spline takes joint {name!r} to {q[k, j]:.4g} at t = {grid[k]:.3g} s, outside its"
                    f" limits [{lo:.4g}, {hi:.4g}]: add a point there, move the points away from the limit, or give"
                    " them more time"
                )

    def __call__(self, t: float) -> Reference:
        """The reference at time ``t`` in s (the row of :meth:`sample` at ``t``)."""
        ref = self.sample(np.array([t], dtype=float))
        return Reference(ref.q[0], ref.v[0], ref.a[0])

    def sample(self, times: NDArray[np.float64]) -> Reference:
        """q_d (n, nq), q̇_d and q̈_d (n, nv) at ``times`` in s; held at rest after the last sample."""
        t = np.clip(np.asarray(times, dtype=float), 0.0, self.td)
        d = np.asarray(self._d(t)).reshape(t.size, -1)
        v = np.asarray(self._v(t)).reshape(t.size, -1)
        a = np.asarray(self._a(t)).reshape(t.size, -1)
        after = np.asarray(times, dtype=float) >= self.td
        v[after] = 0.0
        a[after] = 0.0
        if self.model.nq == self.model.nv:
            q = self.q0 + d
        else:
            q = np.array([pin.integrate(self.model, self.q0, row) for row in d]).reshape(t.size, -1)
        return Reference(q, v, a)
