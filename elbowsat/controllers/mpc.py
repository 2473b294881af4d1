r"""Model-predictive control with the torque box as a hard constraint (``mpc``), and ``mpc-oracle``.

``mpc-oracle`` is the same controller on the true plant, a reference.

Every ``1/solve_rate`` seconds the controller solves the box-constrained tracking problem of
:mod:`elbowsat.controllers.ocp` over the ``horizon`` from the measured state, with the references
x_d(t + j h) taken from the desired trajectory's future (it is known, as it is to every
controller here), on Crocoddyl's ``SolverBoxFDDP``:

.. math::
    \min_{\tau}\ \sum_{j<N} h\,\big(\lVert x_j \ominus x_d(t + jh)\rVert^2_W
        + w_\tau\lVert(\tau_j - G_0(q_j))/\bar u\rVert^2\big) + w_N\lVert x_N \ominus x_d(t + Nh)\rVert^2_W,
    \qquad |\tau_j| \le \bar u

Between solves it **follows the solved trajectory with its feedback gains**,
u = sat(τ_j − K_j (x ⊖ x̄(s))) by (15), where K_j are the Riccati gains of the solver's last
backward pass and x̄(s) the solved state interpolated at the time s since the solve. Holding the
torque would be open loop for a whole solve period (10 ms by default, longer than the 1 ms
period the other controllers get feedback at) and would also throw away the part of the solution
that says how to react to the model's error; the gains cost one matrix-vector product per sample.
A solve is warm-started from the previous solution shifted by the time elapsed (held past its
end); the first from the desired trajectory with the nominal inverse dynamics clipped to the box.

A failed solve (a solver exception or a non-finite solution) leaves the last good plan in force,
followed further along its knots (held at its last knot past its end), and is counted:
``failed_solves`` in the run's ``metrics.json`` (``controller_statistics``), beside the number of
solves, those that hit ``max_iterations`` without converging, and the milliseconds per solve.
The solve is taken as instantaneous: in a real loop its time is a delay.

``mpc`` uses the nominal model (0.75 × the URDF's inertial parameters, no payload) and Ψ0 = I,
and bounds τ by ū. ``mpc-oracle`` (a reference, like ``oracle``) uses the true plant's model
(payload included) and bounds τ = Ψ u by Ψ ū, then applies u = Ψ⁻¹ τ; it knows no disturbance
(the plant's w is not predictable) and the plant has no friction.
"""

from __future__ import annotations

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
from elbowsat.controllers.tunable import Tunable
from elbowsat.exceptions import InvalidGainError
from elbowsat.models.actuators import Actuators
from elbowsat.models.inertial import scaled_model
from elbowsat.models.robots import Robot

if TYPE_CHECKING:
    from elbowsat.plants.base import Plant
    from elbowsat.trajectories.base import Trajectory

__all__ = ["MPCController", "MPCOptions", "MPCOracleController"]


@dataclass(frozen=True)
class MPCOptions:
    """Options of :class:`MPCController` (the scenario's ``[controller]`` keys).

    Attributes:
        horizon: Prediction horizon in s, positive.
        knot: Knot step h in s, positive and at most the horizon; N = round(horizon / knot).
        solve_rate: Solves per second, in Hz; the control rate 1/dt must be a whole multiple of it.
        max_iterations: Iterations of the solver per solve.
        integrator: ``"euler"`` or ``"rk4"`` between knots.
        position: Weight w_q of the tracking cost (see :class:`~elbowsat.controllers.ocp.TrackingCost`),
            default 10⁴, ten times the optimum's: tuned on the benchmark's training moves, the MPC chose
            w_q / w_τ of 1.3·10⁷ to 1.5·10⁸ on the elbow, UR5 and Panda (docs/benchmark.md).
        velocity: Weight w_v.
        control: Weight w_τ of the regularisation around the gravity torque, default 10⁻³ (the
            optimum's is 10⁻²).
        terminal: Terminal weight w_N.
        nominal_scale: Inertial parameters of the nominal model as a fraction of the URDF's.

    Raises:
        InvalidGainError: On a non-positive horizon, knot or rate, or an unknown integrator.
    """

    horizon: float = 0.4
    knot: float = 0.01
    solve_rate: float = 100.0
    max_iterations: int = 10
    integrator: str = "euler"
    position: float = 1.0e4
    velocity: float = TrackingCost.velocity
    control: float = 1.0e-3
    terminal: float = TrackingCost.terminal
    nominal_scale: float = 0.75

    def __post_init__(self) -> None:
        for name in ("horizon", "knot", "solve_rate", "nominal_scale"):
            value = float(gain_values(getattr(self, name), name, scalar=True))
            if not (np.isfinite(value) and value > 0):
                raise InvalidGainError(f"{name} must be positive, got {value}")
            object.__setattr__(self, name, value)
        if self.knot > self.horizon:
            raise InvalidGainError(f"knot ({self.knot} s) must not exceed horizon ({self.horizon} s)")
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

    @property
    def knots(self) -> int:
        """N = round(horizon / knot), at least 1."""
        return max(round(self.horizon / self.knot), 1)

    def periods_per_solve(self, dt: float) -> int:
        """Control periods between solves, (1/dt) / solve_rate.

        Raises:
            InvalidGainError: If the solve rate does not divide the control rate 1/dt.
        """
        ratio = 1.0 / (dt * self.solve_rate)
        count = round(ratio)
        if count < 1 or abs(ratio - count) > 1e-6 * ratio:
            raise InvalidGainError(
                f"solve_rate {self.solve_rate:g} Hz must divide the control rate {1.0 / dt:g} Hz"
                f" (1/dt): choose {1.0 / dt:g}/n Hz for a whole n"
            )
        return count


