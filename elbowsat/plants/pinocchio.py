r"""The Pinocchio plant: (1) with friction and armature, integrated by classical RK4 with ABA.

.. math:: (D(q) + \mathrm{diag}(J_a))\,\ddot q + C\dot q + G = \tau - b\,\dot q - f_c \tanh(\dot q / v_s)

Friction: viscous b q̇ plus a *smooth* Coulomb term f_c tanh(q̇ / v_s) of width v_s
(``coulomb_width``, default 0.02 rad/s). The smooth model is a right-hand side that RK4 integrates
honestly: it is Lipschitz, so the error stays of order h⁴, whereas sign(q̇) would make RK4 chatter
around q̇ = 0 with an error of order h. Its price is stiffness: near q̇ = 0 the friction acts as a
damper of slope B = diag(b + f_c / v_s). The fastest rate it sets is λ_max((D + diag(J_a))⁻¹ B), and
RK4 at step h is stable on the real axis up to h λ = 2.79. With friction on, the plant therefore
chooses, at the start of every control period, the number of RK4 sub-steps that keeps
h λ_max ≤ 1 at the current configuration (at least ``substeps``). Below |q̇| ≈ v_s the joint creeps
instead of sticking: a real joint holds a static torque up to f_c, this one yields at a speed of
about v_s τ / f_c.

Armature J_a goes into Pinocchio's ``model.armature``, which ABA and CRBA add to D's diagonal.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from elbowsat.plants.base import Plant

__all__ = ["PinocchioPlant", "friction_torque"]


def friction_torque(
    v: NDArray[np.float64], viscous: NDArray[np.float64], coulomb: NDArray[np.float64], width: float
) -> NDArray[np.float64]:
    r"""τ_f = b q̇ + f_c tanh(q̇ / v_s), in N·m, shape (nv,) — the friction the joints resist with."""
    return viscous * v + coulomb * np.tanh(v / width)


class PinocchioPlant(Plant):
    """The true arm integrated by classical RK4 with Pinocchio's ABA (see :class:`~elbowsat.plants.base.Plant`).

    The control u is held over each period (zero-order hold) and (1) is integrated on ``substeps``
    sub-intervals (more when friction needs them, see the module's docstring). Configurations
    advance with ``pin.integrate`` (nq ≠ nv is handled).
    """

    engine = "pinocchio"

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if np.any(self.armature > 0):
            self._dynamics = self.model.copy()
            self._dynamics.armature = np.array(self.armature)
        else:
            self._dynamics = self.model
        self._dyn_data = self._dynamics.createData()
        self._friction = self.has_friction
        self._slope = np.sqrt(self.viscous_friction + self.coulomb_friction / self.coulomb_width)

    def friction_rate(self, q: NDArray[np.float64]) -> float:
        """λ_max((D(q) + diag(J_a))⁻¹ B) in 1/s, B = diag(b + f_c / v_s): friction's fastest rate."""
        data = self._dyn_data
        D = np.asarray(pin.crba(self._dynamics, data, q))
        D = np.triu(D) + np.triu(D, 1).T
        L = np.linalg.cholesky(D)
        M = np.linalg.solve(L, np.diag(self._slope))  # L⁻¹ B^½; its Gram matrix has D⁻¹B's eigenvalues
        return float(np.linalg.eigvalsh(M.T @ M)[-1])

    def substeps_for(self, q: NDArray[np.float64], dt: float) -> int:
        """RK4 sub-steps per period: ``substeps``, or more so that h λ_max((D + diag J_a)⁻¹ B) ≤ 1."""
        if not self._friction:
            return self.substeps
        return max(self.substeps, math.ceil(dt * self.friction_rate(q)))

    def _advance(
        self, q: NDArray[np.float64], v: NDArray[np.float64], tau: NDArray[np.float64], dt: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        substeps = self.substeps_for(q, dt)
        h = dt / substeps
        for _ in range(substeps):
            q, v = self._rk4(q, v, tau, h)
        return q, v

    def _rk4(
        self, q: NDArray[np.float64], v: NDArray[np.float64], tau: NDArray[np.float64], h: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """One classical RK4 step of (q̇, v̇) = (v, ABA(q, v, τ − τ_f(v))) in the tangent space at q."""
        model, data = self._dynamics, self._dyn_data
        friction = self._friction
        b, fc, width = self.viscous_friction, self.coulomb_friction, self.coulomb_width

        def accel(dq: NDArray[np.float64], vel: NDArray[np.float64]) -> NDArray[np.float64]:
            torque = tau - friction_torque(vel, b, fc, width) if friction else tau
            return np.array(pin.aba(model, data, pin.integrate(model, q, dq), vel, torque))

        zero = 0.0 * v
        a1 = accel(zero, v)
        v2 = v + 0.5 * h * a1
        a2 = accel(0.5 * h * v, v2)
        v3 = v + 0.5 * h * a2
        a3 = accel(0.5 * h * v2, v3)
        v4 = v + h * a3
        a4 = accel(h * v3, v4)
        dq = (h / 6.0) * (v + 2 * v2 + 2 * v3 + v4)
        return np.asarray(pin.integrate(model, q, dq)), v + (h / 6.0) * (a1 + 2 * a2 + 2 * a3 + a4)
