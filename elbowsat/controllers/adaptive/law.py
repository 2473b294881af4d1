r"""The adaptive bounded controller of Tran, Ge and He (2016), eqs (4)–(28): ``proposed``.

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
:mod:`~elbowsat.controllers.adaptive.loop` is the one place where that loop is resolved. This
controller (``proposed``) solves it exactly at each sample, which is well-posed because ζ̂ is
projected so that the loop is a contraction; the deviations from the printed law are:

1. Φ uses this sample's η̇ from (16) (the fixed point), not the previous sample's.
2. η̈ is (16) differentiated with δ held over the period, η̈ = −D0⁻¹(C0 + K)η̇, not a numerical
   derivative (the paper does not say how η̈ is obtained, ERRATA 11).
3. ζ̂ of (28) is projected onto [0, ζ̄(q, η)], with ζ̄ of :meth:`AdaptiveSaturatedController.zeta_bound`.

:class:`~elbowsat.controllers.adaptive.literal.LiteralAdaptiveSaturatedController` (``literal``) is
the law as printed, which diverges within milliseconds once the bounds bind.
"""

from __future__ import annotations

import contextlib
from dataclasses import fields
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from elbowsat.controllers.adaptive import loop, robust
from elbowsat.controllers.adaptive.constants import LawConstants
from elbowsat.controllers.adaptive.loop import LoopSolution, NextState, back_at_rest
from elbowsat.controllers.adaptive.model_reference import ModelReference, ReferenceMaps
from elbowsat.controllers.adaptive.sliding import sliding_errors
from elbowsat.controllers.base import Controller, ControllerState
from elbowsat.controllers.gains import AdaptiveSaturatedGains
from elbowsat.controllers.sampling import GAMMA_TUNABLE, K_TUNABLE, LAMBDA_TUNABLE
from elbowsat.controllers.tunable import Tunable
from elbowsat.exceptions import NonFiniteError
from elbowsat.kernels import compiling, resolve_kernel
from elbowsat.models.actuators import Actuators
from elbowsat.models.inertial import scaled_model
from elbowsat.models.regressor import Regressor, make_regressor
from elbowsat.models.robots import Robot

if TYPE_CHECKING:
    from elbowsat.controllers.adaptive.compiled import CompiledSample

