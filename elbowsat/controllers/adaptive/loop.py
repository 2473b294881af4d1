r"""The implicit part of ``proposed``'s sample: the loop v → δ → η̇, η̈ → Φ → v solved, and the implicit step.

The printed law is implicit when the bounds bind (ERRATA 9): v of (26) needs Φ(η̇, η̈) of (24),
and η̇ of (16) needs δ = sat(v) − v of (15), (17). :func:`solve_loop` resolves that loop at each
sample:

1. η̇ is the model reference's own, (16) at this sample's δ, and η̈ comes from (16) with δ held
   over the period (:meth:`~elbowsat.controllers.adaptive.model_reference.ReferenceMaps.eta_ddot`):
   no numerical differentiation.
2. ζ̂ is projected onto [0, ζ̄] (:func:`~elbowsat.controllers.adaptive.robust.zeta_bound`), which
   makes the map Φ ↦ Φ a contraction of gain ``loop_gain`` < 1.
3. Its unique fixed point is found by iteration from the previous sample's Φ (:func:`fixed_point`),
   to the relative :data:`~elbowsat.controllers.adaptive.constants.TOLERANCE`.

While η = η̇ = 0 and the bounds do not bind, δ = 0 and Φ = 0 exactly, and nothing is solved (the
shortcut). :func:`implicit_step` then advances η of (16) and θ̂ of (27) together by one linearly
implicit Euler step, and :func:`back_at_rest` decides when the shortcut is taken again. The compiled
twins of :func:`fixed_point` and :func:`implicit_step` have the same names in
:mod:`~elbowsat.controllers.adaptive.kernel`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from elbowsat.controllers.adaptive.constants import REST_TOLERANCE, LawConstants
from elbowsat.controllers.adaptive.model_reference import ModelReference, ReferenceMaps
from elbowsat.controllers.adaptive.robust import norm, robust_control, robust_signal, zeta_bound
from elbowsat.models.actuators import saturate

__all__ = ["LoopSolution", "NextState", "back_at_rest", "fixed_point", "implicit_step", "solve_loop"]


class LoopSolution(NamedTuple):
    """The loop of one sample, solved (:func:`solve_loop`).

    Attributes:
        Phi: Φ of (24) at the fixed point.
        v: Required control v of (26), in N·m, shape (nv,).
        u: u = sat(v) of (15), in N·m, shape (nv,).
        maps: (16) at this sample, or None on the shortcut (nothing was solved).
        zeta_bar: ζ̄ of the projection at this sample (∞ on the shortcut).
    """

    Phi: float
    v: NDArray[np.float64]
    u: NDArray[np.float64]
    maps: ReferenceMaps | None
    zeta_bar: float


class NextState(NamedTuple):
    """The controller's state one period later, as :meth:`AdaptiveSaturatedController.update` commits it.

    Attributes:
        eta: η of (16), in rad/s, shape (nv,).
        eta_dot: η̇ of (16) at the sample just taken, shape (nv,).
        eta_ddot: η̈ carried to the next sample, shape (nv,).
        theta_hat: θ̂ of (27), shape (ℓ,).
        zeta_hat: ζ̂ of (28), projected onto [0, ζ̄].
        at_rest: Whether the model reference is at rest (η = η̇ = 0), see :func:`back_at_rest`.
    """

    eta: NDArray[np.float64]
    eta_dot: NDArray[np.float64]
    eta_ddot: NDArray[np.float64]
    theta_hat: NDArray[np.float64]
    zeta_hat: float
    at_rest: bool

    def is_finite(self) -> bool:
        """Whether every entry is finite."""
        return all(np.isfinite(x).all() for x in (self.eta, self.eta_dot, self.eta_ddot, self.theta_hat)) and (
            math.isfinite(self.zeta_hat)
        )


def back_at_rest(delta_is_zero: bool, eta_norm: float, eta_dot_norm: float) -> bool:
    r"""Whether the model reference (16) is back at rest, so that the next samples take the shortcut.

    This is the one place that decides it, for the numpy path and the compiled kernel alike. At rest
    means: no bound binds at this sample (δ = 0 exactly), and :math:`\|\eta_{k+1}\| \le \epsilon` and
    :math:`\|\dot\eta_k\| \le \epsilon` with ε = :data:`~elbowsat.controllers.adaptive.constants.REST_TOLERANCE`.
    Then η, η̇ and η̈ are set to 0, Φ of (24) is 0 from the next sample on, and :func:`solve_loop`
    skips (16) until the bounds bind again. The torque changes by at most about
    ζ̂ b ‖Ψ0⁻¹‖ ‖B‖ ε, and θ̂ by Γ Yᵀ ε / λ over the decay of rate λ of (16): below 1e-12 of u on
    the shipped scenarios (``tests/controllers/test_sample_kernel.py``).

    Args:
        delta_is_zero: Whether δ of (17) is 0 at this sample.
        eta_norm: ‖η‖ after the step of this sample, in rad/s.
        eta_dot_norm: ‖η̇‖ of (16) at this sample, in rad/s².
    """
    return delta_is_zero and eta_norm <= REST_TOLERANCE and eta_dot_norm <= REST_TOLERANCE


def solve_loop(
    constants: LawConstants,
    reference: ModelReference,
    q: NDArray[np.float64],
    v: NDArray[np.float64],
    eta: NDArray[np.float64],
    at_rest: bool,
    z: NDArray[np.float64],
    v_free: NDArray[np.float64],
    zeta_hat: float,
    Phi: float,
) -> LoopSolution:
    """Solve the loop v → δ → η̇, η̈ → Φ → v of this sample exactly (ERRATA 9); see the module docstring.

    Args:
        constants: The law's constants.
        reference: The model reference (16).
        q: Configuration, shape (nq,).
        v: Velocity q̇ in rad/s, shape (nv,).
        eta: η at this sample, in rad/s, shape (nv,).
        at_rest: Whether the model reference is at rest (η = η̇ = 0).
        z: z = r − η of (20), shape (nv,).
        v_free: The part −Ψ0⁻¹(K r − Y θ̂) of (26), without its robust term, in N·m, shape (nv,).
        zeta_hat: ζ̂ before its projection.
        Phi: Φ of the previous sample, where the iteration starts.
    """
    u_free = saturate(v_free, constants.limit)  # (15)
    if at_rest and not (u_free - v_free).any():
        return LoopSolution(0.0, v_free, u_free, None, math.inf)
    maps = reference.maps(q, v, eta)
    zeta_bar = zeta_bound(maps, eta, constants)
    zeta_hat = min(zeta_hat, zeta_bar)
    if zeta_hat == 0.0:  # no robust term: v does not depend on Φ, and Φ follows from δ at once
        eta_dot = maps.eta_dot(u_free - v_free)  # (17), (16)
        Phi = robust_signal(constants.b, eta, eta_dot, maps.eta_ddot(eta_dot))  # (24)
        return LoopSolution(Phi, v_free, u_free, maps, zeta_bar)
    Phi, v_req, u = fixed_point(constants, maps, eta, z, v_free, zeta_hat, Phi)
    return LoopSolution(Phi, v_req, u, maps, zeta_bar)


def fixed_point(
    constants: LawConstants,
    maps: ReferenceMaps,
    eta: NDArray[np.float64],
    z: NDArray[np.float64],
    v_free: NDArray[np.float64],
    zeta_hat: float,
    Phi: float,
) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    """The fixed point of Φ ↦ (26) → (15), (17) → (16) → (24), by iteration from ``Phi``; returns (Φ, v, u).

    It stops when two iterates differ by at most ``tolerance`` (1 + Φ), or after ``max_iterations``.

    Args:
        constants: The law's constants.
        maps: (16) at this sample.
        eta: η at this sample, shape (nv,).
        z: z of (20), shape (nv,).
        v_free: (26) without its robust term, in N·m, shape (nv,).
        zeta_hat: ζ̂, projected onto [0, ζ̄] (so that the map is a contraction).
        Phi: The first iterate (the previous sample's Φ).
    """
    limit, z_norm = constants.limit, norm(z)
    for _ in range(constants.max_iterations):
        v_req = v_free + robust_control(z, z_norm, Phi, zeta_hat, constants)  # (26)
        eta_dot = maps.eta_dot(saturate(v_req, limit) - v_req)  # (15), (17), (16)
        Phi_next = robust_signal(constants.b, eta, eta_dot, maps.eta_ddot(eta_dot))  # (24)
        converged = abs(Phi_next - Phi) <= constants.tolerance * (1.0 + Phi)
        Phi = Phi_next
        if converged:
            break
    v_req = v_free + robust_control(z, z_norm, Phi, zeta_hat, constants)  # (26)
    return Phi, v_req, saturate(v_req, limit)


def implicit_step(
    constants: LawConstants,
    maps: ReferenceMaps | None,
    Y: NDArray[np.float64],
    r: NDArray[np.float64],
    delta: NDArray[np.float64],
    eta: NDArray[np.float64],
    theta_hat: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    r"""(η, θ̂) after one period of (16) and (27), by one linearly implicit Euler step.

    The measurements (q, q̇, r, Y) are held over the period (zero-order hold):

    .. math::
        \hat\theta_{k+1} &= M\big(\hat\theta_k - \Delta t\,\Gamma Y^\top (r - \eta_{k+1})\big),
            \qquad M = (I + \Delta t\,\Gamma k_2)^{-1} \\
        \eta_{k+1} &= \eta_k + \Delta t\,D_0^{-1}\big(-(C_0 + K)\eta_{k+1} + \Psi_0\delta_{k+1}\big),
            \qquad \delta_{k+1} = \delta_k - S\Psi_0^{-1}Y(\hat\theta_{k+1} - \hat\theta_k)

    where S selects the saturated joints (there v of (26) moves with Y θ̂ and u = ±ū does not).
    While the bounds bind, (16) and (27) form a loop θ̂ → v → δ → η → z → θ̂ of about
    √λ(Γ Yᵀ D0⁻¹ Y) rad/s, a few hundred on Panda and more as the velocities in Y grow; an
    explicit step of θ̂ turns it unstable at 1 kHz, the implicit step is stable for every period.
    Eliminating θ̂⁺ leaves one nv × nv solve
    (:meth:`~elbowsat.controllers.adaptive.model_reference.ReferenceMaps.step`).

    Args:
        constants: The law's constants.
        maps: (16) at this sample, or None while the model reference is at rest (η = 0, δ = 0),
            where η stays.
        Y: Regressor of (8) at this sample, shape (nv, ℓ).
        r: r of (5) at this sample, shape (nv,).
        delta: Deficit δ of (17) at this sample, in N·m, shape (nv,); its nonzero entries mark
            the saturated joints S.
        eta: η at this sample, in rad/s, shape (nv,).
        theta_hat: θ̂ at this sample, shape (ℓ,).

    Returns:
        η at the next sample, shape (nv,), and θ̂ there, shape (ℓ,).
    """
    c = constants
    # θ̂⁺ = M θ̂ − W (r − η⁺), W = Δt M Γ Yᵀ
    saturated = delta != 0.0
    if maps is None:
        eta_next = eta
    elif saturated.any():  # δ⁺ = δ + J (θ̂⁺ − θ̂), J = −S Ψ0⁻¹ Y, θ̂⁺ − θ̂ = h + W η⁺
        W = c.dt_Gamma_leak[:, None] * Y.T  # shape (ℓ, nv)
        J = -c.Psi0_inv[saturated, None] * Y[saturated]
        h = (c.leak - 1.0) * theta_hat - W @ r
        delta_next = delta.copy()
        delta_next[saturated] += J @ h
        delta_gain = np.zeros((eta.size, eta.size))
        delta_gain[saturated] = J @ W
        eta_next = maps.step(eta, delta_next, c.dt, delta_gain)  # (16), linearly implicit
    else:
        eta_next = maps.step(eta, delta, c.dt)  # (16), linearly implicit
    return eta_next, c.leak * theta_hat - c.dt_Gamma_leak * (Y.T @ (r - eta_next))  # (27), implicit
