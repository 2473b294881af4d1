r"""The adaptive bounded controller of Tran, Ge and He (2016), eqs (4)–(28).

Per sample, with the measured (q, q̇) and the reference (q_d, q̇_d, q̈_d):

.. math::
    p &= q \ominus q_d, \quad r = \dot p + \Lambda p, \quad \omega = \dot q_d - \Lambda p
        && (4), (5), (7) \\
    z &= r - \eta, \quad \Phi = b(\|\dot\eta\| + \|\ddot\eta\|\,\|\eta\|),
        \quad \varepsilon = k_4 / (\Phi + k_5) && (20), (24) \\
    v &= -\Psi_0^{-1}\Big(K r - Y\hat\theta + \frac{\hat\zeta\,\Phi\, z}{\|z\| + \varepsilon}\Big)
        && (26) \\
    u &= \mathrm{sat}(v), \quad \delta = u - v && (15), (17)

and the states advance by one period under

.. math::
    D_0\dot\eta &= -(C_0 + K)\eta + \Psi_0\delta && (16) \\
    \dot{\hat\theta} &= -\Gamma(Y^\top z + k_2\hat\theta) && (27) \\
    \dot{\hat\zeta} &= \frac{k_1\|z\|^2\Phi}{\|z\| + \varepsilon} - k_2 k_3\hat\zeta && (28)

integrated over the control period with the measurements held (zero-order hold): η and θ̂ together
by a linearly implicit Euler step (stable for the stiff modes of (16) and for the loop that (16) and
(27) form while the bounds bind), ζ̂ by forward Euler.

The law is implicit when the bounds bind (ERRATA 9): v needs Φ(η̇, η̈), and η̇ needs δ = sat(v) − v.
:meth:`AdaptiveSaturatedController._resolve_loop` is the one place where that loop is resolved.
This controller (``proposed``) solves it exactly at each sample, which is well-posed because ζ̂ is
projected so that the loop is a contraction; the deviations from the printed law are:

1. Φ uses this sample's η̇ from (16) (the fixed point), not the previous sample's.
2. η̈ is (16) differentiated with δ held over the period, η̈ = −D0⁻¹(C0 + K)η̇, not a numerical
   derivative (the paper does not say how η̈ is obtained, ERRATA 11).
3. ζ̂ of (28) is projected onto [0, ζ̄(q, η)], with ζ̄ of :meth:`AdaptiveSaturatedController.zeta_bound`.

:class:`~elbowsat.controllers.literal.LiteralAdaptiveSaturatedController` (``literal``) is the law
as printed, which diverges within milliseconds once the bounds bind.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import fields
from typing import TYPE_CHECKING, Any, NamedTuple, cast

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from elbowsat.controllers.base import Controller, ControllerState
from elbowsat.controllers.gains import AdaptiveSaturatedGains
from elbowsat.controllers.kernels import compiling, resolve_kernel
from elbowsat.controllers.sampling import GAMMA_TUNABLE, K_TUNABLE, LAMBDA_TUNABLE
from elbowsat.controllers.sliding import sliding_errors
from elbowsat.controllers.tunable import Tunable
from elbowsat.exceptions import NonFiniteError
from elbowsat.model_reference import ModelReference, ReferenceMaps
from elbowsat.models.inertial import scaled_model
from elbowsat.models.regressor import Regressor, make_regressor
from elbowsat.models.robots import Robot
from elbowsat.saturation import saturate

if TYPE_CHECKING:
    from elbowsat.controllers.compiled_sample import CompiledSample

__all__ = ["REST_TOLERANCE", "AdaptiveSaturatedController", "NextState", "back_at_rest"]

#: Iterations and relative tolerance of the fixed-point solve of :meth:`AdaptiveSaturatedController._resolve_loop`.
_MAX_ITERATIONS = 100
_TOLERANCE = 1e-10

#: ‖η‖ (rad/s) and ‖η̇‖ (rad/s²) below which, with δ = 0, the model reference (16) is back at rest.
REST_TOLERANCE = 1e-15


def back_at_rest(delta_is_zero: bool, eta_norm: float, eta_dot_norm: float) -> bool:
    r"""Whether the model reference (16) is back at rest, so that the next samples take the shortcut.

    This is the one place that decides it, for the numpy path and the compiled kernel alike (the
    kernel compiles this very function). At rest means: no bound binds at this sample (δ = 0
    exactly), and :math:`\|\eta_{k+1}\| \le \epsilon` and :math:`\|\dot\eta_k\| \le \epsilon` with
    ε = :data:`REST_TOLERANCE`. Then η, η̇ and η̈ are set to 0, Φ of (24) is 0 from the next
    sample on, and :meth:`AdaptiveSaturatedController._resolve_loop` skips (16) until the bounds bind
    again. The torque changes by at most about ζ̂ b ‖Ψ0⁻¹‖ ‖B‖ ε, and θ̂ by Γ Yᵀ ε / λ over the decay
    of rate λ of (16): far below 1e-12 of u on the shipped scenarios (``tests/test_sample_kernel.py``).

    Args:
        delta_is_zero: Whether δ of (17) is 0 at this sample.
        eta_norm: ‖η‖ after the step of this sample, in rad/s.
        eta_dot_norm: ‖η̇‖ of (16) at this sample, in rad/s².
    """
    return delta_is_zero and eta_norm <= REST_TOLERANCE and eta_dot_norm <= REST_TOLERANCE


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


#: The gains ``elbowsat benchmark`` may tune, with their ranges (docs/benchmark.md).
TUNABLES = (
    LAMBDA_TUNABLE,
    K_TUNABLE,
    GAMMA_TUNABLE,
    Tunable("k3", 1.0, 1000.0, source="1/s; default 75: the robust term's adaptation, ×1/75 to ×13 (log)"),
)


class AdaptiveSaturatedController(Controller):
    """Adaptive control with input saturation, unknown input scaling and disturbances.

    Args:
        model: A :class:`~elbowsat.models.robots.Robot` or a ``pinocchio.Model`` with the URDF's
            inertial parameters; the controller uses them only for θ̂(0) and the nominal model.
        dt: Control period in s.
        torque_limit: Input bound ū in N·m, scalar or shape (nv,); default: the robot's.
        gains: :class:`AdaptiveSaturatedGains`; default :meth:`AdaptiveSaturatedGains.for_model`.
        regressor: ``"base"`` (default), ``"standard"``, ``"paper"`` (the elbow's (54)) or a
            :class:`~elbowsat.models.regressor.Regressor`.
        nominal: Nominal model for D0 and C0; default: the model with its inertial parameters
            multiplied by ``gains.nominal_scale``.
        kernel: ``"auto"``, ``"numba"`` or ``"numpy"`` (:mod:`elbowsat.controllers.kernels`); None
            reads ``$ELBOWSAT_KERNEL`` (default ``"auto"``: numba when installed). Same torques either way.

    Raises:
        ShapeError: If a gain's length does not match the model or the regressor.
        InvalidGainError: If ``theta_hat0`` does not match the regressor.
        KernelError: If ``kernel`` is not a known name.
        MissingExtraError: If ``kernel="numba"`` and numba is not installed.
    """

    #: Whether :mod:`elbowsat.controllers.sample_kernel` implements this class's law (``literal`` does not).
    compiled_law = True
    #: (out, η, θ̂) of the last compiled sample, whose snapshot :attr:`_last` builds when read.
    _pending: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None = None

    name = "proposed"
    tunables: tuple[Tunable, ...] = TUNABLES
    options = (*(f.name for f in fields(AdaptiveSaturatedGains)), "regressor")
    constructor_options = ("regressor",)

    def __init__(
        self,
        model: Robot | pin.Model,
        *,
        dt: float = 0.001,
        torque_limit: ArrayLike | None = None,
        gains: AdaptiveSaturatedGains | None = None,
        regressor: str | Regressor = "base",
        nominal: pin.Model | None = None,
        kernel: str | None = None,
    ) -> None:
        self._compiled: CompiledSample | None = None
        super().__init__(model, dt=dt, torque_limit=torque_limit)
        self.regressor = regressor if isinstance(regressor, Regressor) else make_regressor(self.model, regressor)
        given = gains if gains is not None else AdaptiveSaturatedGains()
        self.gains = given.completed(self.model, dt=self.dt, regressor=self.regressor)  # warns on a broken margin
        g = self.gains.resolved(self.nv, self.regressor.count)
        self.Lambda, self.K, self.Psi0, self.Gamma = g["Lambda"], g["K"], g["Psi0"], g["Gamma"]
        self._Psi0_inv = 1.0 / self.Psi0
        self._Psi0_inv_max = float(np.max(self._Psi0_inv))
        # (27) by implicit Euler: θ̂⁺ = M (θ̂ − Δt Γ Yᵀ z⁺), M = (I + Δt Γ k2)⁻¹ (diagonal)
        self._k2, self._k3 = cast(float, self.gains.k2), cast(float, self.gains.k3)  # set: the gains are complete
        self._leak = 1.0 / (1.0 + self.dt * self.Gamma * self._k2)
        self._dt_Gamma_leak = self.dt * self.Gamma * self._leak
        self._theta_hat0 = self.gains.initial_estimate(self.regressor, self.model)
        self.nominal = nominal if nominal is not None else scaled_model(self.model, self.gains.nominal_scale)
        self.model_reference = ModelReference(self.nominal, self.K, self.Psi0)
        self.reset()
        self.kernel = resolve_kernel(kernel) if self.compiled_law else "numpy"
        if self.kernel == "numba":
            with compiling():
                from elbowsat.controllers.compiled_sample import CompiledSample  # imports numba

            self._compiled = CompiledSample(self)
            if type(self).update is AdaptiveSaturatedController.update:  # a subclass's own update() stays
                self.update = self._compiled.update  # type: ignore[method-assign]  # one call less per sample

    @property
    def _last(self) -> ControllerState:
        """The snapshot of the last sample; the compiled path leaves it pending until it is read."""
        pending = self._pending
        if pending is not None and self._compiled is not None:
            self._snapshot = self._compiled.snapshot(*pending)
            self._pending = None
        return self._snapshot

    @_last.setter
    def _last(self, state: ControllerState) -> None:
        self._snapshot = state
        self._pending = None

    def warm_up(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_d: NDArray[np.float64],
        v_d: NDArray[np.float64],
        a_d: NDArray[np.float64],
    ) -> None:
        """Compile the numba kernel by one sample off rest, then :meth:`reset` (nothing with numpy).

        See :meth:`Controller.warm_up`.
        """
        if self._compiled is None:
            return
        moving = np.full(self.nv, 0.1)  # [rad/s] off rest, so that the full law is compiled, not only the rest path
        with compiling(), contextlib.suppress(NonFiniteError):
            self.update(q, v + moving, q_d, v_d, a_d)
        self.reset()

    def reset(self) -> None:
        """Restore η = η̇ = η̈ = 0, θ̂ = θ̂(0) and ζ̂ = ζ̂(0)."""
        zero = np.zeros(self.nv)
        self.eta = zero
        self.eta_dot = zero
        self.eta_ddot = zero
        self._reference_at_rest = True
        self.theta_hat = self._theta_hat0.copy()
        self.zeta_hat = float(self.gains.zeta_hat0)
        self._maps: ReferenceMaps | None = None
        self._zeta_bar = math.inf
        self._last = ControllerState(zero, zero, zero, zero, self.theta_hat.copy(), self.zeta_hat, 0.0)

    def update(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_d: NDArray[np.float64],
        v_d: NDArray[np.float64],
        a_d: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Torque u of (15) for this sample, then advance η, θ̂ and ζ̂ by ``dt``.

        The next state is computed first, checked, and only then committed: an input or a state
        that is not finite raises :class:`~elbowsat.exceptions.NonFiniteError` and leaves the
        controller as it was. See :meth:`Controller.update` for the arguments.
        """
        if self._compiled is not None:  # the same law, compiled (elbowsat.controllers.compiled_sample)
            return self._compiled.update(q, v, q_d, v_d, a_d)
        q, v, q_d, v_d, a_d = self._inputs(q, v, q_d, v_d, a_d)
        e = sliding_errors(self.tracking_error(q, q_d), v - v_d, v_d, a_d, self.Lambda)  # (4), (5), (7)
        r = e.r
        Y = self.regressor(q, v, e.omega, e.omega_dot)  # (8)
        z = r - self.eta  # (20)
        Phi, v_req, u = self._resolve_loop(q, v, r, z, Y)
        if not np.isfinite(v_req).all():  # a non-finite input or state reaches v: nothing is advanced
            self._raise_non_finite(q, v, q_d, v_d, a_d)
        delta = u - v_req  # (17)
        zeta_hat = min(self.zeta_hat, self._zeta_bar)  # the projection that v used
        following = self._advance(q, v, z, Y, Phi, delta, zeta_hat)
        if not following.is_finite():
            self._raise_non_finite(q, v, q_d, v_d, a_d)
        self._last = ControllerState(u, v_req, delta, self.eta, self.theta_hat, zeta_hat, Phi)
        self.eta, self.eta_dot, self.eta_ddot, self.theta_hat, self.zeta_hat, self._reference_at_rest = following
        return u.copy()  # the snapshot keeps its own

    def control(
        self, r: NDArray[np.float64], z: NDArray[np.float64], Y: NDArray[np.float64], Phi: float, zeta_hat: float
    ) -> NDArray[np.float64]:
        r"""Required control v of (26), in N·m, shape (nv,).

        .. math:: v = -\Psi_0^{-1}\Big(K r - Y\hat\theta + \frac{\hat\zeta\,\Phi\,z}{\|z\| + \varepsilon}\Big),
                  \qquad \varepsilon = \frac{k_4}{\Phi + k_5}
        """
        return self._nominal_control(r, Y) + self._robust_control(z, _norm(z), Phi, zeta_hat)

    def _nominal_control(self, r: NDArray[np.float64], Y: NDArray[np.float64]) -> NDArray[np.float64]:
        """The part −Ψ0⁻¹(K r − Y θ̂) of (26), in N·m."""
        return -self._Psi0_inv * (self.K * r - Y @ self.theta_hat)

    def _robust_control(
        self, z: NDArray[np.float64], z_norm: float, Phi: float, zeta_hat: float
    ) -> NDArray[np.float64]:
        """The part −Ψ0⁻¹ ζ̂ Φ z / (‖z‖ + ε) of (26), in N·m (0 when ζ̂ Φ = 0)."""
        if zeta_hat != 0.0 and Phi != 0.0:  # NaN != 0 too, so a non-finite Φ or ζ̂ reaches v
            return (-zeta_hat * _ratio(Phi, z_norm + self.epsilon(Phi))) * (self._Psi0_inv * z)
        return 0.0 * z

    def epsilon(self, Phi: float) -> float:
        """ε = k4 / (Φ + k5) of (26) and (28), as chosen in the proof of Theorem 1 and Section 4 (ERRATA 10)."""
        return self.gains.k4 / (Phi + self.gains.k5)

    def robust_signal(
        self, eta: NDArray[np.float64], eta_dot: NDArray[np.float64], eta_ddot: NDArray[np.float64]
    ) -> float:
        r"""Φ of Lemma 2, eq. (24): :math:`\Phi = b(\|\dot\eta\| + \|\ddot\eta\|\,\|\eta\|)`."""
        eta_norm = _norm(eta)
        return self.gains.b * (_norm(eta_dot) + (_norm(eta_ddot) * eta_norm if eta_norm else 0.0))

    def zeta_bound(self, maps: ReferenceMaps, eta: NDArray[np.float64]) -> float:
        r"""Largest ζ̂ for which the loop of this sample is a contraction of gain ``loop_gain``.

        With ``maps`` the affine form of (16) at the auxiliary state ``eta``, η̇ = Aδ + c and η̈ = Bη̇,
        the map δ ↦ Φ of (24) is
        Lipschitz with constant b‖A‖(1 + ‖B‖‖η‖), the map Φ ↦ v of (26) with 2‖Ψ0⁻¹‖ζ̂, and
        v ↦ δ = sat(v) − v with 1. Frobenius norms bound the spectral ones, so

        .. math:: \bar\zeta = \frac{c}{2\,b\,\|\Psi_0^{-1}\|\,\|A\|_F\,(1 + \|B\|_F\|\eta\|)}

        makes the loop gain at most c = ``loop_gain`` < 1 for every ζ̂ ≤ ζ̄.
        """
        norm_A = _norm(maps.A.ravel())  # Frobenius
        norm_B = _norm(maps.B.ravel())
        spread = 2.0 * self.gains.b * self._Psi0_inv_max * norm_A * (1.0 + norm_B * _norm(eta))
        return self.gains.loop_gain / spread if spread > 0.0 else math.inf

    def _resolve_loop(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        r: NDArray[np.float64],
        z: NDArray[np.float64],
        Y: NDArray[np.float64],
    ) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
        r"""Solve the loop v → δ → η̇, η̈ → Φ → v of this sample exactly (ERRATA 9); return (Φ, v, u).

        The printed law is implicit when the bounds bind: v of (26) needs Φ(η̇, η̈) of (24), and η̇
        of (16) needs δ = sat(v) − v of (15), (17). Here, at each sample:

        1. η̇ is the model reference's own, (16) at this sample's δ, and η̈ comes from (16) with
           δ held over the period (:meth:`~elbowsat.model_reference.ReferenceMaps.eta_ddot`):
           no numerical differentiation.
        2. ζ̂ is projected onto [0, ζ̄] (:meth:`zeta_bound`), which makes the map Φ ↦ Φ a
           contraction of gain ``loop_gain`` < 1.
        3. Its unique fixed point is found by iteration from the previous sample's Φ.

        While η = η̇ = 0 and the bounds do not bind, δ = 0 and Φ = 0 exactly, and nothing is solved.
        """
        limit = self.torque_limit
        v_free = self._nominal_control(r, Y)  # (26) without its robust term
        u_free = saturate(v_free, limit)  # (15)
        if self._reference_at_rest and not (u_free - v_free).any():
            self._maps, self._zeta_bar = None, math.inf
            return 0.0, v_free, u_free
        maps = self.model_reference.maps(q, v, self.eta)
        self._maps, self._zeta_bar = maps, self.zeta_bound(maps, self.eta)
        zeta_hat = min(self.zeta_hat, self._zeta_bar)
        if zeta_hat == 0.0:  # no robust term: v does not depend on Φ, and Φ follows from δ at once
            eta_dot = maps.eta_dot(u_free - v_free)  # (17), (16)
            return self.robust_signal(self.eta, eta_dot, maps.eta_ddot(eta_dot)), v_free, u_free  # (24)
        Phi, z_norm = self._last.Phi, _norm(z)
        for _ in range(_MAX_ITERATIONS):
            v_req = v_free + self._robust_control(z, z_norm, Phi, zeta_hat)  # (26)
            eta_dot = maps.eta_dot(saturate(v_req, limit) - v_req)  # (15), (17), (16)
            Phi_next = self.robust_signal(self.eta, eta_dot, maps.eta_ddot(eta_dot))  # (24)
            converged = abs(Phi_next - Phi) <= _TOLERANCE * (1.0 + Phi)
            Phi = Phi_next
            if converged:
                break
        v_req = v_free + self._robust_control(z, z_norm, Phi, zeta_hat)  # (26)
        return Phi, v_req, saturate(v_req, limit)

    def _second_derivative(self, maps: ReferenceMaps, eta_dot: NDArray[np.float64]) -> NDArray[np.float64]:
        """η̈ carried to the next sample: (16) with δ held (see :meth:`_resolve_loop`)."""
        return maps.eta_ddot(eta_dot)

    def _advance(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        z: NDArray[np.float64],
        Y: NDArray[np.float64],
        Phi: float,
        delta: NDArray[np.float64],
        zeta_hat: float,
    ) -> NextState:
        r"""The state one period later: η by (16), θ̂ by (27) and ζ̂ by (28), projected onto [0, ζ̄].

        Nothing is committed here: :meth:`update` checks the result and then stores it.
        The measurements (q, q̇, r, Y) are held over the period (zero-order hold). η and θ̂ are
        advanced together by one linearly implicit Euler step, ζ̂ by forward Euler:

        .. math::
            \hat\theta_{k+1} &= M\big(\hat\theta_k - \Delta t\,\Gamma Y^\top (r - \eta_{k+1})\big),
                \qquad M = (I + \Delta t\,\Gamma k_2)^{-1} \\
            \eta_{k+1} &= \eta_k + \Delta t\,D_0^{-1}\big(-(C_0 + K)\eta_{k+1} + \Psi_0\delta_{k+1}\big),
                \qquad \delta_{k+1} = \delta_k - S\Psi_0^{-1}Y(\hat\theta_{k+1} - \hat\theta_k)

        where S selects the saturated joints (there v of (26) moves with Y θ̂ and u = ±ū does not).
        While the bounds bind, (16) and (27) form a loop θ̂ → v → δ → η → z → θ̂ of about
        √λ(Γ Yᵀ D0⁻¹ Y) rad/s, a few hundred on Panda and more as the velocities in Y grow; an
        explicit step of θ̂ turns it unstable at 1 kHz, the implicit step is stable for every period.
        Eliminating θ̂⁺ leaves one nv × nv solve (:meth:`~elbowsat.model_reference.ReferenceMaps.step`).
        Once the reference is back at rest (:func:`back_at_rest`), η, η̇ and η̈ are set to 0 and the
        next samples take the shortcut of :meth:`_resolve_loop` again.

        Args:
            q: Configuration, shape (nq,).
            v: Velocity q̇ in rad/s, shape (nv,).
            z: z = r − η of (20) at this sample, shape (nv,).
            Y: Regressor of (8), shape (nv, ℓ).
            Phi: Φ of (24) at this sample.
            delta: Deficit δ of (17), in N·m, shape (nv,).
            zeta_hat: ζ̂ at this sample, already projected onto [0, ζ̄].
        """
        dt, k = self.dt, self.gains
        maps = None  # at rest with δ = 0, η stays 0 and (16) is skipped
        eta_dot, eta_ddot, at_rest = self.eta_dot, self.eta_ddot, self._reference_at_rest
        if self._maps is not None or not (self._reference_at_rest and not delta.any()):
            maps = self._maps if self._maps is not None else self.model_reference.maps(q, v, self.eta)
            eta_dot = maps.eta_dot(delta)  # (16) at this sample, as used by Φ
            eta_ddot = self._second_derivative(maps, eta_dot)
            at_rest = False
        eta, theta_hat = self.implicit_step(maps, Y, z + self.eta, delta)  # (16), (27)
        if maps is not None and back_at_rest(not delta.any(), _norm(eta), _norm(eta_dot)):
            eta = eta_dot = eta_ddot = np.zeros(self.nv)
            at_rest = True
        if Phi != 0.0 or zeta_hat != 0.0:
            z_norm = _norm(z)
            rate = k.k1 * _ratio(z_norm**2 * Phi, z_norm + self.epsilon(Phi)) - self._k2 * self._k3 * zeta_hat  # (28)
            zeta_hat = min(max(zeta_hat + dt * rate, 0.0), self._zeta_bar)
        return NextState(eta, eta_dot, eta_ddot, theta_hat, zeta_hat, at_rest)

    def implicit_step(
        self,
        maps: ReferenceMaps | None,
        Y: NDArray[np.float64],
        r: NDArray[np.float64],
        delta: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        r"""(η, θ̂) after one period of (16) and (27), by the linearly implicit Euler step of :meth:`_advance`.

        Args:
            maps: (16) at this sample (:meth:`~elbowsat.model_reference.ModelReference.maps`), or
                None while the model reference is at rest (η = 0, δ = 0), where η stays 0.
            Y: Regressor of (8) at this sample, shape (nv, ℓ).
            r: r of (5) at this sample, shape (nv,).
            delta: Deficit δ of (17) at this sample, in N·m, shape (nv,); its nonzero entries mark
                the saturated joints S.

        Returns:
            η at the next sample, shape (nv,), and θ̂ there, shape (ℓ,), from the controller's current
            η and θ̂.
        """
        # θ̂⁺ = M θ̂ − W (r − η⁺), W = Δt M Γ Yᵀ
        saturated = delta != 0.0
        if maps is None:
            eta = self.eta
        elif saturated.any():  # δ⁺ = δ + J (θ̂⁺ − θ̂), J = −S Ψ0⁻¹ Y, θ̂⁺ − θ̂ = h + W η⁺
            W = self._dt_Gamma_leak[:, None] * Y.T  # shape (ℓ, nv)
            J = -self._Psi0_inv[saturated, None] * Y[saturated]
            h = (self._leak - 1.0) * self.theta_hat - W @ r
            delta_next = delta.copy()
            delta_next[saturated] += J @ h
            delta_gain = np.zeros((self.nv, self.nv))
            delta_gain[saturated] = J @ W
            eta = maps.step(self.eta, delta_next, self.dt, delta_gain)  # (16), linearly implicit
        else:
            eta = maps.step(self.eta, delta, self.dt)  # (16), linearly implicit
        return eta, self._leak * self.theta_hat - self._dt_Gamma_leak * (Y.T @ (r - eta))  # (27), implicit

    def describe(self) -> dict[str, Any]:
        """Settings for the run's metadata: gains, regressor and parameter count."""
        return {
            "gains": self.gains.to_dict(),
            "regressor": type(self.regressor).__name__,
            "n_params": self.regressor.count,
            "parameter_names": list(self.regressor.names),
        }


def _norm(x: NDArray[np.float64]) -> float:
    """Euclidean norm of a vector (``np.linalg.norm`` without its overhead)."""
    return math.sqrt(float(x @ x))


def _ratio(numerator: float, denominator: float) -> float:
    """The quotient, or 0 where the denominator is 0 (‖z‖ + ε vanishes only as Φ → ∞ with z = 0)."""
    return numerator / denominator if denominator else 0.0
