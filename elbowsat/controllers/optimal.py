r"""The offline optimum (``optimal``): one box-constrained optimal-control solve over the whole run, on the true plant.

At its first sample the controller solves the tracking problem of
:mod:`elbowsat.controllers.ocp` once, over the motion and the ``settle`` time after it,
[0, T'] with T' = min(T, t_d + 1 s) by default (T the scenario's duration; past T' the arm is at
rest at q_f and the plan holds its last knot's torque and Riccati gains), from
the measured initial state, with the plant's true model (payload included), τ = Ψ u bounded by
Ψ ū, and the desired trajectory at every knot:

.. math::
    \min_{\tau}\ \sum_{j<N} h\,\big(\lVert x_j \ominus x_d(jh)\rVert^2_W
        + w_\tau\lVert(\tau_j - G(q_j))/\Psi\bar u\rVert^2\big) + w_N\lVert x_N \ominus x_d(Nh)\rVert^2_W,
    \qquad |\tau_j| \le \Psi\bar u,\quad N h \ge T'

The weights put almost all of the cost on ‖p‖² (w_v and w_τ are small regularisers), so the
solution's ∫‖p‖² is, up to them, the least that any controller can reach under the bounds: its RMS
is the scenario's **lower bound**, up to the disturbance w (unknown to it) and the coarser knots.

It is then simulated like any other controller: the computed open-loop torques τ_j, with the
solver's Riccati feedback gains K_j around the solved trajectory,
u = sat(Ψ⁻¹(τ_j − K_j (x ⊖ x̄(t)))) by (15). The gains only correct the small differences between
the knot model (explicit Euler at h = dt by default) and the plant (RK4 at dt, with w); without
them the open-loop torques drift on an unstable arm. The knots are at the control period because
the torque is held over a knot: with h = 5 ms (RK4) the optimum's RMS on ``panda_binding`` was
2.2 mrad, above the oracle's 0.87, as Panda's wrist (effective inertia 0.005 kg·m², ū = 3 N·m)
drifts 1–2 mrad in 5 ms; at h = dt it is 0.07 mrad. The solve starts on the references with the
true inverse dynamics clipped to the box (infeasible; the solver closes the gaps): started from
the rollout of the oracle's law instead, it had not converged after 200 iterations on
``planar_elbow_binding`` (RMS 0.098 rad, not settled) where this start gives 0.096 rad, settled.

It is a **reference** (``is_reference``): it knows the true plant and the whole future, and is
left out of "best" claims.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from elbowsat.controllers.base import Controller
from elbowsat.controllers.gains import gain_values
from elbowsat.controllers.ocp import INTEGRATORS, Plan, TrackingCost, TrackingProblem, crocoddyl_problem
from elbowsat.controllers.true_plant import true_dynamics
from elbowsat.exceptions import InvalidGainError, ScenarioError
from elbowsat.models.actuators import Actuators
from elbowsat.models.robots import Robot

if TYPE_CHECKING:
    from elbowsat.plants.base import Plant
    from elbowsat.trajectories.base import Trajectory

__all__ = ["OptimalController", "OptimalOptions"]


@dataclass(frozen=True)
class OptimalOptions:
    """Options of :class:`OptimalController` (the scenario's ``[controller]`` keys).

    Attributes:
        knot: Knot step h in s, positive; ``None`` takes the control period dt.
        settle: Time in s after the end of the motion (the trajectory's ``td``) that the solve
            covers; past it the plan holds its last knot's torque and gains. ``None`` covers the
            whole run.
        max_iterations: Iterations of the solver.
        integrator: ``"euler"`` or ``"rk4"`` between knots.
        position: Weight w_q (see :class:`~elbowsat.controllers.ocp.TrackingCost`).
        velocity: Weight w_v.
        control: Weight w_τ.
        terminal: Terminal weight w_N.

    Raises:
        InvalidGainError: On a non-positive knot or iteration count, or an unknown integrator.
    """

    knot: float | None = None
    settle: float | None = 1.0
    max_iterations: int = 200
    integrator: str = "euler"
    position: float = 1.0e3
    velocity: float = 1.0e-2
    control: float = 1.0e-4
    terminal: float = 1.0

    def __post_init__(self) -> None:
        if self.knot is not None:
            value = float(gain_values(self.knot, "knot", scalar=True))
            if not (np.isfinite(value) and value > 0):
                raise InvalidGainError(f"knot must be positive (or omitted for dt), got {value}")
            object.__setattr__(self, "knot", value)
        if self.settle is not None:
            settle = float(gain_values(self.settle, "settle", scalar=True))
            if not (np.isfinite(settle) and settle > 0):
                raise InvalidGainError(f"settle must be positive (or omitted for the whole run), got {settle}")
            object.__setattr__(self, "settle", settle)
        iterations = self.max_iterations
        if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) or iterations < 1:
            raise InvalidGainError(f"max_iterations must be a positive integer, got {iterations!r}")
        if self.integrator not in INTEGRATORS:
            raise InvalidGainError(f"unknown integrator {self.integrator!r}: choose one of 'euler', 'rk4'")
        _ = self.cost  # validates the weights

    @property
    def cost(self) -> TrackingCost:
        """The weights as a :class:`~elbowsat.controllers.ocp.TrackingCost`."""
        return TrackingCost(self.position, self.velocity, self.control, self.terminal)


class OptimalController(Controller):
    """One optimal-control solve over the whole run on the true plant, then followed with its gains.

    Build it from a scenario or with :meth:`for_plant`; it needs the trajectory and the duration,
    which :func:`~elbowsat.sim.simulation.simulate` hands over (:meth:`prepare`).

    Args:
        model: A :class:`~elbowsat.models.robots.Robot` or a ``pinocchio.Model``.
        dt: Control period in s.
        torque_limit: Bound ū in N·m; default: the robot's.
        options: :class:`OptimalOptions`.
        dynamics_model: The true model (with payload); default ``model``'s.
        input_scaling: Diagonal of the true Ψ; default 1.

    Raises:
        MissingExtraError: If Crocoddyl is not installed (when the solve runs).
    """

    name = "optimal"
    options = ("knot", "settle", "max_iterations", "integrator", "position", "velocity", "control", "terminal")
    is_reference = True
    needs_future = True

    def __init__(
        self,
        model: Robot | pin.Model,
        *,
        dt: float = 0.001,
        torque_limit: ArrayLike | Actuators | None = None,
        options: OptimalOptions | None = None,
        dynamics_model: pin.Model | None = None,
        input_scaling: ArrayLike = 1.0,
    ) -> None:
        super().__init__(model, dt=dt, torque_limit=torque_limit)
        self.settings = options if options is not None else OptimalOptions()
        self.dynamics = dynamics_model if dynamics_model is not None else self.model
        #: ū with the Ψ the predictions assume: the box ψ ū of the problem (``assumed.capacity``).
        self.assumed = self.actuators.with_scaling(input_scaling)
        self.input_scaling = self.assumed.scaling
        self.trajectory: Trajectory | None = None
        self.duration: float | None = None
        self.ocp: TrackingProblem | None = None
        self.reset()

    @classmethod
    def for_plant(cls, plant: Plant, *, dt: float = 0.001, options: OptimalOptions | None = None) -> OptimalController:
        """The optimum of ``plant``: its true model, its Ψ and its bounds."""
        true = true_dynamics(cls.name, plant)
        return cls(plant.robot, dt=dt, torque_limit=plant.actuators, options=options, **true)

    @classmethod
    def _settings(cls, robot: Robot, options: dict[str, Any], plant: Plant | None) -> dict[str, Any]:
        """:class:`OptimalOptions` with the plant's true model and Ψ."""
        return {"options": OptimalOptions(**options), **true_dynamics(cls.name, plant)}

    @classmethod
    def missing_extra(cls) -> str | None:
        """The reason Crocoddyl cannot be used here, or None."""
        return crocoddyl_problem()

    def prepare(self, trajectory: Trajectory, duration: float) -> None:
        """Take the trajectory and the run's length; the solve runs at the first sample."""
        self.trajectory, self.duration = trajectory, float(duration)

    def reset(self) -> None:
        """Forget the plan and the clock."""
        super().reset()
        self._k = 0
        self.plan: Plan | None = None
        self.solve_seconds = 0.0
        self.converged = False
        self.iterations = 0

    def update(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_d: NDArray[np.float64],
        v_d: NDArray[np.float64],
        a_d: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Solve at the first sample, then u = sat(Ψ⁻¹(τ_j − K_j (x ⊖ x̄(t)))); see :meth:`Controller.update`.

        Raises:
            ScenarioError: If no trajectory was given (:meth:`prepare`).
        """
        inputs = self._inputs(q, v, q_d, v_d, a_d)
        q, v = inputs[0], inputs[1]
        if not all(np.isfinite(x).all() for x in inputs):
            self._raise_non_finite(*inputs)
        x = np.concatenate([q, v])
        if self.plan is None:
            self._solve(x)
        assert self.ocp is not None and self.plan is not None
        tau = self.ocp.control(self.plan, self._k * self.dt, x)
        self._k += 1
        return self._saturated(tau / self.input_scaling, inputs)  # (15)

    def span(self) -> float:
        """Time covered by the solve in s: min(T, t_d + settle), or T without a ``td`` or ``settle``."""
        assert self.duration is not None
        td = getattr(self.trajectory, "td", None)
        if self.settings.settle is None or td is None:
            return self.duration
        return min(self.duration, float(td) + self.settings.settle)

    def _solve(self, x0: NDArray[np.float64]) -> None:
        """The one solve over [0, span] from ``x0``, started on the references with clipped inverse dynamics."""
        if self.trajectory is None or self.duration is None:
            raise ScenarioError("optimal needs the trajectory and the duration: run it with simulate() or a scenario")
        h = self.settings.knot if self.settings.knot is not None else self.dt
        knots = max(math.ceil(self.span() / h - 1e-9), 1)
        if self.ocp is None or self.ocp.knots != knots:
            self.ocp = TrackingProblem(
                self.dynamics,
                self.assumed.capacity,
                knots=knots,
                step=h,
                cost=self.settings.cost,
                integrator=self.settings.integrator,
            )
        refs = [self.trajectory(j * h) for j in range(knots + 1)]
        xs_ref = np.array([np.concatenate([r.q, r.v]) for r in refs])
        self.ocp.set_references(xs_ref)
        data = self.dynamics.createData()
        us = np.array([pin.rnea(self.dynamics, data, r.q, r.v, r.a) for r in refs[:-1]])
        tic = time.perf_counter()
        self.plan, self.converged = self.ocp.solve(
            x0, xs_ref, np.clip(us, -self.ocp.bound, self.ocp.bound), self.settings.max_iterations
        )
        self.solve_seconds = time.perf_counter() - tic
        self.iterations = int(self.ocp.solver.iter)

    def statistics(self) -> dict[str, Any]:
        """Knots, iterations, whether it converged and the solve's time in s."""
        if self.ocp is None:
            return {}
        return {
            "knots": self.ocp.knots,
            "iterations": self.iterations,
            "converged": self.converged,
            "solve_s": self.solve_seconds,
            "failed_solves": 0,
        }

    def describe(self) -> dict[str, Any]:
        """Options; the model is the plant's."""
        return {**{key: getattr(self.settings, key) for key in self.options}, "model": "true plant", "reference": True}
