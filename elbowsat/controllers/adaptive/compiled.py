r"""``proposed``'s update() through the compiled kernel (:mod:`~elbowsat.controllers.adaptive.kernel`, numba).

:class:`CompiledSample` runs :meth:`AdaptiveSaturatedController.update
<elbowsat.controllers.adaptive.law.AdaptiveSaturatedController.update>` with the same equations in
the same order as its numpy path, in two compiled calls around the Pinocchio calls:

1. :func:`~elbowsat.controllers.adaptive.kernel.sliding_errors`: p of (4), r of (5), ω and ω̇ of
   (7), and the polarization arguments (q̇ ± ω)/2 of :class:`~elbowsat.models.regressor.SlotineLiRegressor`;
2. Pinocchio: the two regressor calls of (8), and only when (16) is needed, D0⁻¹ and C0;
3. :func:`~elbowsat.controllers.adaptive.kernel.sample`: Y of (8) from the two calls, v of (26),
   the shortcut of :func:`~elbowsat.controllers.adaptive.loop.solve_loop`, or the maps of (16), ζ̄,
   the loop's fixed point, the implicit step of (16) and (27) and the step of (28). It writes the
   next state into a fresh vector (:class:`OutLayout`) and reports whether it is finite; nothing is
   committed otherwise.

The law's :class:`~elbowsat.controllers.adaptive.constants.LawConstants` reach the kernel as one
float vector (:func:`pack`, undone by :func:`~elbowsat.controllers.adaptive.kernel.unpack`): a
NamedTuple argument would cost numba several µs per call. Whether the reference is back at rest is
decided by :func:`~elbowsat.controllers.adaptive.loop.back_at_rest` in Python for both paths.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from elbowsat.controllers.adaptive import kernel
from elbowsat.controllers.adaptive.constants import LawConstants
from elbowsat.controllers.adaptive.loop import back_at_rest
from elbowsat.controllers.adaptive.model_reference import ModelReference
from elbowsat.controllers.base import ControllerState
from elbowsat.models.regressor import Regressor, SlotineLiRegressor

__all__ = ["AdaptiveState", "CompiledSample", "OutLayout", "pack"]


class OutLayout(NamedTuple):
    """Where :func:`~elbowsat.controllers.adaptive.kernel.sample` writes in its output vector, as offsets.

    u returned (at 0), then the vectors u, v, δ, η⁺, η̇, η̈ (nv each) and θ̂⁺ (ℓ), then the scalars
    Φ, the projected ζ̂, ζ̂⁺, [δ = 0], ‖η⁺‖ and ‖η̇‖ (:data:`~elbowsat.controllers.adaptive.kernel.SCALARS`).
    """

    u: int
    v: int
    delta: int
    eta: int
    eta_dot: int
    eta_ddot: int
    theta: int
    scalars: int
    size: int

    def scalar(self, name: str) -> int:
        """The offset of one of :data:`~elbowsat.controllers.adaptive.kernel.SCALARS`."""
        return self.scalars + kernel.SCALARS.index(name)


def pack(constants: LawConstants, columns: NDArray[np.int64]) -> NDArray[np.float64]:
    """The fields of ``constants`` in their order, then the columns of Y (8) in the regressor calls, as one vector.

    Args:
        constants: The law's constants.
        columns: Indices of the columns of the regressor calls that form Y, shape (ℓ,).
    """
    parts = [np.atleast_1d(np.asarray(value, dtype=float)).ravel() for value in (*constants, columns)]
    return np.ascontiguousarray(np.concatenate(parts))


class AdaptiveState(Protocol):
    """What :class:`CompiledSample` reads of its controller, and the state it writes back (all public)."""

    model: pin.Model
    regressor: Regressor
    model_reference: ModelReference
    constants: LawConstants
    eta: NDArray[np.float64]
    eta_dot: NDArray[np.float64]
    eta_ddot: NDArray[np.float64]
    theta_hat: NDArray[np.float64]
    zeta_hat: float
    reference_at_rest: bool

    def tracking_error(self, q: NDArray[np.float64], q_d: NDArray[np.float64]) -> NDArray[np.float64]:
        """Tracking error p = q ⊖ q_d of (4)."""
        ...


class CompiledSample:
    """:meth:`AdaptiveSaturatedController.update` through the compiled kernel, for one controller.

    It reads the controller's state (``eta``, ``theta_hat``, ``zeta_hat``, ``reference_at_rest``)
    at each call and writes the next one back only when it is finite, exactly as the numpy path
    does, so ``reset`` and code that sets ``controller.eta`` keep working. The snapshot of a sample
    is built only when read (:attr:`pending`, :meth:`snapshot`).

    Args:
        controller: The controller; its constants, regressor and nominal model are read once here.
        inputs: The controller's check of (q, q̇, q_d, q̇_d, q̈_d): float arrays of the right lengths,
            or :class:`~elbowsat.exceptions.ShapeError`.
        non_finite: The controller's report of a non-finite input or state, which raises
            :class:`~elbowsat.exceptions.NonFiniteError`.
    """

    def __init__(
        self,
        controller: AdaptiveState,
        *,
        inputs: Callable[..., tuple[NDArray[np.float64], ...]],
        non_finite: Callable[..., Any],
    ) -> None:
        c = self.controller = controller
        self._inputs, self._non_finite = inputs, non_finite
        regressor, n, ell = c.regressor, c.model.nv, c.regressor.count
        self._n = n
        self._same_space = c.model.nq == c.model.nv
        self._zero = np.zeros(n)
        columns = np.arange(ell)
        # Pinocchio returns a 1-D regressor row for one joint: that model goes through the regressor's own call
        self._polarized = isinstance(regressor, SlotineLiRegressor) and n > 1
        if isinstance(regressor, SlotineLiRegressor) and self._polarized:
            model, no_gravity = regressor.model, regressor.model_no_gravity
            self._models = (model, model.createData(), no_gravity, no_gravity.createData())
            if regressor.basis is not None:
                columns = np.asarray(regressor.basis.columns)
        self._flags = kernel.POLARIZED if self._polarized else 0
        self._consts = pack(c.constants, columns)
        self._Lambda = np.ascontiguousarray(c.constants.Lambda, dtype=float)
        self._work = np.zeros((5, n))
        self._omega, self._omega_dot, self._half_sum, self._half_diff = (
            self._work[row] for row in (kernel.OMEGA, kernel.OMEGA_DOT, kernel.HALF_SUM, kernel.HALF_DIFF)
        )
        self._nominal = c.model_reference.nominal
        self._nominal_data = self._nominal.createData()
        #: Where the kernel writes in its output vector.
        self.layout = OutLayout(*kernel.out_layout(n, ell))
        at = self.layout
        self._u, self._theta = slice(0, n), slice(at.theta, at.scalars)
        self._Phi, self._zeta_next = at.scalar("Phi"), at.scalar("zeta_next")
        #: Whether the snapshot of the last sample is still to be built (:meth:`snapshot`).
        self.pending = False
        self._last: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None = None

    def update(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_d: NDArray[np.float64],
        v_d: NDArray[np.float64],
        a_d: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """One sample; the arguments and the result are those of :meth:`Controller.update`."""
        c, work, consts = self.controller, self._work, self._consts
        try:  # contiguous float vectors of the right lengths, and nq = nv: p = q − q_d at once
            ready = self._same_space and kernel.sliding_errors(q, q_d, v, v_d, a_d, self._Lambda, work)  # (4)–(7)
        except TypeError:  # lists, other dtypes, strided or read-only arrays: checked and copied below
            ready = False
        if not ready:
            q, v, q_d, v_d, a_d = (np.array(x, dtype=float) for x in self._inputs(q, v, q_d, v_d, a_d))
            p = np.array(c.tracking_error(q, q_d), dtype=float)
            kernel.sliding_errors(p, self._zero, v, v_d, a_d, self._Lambda, work)
        if self._polarized:  # the two calls of SlotineLiRegressor, (8)
            model, data, model_no_gravity, data_no_gravity = self._models
            plus = _regressor(model, data, q, self._half_sum, self._omega_dot)
            minus = _regressor(model_no_gravity, data_no_gravity, q, self._half_diff, self._zero)
        else:
            plus = minus = np.asarray(c.regressor(q, v, self._omega.copy(), self._omega_dot.copy()), dtype=float)
        out = np.empty(self.layout.size)
        eta, theta_hat, zeta_hat = c.eta, c.theta_hat, c.zeta_hat
        last = self._last
        Phi = last[0][self._Phi] if last is not None else 0.0  # where the loop solve starts
        flags = self._flags | (kernel.AT_REST if c.reference_at_rest else 0)
        status = kernel.NEEDS_MAPS
        if c.reference_at_rest:  # the shortcut, unless a bound binds
            status = kernel.sample(plus, minus, eta, theta_hat, consts, work, out, plus, plus, zeta_hat, Phi, flags)
        if status == kernel.NEEDS_MAPS:  # (16) is needed: D0⁻¹ and C0 of the nominal model
            Minv = pin.computeMinverse(self._nominal, self._nominal_data, q)
            C0 = pin.computeCoriolisMatrix(self._nominal, self._nominal_data, q, v)
            flags |= kernel.MAPS_GIVEN
            status = kernel.sample(plus, minus, eta, theta_hat, consts, work, out, Minv, C0, zeta_hat, Phi, flags)
            if status == kernel.DONE:
                self._commit_maps(out)
        if status != kernel.DONE:
            self._non_finite(q, v, q_d, v_d, a_d)
        self._last, self.pending = (out, eta, theta_hat), True  # the snapshot, built when read
        c.theta_hat = out[self._theta]
        c.zeta_hat = out[self._zeta_next]
        return out[self._u]

    def _commit_maps(self, out: NDArray[np.float64]) -> None:
        """η⁺, η̇ and η̈ after a sample on the full path, or 0 once back at rest (:func:`back_at_rest`)."""
        c, at = self.controller, self.layout
        delta_zero, eta_norm, eta_dot_norm = out[at.scalar("delta_zero") : at.size].tolist()
        if back_at_rest(delta_zero == 1.0, eta_norm, eta_dot_norm):
            c.eta = c.eta_dot = c.eta_ddot = np.zeros(self._n)
            c.reference_at_rest = True
        else:
            c.eta, c.eta_dot = out[at.eta : at.eta_dot], out[at.eta_dot : at.eta_ddot]
            c.eta_ddot = out[at.eta_ddot : at.theta]
            c.reference_at_rest = False

    def snapshot(self) -> ControllerState:
        """The :class:`ControllerState` of the last sample, from η and θ̂ before it; clears :attr:`pending`.

        Raises:
            RuntimeError: If no sample was taken since the last :meth:`restart`.
        """
        if self._last is None:
            raise RuntimeError("no compiled sample since the controller was reset")
        out, eta, theta_hat = self._last
        at = self.layout
        Phi, zeta_projected = out[self._Phi : self._Phi + 2].tolist()
        self.pending = False
        u, v, delta = out[at.u : at.v], out[at.v : at.delta], out[at.delta : at.eta]
        return ControllerState(u, v, delta, eta, theta_hat, zeta_projected, Phi)

    def restart(self) -> None:
        """Forget the last sample (the controller was reset): the next loop solve starts from Φ = 0."""
        self._last, self.pending = None, False


_regressor = pin.computeJointTorqueRegressor
