r"""Feasibility said before the run: what the true plant needs against what its actuators can give.

The actuators deliver at most Ψ ū on each joint (Ψ the true input scaling of (1), ū the bound of
(2)), and the disturbance may take w̄ of it. With the true model of the plant (payload included),

.. math::
    \tau^{\mathrm{start}}_i = |G_i(q_0)| + \bar w, \qquad
    \tau^{\mathrm{hold}}_i = |G_i(q_f)| + \bar w, \qquad
    \tau^{\mathrm{path}}_i = \max_{t} |(D(q_d) + J_a)\ddot q_d + C(q_d, \dot q_d)\dot q_d + G(q_d)
        + b\,\dot q_d + f_c \tanh(\dot q_d / v_s)|_i + \bar w

with the plant's armature J_a and friction b, f_c (zero unless the scenario's ``[plant]`` table
gives them; the smooth Coulomb term is the Pinocchio engine's, and MuJoCo's ``frictionloss`` is
close to it), and the margins are ψ_i ū_i − τ_i in N·m. Coulomb friction is zero at rest in the
smooth model, so it does not help the hold. A negative start margin means that the arm cannot hold
its start pose: it falls from the first sample whatever the controller does, and no controller can
settle it there. A negative hold margin means that no controller can hold
q_f: the run cannot settle. A negative path margin means that the desired motion asks for more than
the bounds allow somewhere along the way, so the bounds will bind (the case the paper's design is
for). Both are computed from the plant the scenario builds, which the controllers do not know.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from elbowsat.trajectories.base import Trajectory

__all__ = ["Feasibility", "assess"]

#: Most samples of the desired path (a path longer than this many periods is sampled more coarsely).
_MAX_SAMPLES = 100_000


def _times(ratio: float) -> str:
    """A demand-to-capacity ratio for a message: two decimals, or three digits from 10⁶ on (never 300 digits)."""
    return f"{ratio:.2f}" if ratio < 1e6 else f"{ratio:.3g}"


class Feasibility(NamedTuple):
    """Torque demands of a scenario against its actuators, per joint, in N·m.

    Attributes:
        capacity: ψ_i ū_i, what the actuators deliver at their bound, shape (nv,).
        hold: |G_i(q_f)| + w̄, what holding the final configuration needs, shape (nv,).
        path: max over the desired path of |RNEA_i(q_d, q̇_d, q̈_d) + J_a q̈_d + τ_f(q̇_d)| + w̄,
            shape (nv,).
        start: |G_i(q_0)| + w̄, what holding the start pose at rest needs, shape (nv,); None if not
            assessed (then taken as feasible).
    """

    capacity: NDArray[np.float64]
    hold: NDArray[np.float64]
    path: NDArray[np.float64]
    start: NDArray[np.float64] | None = None

    @property
    def start_margin(self) -> NDArray[np.float64]:
        """Capacity − start in N·m; negative where the start pose cannot be held."""
        return self.capacity - (self.start if self.start is not None else np.zeros_like(self.capacity))

    @property
    def start_feasible(self) -> bool:
        """Whether every joint can hold the start pose at rest."""
        return bool(np.all(self.start_margin >= 0))

    @property
    def hold_margin(self) -> NDArray[np.float64]:
        """Capacity − hold in N·m; negative where q_f cannot be held."""
        return self.capacity - self.hold

    @property
    def path_margin(self) -> NDArray[np.float64]:
        """Capacity − path in N·m; negative where the desired motion needs more than the bounds give."""
        return self.capacity - self.path

    @property
    def hold_feasible(self) -> bool:
        """Whether every joint can hold q_f."""
        return bool(np.all(self.hold_margin >= 0))

    @property
    def path_feasible(self) -> bool:
        """Whether the desired path stays within the bounds on every joint."""
        return bool(np.all(self.path_margin >= 0))

    def warnings(self, joint_names: Sequence[str]) -> list[str]:
        """One line per infeasibility: the start, the hold (they keep a run from settling), then the path."""
        out = []
        if not self.start_feasible and self.start is not None:
            ratio = self.start / self.capacity
            i = int(np.argmax(ratio))
            over = [joint_names[k] for k in np.flatnonzero(ratio > 1).tolist()]
            out.append(
                f"the arm cannot hold its start pose q0: it needs {self.start[i]:.3g} N·m on joint {joint_names[i]!r},"
                f" {_times(ratio[i])} × its ψ·ū = {self.capacity[i]:.3g} N·m (gravity, payload and w̄): it falls from"
                f" the first sample and no controller can settle it there (joints over: {', '.join(over)})"
            )
        for label, demand, feasible in (
            ("hold", self.hold, self.hold_feasible),
            ("path", self.path, self.path_feasible),
        ):
            if feasible:
                continue
            ratio = demand / self.capacity
            i = int(np.argmax(ratio))
            times = _times(ratio[i])
            over = [joint_names[k] for k in np.flatnonzero(ratio > 1).tolist()]
            if label == "hold":
                out.append(
                    f"holding q_f needs {demand[i]:.3g} N·m on joint {joint_names[i]!r}, {times} × its"
                    f" ψ·ū = {self.capacity[i]:.3g} N·m (gravity, payload and w̄): no controller can settle"
                    f" (joints over: {', '.join(over)})"
                )
            else:
                out.append(
                    f"the desired path needs up to {demand[i]:.3g} N·m on joint {joint_names[i]!r},"
                    f" {times} × its ψ·ū = {self.capacity[i]:.3g} N·m: the bounds will bind"
                    f" (joints over: {', '.join(over)})"
                )
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain values for ``metrics.json: feasibility`` (margins per joint in N·m)."""
        return {
            "capacity": self.capacity.tolist(),
            "hold_torque": self.hold.tolist(),
            "path_peak_torque": self.path.tolist(),
            "start_torque": None if self.start is None else self.start.tolist(),
            "start_margin": self.start_margin.tolist(),
            "start_feasible": self.start_feasible,
            "hold_margin": self.hold_margin.tolist(),
            "path_margin": self.path_margin.tolist(),
            "hold_feasible": self.hold_feasible,
            "path_feasible": self.path_feasible,
        }


