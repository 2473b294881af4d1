r"""The box-constrained tracking problem solved by ``mpc``, ``mpc-oracle`` and ``optimal``, on Crocoddyl.

A multiple-shooting problem over N knots of step h (Crocoddyl [MCB20]), on the state x = (q, q̇)
of a Pinocchio model (``StateMultibody``: x ⊖ x_ref uses ``pin.difference``, so nq ≠ nv works),
free forward dynamics (``DifferentialActionModelFreeFwdDynamics``, ABA) integrated by explicit
Euler or RK4, and the torque box as a hard bound on the control (``SolverBoxFDDP``):

.. math::
    \min_{\tau_0..\tau_{N-1}} \sum_{j<N} h\,\big(\lVert x_j \ominus x_d(t_j)\rVert^2_{W}
        + w_\tau \lVert (\tau_j - G(q_j)) / \bar\tau\rVert^2\big)
        + w_N \lVert x_N \ominus x_d(t_N)\rVert^2_{W}
    \quad \text{s.t.}\quad x_{j+1} = f_h(x_j, \tau_j),\ \ |\tau_j| \le \bar\tau

with W = diag(w_q I, w_v I), x_d(t) = (q_d(t), q̇_d(t)) the desired trajectory at the knot times
t_j = t + j h, and G the model's gravity (Crocoddyl's ``ResidualModelControlGrav``): the small
regularisation is around the gravity torque. The division by τ̄ makes w_τ dimensionless per joint.
Here τ is the torque the model receives: τ̄ = Ψ ū on the true plant, ū on the nominal model
(Ψ0 = I), and the controller applies u = Ψ⁻¹ τ, saturated by (15).

The solution is a :class:`Plan`: the knot states, the controls and the Riccati feedback gains K_j
of the last backward pass, followed between knots as u = τ_j − K_j (x ⊖ x̄(s)) with x̄ the state
interpolated along the solved trajectory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import ModuleType
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from elbowsat.controllers.gains import gain_values
from elbowsat.exceptions import InvalidGainError, MissingExtraError

__all__ = [
    "INTEGRATORS",
    "Plan",
    "TrackingCost",
    "TrackingProblem",
    "crocoddyl_problem",
    "import_crocoddyl",
]

#: Integrators of the knots: name → Crocoddyl's integrated action model.
INTEGRATORS = ("euler", "rk4")


_CHECKED: list[ModuleType] = []


def import_crocoddyl() -> ModuleType:
    """Import Crocoddyl and check it against the installed Pinocchio, once per process.

    Crocoddyl's wheels link Pinocchio's C++ library; a Crocoddyl built against another Pinocchio
    ABI (crocoddyl 3.2.1 with pin 4.1, for instance) imports fine but computes wrong dynamics and
    crashes in some residuals. The check runs one forward dynamics through Crocoddyl and through
    ``pin.aba`` on a two-link model and compares them.

    Raises:
        MissingExtraError: One line saying what to install, if Crocoddyl is missing or does not
            match Pinocchio.
    """
    if _CHECKED:
        return _CHECKED[0]
    try:
        import crocoddyl
    except ImportError as exc:
        raise MissingExtraError(
            "the mpc, mpc-oracle and optimal controllers need Crocoddyl: pip install 'elbowsat[mpc]'"
        ) from exc
    if not _matches_pinocchio(crocoddyl):
        raise MissingExtraError(
            f"Crocoddyl {getattr(crocoddyl, '__version__', '?')} was built for another Pinocchio than the"
            f" installed pin {pin.__version__} (its dynamics disagree with pin.aba): install the Pinocchio 3"
            " stack that the mpc extra pins, pip install 'elbowsat[mpc]'"
        )
    _CHECKED.append(crocoddyl)
    return crocoddyl


def crocoddyl_problem() -> str | None:
    """The one-line reason Crocoddyl cannot be used here (missing or mismatched), or None."""
    try:
        import_crocoddyl()
    except MissingExtraError as exc:
        return str(exc)
    return None


def _matches_pinocchio(crocoddyl: ModuleType) -> bool:
    """Whether Crocoddyl's forward dynamics equal ``pin.aba`` on a two-link arm at one state."""
    model = pin.Model()
    parent = 0
    for i in range(2):
        placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.3 * i]))
        parent = model.addJoint(parent, pin.JointModelRY(), placement, f"j{i}")
        model.appendBodyToJoint(
            parent, pin.Inertia(1.0 + i, np.array([0.0, 0.0, 0.15]), np.eye(3) * 0.01), pin.SE3.Identity()
        )
    x = np.array([0.3, -0.2, 0.1, 0.4])
    tau = np.array([1.0, -0.5])
    try:
        state = crocoddyl.StateMultibody(model)
        costs = crocoddyl.CostModelSum(state, model.nv)
        dam = crocoddyl.DifferentialActionModelFreeFwdDynamics(state, crocoddyl.ActuationModelFull(state), costs)
        data = dam.createData()
        dam.calc(data, x, tau)
        expected = pin.aba(model, model.createData(), x[:2], x[2:], tau)
        return bool(np.allclose(np.asarray(data.xout), expected, rtol=1e-8, atol=1e-10))
    except Exception:  # a mismatched ABI may raise anything (MemoryError, RuntimeError)
        return False


