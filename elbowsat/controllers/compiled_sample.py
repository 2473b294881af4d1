"""``proposed``'s update() through the compiled kernel of :mod:`elbowsat.controllers.sample_kernel` (numba)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from elbowsat.controllers.adaptive_saturated import _MAX_ITERATIONS, _TOLERANCE, back_at_rest
from elbowsat.controllers.base import ControllerState
from elbowsat.controllers.sample_kernel import _DONE, _NEEDS_MAPS, _errors, _law, _rest
from elbowsat.models.regressor import SlotineLiRegressor

if TYPE_CHECKING:
    from elbowsat.controllers.adaptive_saturated import AdaptiveSaturatedController

__all__ = ["CompiledSample"]


class CompiledSample:
    """:meth:`AdaptiveSaturatedController.update` through the compiled kernel, for one controller.

    It reads the controller's state (``eta``, ``theta_hat``, ``zeta_hat``, …) at each call and
    writes the next one back only when it is finite, exactly as the numpy path does, so ``reset``,
    the snapshot and code that sets ``controller.eta`` keep working.

    Layouts: ``consts`` K, Ψ0, Ψ0⁻¹, ū (nv each), M and Δt Γ M of (27) and the columns of Y (ℓ
    each), then Δt, b, k1–k5, the loop gain, max Ψ0⁻¹, the loop's tolerance and iterations, then the
    work rows of :func:`_errors`: r, ω, ω̇, (q̇ + ω)/2, (q̇ + ω)/2 − ω, and Λ (nv each). ``out``
    (fresh each sample): u returned, u, v, δ, η⁺, η̇, η̈ (nv each), θ̂⁺ (ℓ), then Φ, the projected
    ζ̂, ζ̂⁺, [δ = 0], ‖η⁺‖, ‖η̇‖.

    Args:
        controller: The controller; its gains, regressor and nominal model are read once here.
    """

    def __init__(self, controller: AdaptiveSaturatedController) -> None:
        c = self.controller = controller
        n, ell = c.nv, c.regressor.count
        self._n, self._ell = n, ell
        self._same_space = c.model.nq == c.model.nv
        self._zero = np.zeros(n)
        regressor = c.regressor
        # Pinocchio returns a 1-D regressor row for one joint: that model goes through the regressor's own call
        polarized = False
        if isinstance(regressor, SlotineLiRegressor) and n > 1:
            polarized = True
            self._models = (regressor.model, regressor._data, regressor.model_no_gravity, regressor._data_no_gravity)
            columns = regressor._columns if regressor._columns is not None else np.arange(ell)
        else:
            columns = np.arange(ell)
        self._polarized = polarized
        self._flags = 4 if polarized else 0
        g = c.gains
        scalars = [c.dt, g.b, g.k1, g.k2, g.k3, g.k4, g.k5, g.loop_gain, c._Psi0_inv_max, _TOLERANCE, _MAX_ITERATIONS]
        parts = (c.K, c.Psi0, c._Psi0_inv, c.torque_limit, c._leak, c._dt_Gamma_leak, columns, scalars)
        work = (np.zeros(5 * n), np.broadcast_to(c.Lambda, (n,)))
        self._consts: NDArray[np.float64] = np.concatenate([np.asarray(x, dtype=float) for x in (*parts, *work)])
        o = self._consts.size - 6 * n
        self._omega, self._omega_dot, self._half_sum, self._half_diff = (
            self._consts[o + k * n : o + (k + 1) * n] for k in range(1, 5)
        )
        self._nominal, self._nominal_data = c.model_reference.nominal, c.model_reference._data
        self._size = 7 * n + ell + 6
        self._scalars = 7 * n + ell
        self._u, self._theta = slice(0, n), slice(7 * n, 7 * n + ell)

    def update(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_d: NDArray[np.float64],
        v_d: NDArray[np.float64],
        a_d: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """One sample; the arguments and the result are those of :meth:`Controller.update`."""
        c, consts = self.controller, self._consts
        try:  # contiguous float vectors of the right lengths, and nq = nv: p = q − q_d at once
            ready = self._same_space and _errors(q, q_d, v, v_d, a_d, consts, self._n)  # (4), (5), (7)
        except TypeError:  # lists, other dtypes, strided or read-only arrays: checked and copied below
            ready = False
        if not ready:
            q, v, q_d, v_d, a_d = (np.array(x, dtype=float) for x in c._inputs(q, v, q_d, v_d, a_d))
            _errors(np.array(c.tracking_error(q, q_d), dtype=float), self._zero, v, v_d, a_d, consts, self._n)
        if self._polarized:  # the two calls of SlotineLiRegressor, (8)
            model, data, model_no_gravity, data_no_gravity = self._models
            plus = _regressor(model, data, q, self._half_sum, self._omega_dot)
            minus = _regressor(model_no_gravity, data_no_gravity, q, self._half_diff, self._zero)
        else:
            plus = minus = np.asarray(c.regressor(q, v, self._omega.copy(), self._omega_dot.copy()), dtype=float)
        out = np.empty(self._size)
        eta, theta_hat, zeta_hat = c.eta, c.theta_hat, c.zeta_hat
        pending = c._pending
        Phi = pending[0][self._scalars] if pending is not None else c._snapshot.Phi
        flags = self._flags | (1 if c._reference_at_rest else 0)
        if c._reference_at_rest:  # the shortcut, unless a bound binds
            status = _rest(plus, minus, eta, theta_hat, consts, out, zeta_hat, Phi, flags)
        else:
            status = _NEEDS_MAPS
        if status == _NEEDS_MAPS:  # (16) is needed: D0⁻¹ and C0 of the nominal model
            Minv = pin.computeMinverse(self._nominal, self._nominal_data, q)
            C0 = pin.computeCoriolisMatrix(self._nominal, self._nominal_data, q, v)
            status = _law(plus, minus, eta, theta_hat, consts, out, Minv, C0, zeta_hat, Phi, flags | 2)
            if status == _DONE:
                self._commit_maps(out)
        if status != _DONE:
            c._raise_non_finite(q, v, q_d, v_d, a_d)
        c._pending = (out, eta, theta_hat)  # the snapshot, built when read (AdaptiveSaturatedController._last)
        c.theta_hat = out[self._theta]
        c.zeta_hat = out[self._scalars + 2]
        return out[self._u]

    def _commit_maps(self, out: NDArray[np.float64]) -> None:
        """η⁺, η̇ and η̈ after a sample on the full path, or 0 once back at rest (:func:`back_at_rest`)."""
        c, n = self.controller, self._n
        _, _, _, delta_zero, eta_norm, eta_dot_norm = out[self._scalars :].tolist()
        if back_at_rest(delta_zero == 1.0, eta_norm, eta_dot_norm):
            c.eta = c.eta_dot = c.eta_ddot = np.zeros(n)
            c._reference_at_rest = True
        else:
            c.eta, c.eta_dot, c.eta_ddot = out[4 * n : 5 * n], out[5 * n : 6 * n], out[6 * n : 7 * n]
            c._reference_at_rest = False

    def snapshot(
        self, out: NDArray[np.float64], eta: NDArray[np.float64], theta_hat: NDArray[np.float64]
    ) -> ControllerState:
        """The :class:`ControllerState` of the sample that wrote ``out``, from η and θ̂ before it."""
        n = self._n
        Phi, zeta_projected = out[self._scalars : self._scalars + 2].tolist()
        u, v, delta = out[n : 2 * n], out[2 * n : 3 * n], out[3 * n : 4 * n]
        return ControllerState(u, v, delta, eta, theta_hat, zeta_projected, Phi)


_regressor = pin.computeJointTorqueRegressor
