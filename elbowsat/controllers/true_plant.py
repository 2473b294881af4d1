"""What the three references (``oracle``, ``mpc-oracle``, ``optimal``) read off the true plant.

A reference is not a controller one can build: it knows the plant's own model (the payload
included) and its input scaling Ψ, which a real controller must do without. This module is the one
place that reads them, so that the three references know the same things and refuse alike when
there is no plant to read.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from elbowsat.exceptions import ScenarioError
from elbowsat.models.actuators import Actuators

if TYPE_CHECKING:
    from elbowsat.plants.base import Plant

__all__ = ["TruePlant", "read_true_plant", "true_dynamics"]


class TruePlant(NamedTuple):
    """The true plant as a reference knows it.

    Attributes:
        model: The plant's Pinocchio model, payload included (D, C, G of the arm that is driven).
        actuators: The plant's actuators: the bounds ū and the true Ψ (τ = Ψ u + w).
    """

    model: pin.Model
    actuators: Actuators

    @property
    def input_scaling(self) -> NDArray[np.float64]:
        """Diagonal of the true Ψ, shape (nv,), dimensionless."""
        return self.actuators.scaling

    @property
    def torque_limit(self) -> NDArray[np.float64]:
        """The actuator bounds ū, shape (nv,), in N·m (N for prismatic joints)."""
        return self.actuators.limit


def read_true_plant(name: str, plant: Plant | None) -> TruePlant:
    """The true model, Ψ and bounds of ``plant``, for the reference controller ``name``.

    Args:
        name: The reference's name, for the message.
        plant: The plant the reference will drive.

    Raises:
        ScenarioError: If there is no plant to read (one line, naming the two ways to build it).
    """
    if plant is None:
        raise ScenarioError(f"{name} needs the true plant: build it from a scenario or with for_plant()")
    return TruePlant(plant.model, plant.actuators)


def true_dynamics(name: str, plant: Plant | None) -> dict[str, Any]:
    """The keyword arguments ``dynamics_model`` and ``input_scaling`` of a reference built on Crocoddyl.

    ``mpc-oracle`` and ``optimal`` take the plant's own model and Ψ under these names; see
    :func:`read_true_plant` for ``name``, ``plant`` and the error.
    """
    true = read_true_plant(name, plant)
    return {"dynamics_model": true.model, "input_scaling": true.input_scaling}
