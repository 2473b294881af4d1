r"""The true robot of eq. (1) as the simulator sees it: a small base class shared by every engine.

.. math:: D(q)\,\ddot q + C(q, \dot q)\,\dot q + G(q) = \Psi u + w - \tau_f(\dot q), \qquad |u_i| \le \bar u_i
          \quad (1), (2)

The paper's plant is (1) with τ_f = 0 and the joint's rotor inertia (armature) in D. The
effects the paper leaves out — friction τ_f, armature, a sensor between the arm and the controller
and a delay between the controller and the actuators — are the plant's, and no controller knows
them (docs/theory.md, "The plant's unmodelled effects"). A subclass integrates the dynamics over
one control period (:meth:`Plant._advance`); everything else — the actuators' clipping to ±ū, the
input scaling Ψ and the disturbance draw — happens here, identically for every engine.
"""

from __future__ import annotations

import math
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from typing import Any, ClassVar, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from elbowsat._validation import as_vector, readonly
from elbowsat.exceptions import ElbowsatWarning, InvalidGainError, ResourceError
from elbowsat.models.actuators import Actuators, saturate
from elbowsat.models.inertial import with_payload
from elbowsat.models.robots import Robot
from elbowsat.plants.sensor import Sensor

__all__ = ["DEFAULT_COULOMB_WIDTH", "MAX_DELAY", "MAX_SUBSTEPS", "Plant", "PlantStep", "friction_torque"]

#: Velocity scale v_s of the smooth Coulomb model tanh(q̇ / v_s), in rad/s (or m/s).
DEFAULT_COULOMB_WIDTH = 0.02
#: Periods whose disturbance :meth:`Plant.drawing_ahead` draws at once.
DRAW_BLOCK = 1024
#: Most integration sub-steps in one control period: ``substeps``, and what friction's stiffness asks for
#: (a run that needs more at q0 is refused before it starts; later periods are held to it).
MAX_SUBSTEPS = 100_000
#: Longest delay line, in control periods (``plant.delay``).
MAX_DELAY = 100_000
#: Sub-steps of a whole run above which :meth:`Plant.check_cost` says what the run will cost.
COSTLY_SUBSTEPS = 1_000_000
#: Sub-steps between two looks at the stop request inside one period (a stop does not wait for the period).
STOP_CHECK_EVERY = 256


def friction_torque(
    v: NDArray[np.float64], viscous: NDArray[np.float64], coulomb: NDArray[np.float64], width: float
) -> NDArray[np.float64]:
    r"""τ_f = b q̇ + f_c tanh(q̇ / v_s), in N·m, shape (nv,) — the friction the joints resist with."""
    return viscous * v + coulomb * np.tanh(v / width)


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


