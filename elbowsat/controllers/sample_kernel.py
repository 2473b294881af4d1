r"""The per-sample math of ``proposed``, compiled with numba (``pip install 'elbowsat[fast]'``).

:class:`~elbowsat.controllers.compiled_sample.CompiledSample` runs :meth:`AdaptiveSaturatedController.update
<elbowsat.controllers.adaptive_saturated.AdaptiveSaturatedController.update>` with the same
equations in the same order as its numpy path, in two compiled functions around the Pinocchio calls:

1. :func:`_errors`: p of (4), r of (5), ω and ω̇ of (7), and the polarization arguments
   (q̇ ± ω)/2 of :class:`~elbowsat.models.regressor.SlotineLiRegressor`;
2. Pinocchio: the two regressor calls of (8), and only when (16) is needed, D0⁻¹ and C0;
3. :func:`_law`: Y of (8) from the two calls, v of (26), the shortcut decision of
   ``_resolve_loop``, the affine maps of (16) (:class:`~elbowsat.model_reference.ReferenceMaps`),
   ζ̄ (``zeta_bound``), the fixed point of the loop (24) → (26) → (15), (17) → (16), and the next
   state by the linearly implicit step of (16) and (27) (``implicit_step``, ``ReferenceMaps.step``)
   and the Euler step of (28). It writes the next state into a fresh array and reports whether it
   is finite; nothing is committed otherwise.

The numpy methods stay the reference (each equation is documented there, and ``literal`` overrides
them); this module mirrors them line by line, and ``tests/test_sample_kernel.py`` holds both paths
within 1e-12 of each other and of a recorded run. Whether the reference is back at rest is decided
by :func:`~elbowsat.controllers.adaptive_saturated.back_at_rest` in Python for both paths.

The functions are compiled on first use and cached on disk (``cache=True``): the first controller of
a fresh install compiles them once (a few seconds); later processes load the cache (tens of ms).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__: list[str] = []

#: Status codes of :func:`_law`.
_DONE, _NEEDS_MAPS, _NON_FINITE = 0, 1, 2


#: Signature of :func:`_errors`: C-contiguous float vectors only; anything else raises TypeError.
_ERRORS_SIGNATURE = "boolean(" + "float64[::1], " * 6 + "int64)"


@njit(_ERRORS_SIGNATURE, cache=True)
def _errors(a, b, v, v_d, a_d, consts, n):  # pragma: no cover
    """r, ω, ω̇, (q̇ + ω)/2, (q̇ + ω)/2 − ω into the tail of ``consts``, from p = a − b (sliding_errors).

    Returns False, writing nothing, unless all five vectors have length ``n`` = nv.
    """
    if a.shape[0] != n or b.shape[0] != n or v.shape[0] != n or v_d.shape[0] != n or a_d.shape[0] != n:
        return False
    o = consts.shape[0] - 6 * n
    Lambda, work = consts[o + 5 * n :], consts[o:]
    for i in range(n):
        p = a[i] - b[i]  # (4)
        p_dot = v[i] - v_d[i]
        Lambda_p = Lambda[i] * p
        omega = v_d[i] - Lambda_p  # (7)
        half_sum = 0.5 * (v[i] + omega)
        work[i] = p_dot + Lambda_p  # (5)
        work[n + i] = omega
        work[2 * n + i] = a_d[i] - Lambda[i] * p_dot
        work[3 * n + i] = half_sum
        work[4 * n + i] = half_sum - omega
    return True


@njit(cache=True)
def _sat(x, limit):  # pragma: no cover
    """Saturation (15) of one entry; NaN stays NaN, as with numpy's minimum/maximum."""
    if x >= limit:
        return limit
    if x <= -limit:
        return -limit
    return x


@njit(cache=True)
def _norm(x):  # pragma: no cover
    s = 0.0
    for i in range(x.shape[0]):
        s += x[i] * x[i]
    return math.sqrt(s)


@njit(cache=True)
def _matvec(M, x, out):  # pragma: no cover
    for i in range(M.shape[0]):
        s = 0.0
        for j in range(M.shape[1]):
            s += M[i, j] * x[j]
        out[i] = s


@njit(cache=True)
def _robust_signal(b, eta_norm, eta_dot, eta_ddot):  # pragma: no cover
    """Φ of (24) (``robust_signal``)."""
    return b * (_norm(eta_dot) + (_norm(eta_ddot) * eta_norm if eta_norm else 0.0))


