r"""PD control with gravity compensation on the nominal model, saturated by (15).

.. math:: v = G_0(q) - K r = G_0(q) - K\dot p - K\Lambda p, \qquad u = \mathrm{sat}(v)

It shares Λ and K (so the PD gains K_d = K, K_p = KΛ) and the nominal model with ``proposed``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from elbowsat.controllers.adaptive.sliding import sliding_errors
from elbowsat.controllers.base import Controller
from elbowsat.controllers.gains import AdaptiveSaturatedGains, broadcast
from elbowsat.controllers.sampling import K_TUNABLE, LAMBDA_TUNABLE
from elbowsat.controllers.tunable import Tunable
from elbowsat.models.actuators import Actuators
from elbowsat.models.inertial import scaled_model
from elbowsat.models.robots import Robot

if TYPE_CHECKING:
    pass

__all__ = ["PDGravityController"]


#: The gains ``elbowsat benchmark`` may tune, with their ranges (docs/benchmark.md).
TUNABLES = (
    LAMBDA_TUNABLE,
    K_TUNABLE,
)


class PDGravityController(Controller):
    """PD plus gravity compensation on the nominal model.

    Args:
        model: A :class:`~elbowsat.models.robots.Robot` or a ``pinocchio.Model``.
        dt: Control period in s.
        torque_limit: Bound ū in N·m; default: the robot's.
        gains: Gains whose Λ, K and ``nominal_scale`` are used; default
            :meth:`AdaptiveSaturatedGains.for_model`, the same as ``proposed``.
    """

    name = "pd-gravity"
    tunables: tuple[Tunable, ...] = TUNABLES
    options = ("Lambda", "K", "nominal_scale")

    def __init__(
        self,
        model: Robot | pin.Model,
        *,
        dt: float = 0.001,
        torque_limit: ArrayLike | Actuators | None = None,
        gains: AdaptiveSaturatedGains | None = None,
    ) -> None:
        super().__init__(model, dt=dt, torque_limit=torque_limit)
        given = gains if gains is not None else AdaptiveSaturatedGains()
        self.gains = given.completed(self.model, dt=self.dt)  # warns on a broken margin
        self.Lambda = broadcast(self.gains.Lambda, self.nv, "Lambda")
        self.K = broadcast(self.gains.K, self.nv, "K")
        self.nominal = scaled_model(self.model, self.gains.nominal_scale)
        self._data = self.nominal.createData()

    def update(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_d: NDArray[np.float64],
        v_d: NDArray[np.float64],
        a_d: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Torque sat(G0(q) − K r); see :meth:`Controller.update`."""
        q, v, q_d, v_d, a_d = self._inputs(q, v, q_d, v_d, a_d)
        r = sliding_errors(self.tracking_error(q, q_d), v - v_d, v_d, a_d, self.Lambda).r  # (4), (5)
        v_req = np.asarray(pin.computeGeneralizedGravity(self.nominal, self._data, q)) - self.K * r
        return self._saturated(v_req, (q, v, q_d, v_d, a_d))

    def describe(self) -> dict[str, Any]:
        """Λ, K and the nominal scale."""
        return {"Lambda": self.Lambda.tolist(), "K": self.K.tolist(), "nominal_scale": self.gains.nominal_scale}
