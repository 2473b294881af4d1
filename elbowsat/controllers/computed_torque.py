r"""Computed torque (inverse dynamics) on the nominal model with PD, saturated by (15).

.. math::
    a &= \ddot q_d - K_d\,\dot p - K_p\,p \\
    v &= D_0(q)\,a + C_0(q, \dot q)\,\dot q + G_0(q) = \mathrm{RNEA}_0(q, \dot q, a), \qquad u = \mathrm{sat}(v)

With an exact model the error obeys p̈ + K_d ṗ + K_p p = 0. The defaults K_p = ω_n², K_d = 2ω_n with
ω_n = 10 rad/s make it critically damped. The nominal model is that of ``proposed`` (0.75 × the URDF).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from elbowsat.controllers.base import Controller
from elbowsat.controllers.gains import broadcast, gain_values
from elbowsat.controllers.sampling import K_MARGIN
from elbowsat.controllers.tunable import Tunable
from elbowsat.exceptions import InvalidGainError
from elbowsat.models.actuators import Actuators
from elbowsat.models.inertial import scaled_model
from elbowsat.models.robots import Robot

if TYPE_CHECKING:
    from elbowsat.plants.base import Plant

__all__ = ["DEFAULT_NATURAL_FREQUENCY", "ComputedTorqueController"]

#: Default natural frequency ω_n of the error dynamics of computed torque, in rad/s.
DEFAULT_NATURAL_FREQUENCY = 10.0
#: Largest ω_n in rad/s: K_p = ω_n² and the torques it makes stay finite numbers.
MAX_NATURAL_FREQUENCY = 1e100


#: The gains ``elbowsat benchmark`` may tune, with their ranges (docs/benchmark.md).
TUNABLES = (Tunable("omega_n", 1.0, 100.0, source="rad/s; default 10: ×1/10 to ×10 (log)"),)


class ComputedTorqueController(Controller):
    """Inverse dynamics of a model with PD feedback.

    Args:
        model: A :class:`~elbowsat.models.robots.Robot` or a ``pinocchio.Model``.
        dt: Control period in s.
        torque_limit: Bound ū in N·m; default: the robot's.
        omega_n: Natural frequency ω_n of the error dynamics in rad/s: K_p = ω_n², K_d = 2ω_n; default
            min(10, 0.05/Δt), which keeps Δt K_d within the r-loop's margin of
            :mod:`elbowsat.controllers.sampling`.
        nominal_scale: Inertial parameters of the nominal model as a fraction of the URDF's.
        inverse_model: Model whose inverse dynamics are used; default: the nominal model.
        input_scaling: Diagonal of the input scaling the law divides by (v = Ψ⁻¹ RNEA); default 1.
    """

    name = "computed-torque"
    tunables: tuple[Tunable, ...] = TUNABLES
    options: tuple[str, ...] = ("omega_n", "nominal_scale")

    def __init__(
        self,
        model: Robot | pin.Model,
        *,
        dt: float = 0.001,
        torque_limit: ArrayLike | Actuators | None = None,
        omega_n: float | None = None,
        nominal_scale: float = 0.75,
        inverse_model: pin.Model | None = None,
        input_scaling: ArrayLike = 1.0,
    ) -> None:
        super().__init__(model, dt=dt, torque_limit=torque_limit)
        if omega_n is None:  # the sampling-aware rule: Δt K_d = 2 Δt ω_n within the r-loop's margin
            omega_n = min(DEFAULT_NATURAL_FREQUENCY, K_MARGIN / (2.0 * self.dt))
        for name, value in (("omega_n", omega_n), ("nominal_scale", nominal_scale)):
            value = float(gain_values(value, name, scalar=True))
            if not (np.isfinite(value) and value > 0):
                raise InvalidGainError(f"{name} must be positive, got {value}")
        if not float(omega_n) <= MAX_NATURAL_FREQUENCY:  # K_p = ω_n² must be a finite number
            raise InvalidGainError(f"omega_n must be at most {MAX_NATURAL_FREQUENCY:g} rad/s, got {float(omega_n):.3g}")
        self.omega_n = float(omega_n)
        self.Kp, self.Kd = self.omega_n**2, 2.0 * self.omega_n  # [1/s²], [1/s]
        self.nominal_scale = float(nominal_scale)
        self.inverse_model = inverse_model if inverse_model is not None else scaled_model(self.model, nominal_scale)
        self._data = self.inverse_model.createData()
        self._scaling_inv = 1.0 / broadcast(input_scaling, self.nv, "input_scaling")

    @classmethod
    def _settings(cls, robot: Robot, options: dict[str, Any], plant: Plant | None) -> dict[str, Any]:
        """``omega_n`` and ``nominal_scale``, as numbers."""
        return dict(options)

    def update(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_d: NDArray[np.float64],
        v_d: NDArray[np.float64],
        a_d: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Torque sat(Ψ⁻¹ RNEA(q, q̇, q̈_d − K_d ṗ − K_p p)); see :meth:`Controller.update`."""
        q, v, q_d, v_d, a_d = self._inputs(q, v, q_d, v_d, a_d)
        a = a_d - self.Kd * (v - v_d) - self.Kp * self.tracking_error(q, q_d)
        v_req = self._scaling_inv * np.asarray(pin.rnea(self.inverse_model, self._data, q, v, a))
        return self._saturated(v_req, (q, v, q_d, v_d, a_d))

    def describe(self) -> dict[str, Any]:
        """ω_n, K_p, K_d and the nominal scale."""
        return {"omega_n": self.omega_n, "Kp": self.Kp, "Kd": self.Kd, "nominal_scale": self.nominal_scale}