__all__ = ["TUNABLES", "AdaptiveSaturatedController"]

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
        kernel: ``"auto"``, ``"numba"`` or ``"numpy"`` (:mod:`elbowsat.kernels`); None
            reads ``$ELBOWSAT_KERNEL`` (default ``"auto"``: numba when installed). Same torques either
            way, within the tolerance of :mod:`~elbowsat.controllers.adaptive.kernel`.

    Attributes:
        constants: The law's :class:`~elbowsat.controllers.adaptive.constants.LawConstants`.
        eta: η of (16), in rad/s, shape (nv,).
        eta_dot: η̇ of (16) at the last sample, shape (nv,).
        eta_ddot: η̈ carried to the next sample, shape (nv,).
        theta_hat: θ̂ of (27), shape (ℓ,).
        zeta_hat: ζ̂ of (28).
        reference_at_rest: Whether the model reference is at rest (η = η̇ = 0), so that the next
            sample may take the shortcut (:func:`~elbowsat.controllers.adaptive.loop.back_at_rest`).

    Raises:
        ShapeError: If a gain's length does not match the model or the regressor.
        InvalidGainError: If ``theta_hat0`` does not match the regressor.
        KernelError: If ``kernel`` is not a known name.
        MissingExtraError: If ``kernel="numba"`` and numba is not installed.
    """

    #: Whether :mod:`elbowsat.controllers.adaptive.kernel` implements this class's law (``literal`` does not).
    compiled_law = True

    name = "proposed"
    tunables: tuple[Tunable, ...] = TUNABLES
    options = (*(f.name for f in fields(AdaptiveSaturatedGains)), "regressor")
    constructor_options = ("regressor",)

    def __init__(
        self,
        model: Robot | pin.Model,
        *,
        dt: float = 0.001,
        torque_limit: ArrayLike | Actuators | None = None,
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
        self.constants = self._constants()
        self._theta_hat0 = self.gains.initial_estimate(self.regressor, self.model)
        self.nominal = nominal if nominal is not None else scaled_model(self.model, self.gains.nominal_scale)
        self.model_reference = ModelReference(self.nominal, self.K, self.Psi0)
        self.reset()
        self.kernel = resolve_kernel(kernel) if self.compiled_law else "numpy"
        if self.kernel == "numba":
            with compiling():
                from elbowsat.controllers.adaptive.compiled import CompiledSample  # imports numba

            self._compiled = CompiledSample(self, inputs=self._inputs, non_finite=self._raise_non_finite)
            if type(self).update is AdaptiveSaturatedController.update:  # a subclass's own update() stays
                self.update = self._compiled.update  # type: ignore[method-assign]  # one call less per sample

    def _constants(self) -> LawConstants:
        """The :class:`LawConstants` of these gains and this period."""
        k = self.gains
        Psi0_inv = 1.0 / self.Psi0
        k2, k3 = cast(float, k.k2), cast(float, k.k3)  # set: the gains are complete
        leak = 1.0 / (1.0 + self.dt * self.Gamma * k2)  # M of (27) by implicit Euler, diagonal
        return LawConstants(
            Lambda=np.broadcast_to(self.Lambda, (self.nv,)).astype(float),
            K=self.K,
            Psi0=self.Psi0,
            Psi0_inv=Psi0_inv,
            limit=self.torque_limit,
            leak=leak,
            dt_Gamma_leak=self.dt * self.Gamma * leak,
            dt=self.dt,
            b=k.b,
            k1=k.k1,
            k2=k2,
            k3=k3,
            k4=k.k4,
            k5=k.k5,
            loop_gain=k.loop_gain,
            Psi0_inv_max=float(np.max(Psi0_inv)),
        )

    @property
    def _last(self) -> ControllerState:
        """The snapshot of the last sample; the compiled path leaves it pending until it is read."""
        compiled = self._compiled
        if compiled is not None and compiled.pending:
            self._snapshot = compiled.snapshot()
        return self._snapshot

    @_last.setter
    def _last(self, state: ControllerState) -> None:
        self._snapshot = state
        if self._compiled is not None:
            self._compiled.restart()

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
        self.reference_at_rest = True
        self.theta_hat = self._theta_hat0.copy()
        self.zeta_hat = float(self.gains.zeta_hat0)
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
        if self._compiled is not None:  # the same law, compiled (elbowsat.controllers.adaptive.compiled)
            return self._compiled.update(q, v, q_d, v_d, a_d)
        q, v, q_d, v_d, a_d = self._inputs(q, v, q_d, v_d, a_d)
        e = sliding_errors(self.tracking_error(q, q_d), v - v_d, v_d, a_d, self.Lambda)  # (4), (5), (7)
        r = e.r
        Y = self.regressor(q, v, e.omega, e.omega_dot)  # (8)
        z = r - self.eta  # (20)
        solution = self._resolve_loop(q, v, r, z, Y)
        Phi, v_req, u = solution.Phi, solution.v, solution.u
        if not np.isfinite(v_req).all():  # a non-finite input or state reaches v: nothing is advanced
            self._raise_non_finite(q, v, q_d, v_d, a_d)
        delta = u - v_req  # (17)
        zeta_hat = min(self.zeta_hat, solution.zeta_bar)  # the projection that v used
        following = self._advance(q, v, z, Y, solution, delta, zeta_hat)
        if not following.is_finite():
            self._raise_non_finite(q, v, q_d, v_d, a_d)
        self._last = ControllerState(u, v_req, delta, self.eta, self.theta_hat, zeta_hat, Phi)
        self.eta, self.eta_dot, self.eta_ddot, self.theta_hat, self.zeta_hat, self.reference_at_rest = following
        return u.copy()  # the snapshot keeps its own

    def control(
        self, r: NDArray[np.float64], z: NDArray[np.float64], Y: NDArray[np.float64], Phi: float, zeta_hat: float
    ) -> NDArray[np.float64]:
        r"""Required control v of (26), in N·m, shape (nv,).

        .. math:: v = -\Psi_0^{-1}\Big(K r - Y\hat\theta + \frac{\hat\zeta\,\Phi\,z}{\|z\| + \varepsilon}\Big),
                  \qquad \varepsilon = \frac{k_4}{\Phi + k_5}

        The robust term is :func:`~elbowsat.controllers.adaptive.robust.robust_control`.
        """
        return self._nominal_control(r, Y) + robust.robust_control(z, robust.norm(z), Phi, zeta_hat, self.constants)

    def _nominal_control(self, r: NDArray[np.float64], Y: NDArray[np.float64]) -> NDArray[np.float64]:
        """The part −Ψ0⁻¹(K r − Y θ̂) of (26), in N·m."""
        return -self.constants.Psi0_inv * (self.K * r - Y @ self.theta_hat)

    def epsilon(self, Phi: float) -> float:
        """ε = k4 / (Φ + k5) of (26) and (28) (:func:`~elbowsat.controllers.adaptive.robust.epsilon`)."""
        return robust.epsilon(Phi, self.gains.k4, self.gains.k5)

    def robust_signal(
        self, eta: NDArray[np.float64], eta_dot: NDArray[np.float64], eta_ddot: NDArray[np.float64]
    ) -> float:
        r"""Φ of Lemma 2, eq. (24) (:func:`~elbowsat.controllers.adaptive.robust.robust_signal`)."""
        return robust.robust_signal(self.constants.b, eta, eta_dot, eta_ddot)

    def zeta_bound(self, maps: ReferenceMaps, eta: NDArray[np.float64]) -> float:
        r"""Largest ζ̂ for which the loop of this sample is a contraction of gain ``loop_gain``.

        :math:`\bar\zeta = c / (2\,b\,\|\Psi_0^{-1}\|\,\|A\|_F\,(1 + \|B\|_F\|\eta\|))`, with ``maps``
        the affine form of (16) at ``eta`` (:func:`~elbowsat.controllers.adaptive.robust.zeta_bound`).
        """
        return robust.zeta_bound(maps, eta, self.constants)

    def _resolve_loop(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        r: NDArray[np.float64],
        z: NDArray[np.float64],
        Y: NDArray[np.float64],
    ) -> LoopSolution:
        """The loop v → δ → η̇, η̈ → Φ → v of this sample, solved exactly (:func:`~.loop.solve_loop`).

        ``literal`` overrides it with the printed law's Φ of the previous sample.
        """
        v_free = self._nominal_control(r, Y)  # (26) without its robust term
        at_rest = self.reference_at_rest
        return loop.solve_loop(
            self.constants, self.model_reference, q, v, self.eta, at_rest, z, v_free, self.zeta_hat, self._last.Phi
        )

    def _second_derivative(self, maps: ReferenceMaps, eta_dot: NDArray[np.float64]) -> NDArray[np.float64]:
        """η̈ carried to the next sample: (16) with δ held (``literal`` overrides it)."""
        return maps.eta_ddot(eta_dot)

    def _advance(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        z: NDArray[np.float64],
        Y: NDArray[np.float64],
        solution: LoopSolution,
        delta: NDArray[np.float64],
        zeta_hat: float,
    ) -> NextState:
        r"""The state one period later: η by (16), θ̂ by (27) and ζ̂ by (28), projected onto [0, ζ̄].

        Nothing is committed here: :meth:`update` checks the result and then stores it. η and θ̂
        advance together by :meth:`implicit_step`, ζ̂ by :func:`~elbowsat.controllers.adaptive.robust.zeta_step`.
        Once the reference is back at rest (:func:`~elbowsat.controllers.adaptive.loop.back_at_rest`),
        η, η̇ and η̈ are set to 0 and the next samples take the shortcut again.

        Args:
            q: Configuration, shape (nq,).
            v: Velocity q̇ in rad/s, shape (nv,).
            z: z = r − η of (20) at this sample, shape (nv,).
            Y: Regressor of (8), shape (nv, ℓ).
            solution: The loop of this sample (:meth:`_resolve_loop`).
            delta: Deficit δ of (17), in N·m, shape (nv,).
            zeta_hat: ζ̂ at this sample, already projected onto [0, ζ̄].
        """
        maps = None  # at rest with δ = 0, η stays 0 and (16) is skipped
        eta_dot, eta_ddot, at_rest = self.eta_dot, self.eta_ddot, self.reference_at_rest
        if solution.maps is not None or not (self.reference_at_rest and not delta.any()):
            maps = solution.maps if solution.maps is not None else self.model_reference.maps(q, v, self.eta)
            eta_dot = maps.eta_dot(delta)  # (16) at this sample, as used by Φ
            eta_ddot = self._second_derivative(maps, eta_dot)
            at_rest = False
        eta, theta_hat = self.implicit_step(maps, Y, z + self.eta, delta)  # (16), (27)
        if maps is not None and back_at_rest(not delta.any(), robust.norm(eta), robust.norm(eta_dot)):
            eta = eta_dot = eta_ddot = np.zeros(self.nv)
            at_rest = True
        zeta_hat = robust.zeta_step(z, solution.Phi, zeta_hat, solution.zeta_bar, self.constants)  # (28)
        return NextState(eta, eta_dot, eta_ddot, theta_hat, zeta_hat, at_rest)

    def implicit_step(
        self,
        maps: ReferenceMaps | None,
        Y: NDArray[np.float64],
        r: NDArray[np.float64],
        delta: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(η, θ̂) after one period of (16) and (27) from the controller's η and θ̂ (:func:`~.loop.implicit_step`).

        Args:
            maps: (16) at this sample (:meth:`~elbowsat.controllers.adaptive.model_reference.ModelReference.maps`),
                or None while the model reference is at rest (η = 0, δ = 0), where η stays 0.
            Y: Regressor of (8) at this sample, shape (nv, ℓ).
            r: r of (5) at this sample, shape (nv,).
            delta: Deficit δ of (17) at this sample, in N·m, shape (nv,).

        Returns:
            η at the next sample, shape (nv,), and θ̂ there, shape (ℓ,).
        """
        return loop.implicit_step(self.constants, maps, Y, r, delta, self.eta, self.theta_hat)

    def describe(self) -> dict[str, Any]:
        """Settings for the run's metadata: gains, regressor and parameter count."""
        return {
            "gains": self.gains.to_dict(),
            "regressor": type(self.regressor).__name__,
            "n_params": self.regressor.count,
            "parameter_names": list(self.regressor.names),
        }
