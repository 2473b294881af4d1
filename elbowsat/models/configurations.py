"""Deterministic sets of configurations, for identification and gain scaling (no random draws)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray
from scipy.stats import qmc

__all__ = ["configuration_from_unit", "halton_points", "within_a_turn"]


def halton_points(dimension: int, count: int) -> NDArray[np.float64]:
    """The first ``count`` points of the unscrambled Halton sequence in [0, 1)^dimension, origin skipped."""
    return np.asarray(qmc.Halton(d=dimension, scramble=False).random(count + 1)[1:])


def within_a_turn(lower: NDArray[np.float64], upper: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Which joint ranges are finite and at most 2π wide (limits of ±1e308 are not, without an overflow warning)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return np.asarray(np.isfinite(lower) & np.isfinite(upper) & (upper - lower <= 2 * np.pi + 1e-9))


def configuration_from_unit(model: pin.Model, unit: NDArray[np.float64]) -> NDArray[np.float64]:
    """A configuration from a point of the unit cube, shape (nv,) → (nq,).

    Each coordinate of a joint with nq = nv (revolute, prismatic) sweeps the joint's range where the
    model bounds it within 2π, and [−π, π] otherwise. Joints with nq ≠ nv (continuous, for instance)
    move by a tangent displacement in [−π, π] from their neutral configuration.
    """
    lo = np.asarray(model.lowerPositionLimit, dtype=float)
    hi = np.asarray(model.upperPositionLimit, dtype=float)
    q = np.asarray(pin.neutral(model), dtype=float).copy()
    tangent = np.zeros(model.nv)
    for j in range(1, model.njoints):
        iq, iv, nq, nv = model.idx_qs[j], model.idx_vs[j], model.nqs[j], model.nvs[j]
        u = unit[iv : iv + nv]
        if nq == nv:
            lower, upper = lo[iq : iq + nq], hi[iq : iq + nq]
            bounded = within_a_turn(lower, upper) & (upper > lower)
            with np.errstate(over="ignore", invalid="ignore"):  # an unbounded entry's span may overflow: not used
                q[iq : iq + nq] = np.where(bounded, lower + (upper - lower) * u, -np.pi + 2 * np.pi * u)
        else:
            tangent[iv : iv + nv] = -np.pi + 2 * np.pi * u
    return np.asarray(pin.integrate(model, q, tangent)) if tangent.any() else q