#: The gains ``elbowsat benchmark`` may tune, with their ranges (docs/benchmark.md).
TUNABLES = (
    Tunable("horizon", 0.1, 1.0, source="s; default 0.4 (log)"),
    Tunable("position", 100.0, 1.0e6, source="default 1e4: ×1/100 to ×100 (log)"),
    Tunable("control", 1.0e-5, 0.1, source="default 0.001: ×1/100 to ×100 (log)"),
)


class MPCController(Controller):
    """Receding-horizon tracking with the torque box, on the nominal model.

    Args:
        model: A :class:`~elbowsat.models.robots.Robot` or a ``pinocchio.Model``.
        dt: Control period in s.
        torque_limit: Bound ū in N·m; default: the robot's.
        options: :class:`MPCOptions`; default the defaults.
        dynamics_model: Model of the predictions; default the nominal model.
        input_scaling: Diagonal of Ψ assumed by the predictions (τ = Ψ u); default 1 (Ψ0 = I).

    Raises:
        MissingExtraError: If Crocoddyl is not installed.
    """

    name = "mpc"
    needs_future = True
    tunables: tuple[Tunable, ...] = TUNABLES
    options: tuple[str, ...] = (
        "horizon", "knot", "solve_rate", "max_iterations", "integrator",
        "position", "velocity", "control", "terminal", "nominal_scale",
    )  # fmt: skip

    def __init__(
        self,
        model: Robot | pin.Model,
        *,
        dt: float = 0.001,
        torque_limit: ArrayLike | Actuators | None = None,
        options: MPCOptions | None = None,
        dynamics_model: pin.Model | None = None,
        input_scaling: ArrayLike = 1.0,
    ) -> None:
        super().__init__(model, dt=dt, torque_limit=torque_limit)
        self.settings = options if options is not None else MPCOptions()
        self.solve_every = self.settings.periods_per_solve(self.dt)
        self.dynamics = (
            dynamics_model if dynamics_model is not None else scaled_model(self.model, self.settings.nominal_scale)
        )
        #: ū with the Ψ the predictions assume: the box ψ ū of the problem (``assumed.capacity``).
        self.assumed = self.actuators.with_scaling(input_scaling)
        self.input_scaling = self.assumed.scaling
        self.ocp = TrackingProblem(
            self.dynamics,
            self.assumed.capacity,
            knots=self.settings.knots,
            step=self.settings.knot,
            cost=self.settings.cost,
            integrator=self.settings.integrator,
        )
        self._dyn_data = self.dynamics.createData()
        self.trajectory: Trajectory | None = None
        self.reset()

    @classmethod
    def _settings(cls, robot: Robot, options: dict[str, Any], plant: Plant | None) -> dict[str, Any]:
        """The ``[controller]`` keys as :class:`MPCOptions`."""
        return {"options": MPCOptions(**options)}

    @classmethod
    def missing_extra(cls) -> str | None:
        """The reason Crocoddyl cannot be used here, or None."""
        return crocoddyl_problem()

    def prepare(self, trajectory: Trajectory, duration: float) -> None:
        """Take the desired trajectory, whose future the horizon reads."""
        self.trajectory = trajectory

    def reset(self) -> None:
        """Forget the plan, the clock and the counters."""
        super().reset()
        self._k = 0
        self.plan: Plan | None = None
        self._plan_time = 0.0
        self.solves = self.failed_solves = self.unconverged_solves = 0
        self.solve_seconds: list[float] = []
        self._iterations = 0
        self._update_seconds = 0.0

    def update(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_d: NDArray[np.float64],
        v_d: NDArray[np.float64],
        a_d: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Solve every ``solve_every`` samples, then u = sat(Ψ⁻¹(τ_j − K_j (x ⊖ x̄))); see :meth:`Controller.update`."""
        tic = time.perf_counter()
        inputs = self._inputs(q, v, q_d, v_d, a_d)
        q, v, q_d, v_d, a_d = inputs
        if not all(np.isfinite(x).all() for x in inputs):
            self._raise_non_finite(*inputs)
        t = self._k * self.dt
        x = np.concatenate([q, v])
        if self._k % self.solve_every == 0:
            self._replan(t, x, q_d, v_d, a_d)
        if self.plan is None:  # no solve has succeeded yet: hold the nominal gravity
            tau = np.asarray(pin.computeGeneralizedGravity(self.dynamics, self._dyn_data, q))
        else:
            tau = self.ocp.control(self.plan, t - self._plan_time, x)
        self._k += 1
        u = self._saturated(tau / self.input_scaling, inputs)  # (15)
        self._update_seconds += time.perf_counter() - tic
        return u

    def _references(
        self, t: float, q_d: NDArray[np.float64], v_d: NDArray[np.float64], a_d: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """x_d(t + j h) for j = 0..N, and the accelerations, from the trajectory.

        Without a trajectory (``update`` called outside :func:`~elbowsat.sim.simulation.simulate`), the
        reference is extrapolated at constant velocity from (q_d, q̇_d).
        """
        n, h = self.ocp.knots, self.ocp.step
        xs = np.empty((n + 1, self.model.nq + self.nv))
        accelerations = np.zeros((n + 1, self.nv))
        for j in range(n + 1):
            if self.trajectory is not None:
                ref = self.trajectory(t + j * h)
                xs[j, : self.model.nq], xs[j, self.model.nq :] = ref.q, ref.v
                accelerations[j] = ref.a
            else:
                xs[j, : self.model.nq] = pin.integrate(self.model, q_d, v_d * (j * h))
                xs[j, self.model.nq :] = v_d
        return xs, accelerations

    def _warm_start(
        self, t: float, references: NDArray[np.float64], accelerations: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The previous plan shifted to ``t``, or the references with clipped inverse dynamics."""
        if self.plan is not None:
            return self.ocp.shifted(self.plan, t - self._plan_time)
        nq = self.model.nq
        us = np.array(
            [
                pin.rnea(self.dynamics, self._dyn_data, x[:nq], x[nq:], a)
                for x, a in zip(references[:-1], accelerations[:-1], strict=True)
            ]
        )
        return references.copy(), np.clip(us, -self.ocp.bound, self.ocp.bound)

    def _replan(
        self,
        t: float,
        x: NDArray[np.float64],
        q_d: NDArray[np.float64],
        v_d: NDArray[np.float64],
        a_d: NDArray[np.float64],
    ) -> None:
        """Solve from ``x`` at ``t``; a failure keeps the last good plan and is counted."""
        references, accelerations = self._references(t, q_d, v_d, a_d)
        xs, us = self._warm_start(t, references, accelerations)
        self.ocp.set_references(references)
        tic = time.perf_counter()
        self.solves += 1
        try:
            plan, converged = self.ocp.solve(x, xs, us, self.settings.max_iterations)
        except (FloatingPointError, RuntimeError, ValueError, ArithmeticError):
            self.failed_solves += 1
            return
        finally:
            self.solve_seconds.append(time.perf_counter() - tic)
        self._iterations += int(self.ocp.solver.iter)
        self.unconverged_solves += not converged
        self.plan, self._plan_time = plan, t

    def statistics(self) -> dict[str, Any]:
        """Solves, failed and unconverged solves, ms per solve, iterations and ms of compute per sample."""
        seconds = np.asarray(self.solve_seconds)
        return {
            "solves": self.solves,
            "failed_solves": self.failed_solves,
            "unconverged_solves": self.unconverged_solves,
            "ms_per_solve": float(1e3 * seconds.mean()) if seconds.size else None,
            "max_ms_per_solve": float(1e3 * seconds.max()) if seconds.size else None,
            "iterations_per_solve": self._iterations / max(self.solves - self.failed_solves, 1),
            "ms_per_sample": 1e3 * self._update_seconds / max(self._k, 1),
        }

    def describe(self) -> dict[str, Any]:
        """Options, knots and periods per solve."""
        return {
            **{key: getattr(self.settings, key) for key in self.options},
            "knots": self.ocp.knots,
            "periods_per_solve": self.solve_every,
            "model": "nominal",
        }


class MPCOracleController(MPCController):
    """The same MPC on the true plant (model with payload, Ψ in the box): a reference.

    Build it from a scenario or with :meth:`for_plant`.
    """

    name = "mpc-oracle"
    tunables: tuple[Tunable, ...] = ()
    options = tuple(key for key in MPCController.options if key != "nominal_scale")
    is_reference = True

    @classmethod
    def for_plant(cls, plant: Plant, *, dt: float = 0.001, options: MPCOptions | None = None) -> MPCOracleController:
        """The MPC of ``plant``: its true model, its Ψ and its bounds."""
        true = true_dynamics(cls.name, plant)
        return cls(plant.robot, dt=dt, torque_limit=plant.actuators, options=options, **true)

    @classmethod
    def _settings(cls, robot: Robot, options: dict[str, Any], plant: Plant | None) -> dict[str, Any]:
        """:class:`MPCOptions` with the plant's true model and Ψ."""
        return {"options": MPCOptions(**options), **true_dynamics(cls.name, plant)}

    def describe(self) -> dict[str, Any]:
        """Options; the model is the plant's."""
        return {**super().describe(), "model": "true plant", "reference": True}
