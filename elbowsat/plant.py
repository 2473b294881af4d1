r"""The true robot of eq. (1), integrated between control samples.

.. math:: D(q)\,\ddot q + C(q, \dot q)\,\dot q + G(q) = \Psi u + w, \qquad |u_i| \le \bar u_i \quad (1), (2)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from elbowsat._validation import as_vector, readonly
from elbowsat.exceptions import InvalidGainError
from elbowsat.inertial import with_payload
from elbowsat.robots import Robot

__all__ = ["Plant", "PlantStep"]


class PlantStep(NamedTuple):
    """State after one control period.

    Attributes:
        q: Configuration, shape (nq,).
        v: Velocity in rad/s, shape (nv,).
        u: Torque the actuators applied, clipped to ±ū, in N·m, shape (nv,).
        w: Disturbance drawn for the period, in N·m, shape (nv,).
        violated: Whether the commanded torque exceeded ū on some joint.
    """

    q: NDArray[np.float64]
    v: NDArray[np.float64]
    u: NDArray[np.float64]
    w: NDArray[np.float64]
    violated: bool


class Plant:
    """The true arm: unknown inertias (and payload), input scaling Ψ and disturbance w.

    The control u is held constant over each period (zero-order hold), the actuators clip it to
    ±ū and count the samples where the command exceeded the bound, and (1) is integrated by
    classical RK4 on ``substeps`` sub-intervals with Pinocchio's ABA. Configurations advance
    with ``pin.integrate`` (nq ≠ nv is handled).

    Args:
        robot: The robot; its model holds the true inertial parameters.
        torque_limit: Actuator bound ū in N·m, scalar or shape (nv,); default: the robot's.
        input_scaling: Diagonal of the true Ψ, positive, scalar or shape (nv,).
        disturbance: Bound w̄: each w_i is uniform in [−w̄, w̄], redrawn every period, in N·m.
        payload: Point mass in kg at the robot's tip frame, unknown to the controller.
        rng: Generator of the disturbance draws (seed it from the scenario).
        substeps: RK4 sub-intervals per control period.
    """

    def __init__(
        self,
        robot: Robot,
        *,
        torque_limit: ArrayLike | None = None,
        input_scaling: ArrayLike = 1.0,
        disturbance: float = 0.0,
        payload: float = 0.0,
        rng: np.random.Generator | None = None,
        substeps: int = 1,
    ) -> None:
        nv = robot.nv
        self.robot = robot
        self.torque_limit = readonly(
            as_vector(robot.torque_limit if torque_limit is None else torque_limit, nv, "torque_limit")
        )
        if np.any(self.torque_limit <= 0):
            raise InvalidGainError(
                f"torque_limit must be positive (the bound ū in N·m), got {self.torque_limit.tolist()}"
            )
        self.input_scaling = readonly(as_vector(input_scaling, nv, "input_scaling"))
        if np.any(self.input_scaling <= 0):
            raise InvalidGainError(f"input_scaling must be positive (Assumption 1), got {self.input_scaling.tolist()}")
        if not (np.isfinite(disturbance) and disturbance >= 0):
            raise InvalidGainError(f"disturbance must be a non-negative bound in N·m, got {disturbance}")
        if not (np.isfinite(payload) and payload >= 0):
            raise InvalidGainError(f"payload must be a non-negative mass in kg, got {payload}")
        if int(substeps) < 1:
            raise InvalidGainError(f"substeps must be at least 1, got {substeps}")
        self.disturbance = float(disturbance)
        self.payload = float(payload)
        self.substeps = int(substeps)
        self.rng = rng if rng is not None else np.random.default_rng(0)
        tip = robot.tip_frame or str(robot.model.frames[robot.model.nframes - 1].name)
        self.model = with_payload(robot.model, tip, self.payload) if self.payload else robot.model
        self.data = self.model.createData()

    def step(self, q: NDArray[np.float64], v: NDArray[np.float64], u_cmd: NDArray[np.float64], dt: float) -> PlantStep:
        """Apply ``u_cmd`` for ``dt`` seconds from (q, v) and return the new state.

        Args:
            q: Configuration, shape (nq,).
            v: Velocity in rad/s, shape (nv,).
            u_cmd: Commanded torque in N·m, shape (nv,).
            dt: Control period in s.
        """
        limit = self.torque_limit
        violated = bool(np.any(np.abs(u_cmd) > limit))
        u = np.clip(u_cmd, -limit, limit)
        w = self.rng.uniform(-self.disturbance, self.disturbance, size=u.size) if self.disturbance else 0.0 * u
        tau = self.input_scaling * u + w
        h = dt / self.substeps
        for _ in range(self.substeps):
            q, v = self._rk4(q, v, tau, h)
        return PlantStep(q, v, u, w, violated)

    def _rk4(
        self, q: NDArray[np.float64], v: NDArray[np.float64], tau: NDArray[np.float64], h: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """One classical RK4 step of (q̇, v̇) = (v, ABA(q, v, τ)) in the tangent space at q."""
        model, data = self.model, self.data

        def accel(dq: NDArray[np.float64], vel: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.array(pin.aba(model, data, pin.integrate(model, q, dq), vel, tau))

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