@dataclass(frozen=True)
class TrackingCost:
    """Weights of the tracking problem (see the module's equation).

    Attributes:
        position: w_q on ‖q ⊖ q_d‖², in 1/(rad²·s).
        velocity: w_v on ‖q̇ − q̇_d‖², in s/rad².
        control: w_τ on ‖(τ − G(q))/τ̄‖², in 1/s.
        terminal: w_N, the terminal weight as a multiple of W, in s.

    Raises:
        InvalidGainError: If a weight is negative or not finite, or w_q = 0.
    """

    position: float = 1.0e3
    velocity: float = 1.0
    control: float = 1.0e-2
    terminal: float = 0.1

    def __post_init__(self) -> None:
        for name in ("position", "velocity", "control", "terminal"):
            value = float(gain_values(getattr(self, name), name, scalar=True))
            if not (np.isfinite(value) and value >= 0):
                raise InvalidGainError(f"cost weight {name} must be non-negative, got {value}")
            object.__setattr__(self, name, value)
        if self.position <= 0:
            raise InvalidGainError(f"cost weight position must be positive, got {self.position}")


class Plan(NamedTuple):
    """A solved problem, as a policy of the time since its start.

    Attributes:
        xs: Knot states x_j = (q_j, q̇_j), shape (N + 1, nq + nv).
        us: Knot torques τ_j in N·m, shape (N, nv).
        K: Feedback gains K_j, shape (N, nv, 2 nv).
        step: Knot step h in s.
    """

    xs: NDArray[np.float64]
    us: NDArray[np.float64]
    K: NDArray[np.float64]
    step: float

    @property
    def span(self) -> float:
        """Time covered by the knots, N h, in s."""
        return self.us.shape[0] * self.step


