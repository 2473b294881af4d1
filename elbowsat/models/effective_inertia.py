r"""Effective inertias of a model's joints, 1/(D⁻¹(q))_ii, over deterministic configurations.

:math:`m_i(q) = 1/(D^{-1}(q))_{ii}` is the inertia that joint i shows to its own torque while the
other joints are free. Near configurations where two joint axes align it drops far below
:math:`D_{ii}`. Its extremes over Halton configurations in the joint ranges set the sampling-aware
gains (:mod:`elbowsat.controllers.sampling`), the PID's gains and the plant's end stops, and the
default disturbance of a scenario.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from elbowsat.exceptions import InvalidGainError
from elbowsat.models.configurations import configuration_from_unit, halton_points

__all__ = ["SAMPLES", "EffectiveInertias", "effective_inertias", "joint_names", "smallest_effective_inertia"]

#: Configurations over which the extremes are taken.
SAMPLES = 64


class EffectiveInertias(NamedTuple):
    """The effective inertias of a model's joints over the sampled configurations.

    Attributes:
        m_min: Smallest effective inertia 1/(D⁻¹)_ii of each joint, in kg·m² (kg for a prismatic
            joint), shape (nv,).
        m_max: Largest effective inertia of each joint, same units, shape (nv,).
        minv: D⁻¹ at each sampled configuration, shape (samples, nv, nv).
    """

    m_min: NDArray[np.float64]
    m_max: NDArray[np.float64]
    minv: NDArray[np.float64]


def effective_inertias(model: pin.Model, samples: int = SAMPLES) -> EffectiveInertias:
    """D⁻¹ and the effective inertias of ``model`` at the first ``samples`` Halton configurations.

    The configurations are :func:`~elbowsat.models.configurations.halton_points` of dimension nv
    mapped into the joint ranges (:func:`~elbowsat.models.configurations.configuration_from_unit`).

    Raises:
        InvalidGainError: If D(q) is singular at a sampled configuration (a joint that carries no
            inertia), naming the joint.
    """
    data = model.createData()
    nv = model.nv
    minv = np.empty((samples, nv, nv))
    for k, unit in enumerate(halton_points(nv, samples)):
        upper = np.array(pin.computeMinverse(model, data, configuration_from_unit(model, unit)))
        minv[k] = np.triu(upper) + np.triu(upper, 1).T
    diagonal = np.diagonal(minv, axis1=1, axis2=2)
    bad = ~(np.isfinite(diagonal).all(axis=0) & (diagonal > 0).all(axis=0))
    if bad.any():
        names = joint_names(model)
        joints = list(dict.fromkeys(names[i] for i in _inertialess_coordinates(model)))
        which = ", ".join(repr(name) for name in joints) if joints else "some joint"
        plural = "joints" if len(joints) > 1 else "joint"
        raise InvalidGainError(
            f"the inertia matrix D(q) is singular for {plural} {which}: the links moved carry no inertia;"
            " give them mass and inertia in the URDF, or lock the joint (locked_joints)"
        )
    effective = 1.0 / diagonal
    return EffectiveInertias(m_min=effective.min(axis=0), m_max=effective.max(axis=0), minv=minv)


def smallest_effective_inertia(model: pin.Model) -> NDArray[np.float64]:
    """Min over the sampled configurations of 1 / (D⁻¹(q))_ii for each joint i, shape (nv,), in kg·m² (revolute)."""
    return effective_inertias(model).m_min


def joint_names(model: pin.Model) -> list[str]:
    """One name per velocity coordinate (a joint with several gets its name once per coordinate)."""
    names = []
    for j in range(1, model.njoints):
        names.extend([str(model.names[j])] * int(model.nvs[j]))
    return names


def _inertialess_coordinates(model: pin.Model) -> list[int]:
    """The velocity coordinates in the null space of D(q) at the Halton configurations.

    A joint whose links carry no inertia about its axis spans a direction u with uᵀ D u = 0; the
    coordinates where such directions are not zero are the joints to name.
    """
    data = model.createData()
    found: set[int] = set()
    for unit in halton_points(model.nv, 8):
        q = configuration_from_unit(model, unit)
        D = np.array(pin.crba(model, data, q))
        D = np.triu(D) + np.triu(D, 1).T
        values, vectors = np.linalg.eigh(D)
        scale = max(float(np.abs(values).max()), 1e-300)
        null = vectors[:, values <= 1e-12 * scale]
        found.update(int(i) for i in np.flatnonzero((np.abs(null) > 1e-6).any(axis=1)))
    return sorted(found)