class Plant(ABC):
    """The true arm: unknown inertias (and payload), Ψ, w, friction, armature, sensor and delay.

    The control u is held constant over each period (zero-order hold); the actuators clip it to
    ±ū and count the samples where the command exceeded the bound; then the engine integrates.

    Args:
        robot: The robot; its model holds the true rigid-body inertial parameters.
        torque_limit: Actuator bound ū in N·m, scalar or shape (nv,); default: the robot's
            (``robot.actuators``).
        input_scaling: Diagonal of the true Ψ, positive, scalar or shape (nv,).
        disturbance: Bound w̄: each w_i is uniform in [−w̄, w̄], redrawn every period, in N·m.
        payload: Point mass in kg at the robot's tip frame, unknown to the controller.
        rng: Generator of the disturbance draws (seed it from the scenario).
        substeps: Integration sub-intervals per control period (at least; an engine may add some).
        viscous_friction: b ≥ 0 per joint, in N·m·s/rad, scalar or shape (nv,).
        coulomb_friction: Dry friction level f_c ≥ 0 per joint, in N·m, scalar or shape (nv,).
        coulomb_width: v_s > 0 of the smooth Coulomb model, in rad/s (Pinocchio engine only).
        armature: Rotor inertia reflected at each joint, ≥ 0, in kg·m², scalar or shape (nv,).
        sensor: What the controller reads; default: the exact state.
        delay: Whole control periods between the measurement and the torque it produces, ≥ 0.

    Attributes:
        model: The true rigid-body model (payload included, armature not), for the oracle and θ.
        actuators: The true actuators, ū and Ψ (:class:`~elbowsat.models.actuators.Actuators`): the
            one owner of the clip, the at-bound test and the capacity ψ ū.

    Raises:
        ActuatorError: If ``torque_limit`` or ``input_scaling`` is invalid (one line).
    """

    #: The engine's name in a scenario (``[plant] engine``).
    engine: ClassVar[str] = ""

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
        viscous_friction: ArrayLike = 0.0,
        coulomb_friction: ArrayLike = 0.0,
        coulomb_width: float = DEFAULT_COULOMB_WIDTH,
        armature: ArrayLike = 0.0,
        sensor: Sensor | None = None,
        delay: int = 0,
    ) -> None:
        nv = robot.nv
        self.robot = robot
        bound = robot.actuators if torque_limit is None else Actuators.of(nv, torque_limit)
        self.actuators = bound.with_scaling(input_scaling)
        if not (np.isfinite(disturbance) and disturbance >= 0):
            raise InvalidGainError(f"disturbance must be a non-negative bound in N·m, got {disturbance}")
        if not (np.isfinite(payload) and payload >= 0):
            raise InvalidGainError(f"payload must be a non-negative mass in kg, got {payload}")
        if int(substeps) < 1 or int(substeps) > MAX_SUBSTEPS:
            raise InvalidGainError(f"substeps must be between 1 and {MAX_SUBSTEPS}, got {substeps}")
        self.viscous_friction = _non_negative(viscous_friction, nv, "viscous_friction", "N·m·s/rad")
        self.coulomb_friction = _non_negative(coulomb_friction, nv, "coulomb_friction", "N·m")
        self.armature = _non_negative(armature, nv, "armature", "kg·m²")
        if not (np.isfinite(coulomb_width) and coulomb_width > 0):
            raise InvalidGainError(f"coulomb_width must be a positive velocity in rad/s, got {coulomb_width}")
        if isinstance(delay, bool) or int(delay) != delay or delay < 0 or delay > MAX_DELAY:
            raise InvalidGainError(
                f"delay must be a whole number of control periods between 0 and {MAX_DELAY}, got {delay}"
            )
        self.coulomb_width = float(coulomb_width)
        self.delay = int(delay)
        self.disturbance = float(disturbance)
        self.payload = float(payload)
        self.substeps = int(substeps)
        self.rng = rng if rng is not None else np.random.default_rng(0)
        tip = robot.tip_frame or str(robot.model.frames[robot.model.nframes - 1].name)
        self.tip_frame = tip
        self.model = with_payload(robot.model, tip, self.payload) if self.payload else robot.model
        self.data = self.model.createData()
        self.sensor = sensor if sensor is not None else Sensor(robot.model)
        self._block: NDArray[np.float64] | None = None  # disturbances drawn ahead (drawing_ahead)
        self._block_next = 0
        self._block_state: Mapping[str, Any] | None = None
        #: Asked every :data:`STOP_CHECK_EVERY` sub-steps of a long period (the simulator sets it for its run);
        #: true raises :class:`~elbowsat._signals.PeriodInterrupted` and the period is dropped.
        self.stop: Callable[[], bool] | None = None

    @property
    def torque_limit(self) -> NDArray[np.float64]:
        """The bound ū, in N·m, shape (nv,), read-only (``actuators.limit``)."""
        return self.actuators.limit

    @property
    def input_scaling(self) -> NDArray[np.float64]:
        """The diagonal of the true Ψ, shape (nv,), read-only (``actuators.scaling``)."""
        return self.actuators.scaling

    def substeps_needed(self, q: NDArray[np.float64], dt: float) -> float:
        """Integration sub-steps the period from ``q`` needs, before :data:`MAX_SUBSTEPS` holds it (may be inf)."""
        return float(self.substeps)

    def seconds_per_substep(self, q: NDArray[np.float64], dt: float, substeps: int) -> float | None:
        """Wall time of one integration sub-step from ``q``, in s, measured on a few; None if not measured."""
        return None

    def check_cost(self, q: NDArray[np.float64], dt: float, samples: int = 1) -> int:
        """Refuse, before a run, a period from ``q`` that needs more than :data:`MAX_SUBSTEPS` sub-steps.

        A run of ``samples`` periods that integrates more than :data:`COSTLY_SUBSTEPS` sub-steps in all
        is announced with a warning that says their number and the time they should take.

        Returns:
            The sub-steps of that period.

        Raises:
            ResourceError: Naming ``coulomb_width`` and the width that would fit.
        """
        need = self.substeps_needed(q, dt)
        if need <= MAX_SUBSTEPS:
            substeps = max(int(need), 1)
            total = substeps * samples
            if substeps > self.substeps and total > COSTLY_SUBSTEPS:
                per = self.seconds_per_substep(q, dt, substeps)
                when = f", about {per * total:.3g} s of wall time" if per is not None else ""
                warnings.warn(
                    f"friction makes the plant stiff: coulomb_width = {self.coulomb_width:g} rad/s needs {substeps}"
                    f" RK4 sub-steps per control period, {total:.3g} for the run{when} (the sub-steps grow as"
                    " 1/coulomb_width)",
                    ElbowsatWarning,
                    stacklevel=3,
                )
            return substeps
        width = self.coulomb_width * need / MAX_SUBSTEPS if math.isfinite(need) else math.inf
        hint = (
            f"plant.coulomb_width = {width:.2g} rad/s or more"
            if math.isfinite(width)
            else "a wider plant.coulomb_width"
        )
        raise ResourceError(
            f"friction makes the plant stiff: coulomb_width = {self.coulomb_width:g} rad/s needs"
            f" {need:.3g} RK4 sub-steps per control period at q0, above the limit of {MAX_SUBSTEPS}: set {hint},"
            " or lower plant.coulomb_friction"
        )

    @property
    def has_friction(self) -> bool:
        """Whether any joint has viscous or Coulomb friction."""
        return bool(np.any(self.viscous_friction > 0) or np.any(self.coulomb_friction > 0))

    def friction(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        """τ_f(q̇) = b q̇ + f_c tanh(q̇ / v_s) of this plant's joints, in N·m, shape (nv,).

        The smooth model the Pinocchio engine integrates (MuJoCo's ``frictionloss`` is close to it);
        what the joints resist with at velocity ``v`` (rad/s, shape (nv,)).
        """
        return friction_torque(v, self.viscous_friction, self.coulomb_friction, self.coulomb_width)

    def step(self, q: NDArray[np.float64], v: NDArray[np.float64], u_cmd: NDArray[np.float64], dt: float) -> PlantStep:
        """Apply ``u_cmd`` for ``dt`` seconds from (q, v) and return the new state.

        Args:
            q: Configuration, shape (nq,).
            v: Velocity in rad/s, shape (nv,).
            u_cmd: Torque that reaches the actuators in N·m, shape (nv,).
            dt: Control period in s.
        """
        u, w, tau, violated = self._actuators(u_cmd)
        q, v = self._advance(q, v, tau, dt)
        return PlantStep(q, v, u, w, violated)

    def _actuators(
        self, u_cmd: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], bool]:
        """The actuators' part of a period: u = u_cmd clipped to ±ū, w, τ = Ψ u + w, and whether |u_cmd_i| > ū_i.

        Returns:
            u (N·m), the disturbance w drawn for the period (N·m), τ (N·m), each of shape (nv,), and
            whether the command exceeded ū on some joint.
        """
        return self._actuate(u_cmd, self._draw(self.robot.nv) if self.disturbance else None)

    def _actuate(
        self, u_cmd: NDArray[np.float64], w: NDArray[np.float64] | None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], bool]:
        """:meth:`_actuators` given the period's disturbance (None: no disturbance, w = 0 u)."""
        limit = self.torque_limit
        u = saturate(u_cmd, limit)  # the actuators' clip, (2)
        # |u_cmd_i| > ū_i only where the clipping changed u_cmd: the bytes compare first (cheap), the
        # definition where they differ (NaN, another dtype or a clipped joint)
        violated = u.tobytes() != np.asarray(u_cmd).tobytes() and bool((np.abs(u_cmd) > limit).any())
        if w is None:
            w = 0.0 * u
        return u, w, self.input_scaling * u + w, violated

    def _draw(self, n: int) -> NDArray[np.float64]:
        """The disturbance of this period, uniform in [−w̄, w̄]^n: one draw, or the next row drawn ahead."""
        block = self._block
        if block is None:
            return self.rng.uniform(-self.disturbance, self.disturbance, size=n)
        i = self._block_next
        if i == block.shape[0]:
            self._block_state = self.rng.bit_generator.state
            block = self._block = self.rng.uniform(-self.disturbance, self.disturbance, size=(DRAW_BLOCK, n))
            i = 0
        self._block_next = i + 1
        return block[i]

    @contextmanager
    def drawing_ahead(self) -> Iterator[None]:
        """Inside the block, the disturbance of :data:`DRAW_BLOCK` periods is drawn at once (the simulator's loop).

        The values and their order are those of one draw per period: numpy's generator fills a
        block with the values it would give one draw after another. At exit the generator is put
        back where one draw per period would have left it, so later draws are unchanged too. Nothing
        changes without a disturbance, or when the sensor draws from the same generator.
        """
        if not self.disturbance or self.sensor.rng is self.rng or self._block is not None:
            yield
            return
        self._block, self._block_next, self._block_state = np.empty((0, self.robot.nv)), 0, None
        try:
            yield
        finally:
            if self._block_state is not None:  # back to the start of the last block, then its rows used
                self.rng.bit_generator.state = self._block_state
                if self._block_next:
                    self.rng.uniform(-self.disturbance, self.disturbance, size=(self._block_next, self.robot.nv))
            self._block, self._block_state = None, None

    @abstractmethod
    def _advance(
        self, q: NDArray[np.float64], v: NDArray[np.float64], tau: NDArray[np.float64], dt: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Integrate (1) over ``dt`` seconds with the joint torque ``tau`` (N·m, shape (nv,)) held."""

    def describe(self) -> dict[str, object]:
        """The plant's engine and unmodelled effects, as plain values (for a run's metadata)."""
        return {
            "engine": self.engine,
            "viscous_friction": self.viscous_friction.tolist(),
            "coulomb_friction": self.coulomb_friction.tolist(),
            "armature": self.armature.tolist(),
            "delay": self.delay,
            "sensor": self.sensor.describe(),
        }


def _non_negative(value: ArrayLike, n: int, name: str, unit: str) -> NDArray[np.float64]:
    vector = as_vector(value, n, name)
    if not np.all(np.isfinite(vector)) or np.any(vector < 0):
        raise InvalidGainError(f"{name} must be ≥ 0 in {unit} on every joint, got {vector.tolist()}")
    return readonly(vector)