class TrackingProblem:
    """The problem of the module docstring on ``model``, with references set per solve.

    Args:
        model: Pinocchio model of the dynamics (the nominal model, or the true plant's).
        torque_bound: τ̄ in N·m, shape (nv,).
        knots: N, the number of running knots.
        step: h, the knot step in s.
        cost: The weights.
        integrator: One of :data:`INTEGRATORS`.
        tolerance: The solver's stopping threshold on ‖Q_u‖² summed over the knots (``th_stop``), in
            the cost's units squared; small costs (errors of a milliradian) need a small one.
    """

    def __init__(
        self,
        model: pin.Model,
        torque_bound: NDArray[np.float64],
        *,
        knots: int,
        step: float,
        cost: TrackingCost,
        integrator: str = "euler",
        tolerance: float = 1e-9,
    ) -> None:
        croc = import_crocoddyl()
        if integrator not in INTEGRATORS:
            raise InvalidGainError(f"unknown integrator {integrator!r}: choose one of 'euler', 'rk4'")
        self.model = model
        self.nq, self.nv = model.nq, model.nv
        self.step = float(step)
        self.state = croc.StateMultibody(model)
        actuation = croc.ActuationModelFull(self.state)
        bound = np.asarray(torque_bound, dtype=float)
        weights = np.concatenate([np.full(self.nv, cost.position), np.full(self.nv, cost.velocity)])
        x_rest = self.state.zero()

        def differential(terminal: bool) -> Any:
            costs = croc.CostModelSum(self.state, self.nv)
            scale = cost.terminal if terminal else 1.0
            track = croc.ResidualModelState(self.state, x_rest, self.nv)
            costs.addCost(
                "state",
                croc.CostModelResidual(self.state, croc.ActivationModelWeightedQuad(scale * weights), track),
                1.0,
            )
            if not terminal and cost.control > 0:
                gravity = croc.ResidualModelControlGrav(self.state, self.nv)
                activation = croc.ActivationModelWeightedQuad(cost.control / bound**2)
                costs.addCost("control", croc.CostModelResidual(self.state, activation, gravity), 1.0)
            return croc.DifferentialActionModelFreeFwdDynamics(self.state, actuation, costs)

        def integrated(dam: Any, h: float) -> Any:
            if integrator == "rk4":
                return croc.IntegratedActionModelRK(dam, croc.RKType.four, h)
            return croc.IntegratedActionModelEuler(dam, h)

        self.running = []
        for _ in range(int(knots)):
            action = integrated(differential(False), self.step)
            action.u_lb, action.u_ub = -bound, bound.copy()
            self.running.append(action)
        self.terminal = integrated(differential(True), 0.0)
        self.problem = croc.ShootingProblem(x_rest, self.running, self.terminal)
        self.solver = croc.SolverBoxFDDP(self.problem)
        self.solver.th_stop = float(tolerance)
        self.bound = bound
        self._croc = croc

    @property
    def knots(self) -> int:
        """N, the number of running knots."""
        return len(self.running)

    def set_references(self, references: NDArray[np.float64]) -> None:
        """Desired states x_d(t_j) of the knots, shape (N + 1, nq + nv)."""
        for action, x_ref in zip((*self.running, self.terminal), references, strict=True):
            action.differential.costs.costs["state"].cost.residual.reference = x_ref

    def solve(
        self,
        x0: NDArray[np.float64],
        xs: NDArray[np.float64],
        us: NDArray[np.float64],
        max_iterations: int,
        feasible: bool = False,
    ) -> tuple[Plan, bool]:
        """Solve from ``x0``, warm-started by ``xs`` (N + 1, nq + nv) and ``us`` (N, nv).

        ``feasible`` says that ``xs`` is the rollout of ``us`` from ``x0`` (no gaps).

        Returns:
            The plan and whether the solver converged within ``max_iterations``.

        Raises:
            FloatingPointError: If the solution is not finite.
        """
        self.problem.x0 = x0
        warm_x = [x0, *list(xs[1:])]
        converged = bool(self.solver.solve(warm_x, list(us), int(max_iterations), bool(feasible)))
        plan = Plan(
            xs=np.array(self.solver.xs),
            us=np.array(self.solver.us),
            K=np.array(self.solver.K),
            step=self.step,
        )
        if not (np.isfinite(plan.xs).all() and np.isfinite(plan.us).all() and np.isfinite(plan.K).all()):
            raise FloatingPointError("non-finite solution")
        return plan, converged

    def diff(self, x0: NDArray[np.float64], x1: NDArray[np.float64]) -> NDArray[np.float64]:
        """x1 ⊖ x0 in the tangent space, shape (2 nv,)."""
        if self.nq == self.nv:
            return x1 - x0
        return np.asarray(self.state.diff(x0, x1))

    def interpolate(self, plan: Plan, s: float) -> tuple[int, NDArray[np.float64]]:
        """The knot index j ≤ N − 1 at time ``s`` [s] after the plan's start, and x̄(s) on the solved path."""
        last = plan.us.shape[0] - 1
        position = max(s, 0.0) / plan.step
        j = min(math.floor(position), last)
        alpha = min(position - j, 1.0)
        x_a, x_b = plan.xs[j], plan.xs[j + 1]
        if alpha == 0.0:
            return j, x_a
        if self.nq == self.nv:
            return j, x_a + alpha * (x_b - x_a)
        return j, np.asarray(self.state.integrate(x_a, alpha * self.diff(x_a, x_b)))

    def control(self, plan: Plan, s: float, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """τ = τ_j − K_j (x ⊖ x̄(s)) at time ``s`` [s] into ``plan``, for the measured state ``x``, in N·m."""
        j, x_bar = self.interpolate(plan, s)
        return plan.us[j] - plan.K[j] @ self.diff(x_bar, x)

    def shifted(self, plan: Plan, s: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The plan's states and torques at times s + j h (held past its end): a warm start."""
        n = self.knots
        xs = np.empty((n + 1, self.nq + self.nv))
        us = np.empty((n, self.nv))
        for j in range(n + 1):
            time = s + j * self.step
            k, xs[j] = self.interpolate(plan, min(time, plan.span))
            if time >= plan.span:
                xs[j] = plan.xs[-1]
            if j < n:
                us[j] = plan.us[k]
        return xs, us