def assess(
    model: pin.Model,
    capacity: NDArray[np.float64],
    disturbance: float,
    trajectory: Trajectory,
    horizon: float,
    dt: float,
    *,
    armature: ArrayLike = 0.0,
    friction: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None,
) -> Feasibility:
    """The demands of ``trajectory`` on the true ``model`` against ``capacity``.

    Args:
        model: The true model of the plant (payload included).
        capacity: ψ_i ū_i in N·m, shape (nv,).
        disturbance: Bound w̄ of the disturbance in N·m.
        trajectory: The desired motion; q_f is its value at ``horizon``.
        horizon: The run's duration in s; the path is sampled up to it, or up to t_d for a
            rest-to-rest move.
        dt: Sampling step of the path in s (the control period; coarser past 100 000 samples).
        armature: Rotor inertia J_a reflected at each joint in kg·m², scalar or shape (nv,).
        friction: τ_f(q̇) in N·m, shape (nv,), the friction the joints resist with
            (:meth:`elbowsat.plants.Plant.friction`); None for none.
    """
    inertia = np.broadcast_to(np.asarray(armature, dtype=float), (model.nv,))
    data = model.createData()
    peak = np.zeros(model.nv)
    moving = min(horizon, float(getattr(trajectory, "td", horizon)))  # a rest-to-rest move holds q_f after t_d
    steps = max(min(round(moving / dt), _MAX_SAMPLES), 1)
    for t in np.linspace(0.0, moving, steps + 1):
        ref = trajectory(float(t))
        tau = pin.rnea(model, data, ref.q, ref.v, ref.a) + inertia * ref.a
        if friction is not None:
            tau = tau + friction(ref.v)
        peak = np.maximum(peak, np.abs(tau))
    final = trajectory(horizon).q
    hold = np.abs(np.asarray(pin.computeGeneralizedGravity(model, data, final)))
    start = np.abs(np.asarray(pin.computeGeneralizedGravity(model, data, trajectory(0.0).q)))
    capacity = np.asarray(capacity, dtype=float)
    return Feasibility(capacity, hold + disturbance, peak + disturbance, start + disturbance)


def path_demand(model: pin.Model, limit: ArrayLike, trajectory: Trajectory, horizon: float, dt: float) -> float:
    r"""The desired motion's peak torque demand over the bound, on a nominal model: what a controller may know.

    .. math:: d = \max_i \max_t |\tau_i(q_d, \dot q_d, \ddot q_d)| / \bar u_i

    on ``model`` (the URDF's parameters, no payload) with Ψ = I and no disturbance: d ≤ 1 where
    the bounds allow the motion as the controller sees it. The sampling-aware rule sets Λ by it
    (:func:`elbowsat.controllers.sampling.motion_lambda`).

    Args:
        model: The controller's nominal model.
        limit: ū in N·m, shape (nv,).
        trajectory: The desired motion.
        horizon: The run's duration in s.
        dt: Sampling step of the path in s.
    """
    bound = np.broadcast_to(np.asarray(limit, dtype=float), (model.nv,))
    found = assess(model, bound, 0.0, trajectory, horizon, dt)
    return float(np.max(found.path / bound))
