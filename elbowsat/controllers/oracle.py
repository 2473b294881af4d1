r"""The oracle: computed torque on the *true* plant model and the true Ψ, then saturated by (15).

.. math::
    v = \Psi^{-1}\,\mathrm{RNEA}_{\text{true}}(q, \dot q, \ddot q_d - K_d\dot p - K_p p),
    \qquad u = \mathrm{sat}(v)

No real controller knows the plant's inertias (payload included) and its input scaling. The oracle
is a **reference**: it shows how close a controller comes to what perfect knowledge allows under the
same bounds, and is left out of every "best baseline" claim.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from elbowsat.controllers.computed_torque import ComputedTorqueController
from elbowsat.controllers.true_plant import read_true_plant
from elbowsat.controllers.tunable import Tunable
from elbowsat.models.robots import Robot

if TYPE_CHECKING:
    from elbowsat.plants.base import Plant

__all__ = ["OracleController"]


class OracleController(ComputedTorqueController):
    """Computed torque with the true model and Ψ: a reference, not a controller one can build.

    Build it with :meth:`for_plant` (or from a scenario), which reads the plant's model and Ψ.
    """

    name = "oracle"
    options = ("omega_n",)
    is_reference = True
    tunables: tuple[Tunable, ...] = ()

    @classmethod
    def for_plant(cls, plant: Plant, *, dt: float = 0.001, omega_n: float | None = None) -> OracleController:
        """The oracle of ``plant``: its true model (payload included), its Ψ and its bounds."""
        true = read_true_plant(cls.name, plant)
        return cls(
            plant.robot,
            dt=dt,
            torque_limit=true.actuators,
            omega_n=omega_n,
            inverse_model=true.model,
            input_scaling=true.input_scaling,
        )

    @classmethod
    def _settings(cls, robot: Robot, options: dict[str, Any], plant: Plant | None) -> dict[str, Any]:
        """``omega_n``, with the plant's true model and Ψ."""
        true = read_true_plant(cls.name, plant)
        return {"omega_n": options.get("omega_n"), "inverse_model": true.model, "input_scaling": true.input_scaling}

    def describe(self) -> dict[str, Any]:
        """ω_n, K_p, K_d; the model is the plant's."""
        return {"omega_n": self.omega_n, "Kp": self.Kp, "Kd": self.Kd, "model": "true plant", "reference": True}
