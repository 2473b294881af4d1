r"""The robust term of ``proposed``: Φ of (24), ε and the term of (26), ζ̄, and the update (28) of ζ̂.

.. math::
    \Phi = b(\|\dot\eta\| + \|\ddot\eta\|\,\|\eta\|) \quad (24), \qquad
    \varepsilon = \frac{k_4}{\Phi + k_5}, \qquad
    -\Psi_0^{-1}\frac{\hat\zeta\,\Phi\,z}{\|z\| + \varepsilon} \quad (26), \qquad
    \dot{\hat\zeta} = \frac{k_1\|z\|^2\Phi}{\|z\| + \varepsilon} - k_2 k_3\hat\zeta \quad (28)

Each function is the numpy form of its equation; the compiled twin of the same name is in
:mod:`~elbowsat.controllers.adaptive.kernel`, and the controller's methods
(:meth:`~elbowsat.controllers.adaptive.law.AdaptiveSaturatedController.robust_signal`, ``epsilon``,
``zeta_bound``, ``control``) call these.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from elbowsat.controllers.adaptive.constants import LawConstants
from elbowsat.controllers.adaptive.model_reference import ReferenceMaps

__all__ = ["epsilon", "norm", "robust_control", "robust_signal", "zeta_bound", "zeta_step"]


def norm(x: NDArray[np.float64]) -> float:
    """Euclidean norm of a vector (``np.linalg.norm`` without its overhead)."""
    return math.sqrt(float(x @ x))


def _ratio(numerator: float, denominator: float) -> float:
    """The quotient, or 0 where the denominator is 0 (‖z‖ + ε vanishes only as Φ → ∞ with z = 0)."""
    return numerator / denominator if denominator else 0.0


def robust_signal(
    b: float, eta: NDArray[np.float64], eta_dot: NDArray[np.float64], eta_ddot: NDArray[np.float64]
) -> float:
    r"""Φ of Lemma 2, eq. (24): :math:`\Phi = b(\|\dot\eta\| + \|\ddot\eta\|\,\|\eta\|)`.

    Args:
        b: Gain b ≥ 1 of (24).
        eta: η of (16), in rad/s, shape (nv,).
        eta_dot: η̇, in rad/s², shape (nv,).
        eta_ddot: η̈, in rad/s³, shape (nv,).
    """
    eta_norm = norm(eta)
    return b * (norm(eta_dot) + (norm(eta_ddot) * eta_norm if eta_norm else 0.0))


def epsilon(Phi: float, k4: float, k5: float) -> float:
    """ε = k4 / (Φ + k5) of (26) and (28), as chosen in the proof of Theorem 1 and Section 4 (ERRATA 10)."""
    return k4 / (Phi + k5)


def robust_control(
    z: NDArray[np.float64], z_norm: float, Phi: float, zeta_hat: float, constants: LawConstants
) -> NDArray[np.float64]:
    r"""The robust part of (26), :math:`-\Psi_0^{-1}\hat\zeta\,\Phi\,z / (\|z\| + \varepsilon)`, in N·m (0 if ζ̂ Φ = 0).

    Args:
        z: z = r − η of (20), in rad/s, shape (nv,).
        z_norm: ‖z‖.
        Phi: Φ of (24).
        zeta_hat: ζ̂, already projected onto [0, ζ̄].
        constants: The law's :class:`~elbowsat.controllers.adaptive.constants.LawConstants`.
    """
    if zeta_hat != 0.0 and Phi != 0.0:  # NaN != 0 too, so a non-finite Φ or ζ̂ reaches v
        factor = -zeta_hat * _ratio(Phi, z_norm + epsilon(Phi, constants.k4, constants.k5))
        return factor * (constants.Psi0_inv * z)
    return 0.0 * z


def zeta_bound(maps: ReferenceMaps, eta: NDArray[np.float64], constants: LawConstants) -> float:
    r"""Largest ζ̂ for which the loop of this sample is a contraction of gain ``loop_gain``.

    With ``maps`` the affine form of (16) at the auxiliary state ``eta``, η̇ = Aδ + c and η̈ = Bη̇,
    the map δ ↦ Φ of (24) is Lipschitz with constant b‖A‖(1 + ‖B‖‖η‖), the map Φ ↦ v of (26) with
    2‖Ψ0⁻¹‖ζ̂, and v ↦ δ = sat(v) − v with 1. Frobenius norms bound the spectral ones, so

    .. math:: \bar\zeta = \frac{c}{2\,b\,\|\Psi_0^{-1}\|\,\|A\|_F\,(1 + \|B\|_F\|\eta\|)}

    makes the loop gain at most c = ``loop_gain`` < 1 for every ζ̂ ≤ ζ̄ (∞ when the spread is 0).

    Args:
        maps: (16) at this sample.
        eta: η at this sample, in rad/s, shape (nv,).
        constants: The law's constants.
    """
    norm_A = norm(maps.A.ravel())  # Frobenius
    norm_B = norm(maps.B.ravel())
    spread = 2.0 * constants.b * constants.Psi0_inv_max * norm_A * (1.0 + norm_B * norm(eta))
    return constants.loop_gain / spread if spread > 0.0 else math.inf


def zeta_step(z: NDArray[np.float64], Phi: float, zeta_hat: float, zeta_bar: float, constants: LawConstants) -> float:
    r"""ζ̂ one period later: (28) by forward Euler, projected onto [0, ζ̄].

    .. math:: \hat\zeta_{k+1} = \min\Big(\max\big(\hat\zeta_k + \Delta t\,\big(\tfrac{k_1\|z\|^2\Phi}{\|z\|
              + \varepsilon} - k_2 k_3\hat\zeta_k\big),\ 0\big),\ \bar\zeta\Big)

    Args:
        z: z of (20) at this sample, shape (nv,).
        Phi: Φ of (24) at this sample.
        zeta_hat: ζ̂ at this sample, already projected onto [0, ζ̄].
        zeta_bar: ζ̄ of :func:`zeta_bound` (∞ where no loop was solved).
        constants: The law's constants.
    """
    if Phi == 0.0 and zeta_hat == 0.0:
        return zeta_hat
    z_norm = norm(z)
    c = constants
    rate = c.k1 * _ratio(z_norm**2 * Phi, z_norm + epsilon(Phi, c.k4, c.k5)) - c.k2 * c.k3 * zeta_hat  # (28)
    return min(max(zeta_hat + c.dt * rate, 0.0), zeta_bar)
