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

Armature J_a goes into Pinocchio's ``model.armature``, which ABA and CRBA add to D's diagonal. With
``joint_limits = "stop"`` the end stops' τ_stop(q, q̇) of :mod:`elbowsat.plants.end_stop` is
subtracted with τ_f (:meth:`PinocchioPlant.resistance`); without them the arithmetic is unchanged.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from elbowsat._signals import PeriodInterrupted
from elbowsat.kernels import compiling, resolve_kernel
from elbowsat.models.effective_inertia import smallest_effective_inertia
from elbowsat.plants.base import MAX_SUBSTEPS, STOP_CHECK_EVERY, Plant, friction_torque
from elbowsat.plants.end_stop import EndStops, check_end_stops

__all__ = ["PinocchioPlant", "friction_torque"]


class PinocchioPlant(Plant):
    """The true arm integrated by classical RK4 with Pinocchio's ABA (see :class:`~elbowsat.plants.base.Plant`).

    The control u is held over each period (zero-order hold) and (1) is integrated on ``substeps``
    sub-intervals (more when friction needs them, see the module's docstring). Configurations
    advance with ``pin.integrate`` (nq ≠ nv is handled).
    """

    engine = "pinocchio"

    def __init__(self, *args: Any, kernel: str | None = None, joint_limits: str = "free", **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        check_end_stops(joint_limits, 0.0, 1)  # the value; the period is checked where the scenario builds
        #: ``"free"`` (joints pass their URDF range) or ``"stop"`` (:mod:`elbowsat.plants.end_stop`).
        self.joint_limits = joint_limits
        if np.any(self.armature > 0):
            self._dynamics = self.model.copy()
            self._dynamics.armature = np.array(self.armature)
        else:
            self._dynamics = self.model
        self._dyn_data = self._dynamics.createData()
        self._friction = self.has_friction
        self._stops = (
            EndStops(self._dynamics, smallest_effective_inertia(self._dynamics)) if joint_limits == "stop" else None
        )
        self._resisting = self._friction or self._stops is not None
        self._slope = np.sqrt(self.viscous_friction + self.coulomb_friction / self.coulomb_width)
        n = self._n = self.model.nv
        self._vector_space = self.model.nq == n  # then q ⊕ dq is q + dq (revolute and prismatic joints)
        # RK4's work rows (see _rk4_vector): row i holds (q_i, v_i, a_i), so that x_i = (q_i, v_i) and
        # k_i = (v_i, a_i) are both contiguous windows of it
        stages = np.zeros((4, 3 * n))
        self._rows = stages
        self._x = tuple(row[: 2 * n] for row in stages)
        self._k = tuple(row[n:] for row in stages)
        self._qva = tuple((row[:n], row[n : 2 * n], row[2 * n :]) for row in stages)
        self._work = np.zeros(2 * n)
        #: The arithmetic between the ABA calls: ``"numba"`` (:mod:`elbowsat.plants.rk4_kernel`) or ``"numpy"``,
        #: chosen as the controller's kernel is (``kernel`` argument, else ``$ELBOWSAT_KERNEL``); the same results.
        self.kernel = resolve_kernel(kernel)
        self._compiled: Any = None
        if self.kernel == "numba":
            with compiling():
                from elbowsat.plants import rk4_kernel  # imports numba; compiles on a fresh install

            self._compiled = rk4_kernel
            self._writable = tuple(np.array(x) for x in (-self.torque_limit, self.torque_limit, self.input_scaling))
        if not self._vector_space:
            self._rk4_period = self._rk4
        else:
            self._rk4_period = self._rk4_compiled if self._compiled is not None else self._rk4_vector

    def resistance(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        """The joints' own torque against the motion at (q, q̇), N·m, (nv,): τ_f(q̇), plus τ_stop with end stops."""
        torque = self.friction(v) if self._friction else np.zeros(self._n)
        return torque if self._stops is None else torque + self._stops.torque(q, v)

    def describe(self) -> dict[str, object]:
        """The base description, with ``joint_limits``."""
        return {**super().describe(), "joint_limits": self.joint_limits}

    def friction_rate(self, q: NDArray[np.float64]) -> float:
        """λ_max((D(q) + diag(J_a))⁻¹ B) in 1/s, B = diag(b + f_c / v_s): friction's fastest rate."""
        data = self._dyn_data
        D = np.asarray(pin.crba(self._dynamics, data, q))
        D = np.triu(D) + np.triu(D, 1).T
        L = np.linalg.cholesky(D)
        M = np.linalg.solve(L, np.diag(self._slope))  # L⁻¹ B^½; its Gram matrix has D⁻¹B's eigenvalues
        return float(np.linalg.eigvalsh(M.T @ M)[-1])

    def substeps_needed(self, q: NDArray[np.float64], dt: float) -> float:
        """RK4 sub-steps that keep h λ_max((D + diag J_a)⁻¹ B) ≤ 1, at least ``substeps`` (inf on overflow)."""
        if not self._friction:
            return float(self.substeps)
        with np.errstate(over="ignore", invalid="ignore"):
            need = dt * self.friction_rate(q)
        return max(float(self.substeps), math.ceil(need) if math.isfinite(need) else math.inf)

    def seconds_per_substep(self, q: NDArray[np.float64], dt: float, substeps: int) -> float | None:
        """Wall time of one RK4 sub-step from rest at ``q``, in s (the median of eight)."""
        zero = np.zeros(self.model.nv)
        times = []
        for _ in range(8):
            tic = time.perf_counter()
            self._rk4_period(q, zero, zero, dt / substeps)
            times.append(time.perf_counter() - tic)
        return float(np.median(times))

    def substeps_for(self, q: NDArray[np.float64], dt: float) -> int:
        """RK4 sub-steps per period: ``substeps``, or more so that h λ_max((D + diag J_a)⁻¹ B) ≤ 1.

        Held to :data:`~elbowsat.plants.base.MAX_SUBSTEPS` (a run that needs more at q0 is refused by
        :meth:`check_cost` before it starts).
        """
        if not self._friction:
            return self.substeps
        return int(min(self.substeps_needed(q, dt), MAX_SUBSTEPS))

    def _advance(
        self, q: NDArray[np.float64], v: NDArray[np.float64], tau: NDArray[np.float64], dt: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        rk4 = self._rk4_period
        substeps = self.substeps_for(q, dt) if self._friction else self.substeps
        if substeps == 1:
            return rk4(q, v, tau, dt)
        h = dt / substeps
        stop = self.stop
        if stop is None or substeps <= STOP_CHECK_EVERY:
            for _ in range(substeps):
                q, v = rk4(q, v, tau, h)
            return q, v
        for i in range(substeps):  # a long period: a stop request does not wait for its end
            if i % STOP_CHECK_EVERY == 0 and stop():
                raise PeriodInterrupted
            q, v = rk4(q, v, tau, h)
        return q, v

    def _rk4(
        self, q: NDArray[np.float64], v: NDArray[np.float64], tau: NDArray[np.float64], h: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """One classical RK4 step of (q̇, v̇) = (v, ABA(q, v, τ − τ_f(v))) in the tangent space at q."""
        model, data = self._dynamics, self._dyn_data
        resisting = self._resisting

        def accel(dq: NDArray[np.float64], vel: NDArray[np.float64]) -> NDArray[np.float64]:
            config = pin.integrate(model, q, dq)
            torque = tau - self.resistance(config, vel) if resisting else tau
            return np.array(pin.aba(model, data, config, vel, torque))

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

    def _rk4_vector(
        self, q: NDArray[np.float64], v: NDArray[np.float64], tau: NDArray[np.float64], h: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`_rk4` when nq = nv (q ⊕ dq = q + dq): the same arithmetic, in place, on (q, v) stacked.

        With x = (q, v) and k_i = (v_i, a_i), the stages are x_{i+1} = x + c_i h k_i and the step
        x + (h/6)(k_1 + 2 k_2 + 2 k_3 + k_4): the operations of :meth:`_rk4`, element by element
        and in the same order, so the result is the same to the last bit, with half the array
        operations and no temporaries but the result.
        """
        model, data = self._dynamics, self._dyn_data
        x, k, qva, work = self._x, self._k, self._qva, self._work
        half = 0.5 * h
        n = self._n
        x0 = x[0]
        x0[:n] = q
        x0[n:] = v
        for i, c in enumerate((half, half, h, 0.0)):
            q_i, v_i, a_i = qva[i]
            torque = tau - self.resistance(q_i, v_i) if self._resisting else tau
            a_i[:] = pin.aba(model, data, q_i, v_i, torque)
            if c:  # the next stage: x + c k_i
                np.multiply(k[i], c, out=work)
                np.add(x0, work, out=x[i + 1])
        out = np.multiply(k[1], 2.0)
        np.add(k[0], out, out=out)
        np.multiply(k[2], 2.0, out=work)
        np.add(out, work, out=out)
        np.add(out, k[3], out=out)
        np.multiply(out, h / 6.0, out=out)
        np.add(x0, out, out=out)
        return out[:n], out[n:]

    def _actuators(
        self, u_cmd: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], bool]:
        """:meth:`Plant._actuators`, with the compiled kernel when there is one (the same results)."""
        kernel = self._compiled
        if kernel is None:
            return super()._actuators(u_cmd)
        n = self._n
        drawn = self.disturbance != 0
        w = self._draw(n) if drawn else np.empty(n)
        u, tau = np.empty(n), np.empty(n)
        lower, limit, scale = self._writable
        try:
            violated = kernel._actuate(u_cmd, lower, limit, scale, w, drawn, u, tau)
        except TypeError:  # not a writable contiguous float vector: numpy takes it as it is
            return self._actuate(u_cmd, w if drawn else None)
        return u, w, tau, bool(violated)

    def _rk4_compiled(
        self, q: NDArray[np.float64], v: NDArray[np.float64], tau: NDArray[np.float64], h: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`_rk4_vector` with its arithmetic in :mod:`elbowsat.plants.rk4_kernel` (the same to the last bit)."""
        kernel, rows = self._compiled, self._rows
        try:
            kernel._start(rows, q, v)
        except TypeError:  # not writable contiguous float vectors
            return self._rk4_vector(q, v, tau, h)
        model, data, qva = self._dynamics, self._dyn_data, self._qva
        resisting = self._resisting
        half = 0.5 * h
        for i, c in ((0, half), (1, half), (2, h)):
            q_i, v_i, _ = qva[i]
            torque = tau - self.resistance(q_i, v_i) if resisting else tau
            kernel._stage(rows, i, pin.aba(model, data, q_i, v_i, torque), c)
        q_i, v_i, _ = qva[3]
        torque = tau - self.resistance(q_i, v_i) if resisting else tau
        n = self._n
        out = np.empty(2 * n)
        kernel._finish(rows, pin.aba(model, data, q_i, v_i, torque), h / 6.0, out)
        return out[:n], out[n:]
