r"""Joint ranges in the plant: ``[plant] joint_limits = "free"`` (the default) or ``"stop"``.

``"free"`` lets a joint swing past its URDF range, as before (the run reports the time it spent
outside, :mod:`elbowsat.sim.ranges`). ``"stop"`` puts a stiff, damped end stop at each end of every
one-coordinate joint with a finite range: past the limit by e (rad, signed), the stop resists with

.. math:: \tau_{stop,i} = k_i\,e_i + c_i\,\dot q_i, \qquad k_i = m_i\,\omega_s^2,\quad c_i = 2\,m_i\,\omega_s

(subtracted from the joint's torque, as friction is), with m_i the joint's smallest effective inertia
(kg·m²) and ω_s = 2π · 50 Hz: a critically damped contact of about 3 ms in the joint's lightest
pose, softer and still stable in heavier ones. It holds ū_i at a penetration of ū_i / k_i, under a
milliradian on the elbow (ū = (13, 4) N·m, k = (2.4e4, 5.0e3) N·m/rad). The
Pinocchio plant adds τ_stop to the friction it integrates; the MuJoCo plant uses MuJoCo's own limit
constraint instead. The controllers are told nothing of either, as of friction.

RK4 integrates the stop stably while h ω_s ≤ 1 (h the sub-step): one sub-step up to dt = 3.18 ms;
:func:`check_end_stops` refuses a longer period without enough ``substeps``.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from elbowsat.exceptions import InvalidGainError

__all__ = ["JOINT_LIMITS", "STOP_FREQUENCY", "EndStops", "check_end_stops"]

#: The values of ``[plant] joint_limits``.
JOINT_LIMITS = ("free", "stop")
#: ω_s, the end stop's natural angular frequency in the joint's lightest pose, rad/s.
STOP_FREQUENCY = 2 * math.pi * 50.0


def check_end_stops(joint_limits: str, dt: float, substeps: int) -> None:
    """Refuse an unknown ``joint_limits``, or ``"stop"`` with sub-steps longer than 1/ω_s.

    Raises:
        InvalidGainError: In one line, naming the fix.
    """
    if joint_limits not in JOINT_LIMITS:
        raise InvalidGainError(f"plant.joint_limits must be 'free' or 'stop', got {joint_limits!r}")
    if joint_limits == "stop" and dt * STOP_FREQUENCY > substeps:
        need = math.ceil(dt * STOP_FREQUENCY)
        raise InvalidGainError(
            f"plant.joint_limits = 'stop' needs RK4 sub-steps of at most {1 / STOP_FREQUENCY:.3g} s: at dt = {dt:g} s"
            f" give plant.substeps = {need} or more"
        )


class EndStops:
    """The end stops of a model's ranged joints (see the module's docstring).

    Args:
        model: The true arm's model (its position limits, and the inertias that scale k and c).
        inertia: Each joint's smallest effective inertia m_i, kg·m², shape (nv,).
    """

    def __init__(self, model: pin.Model, inertia: NDArray[np.float64]) -> None:
        rows = []
        for i in range(1, model.njoints):
            if model.nqs[i] != 1 or model.nvs[i] != 1:  # continuous joints: no range
                continue
            k = model.idx_qs[i]
            lo, hi = float(model.lowerPositionLimit[k]), float(model.upperPositionLimit[k])
            if np.isfinite(lo) and np.isfinite(hi) and lo < hi:
                rows.append((k, model.idx_vs[i], lo, hi))
        self.nv = model.nv
        self.q_index = np.array([r[0] for r in rows], dtype=int)
        self.v_index = np.array([r[1] for r in rows], dtype=int)
        self.lower = np.array([r[2] for r in rows])
        self.upper = np.array([r[3] for r in rows])
        m = np.asarray(inertia, dtype=float)[self.v_index]
        self.stiffness = m * STOP_FREQUENCY**2  # [N·m/rad]
        self.damping = 2.0 * m * STOP_FREQUENCY  # [N·m·s/rad]

    def torque(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        """τ_stop at (q, q̇), the torque the stops resist with, N·m, shape (nv,): zero inside every range."""
        out = np.zeros(self.nv)
        x = q[self.q_index]
        past = np.where(x > self.upper, x - self.upper, np.where(x < self.lower, x - self.lower, 0.0))  # [rad]
        touching = past != 0.0
        if touching.any():
            out[self.v_index] = np.where(touching, self.stiffness * past + self.damping * v[self.v_index], 0.0)
        return out
