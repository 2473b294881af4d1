"""Rigid-body dynamics D(q), C(q, q̇) and G(q) of eq. (1), from Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

__all__ = ["Dynamics"]


class Dynamics:
    r"""The terms of the manipulator equation (1) for one Pinocchio model.

    .. math:: D(q)\,\ddot q + C(q, \dot q)\,\dot q + G(q) = \tau

    C is built from Christoffel symbols (``computeCoriolisMatrix``), so that Ḋ − 2C is
    skew-symmetric (Property 1 ii). Each method returns a new array.

    Args:
        model: Pinocchio model. The object keeps its own ``data``.
    """

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.data = model.createData()

    def mass_matrix(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Inertia matrix D(q) from ``crba``, symmetrised, shape (nv, nv), in kg·m² for revolute joints."""
        upper = pin.crba(self.model, self.data, q)
        return np.triu(upper) + np.triu(upper, 1).T

    def coriolis_matrix(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        """Coriolis and centrifugal matrix C(q, q̇), shape (nv, nv), in N·m·s for revolute joints."""
        return np.array(pin.computeCoriolisMatrix(self.model, self.data, q, v))

    def gravity(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Gravity torque G(q), shape (nv,), in N·m."""
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, q))

    def inverse_dynamics(
        self, q: NDArray[np.float64], v: NDArray[np.float64], a: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Torque D(q) a + C(q, v) v + G(q) by RNEA, shape (nv,), in N·m."""
        return np.array(pin.rnea(self.model, self.data, q, v, a))

    def forward_dynamics(
        self, q: NDArray[np.float64], v: NDArray[np.float64], tau: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Acceleration q̈ = D⁻¹(τ − C v − G) by ABA, shape (nv,), in rad/s²."""
        return np.array(pin.aba(self.model, self.data, q, v, tau))

    def mass_matrix_derivative(
        self, q: NDArray[np.float64], v: NDArray[np.float64], step: float = 1e-6
    ) -> NDArray[np.float64]:
        """Ḋ(q, q̇) by a central difference along q̇, shape (nv, nv); for checks and tests."""
        plus = self.mass_matrix(pin.integrate(self.model, q, step * v))
        minus = self.mass_matrix(pin.integrate(self.model, q, -step * v))
        return (plus - minus) / (2.0 * step)