@njit(cache=True)
def _required(v_free, Psi0_inv, z, z_norm, Phi, zeta_hat, k4, k5, out):  # pragma: no cover
    """V of (26): v_free plus the robust term −Ψ0⁻¹ ζ̂ Φ z / (‖z‖ + ε) (``_robust_control``)."""
    if zeta_hat != 0.0 and Phi != 0.0:  # NaN != 0 too, so a non-finite Φ or ζ̂ reaches v
        denominator = z_norm + k4 / (Phi + k5)
        factor = -zeta_hat * (Phi / denominator if denominator else 0.0)
        for i in range(v_free.shape[0]):
            out[i] = v_free[i] + factor * (Psi0_inv[i] * z[i])
    else:
        for i in range(v_free.shape[0]):
            out[i] = v_free[i] + 0.0 * z[i]


@njit(cache=True)
def _solve(M, x):  # pragma: no cover
    """Solve M y = x in place (LU with partial pivoting, as LAPACK's gesv); NaN if singular."""
    n = x.shape[0]
    for col in range(n):
        pivot, best = col, abs(M[col, col])
        for row in range(col + 1, n):
            if abs(M[row, col]) > best:
                pivot, best = row, abs(M[row, col])
        if best == 0.0 or best != best:
            x[:] = np.nan
            return
        if pivot != col:
            for j in range(n):
                M[col, j], M[pivot, j] = M[pivot, j], M[col, j]
            x[col], x[pivot] = x[pivot], x[col]
        for row in range(col + 1, n):
            f = M[row, col] / M[col, col]
            for j in range(col + 1, n):
                M[row, j] -= f * M[col, j]
            x[row] -= f * x[col]
    for row in range(n - 1, -1, -1):
        s = x[row]
        for j in range(row + 1, n):
            s -= M[row, j] * x[j]
        x[row] = s / M[row, row]


@njit(cache=True)
def _rest(plus, minus, eta, theta, consts, out, zeta_hat, Phi_last, flags):  # pragma: no cover
    """:func:`_law` without the maps of (16): the shortcut, or :data:`_NEEDS_MAPS`."""
    return _law(plus, minus, eta, theta, consts, out, plus, plus, zeta_hat, Phi_last, flags & ~2)


@njit(cache=True)
def _law(plus, minus, eta, theta, consts, out, Minv, C0, zeta_hat, Phi_last, flags):  # pragma: no cover
    """One sample of ``proposed`` after the Pinocchio calls (layouts: ``compiled_sample.CompiledSample``).

    ``flags``: 1 at rest, 2 the maps of (16) are given, 4 polarized Y; 8 and 16 stop :func:`_full`
    after the loop solve or before it (for ``elbowsat bench``'s breakdown only). The shortcut of
    ``_resolve_loop`` (at rest, no bound binding) is written with offsets into ``consts`` (no
    slices: each costs a reference count); the full path is :func:`_full`.
    """
    n, ell = eta.shape[0], theta.shape[0]
    at_rest, full, polarized = (flags & 1) != 0, (flags & 2) != 0, (flags & 4) != 0
    o_Psi0_inv, o_limit, o_leak, o_gain = 2 * n, 3 * n, 4 * n, 4 * n + ell
    o_cols, o_s = 4 * n + 2 * ell, 4 * n + 3 * ell
    r = consts[consts.shape[0] - 6 * n :]
    z, held, Y_theta, Y_held = np.empty(n), np.empty(n), np.zeros(n), np.zeros(ell)
    for i in range(n):
        z[i] = r[i] - eta[i]  # (20)
        held[i] = (z[i] + eta[i]) - eta[i]  # r − η⁺ of (27) with η⁺ = η, for the shortcut
    for j in range(ell):  # Y θ̂ and Yᵀ(r − η) with Y of (8), (plus − minus)[:, cols], not stored
        column, theta_j, s = int(consts[o_cols + j]) if polarized else j, theta[j], 0.0
        for i in range(n):
            y = plus[i, column] - minus[i, column] if polarized else plus[i, column]
            Y_theta[i] += y * theta_j
            s += y * held[i]
        Y_held[j] = s
    v_free, u_free = np.empty(n), np.empty(n)
    binding = False
    for i in range(n):
        v_free[i] = -consts[o_Psi0_inv + i] * (consts[i] * r[i] - Y_theta[i])  # (26) without its robust term
        u_free[i] = _sat(v_free[i], consts[o_limit + i])  # (15)
        if u_free[i] - v_free[i] != 0.0:
            binding = True
    if not (at_rest and not binding):
        if not full:
            return _NEEDS_MAPS
        Y = np.empty((n, ell))
        for i in range(n):
            for j in range(ell):
                column = int(consts[o_cols + j]) if polarized else j
                Y[i, j] = plus[i, column] - minus[i, column] if polarized else plus[i, column]
        return _full(Y, z, v_free, u_free, eta, theta, consts, out, Minv, C0, zeta_hat, Phi_last, flags)
    finite = True
    for i in range(n):  # the shortcut: Φ = 0, v = v_free, δ = 0, η stays
        out[i], out[n + i], out[2 * n + i] = u_free[i], u_free[i], v_free[i]
        out[3 * n + i] = u_free[i] - v_free[i]  # (17)
        finite = finite and math.isfinite(v_free[i])
    if not finite:
        return _NON_FINITE
    for k in range(ell):
        theta_k = consts[o_leak + k] * theta[k] - consts[o_gain + k] * Y_held[k]  # (27), implicit
        out[7 * n + k] = theta_k
        finite = finite and math.isfinite(theta_k)
    zeta_next = zeta_hat
    if zeta_hat != 0.0:  # (28) with Φ = 0 and ζ̄ = ∞
        zeta_next = zeta_hat + consts[o_s] * (-consts[o_s + 3] * consts[o_s + 4] * zeta_hat)
        if zeta_next < 0.0:
            zeta_next = 0.0
    o = 7 * n + ell
    out[o], out[o + 1], out[o + 2], out[o + 3] = 0.0, zeta_hat, zeta_next, 1.0
    if not (finite and math.isfinite(zeta_next)):
        return _NON_FINITE
    return _DONE


