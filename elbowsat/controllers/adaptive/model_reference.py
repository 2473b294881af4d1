r"""The ISS model reference (16) and Lemma 1's bound, as it holds (ERRATA 14) and as printed (19).

The compiled twins of :meth:`ModelReference.maps`, :meth:`ReferenceMaps.eta_dot` and
:meth:`ReferenceMaps.eta_ddot` have those names in :mod:`elbowsat.controllers.adaptive.kernel`
(``reference_maps``, ``eta_dot``, ``eta_ddot``); :meth:`ReferenceMaps.step` is part of its
``implicit_step``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray
from scipy.linalg import lapack

__all__ = ["ModelReference", "ReferenceMaps", "lemma1_gain", "lemma1_gain_printed"]


class ReferenceMaps(NamedTuple):
    r"""The model reference (16) at one sample, as affine maps of δ.

    With the configuration and velocity of the sample held,

    .. math::
        \dot\eta(\delta) = A\,\delta + c, \qquad A = D_0^{-1}\Psi_0, \quad
        c = B\eta, \quad B = -D_0^{-1}(C_0 + K).

    Attributes:
        A: D0⁻¹Ψ0, shape (nv, nv).
        B: −D0⁻¹(C0 + K), shape (nv, nv).
        c: Bη, shape (nv,).
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    c: NDArray[np.float64]

    def eta_dot(self, delta: NDArray[np.float64]) -> NDArray[np.float64]:
        """η̇ of (16) for the deficit δ, in rad/s², shape (nv,)."""
        return self.A @ delta + self.c

    def eta_ddot(self, eta_dot: NDArray[np.float64]) -> NDArray[np.float64]:
        r"""η̈ of (16) differentiated with δ held over the sample (zero-order hold), shape (nv,).

        .. math:: \ddot\eta = -D_0^{-1}(C_0 + K)\,\dot\eta = B\dot\eta

        The terms Ḋ0η̇ and Ċ0η, of the order of ‖q̇‖ times the above, are neglected.
        """
        return self.B @ eta_dot

    def step(
        self,
        eta: NDArray[np.float64],
        delta: NDArray[np.float64],
        dt: float,
        delta_gain: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        r"""η after one period of (16), by the linearly implicit Euler step.

        The deficit at the end of the period may depend on η there, δ⁺ = δ + G η⁺ (``delta_gain`` G,
        0 by default: δ held). The step solves

        .. math:: (I - \Delta t\,B - \Delta t\,A G)\,\eta_{k+1} = \eta_k + \Delta t\,A\,\delta_k

        which for G = 0 is :math:`(D_0 + \Delta t(C_0 + K))\,\eta_{k+1} = D_0\eta_k + \Delta t\,\Psi_0\delta_k`.
        Unlike forward Euler it is stable for every period: the modes of −D0⁻¹(C0 + K) reach a few
        thousand s⁻¹ on Panda in fast saturated motion, where forward Euler at 1 ms diverges.
        A singular system (non-finite maps) gives NaN, which the controller's next sample reports.

        Args:
            eta: η at the start of the period, shape (nv,).
            delta: Deficit δ of (17) (its part that does not depend on η⁺), in N·m, shape (nv,).
            dt: Period in s.
            delta_gain: G = ∂δ⁺/∂η⁺, shape (nv, nv), or None for 0.
        """
        system = np.eye(eta.size) - dt * self.B
        if delta_gain is not None:
            system -= dt * (self.A @ delta_gain)
        # LAPACK's gesv directly: numpy.linalg.solve costs four times as much on these small systems
        *_, solution, info = lapack.dgesv(system, eta + dt * (self.A @ delta))
        if info != 0:  # singular: only for absurd states (non-finite maps); the next sample reports it
            return np.full(eta.size, np.nan)
        return np.asarray(solution, dtype=float)


class ModelReference:
    r"""Model reference (16), driven by the saturation deficit δ of (17).

    .. math:: D_0(q)\,\dot\eta = -\big(C_0(q, \dot q) + K\big)\,\eta + \Psi_0\,\delta, \qquad \eta(0) = 0

    D0 and C0 are the inertia and Christoffel-consistent Coriolis matrices of a nominal model
    (ERRATA 12), so Ḋ0 − 2C0 is skew-symmetric and condition (18) of Lemma 1 holds.

    Args:
        nominal: Nominal Pinocchio model (the controller's prior, for instance 0.75 × the URDF).
        K: Diagonal of K, shape (nv,).
        Psi0: Diagonal of Ψ0, shape (nv,).
    """

    def __init__(self, nominal: pin.Model, K: NDArray[np.float64], Psi0: NDArray[np.float64]) -> None:
        self.nominal = nominal
        self._data = nominal.createData()
        self.K = K
        self.Psi0 = Psi0
        self._K = np.diag(K)
        self._lower = np.tril_indices(nominal.nv, -1)

    def maps(self, q: NDArray[np.float64], v: NDArray[np.float64], eta: NDArray[np.float64]) -> ReferenceMaps:
        """The affine maps of (16) at (q, q̇, η); see :class:`ReferenceMaps`.

        Args:
            q: Configuration, shape (nq,).
            v: Velocity q̇, shape (nv,).
            eta: Auxiliary state η, shape (nv,).
        """
        pin.computeMinverse(self.nominal, self._data, q)
        D0_inv = self._data.Minv.copy()  # Pinocchio fills the upper triangle
        D0_inv[self._lower] = D0_inv.T[self._lower]
        C0 = pin.computeCoriolisMatrix(self.nominal, self._data, q, v)
        B = -D0_inv @ (C0 + self._K)
        return ReferenceMaps(D0_inv * self.Psi0, B, B @ eta)

    def derivative(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        eta: NDArray[np.float64],
        delta: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """η̇ of (16), shape (nv,), in rad/s² (η has the units of r, rad/s).

        Args:
            q: Configuration, shape (nq,).
            v: Velocity q̇, shape (nv,).
            eta: Auxiliary state η, shape (nv,).
            delta: Deficit δ = u − v of (17), in N·m, shape (nv,).
        """
        return self.maps(q, v, eta).eta_dot(delta)

    def mass_matrix(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """D0(q), symmetrised, shape (nv, nv)."""
        upper = pin.crba(self.nominal, self._data, q)
        return np.triu(upper) + np.triu(upper, 1).T


def lemma1_gain(d_m: float, d_M: float, K: NDArray[np.float64], Psi0: NDArray[np.float64]) -> float:
    r"""The gain α of Lemma 1 as it holds for every K ≻ 0 (ERRATA 14): ‖η(t)‖ ≤ α sup‖δ‖ when η(0) = 0.

    .. math:: \alpha = \sqrt{\frac{d_M}{d_m}}\;\frac{\lambda_{\max}(\Psi_0)}{\lambda_{\min}(K)}

    It replaces (19) and serves unchanged as α of (45). The proof's Young inequality (a4) with the
    weight ε = λmin(K)/λmax(Ψ0) instead of 1 gives it; it is never weaker than the printed bound
    (:func:`lemma1_gain_printed`), and needs no condition beyond K ≻ 0.

    Args:
        d_m: Lower bound of the eigenvalues of D0(q) over the configurations visited.
        d_M: Upper bound of the eigenvalues of D0(q) over the configurations visited.
        K: Diagonal of K in N·m·s/rad, shape (nv,).
        Psi0: Diagonal of Ψ0, shape (nv,).

    Returns:
        α in rad/(N·m·s); ``inf`` when d_m ≤ 0 or K is not positive definite.
    """
    k_min = float(np.min(K))
    if k_min <= 0.0 or d_m <= 0.0:
        return math.inf
    return math.sqrt(d_M / d_m) * float(np.max(Psi0)) / k_min


def lemma1_gain_printed(d_m: float, d_M: float, K: NDArray[np.float64], Psi0: NDArray[np.float64]) -> float:
    r"""The gain α of Lemma 1's bound as printed, (19) and (45), kept for comparison with :func:`lemma1_gain`.

    .. math:: \alpha = \sqrt{\frac{d_M\,\lambda_{\max}(\Psi_0)}{d_m\,(2\lambda_{\min}(K) - \lambda_{\max}(\Psi_0))}}

    Args:
        d_m: Lower bound of the eigenvalues of D0(q).
        d_M: Upper bound of the eigenvalues of D0(q).
        K: Diagonal of K, shape (nv,).
        Psi0: Diagonal of Ψ0, shape (nv,).

    Returns:
        α; ``inf`` when the printed condition 2 λmin(K) > λmax(Ψ0) fails or d_m ≤ 0.
    """
    margin = 2.0 * float(np.min(K)) - float(np.max(Psi0))
    if margin <= 0.0 or d_m <= 0.0:
        return math.inf
    return math.sqrt(d_M * float(np.max(Psi0)) / (d_m * margin))
