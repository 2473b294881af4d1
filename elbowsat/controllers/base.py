"""The interface shared by every controller, and the snapshot they expose for logging."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from elbowsat._validation import format_choices, readonly
from elbowsat.exceptions import ActuatorError, InvalidGainError, NonFiniteError, RobotError, ScenarioError, ShapeError
from elbowsat.models.actuators import Actuators
from elbowsat.models.robots import Robot

if TYPE_CHECKING:
    from elbowsat.controllers.tunable import Tunable
    from elbowsat.plants.base import Plant
    from elbowsat.trajectories.base import Trajectory

__all__ = ["Controller", "ControllerState"]


class ControllerState(NamedTuple):
    """Read-only snapshot of a controller after its last :meth:`Controller.update`.

    Attributes:
        u: Torque applied, bounded by (15), in N·m, shape (nv,).
        v: Required control before saturation, in N·m, shape (nv,).
        delta: Deficit δ = u − v of (17), in N·m, shape (nv,).
        eta: Auxiliary state η of (16), in rad/s, shape (nv,); zeros without a model reference.
        theta_hat: Parameter estimate θ̂, shape (ℓ,); empty for non-adaptive controllers.
        zeta_hat: Robust-term estimate ζ̂ of (28); 0 where absent.
        Phi: Φ of (24); 0 where absent.
    """

    u: NDArray[np.float64]
    v: NDArray[np.float64]
    delta: NDArray[np.float64]
    eta: NDArray[np.float64]
    theta_hat: NDArray[np.float64]
    zeta_hat: float
    Phi: float


class Controller(ABC):
    """Base class of the controllers: a sampled-data law with period ``dt``.

    Every controller returns a torque bounded by the saturation (15) and advances its own state by
    one period on each :meth:`update`.

    Args:
        model: A :class:`~elbowsat.models.robots.Robot` or a ``pinocchio.Model``.
        dt: Control period in s.
        torque_limit: Bound ū in N·m, scalar or shape (nv,), or the
            :class:`~elbowsat.models.actuators.Actuators` that own it (a scenario passes its robot's,
            which is not validated again). Default: the robot's, or the model's ``effortLimit``.

    Attributes:
        actuators: The record of ū that the controller clips to (:meth:`_saturated`, (15)); a
            controller reads no Ψ from it (references and the MPC keep their own).

    Raises:
        ActuatorError: If ``torque_limit`` (or the model's ``effortLimit``) is not nv positive finite numbers.
    """

    #: Name under which scenarios and the CLI select the controller.
    name: str = ""

    def __init__(
        self, model: Robot | pin.Model, *, dt: float = 0.001, torque_limit: ArrayLike | Actuators | None = None
    ) -> None:
        robot = model if isinstance(model, Robot) else None
        self.model: pin.Model = robot.model if robot is not None else model
        if not isinstance(self.model, pin.Model):
            raise RobotError(f"model must be an elbowsat Robot or a pinocchio.Model, got {type(model).__name__}")
        if not (np.isfinite(dt) and dt > 0):
            raise InvalidGainError(f"dt must be a positive number of seconds, got {dt}")
        self.dt = float(dt)
        if isinstance(torque_limit, Actuators):
            self.actuators = torque_limit
        elif torque_limit is None and robot is not None:
            self.actuators = robot.actuators
        else:
            given = np.array(self.model.effortLimit) if torque_limit is None else torque_limit
            try:
                self.actuators = Actuators.of(self.model.nv, given)
            except ActuatorError as exc:
                raise ActuatorError(f"{exc}; pass torque_limit= or load the robot with effort limits") from None
        if self.actuators.nv != self.model.nv:
            raise ActuatorError(f"torque_limit has {self.actuators.nv} entries for a model with nv = {self.model.nv}")
        self._same_space = self.model.nq == self.model.nv
        self._last = self._zero_state()

    @property
    def torque_limit(self) -> NDArray[np.float64]:
        """The bound ū, in N·m, shape (nv,), read-only (``actuators.limit``)."""
        return self.actuators.limit

    #: Keys accepted in a scenario's ``[controller]`` table.
    options: tuple[str, ...] = ()

    #: Keys of the ``[controller]`` table passed to the constructor as they are (not gains).
    constructor_options: tuple[str, ...] = ()

    #: Whether the controller is a reference that knows the true plant (left out of "best" claims).
    is_reference: bool = False

    #: Whether the controller reads the future of q_d (a predictive controller), not only its present.
    needs_future: bool = False

    #: The gains ``elbowsat benchmark`` may tune, declared in the controller's own module
    #: (:class:`~elbowsat.controllers.tunable.Tunable`); none for a reference.
    tunables: tuple[Tunable, ...] = ()

    @classmethod
    def from_options(
        cls,
        robot: Robot,
        *,
        dt: float,
        torque_limit: ArrayLike | Actuators | None,
        options: Mapping[str, Any],
        plant: Plant | None = None,
    ) -> Controller:
        """Build the controller from a scenario's ``[controller]`` table.

        Args:
            robot: The robot, with the URDF's inertial parameters (the controller's prior).
            dt: Control period in s.
            torque_limit: Bound ū in N·m, or the robot's :class:`~elbowsat.models.actuators.Actuators`.
            options: The ``[controller]`` table.
            plant: The true plant; only a reference controller (the oracle) may read it.

        Raises:
            ScenarioError: If a key is not one of :attr:`options`.
        """
        cls._check_options(options)
        return cls(robot, dt=dt, torque_limit=torque_limit, **cls._settings(robot, dict(options), plant))

    @classmethod
    def _settings(cls, robot: Robot, options: dict[str, Any], plant: Plant | None) -> dict[str, Any]:
        """Keyword arguments of the constructor for the (checked) ``[controller]`` table.

        The default builds :class:`AdaptiveSaturatedGains` from the keys that are gains (with the
        defaults of :meth:`AdaptiveSaturatedGains.for_model`) and passes the
        :attr:`constructor_options` through.
        """
        from elbowsat.controllers.gains import AdaptiveSaturatedGains

        passed = {key: options.pop(key) for key in cls.constructor_options if key in options}
        return {"gains": AdaptiveSaturatedGains(**options), **passed}  # the controller completes them

    @classmethod
    def _check_options(cls, options: Mapping[str, Any]) -> None:
        unknown = [key for key in options if key not in cls.options]
        if unknown:
            valid = format_choices(cls.options) if cls.options else "none"
            raise ScenarioError(
                f"unknown key controller.{unknown[0]!r} for controller {cls.name!r}: valid keys are {valid}"
            )

    def describe(self) -> dict[str, Any]:
        """Settings recorded in the run's metadata."""
        return {}

    def prepare(self, trajectory: Trajectory, duration: float) -> None:
        """Receive the desired motion and the run's length before a run (``simulate`` calls it).

        The default ignores them; a predictive controller reads the trajectory's future.

        Args:
            trajectory: The desired motion.
            duration: Simulated time in s.
        """
        return None

    def warm_up(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_d: NDArray[np.float64],
        v_d: NDArray[np.float64],
        a_d: NDArray[np.float64],
    ) -> None:
        """Compile what the first :meth:`update` would compile, before the run's clock starts.

        ``simulate`` calls it before :meth:`reset`, and reports its time as ``compile_time_s``,
        apart from ``wall_time_s``. The default does nothing; a controller that calls it must leave
        its initial state as :meth:`reset` makes it. The arguments are those of :meth:`update`.
        """
        return None

    @classmethod
    def missing_extra(cls) -> str | None:
        """Why the controller cannot run here (an optional extra missing, in one line), or None."""
        return None

    def statistics(self) -> dict[str, Any]:
        """Counters of the last run (solves, failed solves, compute), recorded in ``metrics.json``; default none."""
        return {}

    @property
    def nv(self) -> int:
        """Number of actuated joints."""
        return int(self.model.nv)

    def tracking_error(self, q: NDArray[np.float64], q_d: NDArray[np.float64]) -> NDArray[np.float64]:
        """Tracking error p = q ⊖ q_d of eq. (4), shape (nv,); ``pin.difference`` when nq ≠ nv."""
        if self._same_space:
            return q - q_d
        return np.asarray(pin.difference(self.model, q_d, q))

    def _inputs(
        self,
        q: ArrayLike,
        v: ArrayLike,
        q_d: ArrayLike,
        v_d: ArrayLike,
        a_d: ArrayLike,
    ) -> tuple[NDArray[np.float64], ...]:
        """The state and reference as float arrays of the right shapes (fast when they already are).

        Raises:
            ShapeError: If one has the wrong length, naming it.
        """
        nq, nv = self.model.nq, self.model.nv
        out = []
        for name, value, size in (("q", q, nq), ("v", v, nv), ("q_d", q_d, nq), ("v_d", v_d, nv), ("a_d", a_d, nv)):
            if type(value) is not np.ndarray or value.shape != (size,) or value.dtype != np.float64:
                value = np.asarray(value, dtype=float)
                if value.shape != (size,):
                    raise ShapeError(f"{name} must have length {size}, got shape {value.shape}")
            out.append(value)
        return tuple(out)

    def _raise_non_finite(self, *inputs: NDArray[np.float64]) -> None:
        """Raise :class:`NonFiniteError` naming the non-finite input, or the controller's own state."""
        for name, value in zip(("q", "v", "q_d", "v_d", "a_d"), inputs, strict=False):
            if not np.isfinite(value).all():
                raise NonFiniteError(f"non-finite {name} {np.asarray(value).tolist()}: no torque is computed")
        raise NonFiniteError(
            "the controller's next state would not be finite (the control law diverged, or the inputs are too large"
            " for it): nothing is advanced"
        )

    @abstractmethod
    def update(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_d: NDArray[np.float64],
        v_d: NDArray[np.float64],
        a_d: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Compute the torque for this sample and advance the state by ``dt``.

        Args:
            q: Measured configuration, shape (nq,).
            v: Measured velocity q̇ in rad/s, shape (nv,).
            q_d: Desired configuration, shape (nq,).
            v_d: Desired velocity in rad/s, shape (nv,).
            a_d: Desired acceleration in rad/s², shape (nv,).

        Returns:
            Torque u in N·m with |u_i| ≤ ū_i, shape (nv,).

        Raises:
            NonFiniteError: If an input is not finite; no torque is returned.
        """

    def reset(self) -> None:
        """Restore the initial state; a law without state only clears its snapshot."""
        self._last = self._zero_state()

    def _saturated(
        self,
        v_req: NDArray[np.float64],
        inputs: tuple[NDArray[np.float64], ...],
        theta_hat: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """U = sat(v) of (15) for a law without model reference; records the snapshot, returns a copy of u.

        Raises:
            NonFiniteError: If v is not finite (a non-finite input reaches it); nothing is recorded.
        """
        if not np.isfinite(v_req).all():
            self._raise_non_finite(*inputs)
        u = self.actuators.clip(v_req)  # (15)
        self._last = self._passive_state(u, v_req, theta_hat)
        return u.copy()  # the snapshot keeps its own

    def _zero_state(self, n_params: int = 0) -> ControllerState:
        zero = np.zeros(self.nv)
        return ControllerState(zero, zero, zero, zero, np.zeros(n_params), 0.0, 0.0)

    def _passive_state(
        self, u: NDArray[np.float64], v_req: NDArray[np.float64], theta_hat: NDArray[np.float64] | None = None
    ) -> ControllerState:
        """Snapshot of a controller without model reference (η = 0, ζ̂ = Φ = 0)."""
        theta = theta_hat if theta_hat is not None else self._last.theta_hat
        return ControllerState(u, v_req, u - v_req, self._last.eta, theta, 0.0, 0.0)

    @property
    def state_view(self) -> ControllerState:
        """Snapshot of the last :meth:`update` without copies (what the simulator logs each sample).

        Its arrays are the controller's own: read them before the next :meth:`update` and never
        write to them. :attr:`state` gives read-only copies.
        """
        return self._last

    @property
    def state(self) -> ControllerState:
        """Snapshot of the last :meth:`update`, as read-only copies (see :class:`ControllerState`)."""
        s = self._last
        return ControllerState(
            u=readonly(s.u.copy()),
            v=readonly(s.v.copy()),
            delta=readonly(s.delta.copy()),
            eta=readonly(s.eta.copy()),
            theta_hat=readonly(s.theta_hat.copy()),
            zeta_hat=s.zeta_hat,
            Phi=s.Phi,
        )