@njit(cache=True)
def _full(Y, z, v_free, u_free, eta, theta, consts, out, Minv, C0, zeta_hat, Phi_last, flags):  # pragma: no cover
    """The full path of :func:`_law`: maps of (16), ζ̄, the loop's fixed point, the implicit step."""
    n, ell = eta.shape[0], theta.shape[0]
    K, Psi0, Psi0_inv, limit = consts[:n], consts[n : 2 * n], consts[2 * n : 3 * n], consts[3 * n : 4 * n]
    leak, dt_Gamma_leak = consts[4 * n : 4 * n + ell], consts[4 * n + ell : 4 * n + 2 * ell]
    cs = consts[4 * n + 3 * ell :]
    dt, b, k1, k2, k3, k4, k5 = cs[0], cs[1], cs[2], cs[3], cs[4], cs[5], cs[6]
    loop_gain, Psi0_inv_max, tolerance, iterations = cs[7], cs[8], cs[9], int(cs[10])
    o_u, o_v, o_delta, o_eta, o_eta_dot, o_eta_ddot = n, 2 * n, 3 * n, 4 * n, 5 * n, 6 * n
    o_theta, o_s = 7 * n, 7 * n + ell
    v_req, u, eta_dot, eta_ddot = out[o_v:o_delta], out[o_u:o_v], out[o_eta_dot:o_eta_ddot], out[o_eta_ddot:o_theta]
    eta_next, delta = out[o_eta:o_eta_dot], out[o_delta:o_eta]
    D0_inv, CK = np.empty((n, n)), np.empty((n, n))  # maps of (16)
    for i in range(n):
        for j in range(n):
            D0_inv[i, j] = Minv[i, j] if i <= j else Minv[j, i]  # Pinocchio fills the upper triangle
            CK[i, j] = C0[i, j] + (K[i] if i == j else 0.0)
    A, B, c = np.empty((n, n)), np.empty((n, n)), np.empty(n)
    for i in range(n):
        for j in range(n):
            s = 0.0
            for m in range(n):
                s += -D0_inv[i, m] * CK[m, j]
            B[i, j] = s
            A[i, j] = D0_inv[i, j] * Psi0[j]
    _matvec(B, eta, c)
    eta_norm = _norm(eta)
    spread = 2.0 * b * Psi0_inv_max * _norm(A.ravel()) * (1.0 + _norm(B.ravel()) * eta_norm)  # zeta_bound
    zeta_bar = loop_gain / spread if spread > 0.0 else np.inf
    zeta_p = zeta_bar if zeta_bar < zeta_hat else zeta_hat
    if flags & 16:
        return _DONE
    deficit, trial = np.empty(n), np.empty(n)
    if zeta_p == 0.0:  # v does not depend on Φ
        for i in range(n):
            deficit[i] = u_free[i] - v_free[i]  # (17)
        _matvec(A, deficit, trial)
        for i in range(n):
            trial[i] += c[i]  # (16)
        _matvec(B, trial, deficit)
        Phi = _robust_signal(b, eta_norm, trial, deficit)  # (24)
        v_req[:] = v_free
        u[:] = u_free
    else:
        Phi, z_norm = Phi_last, _norm(z)
        for _ in range(iterations):
            _required(v_free, Psi0_inv, z, z_norm, Phi, zeta_p, k4, k5, v_req)  # (26)
            for i in range(n):
                deficit[i] = _sat(v_req[i], limit[i]) - v_req[i]  # (15), (17)
            _matvec(A, deficit, trial)
            for i in range(n):
                trial[i] += c[i]  # (16)
            _matvec(B, trial, deficit)
            Phi_next = _robust_signal(b, eta_norm, trial, deficit)  # (24)
            converged = abs(Phi_next - Phi) <= tolerance * (1.0 + Phi)
            Phi = Phi_next
            if converged:
                break
        _required(v_free, Psi0_inv, z, z_norm, Phi, zeta_p, k4, k5, v_req)  # (26)
        for i in range(n):
            u[i] = _sat(v_req[i], limit[i])  # (15)
    finite = True
    delta_zero = True
    for i in range(n):
        delta[i] = u[i] - v_req[i]  # (17)
        if delta[i] != 0.0:
            delta_zero = False
        if not math.isfinite(v_req[i]):
            finite = False
    out[:n] = u
    if not finite:
        return _NON_FINITE
    if flags & 8:
        return _DONE
    r_held = np.empty(n)
    for i in range(n):
        r_held[i] = z[i] + eta[i]
    _matvec(A, delta, eta_dot)
    for i in range(n):
        eta_dot[i] += c[i]  # (16) at this sample
    _matvec(B, eta_dot, eta_ddot)
    system, rhs = np.empty((n, n)), np.empty(n)
    for i in range(n):
        for j in range(n):
            system[i, j] = (1.0 if i == j else 0.0) - dt * B[i, j]
    shifted = delta.copy()
    if not delta_zero:  # δ⁺ = δ + J(θ̂⁺ − θ̂), J = −S Ψ0⁻¹ Y (implicit_step)
        W = np.empty((ell, n))
        for k in range(ell):
            for j in range(n):
                W[k, j] = dt_Gamma_leak[k] * Y[j, k]
        h = np.empty(ell)
        for k in range(ell):
            s = 0.0
            for j in range(n):
                s += W[k, j] * r_held[j]
            h[k] = (leak[k] - 1.0) * theta[k] - s
        G = np.zeros((n, n))
        for i in range(n):
            if delta[i] != 0.0:
                s = 0.0
                for k in range(ell):
                    s += -Psi0_inv[i] * Y[i, k] * h[k]
                shifted[i] += s
                for j in range(n):
                    s = 0.0
                    for k in range(ell):
                        s += -Psi0_inv[i] * Y[i, k] * W[k, j]
                    G[i, j] = s
        for i in range(n):
            for j in range(n):
                s = 0.0
                for m in range(n):
                    s += A[i, m] * G[m, j]
                system[i, j] -= dt * s
    _matvec(A, shifted, rhs)
    for i in range(n):
        eta_next[i] = eta[i] + dt * rhs[i]
    _solve(system, eta_next)  # (16), linearly implicit (ReferenceMaps.step)
    for k in range(ell):
        s = 0.0
        for i in range(n):
            s += Y[i, k] * (r_held[i] - eta_next[i])
        out[o_theta + k] = leak[k] * theta[k] - dt_Gamma_leak[k] * s  # (27), implicit
    zeta_next = zeta_p
    if Phi != 0.0 or zeta_p != 0.0:
        z_norm = _norm(z)
        denominator = z_norm + k4 / (Phi + k5)
        numerator = z_norm**2 * Phi
        rate = k1 * (numerator / denominator if denominator else 0.0) - k2 * k3 * zeta_p  # (28)
        zeta_next = zeta_p + dt * rate
        if zeta_next < 0.0:
            zeta_next = 0.0
        if zeta_next > zeta_bar:
            zeta_next = zeta_bar
    out[o_s], out[o_s + 1], out[o_s + 2] = Phi, zeta_p, zeta_next
    out[o_s + 3] = 1.0 if delta_zero else 0.0
    out[o_s + 4], out[o_s + 5] = _norm(eta_next), _norm(eta_dot)
    for x in out[o_eta:o_s]:
        if not math.isfinite(x):
            return _NON_FINITE
    if not math.isfinite(zeta_next):
        return _NON_FINITE
    return _DONE
