r"""The classic adaptive law of Slotine and Li (1987), saturated by (15).

.. math::
    v &= Y(q, \dot q, \omega, \dot\omega)\,\hat\theta - K r, \qquad u = \mathrm{sat}(v) \\
    \dot{\hat\theta} &= -\Gamma\, Y^\top r

with r, ω of (5) and (7) and the same regressor, base parameters, Λ, K, Γ and θ̂(0) as ``proposed``.
It assumes Ψ = I and no bound: no model reference, no robust term, no leakage.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from elbowsat.controllers.adaptive.sliding import sliding_errors
from elbowsat.controllers.base import Controller, ControllerState
from elbowsat.controllers.gains import AdaptiveSaturatedGains
from elbowsat.controllers.sampling import GAMMA_TUNABLE, K_TUNABLE, LAMBDA_TUNABLE
from elbowsat.controllers.tunable import Tunable
from elbowsat.models.actuators import Actuators
from elbowsat.models.regressor import Regressor, make_regressor
from elbowsat.models.robots import Robot

if TYPE_CHECKING:
    pass

__all__ = ["SlotineLiController"]


#: The gains ``elbowsat benchmark`` may tune, with their ranges (docs/benchmark.md).
TUNABLES = (
    LAMBDA_TUNABLE,
    K_TUNABLE,
    GAMMA_TUNABLE,
)


class SlotineLiController(Controller):
    """Slotine–Li adaptive control.

    Args:
        model: A :class:`~elbowsat.models.robots.Robot` or a ``pinocchio.Model``.
        dt: Control period in s.
        torque_limit: Bound ū in N·m; default: the robot's.
        gains: Gains whose Λ, K, Γ and θ̂(0) are used; default as ``proposed``.
        regressor: ``"base"``, ``"standard"``, ``"paper"`` or a :class:`~elbowsat.models.regressor.Regressor`.
    """

    name = "slotine-li"
    tunables: tuple[Tunable, ...] = TUNABLES
    options: tuple[str, ...] = ("Lambda", "K", "Gamma", "theta_hat0", "theta_hat0_scale", "regressor")
    constructor_options: tuple[str, ...] = ("regressor",)

    def __init__(
        self,
        model: Robot | pin.Model,
        *,
        dt: float = 0.001,
        torque_limit: ArrayLike | Actuators | None = None,
        gains: AdaptiveSaturatedGains | None = None,
        regressor: str | Regressor = "base",
    ) -> None:
        super().__init__(model, dt=dt, torque_limit=torque_limit)
        self.regressor = regressor if isinstance(regressor, Regressor) else make_regressor(self.model, regressor)
        given = gains if gains is not None else AdaptiveSaturatedGains()
        self.gains = given.completed(self.model, dt=self.dt, regressor=self.regressor)  # warns on a broken margin
        g = self.gains.resolved(self.nv, self.regressor.count)
        self.Lambda, self.K, self.Gamma = g["Lambda"], g["K"], g["Gamma"]
        self._dt_Gamma = self.dt * self.Gamma
        self._theta_hat0 = self.gains.initial_estimate(self.regressor, self.model)
        self.reset()

    def reset(self) -> None:
        """Restore θ̂ = θ̂(0)."""
        self.theta_hat = self._theta_hat0.copy()
        zero = np.zeros(self.nv)
        self._last = ControllerState(zero, zero, zero, zero, self.theta_hat, 0.0, 0.0)

    def regressor_at(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_d: NDArray[np.float64],
        v_d: NDArray[np.float64],
        a_d: NDArray[np.float64],
        omega: NDArray[np.float64],
        omega_dot: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """The regressor used in v and in the update: Y(q, q̇, ω, ω̇) of (8)."""
        return self.regressor(q, v, omega, omega_dot)

    def feedback(self, r: NDArray[np.float64], p: NDArray[np.float64]) -> NDArray[np.float64]:
        """Feedback torque −K r, in N·m."""
        return -self.K * r

    def update(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_d: NDArray[np.float64],
        v_d: NDArray[np.float64],
        a_d: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Torque sat(Y θ̂ + feedback), then θ̂ ← θ̂ − dt Γ Yᵀ r; see :meth:`Controller.update`.

        The next θ̂ is computed and checked first: a non-finite one raises
        :class:`~elbowsat.exceptions.NonFiniteError` and leaves the controller as it was.
        """
        q, v, q_d, v_d, a_d = self._inputs(q, v, q_d, v_d, a_d)
        e = sliding_errors(self.tracking_error(q, q_d), v - v_d, v_d, a_d, self.Lambda)  # (4), (5), (7)
        Y = self.regressor_at(q, v, q_d, v_d, a_d, e.omega, e.omega_dot)  # (8)
        theta_hat = self.theta_hat - self._dt_Gamma * (Y.T @ e.r)  # checked before anything is committed
        if not np.isfinite(theta_hat).all():
            self._raise_non_finite(q, v, q_d, v_d, a_d)
        u = self._saturated(Y @ self.theta_hat + self.feedback(e.r, e.p), (q, v, q_d, v_d, a_d), self.theta_hat)
        self.theta_hat = theta_hat
        return u

    def describe(self) -> dict[str, Any]:
        """Gains, regressor and parameter names."""
        return {
            "Lambda": self.Lambda.tolist(),
            "K": self.K.tolist(),
            "Gamma": self.Gamma.tolist(),
            "regressor": type(self.regressor).__name__,
            "n_params": self.regressor.count,
            "parameter_names": list(self.regressor.names),
        }
