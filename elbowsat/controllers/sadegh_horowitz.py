r"""The desired compensation adaptive law of Sadegh and Horowitz (1990), reference [28], saturated by (15).

The regressor is evaluated on the desired trajectory, not on the measured state (ERRATA 13):

.. math::
    Y_d &= Y(q_d, \dot q_d, \dot q_d, \ddot q_d), \\
    Y_d\,\theta &= D(q_d)\ddot q_d + C(q_d, \dot q_d)\dot q_d + G(q_d) \\
    v &= Y_d\,\hat\theta - K r - k_a\,\|p\|^2\, r, \qquad u = \mathrm{sat}(v) \\
    \dot{\hat\theta} &= -\Gamma\, Y_d^\top r

with p = q ⊖ q_d and r = ṗ + Λp. The PD feedback is K r = K ṗ + KΛ p (K_v = K, K_p = KΛ) and
k_a ‖p‖² r is the nonlinear term that dominates the mismatch Y θ − Y_d θ, which grows with ‖p‖ and
‖p‖². Λ, K, Γ, θ̂(0) and the regressor's parameters are those of ``proposed``.

The paper's stability condition asks k_a to dominate the Lipschitz constants of the mismatch, which
are not known in closed form for a generic arm, so two scalings are natural: the inertia scale of the
Christoffel terms, 2 λmax(D(q_mid)) (D of the URDF at the middle of the joint ranges), and the
feedback's own scale λmax(K) (the choice of the first comparisons here). Under saturation the stronger
term is the better one on the binding elbow cases (k_a = 15 against 1.31 there), so k_a defaults to the
larger of the two, never the weaker: max(2 λmax(D(q_mid)), λmax(K)) in N·m·s/rad³.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from elbowsat.controllers.gains import AdaptiveSaturatedGains, gain_values
from elbowsat.controllers.slotine_li import SlotineLiController
from elbowsat.exceptions import InvalidGainError
from elbowsat.models.actuators import Actuators
from elbowsat.models.configurations import configuration_from_unit
from elbowsat.models.regressor import Regressor
from elbowsat.models.robots import Robot

__all__ = ["SadeghHorowitzController", "default_ka"]


class SadeghHorowitzController(SlotineLiController):
    """Desired compensation adaptive law (DCAL).

    Args:
        model: A :class:`~elbowsat.models.robots.Robot` or a ``pinocchio.Model``.
        dt: Control period in s.
        torque_limit: Bound ū in N·m; default: the robot's.
        gains: Gains whose Λ, K, Γ and θ̂(0) are used; default as ``proposed``.
        regressor: As for :class:`~elbowsat.controllers.slotine_li.SlotineLiController`.
        ka: Gain k_a ≥ 0 of the nonlinear term, in N·m·s/rad³; default max(2 λmax(D(q_mid)), λmax(K))
            (see above).
    """

    name = "sadegh-horowitz"
    options = (*SlotineLiController.options, "ka")
    constructor_options = ("regressor", "ka")

    def __init__(
        self,
        model: Robot | pin.Model,
        *,
        dt: float = 0.001,
        torque_limit: ArrayLike | Actuators | None = None,
        gains: AdaptiveSaturatedGains | None = None,
        regressor: str | Regressor = "base",
        ka: float | None = None,
    ) -> None:
        super().__init__(model, dt=dt, torque_limit=torque_limit, gains=gains, regressor=regressor)
        self.ka = default_ka(self.model, self.K) if ka is None else float(gain_values(ka, "ka", scalar=True))
        if not (np.isfinite(self.ka) and self.ka >= 0):
            raise InvalidGainError(f"ka must be non-negative, got {ka}")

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
        """Y_d = Y(q_d, q̇_d, q̇_d, q̈_d): the regressor on the desired trajectory only."""
        return self.regressor(q_d, v_d, v_d, a_d)

    def feedback(self, r: NDArray[np.float64], p: NDArray[np.float64]) -> NDArray[np.float64]:
        """Feedback −K r − k_a ‖p‖² r, in N·m."""
        return -(self.K + self.ka * float(p @ p)) * r

    def describe(self) -> dict[str, Any]:
        """Gains (with k_a), regressor and parameter names."""
        return {**super().describe(), "ka": self.ka}


def default_ka(model: pin.Model, K: ArrayLike | None = None) -> float:
    """The default k_a, max(2 λmax(D(q_mid)), λmax(K)), in N·m·s/rad³ (numerically).

    Args:
        model: The URDF's model, for D(q_mid) at the middle of the joint ranges.
        K: Diagonal of K, shape (nv,); None leaves only the inertia term.
    """
    data = model.createData()
    upper = pin.crba(model, data, configuration_from_unit(model, np.full(model.nv, 0.5)))
    inertia = 2.0 * float(np.linalg.eigvalsh(np.triu(upper) + np.triu(upper, 1).T).max())
    return max(inertia, float(np.max(K))) if K is not None else inertia
