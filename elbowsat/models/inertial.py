"""Inertial parameters of a Pinocchio model: standard parameters, scaled copies and payloads."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

__all__ = [
    "STANDARD_PARAMETER_NAMES",
    "scaled_model",
    "standard_parameter_names",
    "standard_parameters",
    "with_payload",
    "without_gravity",
]

#: Pinocchio's order of the 10 standard parameters of one body (``Inertia.toDynamicParameters``).
STANDARD_PARAMETER_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


def standard_parameters(model: pin.Model) -> NDArray[np.float64]:
    """The 10 standard parameters of every body, stacked, shape (10 (njoints − 1),).

    Per body: mass [kg], first moment m c [kg·m] and rotational inertia about the joint frame's
    origin [kg·m²], in Pinocchio's order (:data:`STANDARD_PARAMETER_NAMES`).
    """
    return np.concatenate(
        [np.asarray(model.inertias[i].toDynamicParameters()).ravel() for i in range(1, model.njoints)]
    )


def standard_parameter_names(model: pin.Model) -> tuple[str, ...]:
    """Names ``"<joint>.<parameter>"`` of :func:`standard_parameters`' entries."""
    return tuple(f"{model.names[i]}.{p}" for i in range(1, model.njoints) for p in STANDARD_PARAMETER_NAMES)


def scaled_model(model: pin.Model, factor: float) -> pin.Model:
    """A copy of ``model`` whose inertial parameters are all multiplied by ``factor``.

    Masses and rotational inertias scale, centres of mass stay: every standard parameter
    scales by ``factor``, hence so do D, C and G. With ``factor = 0.75`` this is the nominal
    model of the model reference (16), D0 = 0.75 D and C0 = 0.75 C (ERRATA 12).
    """
    scaled = model.copy()
    for i in range(1, model.njoints):
        inertia = model.inertias[i]
        scaled.inertias[i] = pin.Inertia(
            factor * inertia.mass, np.array(inertia.lever), factor * np.array(inertia.inertia)
        )
    return scaled


def with_payload(model: pin.Model, frame: str, mass: float) -> pin.Model:
    """A copy of ``model`` with a point mass ``mass`` [kg] at the origin of ``frame``.

    The mass is added to the inertia of the frame's parent joint.
    """
    loaded = model.copy()
    if mass == 0.0:
        return loaded
    frame_id = model.getFrameId(frame)
    parent = model.frames[frame_id].parentJoint
    lever = np.array(model.frames[frame_id].placement.translation)
    point = pin.Inertia(mass, lever, np.zeros((3, 3)))
    loaded.inertias[parent] = model.inertias[parent] + point
    return loaded


def without_gravity(model: pin.Model) -> pin.Model:
    """A copy of ``model`` with zero gravity, so that RNEA returns D a + C v only."""
    free = model.copy()
    free.gravity = pin.Motion.Zero()
    return free
