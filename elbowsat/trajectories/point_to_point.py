"""Point-to-point motion along the geodesic from q0 to qf with a time-scaling s(t)."""

from __future__ import annotations

from abc import abstractmethod

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from elbowsat._validation import as_vector
from elbowsat.exceptions import TrajectoryError
from elbowsat.trajectories.base import Reference, Trajectory

__all__ = ["MIN_DURATION", "PointToPoint"]

#: Shortest motion t_d in s: the reference's acceleration, ∝ 1/t_d², stays a finite number.
MIN_DURATION = 1e-6


class PointToPoint(Trajectory):
    r"""Rest-to-rest motion q_d(t) = q0 ⊕ s(t/t_d) (qf ⊖ q0), holding qf for t ≥ t_d.

    ⊕ and ⊖ are ``pin.integrate`` and ``pin.difference``, so continuous joints (nq ≠ nv) are
    handled; for revolute joints this is q0 + s (qf − q0). Subclasses give the scaling s(τ) on
    [0, 1] with s(0) = 0 and s(1) = 1, and its first two derivatives.

    Args:
        model: Pinocchio model, for ⊕ and ⊖.
        q0: Initial configuration, shape (nq,).
        qf: Final configuration, shape (nq,).
        td: Duration t_d of the motion in s.
    """

    def __init__(self, model: pin.Model, q0: ArrayLike, qf: ArrayLike, td: float) -> None:
        self.model = model
        self.q0 = as_vector(q0, model.nq, "q0")
        self.qf = as_vector(qf, model.nq, "qf")
        if not (np.isfinite(td) and td >= MIN_DURATION):
            raise TrajectoryError(
                f"td must be a positive duration of at least {MIN_DURATION:g} s (q̈_d grows as 1/t_d²), got {td:.3g}"
            )
        self.td = float(td)
        self.delta = np.asarray(pin.difference(model, self.q0, self.qf))  # [rad], shape (nv,)

    @abstractmethod
    def scaling(self, tau: float) -> tuple[float, float, float]:
        """s(τ), ds/dτ and d²s/dτ² at τ ∈ [0, 1]."""

    def __call__(self, t: float) -> Reference:
        """The reference at time ``t`` in s."""
        tau = min(max(t / self.td, 0.0), 1.0)
        s, ds, dds = self.scaling(tau)
        if t >= self.td:
            ds = dds = 0.0
        q = (
            self.q0 + s * self.delta
            if self.model.nq == self.model.nv
            else np.asarray(pin.integrate(self.model, self.q0, s * self.delta))
        )
        return Reference(q, (ds / self.td) * self.delta, (dds / self.td**2) * self.delta)

    def sample(self, times: NDArray[np.float64]) -> Reference:
        """The references at every time of ``times``, stacked by row; row k is ``self(times[k])`` bit for bit.

        s(τ) and its derivatives are evaluated by :meth:`scaling` on each τ < 1 (in Python floats,
        exactly as :meth:`__call__` does: numpy's vectorised powers round differently from
        ``float.__pow__`` in the last bit), once for the rest, where τ = 1; the rows are then
        formed by array arithmetic, ⊕ by ``pin.integrate`` row by row when nq ≠ nv.

        Args:
            times: Times in s, shape (n,).

        Returns:
            q_d (n, nq), q̇_d (n, nv) and q̈_d (n, nv).
        """
        t = np.asarray(times, dtype=float)
        tau = np.minimum(np.maximum(t / self.td, 0.0), 1.0)
        moving = tau < 1.0
        scaled = np.empty((t.size, 3))
        if moving.any():
            scaled[moving] = [self.scaling(x) for x in tau[moving].tolist()]
        scaled[~moving] = self.scaling(1.0)
        scaled[t >= self.td, 1:] = 0.0
        s, ds, dds = scaled[:, 0:1], scaled[:, 1:2], scaled[:, 2:3]
        delta = self.delta
        if self.model.nq == self.model.nv:
            q = self.q0 + s * delta
        else:
            q = np.array([pin.integrate(self.model, self.q0, step) for step in s * delta]).reshape(t.size, -1)
        return Reference(q, (ds / self.td) * delta, (dds / self.td**2) * delta)

    def positions(self, times: NDArray[np.float64]) -> NDArray[np.float64]:
        """q_d at each time, shape (len(times), nq)."""
        return np.array([self(float(t)).q for t in times])
