"""The generic move of a model with no ``q0``/``qf`` given: from the middle of each range, inside both ends."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from elbowsat.models.configurations import configuration_from_unit, within_a_turn

__all__ = ["default_move"]

#: Largest move of one joint in rad.
STEP = 0.5


def default_move(model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    """Generic move: from the middle of each joint's range by up to 0.5 rad, inside both ends.

    A joint bounded within 2π starts at the middle of its range and moves towards the end with more
    room, by 0.5 rad or 80 % of that room, whichever is less. A joint without such bounds (a
    continuous joint, or limits wider than 2π) starts at 0 and moves by +0.5 rad.

    Args:
        model: Pinocchio model.

    Returns:
        ``(q0, qf)``, each of shape (nq,); ``qf = q0 ⊕ step`` with ``pin.integrate``.
    """
    q0 = configuration_from_unit(model, np.full(model.nv, 0.5))
    step = np.full(model.nv, STEP)
    lower = np.asarray(model.lowerPositionLimit, dtype=float)
    upper = np.asarray(model.upperPositionLimit, dtype=float)
    for j in range(1, model.njoints):
        iq, iv, nq, nv = model.idx_qs[j], model.idx_vs[j], model.nqs[j], model.nvs[j]
        if nq != nv:
            continue
        lo, hi, start = lower[iq : iq + nq], upper[iq : iq + nq], q0[iq : iq + nq]
        bounded = within_a_turn(lo, hi)
        room_up, room_down = hi - start, start - lo
        step[iv : iv + nv] = np.where(
            bounded,
            np.where(room_up >= room_down, np.minimum(STEP, 0.8 * room_up), -np.minimum(STEP, 0.8 * room_down)),
            STEP,
        )
    return q0, np.asarray(pin.integrate(model, q0, step))
