r"""``proposed``'s sample compiled with numba (``pip install 'elbowsat[fast]'``): the twins of its numpy path.

Each function of an equation here has the name of its numpy twin, which its docstring names with
the equation: :func:`sliding_errors` (4), (5), (7); :func:`saturate` (15); :func:`reference_maps`,
:func:`eta_dot`, :func:`eta_ddot` (16); :func:`robust_signal` (24); :func:`epsilon` and
:func:`control` (26); :func:`zeta_bound` (ζ̄); :func:`fixed_point` (the loop, ERRATA 9);
:func:`implicit_step` (16) and (27); :func:`zeta_step` (28). They take plain arrays and floats (a
NamedTuple argument costs numba several µs per call from Python), write into arrays given to them
and leave their inputs as they are, so that ``elbowsat bench`` times each alone on recorded inputs.
:func:`sample` composes them into one sample after the Pinocchio calls, in the order of the numpy
path, reading the law's :class:`~elbowsat.controllers.adaptive.constants.LawConstants` by name
(:func:`unpack`); :class:`~elbowsat.controllers.adaptive.compiled.CompiledSample` calls it.

The twins do the numpy path's operations in its order, except the summation order of the matrix
products (numpy's BLAS) and the LU of the implicit step (LAPACK's ``gesv``). The two kernels'
torques and states, u, v, δ, η, θ̂, Φ and ζ̂, agree within :data:`AGREEMENT` = 1e-10 of their
scale (1 + the largest magnitude of the quantity at that sample), the relative tolerance to which
the loop solve defines Φ; so do both with the torques recorded before the kernel existed.
Measured, numpy 2.3 and 2.4 with Pinocchio 3.9 and 4.1: at most 6e-13 on the recorded binding runs
and 2e-12 on random states up to 1e6 (``tests/controllers/test_sample_kernel.py`` checks 1e-10).

Every compiled function of the kernel is in this file because numba's disk cache (``cache=True``)
sees changes of this file only. A fresh install compiles them once (about 20 s); later processes
load the cache (about 1 s).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from elbowsat.controllers.adaptive.constants import LawConstants

__all__: list[str] = []  # for compiled.py and elbowsat bench, which import what they call

#: The two kernels agree within this fraction of each quantity's scale: the loop solve's own relative
#: tolerance (``constants.TOLERANCE``), 50 times the largest difference measured (module docstring).
AGREEMENT = 1e-10
#: Status codes of :func:`sample`.
DONE, NEEDS_MAPS, NON_FINITE = 0, 1, 2
#: Bits of :func:`sample`'s ``flags``: the reference is at rest; D0⁻¹ and C0 are given; Y is polarized.
AT_REST, MAPS_GIVEN, POLARIZED = 1, 2, 4
#: Rows of the work array of :func:`sliding_errors`, shape (5, nv): r of (5), ω and ω̇ of (7), and
#: the arguments (q̇ + ω)/2 and (q̇ + ω)/2 − ω of the two calls of Slotine–Li's Y (8).
R, OMEGA, OMEGA_DOT, HALF_SUM, HALF_DIFF = 0, 1, 2, 3, 4
#: The scalars at the end of :func:`sample`'s output, in order (offsets from ``out_layout``'s last start).
SCALARS = ("Phi", "zeta", "zeta_next", "delta_zero", "eta_norm", "eta_dot_norm")
_PHI, _ZETA, _ZETA_NEXT, _DELTA_ZERO, _ETA_NORM, _ETA_DOT_NORM = range(len(SCALARS))

#: Signature of :func:`sliding_errors`: C-contiguous float arrays only; anything else raises TypeError.
_SLIDING_SIGNATURE = "boolean(" + "float64[::1], " * 6 + "float64[:, ::1])"


@njit(_SLIDING_SIGNATURE, cache=True)
def sliding_errors(a, b, v, v_d, a_d, Lambda, work):  # pragma: no cover
    r"""The sliding variable r of (5) and ω, ω̇ of (7) into the rows of ``work``, from p = a − b of (4).

    .. math:: r = \dot p + \Lambda p, \quad \omega = \dot q_d - \Lambda p, \quad \dot\omega = \ddot q_d - \Lambda\dot p

    Returns False, writing nothing, unless the five vectors have the length nv of ``Lambda``.
    """
    n = Lambda.shape[0]
    if a.shape[0] != n or b.shape[0] != n or v.shape[0] != n or v_d.shape[0] != n or a_d.shape[0] != n:
        return False
    for i in range(n):
        p = a[i] - b[i]  # (4)
        p_dot = v[i] - v_d[i]
        Lambda_p = Lambda[i] * p
        omega = v_d[i] - Lambda_p  # (7)
        half_sum = 0.5 * (v[i] + omega)
        work[R, i] = p_dot + Lambda_p  # (5)
        work[OMEGA, i] = omega
        work[OMEGA_DOT, i] = a_d[i] - Lambda[i] * p_dot
        work[HALF_SUM, i] = half_sum
        work[HALF_DIFF, i] = half_sum - omega
    return True


@njit(cache=True)
def saturate(x, limit):  # pragma: no cover
    """Saturation (15) of one entry, in N·m (twin of ``elbowsat.models.actuators.saturate``); NaN stays NaN."""
    if x >= limit:
        return limit
    if x <= -limit:
        return -limit
    return x


@njit(cache=True)
def norm(x):  # pragma: no cover
    """Euclidean norm of a vector (``robust.norm``)."""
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
def reference_maps(Minv, C0, K, Psi0, eta):  # pragma: no cover
    r"""The affine maps (A, B, c) of (16) at this sample (``ModelReference.maps``); Minv's upper triangle is read.

    .. math:: \dot\eta = A\delta + c, \qquad A = D_0^{-1}\Psi_0, \quad B = -D_0^{-1}(C_0 + K), \quad c = B\eta
    """
    n = eta.shape[0]
    D0_inv, CK = np.empty((n, n)), np.empty((n, n))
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
    return A, B, c


@njit(cache=True)
def eta_dot(A, c, delta, out):  # pragma: no cover
    """η̇ = A δ + c of (16) into ``out`` (``ReferenceMaps.eta_dot``)."""
    _matvec(A, delta, out)
    for i in range(out.shape[0]):
        out[i] += c[i]


@njit(cache=True)
def eta_ddot(B, eta_dot, out):  # pragma: no cover
    """η̈ = B η̇, (16) with δ held, into ``out`` (``ReferenceMaps.eta_ddot``)."""
    _matvec(B, eta_dot, out)


@njit(cache=True)
def robust_signal(b, eta_norm, eta_dot, eta_ddot):  # pragma: no cover
    r"""Φ of (24), :math:`b(\|\dot\eta\| + \|\ddot\eta\|\,\|\eta\|)`, from ‖η‖ (``robust.robust_signal``)."""
    return b * (norm(eta_dot) + (norm(eta_ddot) * eta_norm if eta_norm else 0.0))


@njit(cache=True)
def epsilon(Phi, k4, k5):  # pragma: no cover
    """ε = k4 / (Φ + k5) of (26) and (28) (``robust.epsilon``)."""
    return k4 / (Phi + k5)


@njit(cache=True)
def control(v_free, Psi0_inv, z, z_norm, Phi, zeta_hat, k4, k5, out):  # pragma: no cover
    r"""V of (26) into ``out``: v_free plus :math:`-\Psi_0^{-1}\hat\zeta\Phi z / (\|z\| + \varepsilon)` (``control``).

    The twin of ``AdaptiveSaturatedController.control`` with its nominal part v_free given.
    """
    if zeta_hat != 0.0 and Phi != 0.0:  # NaN != 0 too, so a non-finite Φ or ζ̂ reaches v
        denominator = z_norm + epsilon(Phi, k4, k5)
        factor = -zeta_hat * (Phi / denominator if denominator else 0.0)
        for i in range(v_free.shape[0]):
            out[i] = v_free[i] + factor * (Psi0_inv[i] * z[i])
    else:
        for i in range(v_free.shape[0]):
            out[i] = v_free[i] + 0.0 * z[i]


@njit(cache=True)
def zeta_bound(A, B, eta_norm, b, Psi0_inv_max, loop_gain):  # pragma: no cover
    r"""ζ̄ = c / (2 b ‖Ψ0⁻¹‖ ‖A‖_F (1 + ‖B‖_F ‖η‖)), ∞ when the spread is 0 (``robust.zeta_bound``)."""
    spread = 2.0 * b * Psi0_inv_max * norm(A.ravel()) * (1.0 + norm(B.ravel()) * eta_norm)
    return loop_gain / spread if spread > 0.0 else np.inf


@njit(cache=True)
def fixed_point(
    A, B, c, z, v_free, eta_norm, zeta_hat, Phi, Psi0_inv, limit, b, k4, k5, tolerance, iterations, v_req, u
):  # pragma: no cover
    """Fixed point of Φ ↦ (26) → (15), (17) → (16) → (24) from Φ (``loop.fixed_point``): v, u into v_req, u; Φ."""
    n = z.shape[0]
    deficit, trial = np.empty(n), np.empty(n)
    z_norm = norm(z)
    for _ in range(iterations):
        control(v_free, Psi0_inv, z, z_norm, Phi, zeta_hat, k4, k5, v_req)  # (26)
        for i in range(n):
            deficit[i] = saturate(v_req[i], limit[i]) - v_req[i]  # (15), (17)
        eta_dot(A, c, deficit, trial)  # (16)
        eta_ddot(B, trial, deficit)
        Phi_next = robust_signal(b, eta_norm, trial, deficit)  # (24)
        converged = abs(Phi_next - Phi) <= tolerance * (1.0 + Phi)
        Phi = Phi_next
        if converged:
            break
    control(v_free, Psi0_inv, z, z_norm, Phi, zeta_hat, k4, k5, v_req)  # (26)
    for i in range(n):
        u[i] = saturate(v_req[i], limit[i])  # (15)
    return Phi


@njit(cache=True)
def _solve(M, x):  # pragma: no cover
    """Solve M y = x in place, destroying M (LU with partial pivoting, as LAPACK's gesv); NaN if singular."""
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
def _estimate_step(leak, dt_Gamma_leak, theta, projected, out):  # pragma: no cover
    """θ̂⁺ = M θ̂ − Δt Γ M Yᵀ(r − η⁺) of (27), from ``projected`` = Yᵀ(r − η⁺); the shortcut takes it with η⁺ = η."""
    for k in range(theta.shape[0]):
        out[k] = leak[k] * theta[k] - dt_Gamma_leak[k] * projected[k]  # (27), implicit


@njit(cache=True)
def implicit_step(
    A, B, Y, r, eta, theta, delta, dt, leak, dt_Gamma_leak, Psi0_inv, eta_next, theta_next
):  # pragma: no cover
    r"""η⁺ of (16) and θ̂⁺ of (27) by one linearly implicit Euler step (``loop.implicit_step``).

    With J = −S Ψ0⁻¹ Y on the saturated joints S (δ ≠ 0), W = Δt Γ M Yᵀ and δ⁺ = δ + J(θ̂⁺ − θ̂), it
    solves :math:`(I - \Delta t B - \Delta t A G)\,\eta_{k+1} = \eta_k + \Delta t A \delta^+_0`.
    """
    n, ell = eta.shape[0], theta.shape[0]
    system, rhs = np.empty((n, n)), np.empty(n)
    for i in range(n):
        for j in range(n):
            system[i, j] = (1.0 if i == j else 0.0) - dt * B[i, j]
    shifted, saturated = delta.copy(), False
    for i in range(n):
        saturated = saturated or delta[i] != 0.0
    if saturated:  # δ⁺ = δ + J(θ̂⁺ − θ̂), θ̂⁺ − θ̂ = h + W η⁺
        W = np.empty((ell, n))
        for k in range(ell):
            for j in range(n):
                W[k, j] = dt_Gamma_leak[k] * Y[j, k]
        h = np.empty(ell)
        for k in range(ell):
            s = 0.0
            for j in range(n):
                s += W[k, j] * r[j]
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
    projected = np.empty(ell)
    for k in range(ell):
        s = 0.0
        for i in range(n):
            s += Y[i, k] * (r[i] - eta_next[i])
        projected[k] = s
    _estimate_step(leak, dt_Gamma_leak, theta, projected, theta_next)  # (27)


@njit(cache=True)
def zeta_step(z, Phi, zeta_hat, zeta_bar, dt, k1, k2, k3, k4, k5):  # pragma: no cover
    """ζ̂ one period later: (28) by forward Euler, projected onto [0, ζ̄] (``robust.zeta_step``)."""
    if Phi == 0.0 and zeta_hat == 0.0:
        return zeta_hat
    z_norm = norm(z)
    denominator = z_norm + epsilon(Phi, k4, k5)
    rate = k1 * (z_norm**2 * Phi / denominator if denominator else 0.0) - k2 * k3 * zeta_hat  # (28)
    zeta_next = zeta_hat + dt * rate
    if zeta_next < 0.0:
        zeta_next = 0.0
    if zeta_next > zeta_bar:
        zeta_next = zeta_bar
    return zeta_next


@njit(cache=True)
def out_layout(n, ell):  # pragma: no cover
    """Starts in :func:`sample`'s output for nv = n, ℓ = ell: u, v, δ, η⁺, η̇, η̈, θ̂⁺, :data:`SCALARS`; and its length.

    u is also written at 0, the copy returned (the snapshot keeps its own).
    """
    o = 7 * n + ell
    return n, 2 * n, 3 * n, 4 * n, 5 * n, 6 * n, 7 * n, o, o + len(SCALARS)


@njit(cache=True)
def unpack(consts, n, ell):  # pragma: no cover
    """The :class:`LawConstants` and the columns of Y from ``compiled.pack``'s vector (its fields in order)."""
    o = 5 * n
    s = consts[o + 2 * ell :]
    constants = LawConstants(
        consts[:n], consts[n : 2 * n], consts[2 * n : 3 * n], consts[3 * n : 4 * n], consts[4 * n : o],
        consts[o : o + ell], consts[o + ell : o + 2 * ell],
        s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], int(s[10]),
    )  # fmt: skip
    return constants, s[11:]


@njit(cache=True)
def sample(plus, minus, eta, theta, consts, work, out, Minv, C0, zeta_hat, Phi_last, flags):  # pragma: no cover
    """One sample after the Pinocchio calls, into ``out`` (:func:`out_layout`); returns a status code.

    The status is :data:`DONE`, :data:`NEEDS_MAPS` or :data:`NON_FINITE`.

    Y of (8) is ``plus``, or ``plus − minus`` on the packed columns with :data:`POLARIZED`; r is the
    row :data:`R` of ``work``. It takes the shortcut of ``loop.solve_loop`` (at rest, no bound
    binding), or else needs D0⁻¹ and C0 (:data:`MAPS_GIVEN`, or it returns :data:`NEEDS_MAPS`) for
    :func:`full_path`.
    """
    n, ell = eta.shape[0], theta.shape[0]
    c, columns = unpack(consts, n, ell)
    at_u, at_v, at_delta, _, _, _, at_theta, at_s, _ = out_layout(n, ell)
    at_rest, polarized = (flags & AT_REST) != 0, (flags & POLARIZED) != 0
    r = work[R]
    z, held, Y_theta, Y_held = np.empty(n), np.empty(n), np.zeros(n), np.zeros(ell)
    for i in range(n):
        z[i] = r[i] - eta[i]  # (20)
        held[i] = (z[i] + eta[i]) - eta[i]  # r − η⁺ of (27) with η⁺ = η, for the shortcut
    for j in range(ell):  # Y θ̂ and Yᵀ(r − η) with Y of (8), (plus − minus)[:, columns], not stored
        column, theta_j, s = int(columns[j]) if polarized else j, theta[j], 0.0
        for i in range(n):
            y = plus[i, column] - minus[i, column] if polarized else plus[i, column]
            Y_theta[i] += y * theta_j
            s += y * held[i]
        Y_held[j] = s
    v_free, u_free = np.empty(n), np.empty(n)
    binding = False
    for i in range(n):
        v_free[i] = -c.Psi0_inv[i] * (c.K[i] * r[i] - Y_theta[i])  # (26) without its robust term
        u_free[i] = saturate(v_free[i], c.limit[i])  # (15)
        binding = binding or u_free[i] - v_free[i] != 0.0
    if binding or not at_rest:
        if not flags & MAPS_GIVEN:
            return NEEDS_MAPS
        Y = np.empty((n, ell))
        for i in range(n):
            for j in range(ell):
                column = int(columns[j]) if polarized else j
                Y[i, j] = plus[i, column] - minus[i, column] if polarized else plus[i, column]
        return full_path(Y, z, v_free, u_free, eta, theta, c, out, Minv, C0, zeta_hat, Phi_last)
    finite = True
    for i in range(n):  # the shortcut: Φ = 0, v = v_free, δ = 0, η stays
        out[i], out[at_u + i], out[at_v + i] = u_free[i], u_free[i], v_free[i]
        out[at_delta + i] = u_free[i] - v_free[i]  # (17)
        finite = finite and math.isfinite(v_free[i])
    if not finite:
        return NON_FINITE
    theta_next = out[at_theta:at_s]
    _estimate_step(c.leak, c.dt_Gamma_leak, theta, Y_held, theta_next)  # (27) with η⁺ = η
    for k in range(ell):
        finite = finite and math.isfinite(theta_next[k])
    zeta_next = zeta_step(z, 0.0, zeta_hat, np.inf, c.dt, c.k1, c.k2, c.k3, c.k4, c.k5)  # (28) with Φ = 0
    out[at_s + _PHI], out[at_s + _ZETA], out[at_s + _ZETA_NEXT] = 0.0, zeta_hat, zeta_next
    out[at_s + _DELTA_ZERO] = 1.0
    return DONE if finite and math.isfinite(zeta_next) else NON_FINITE


@njit(cache=True)
def full_path(Y, z, v_free, u_free, eta, theta, c, out, Minv, C0, zeta_hat, Phi_last):  # pragma: no cover
    """The full path of :func:`sample`: the maps of (16), ζ̄, the loop's fixed point, the implicit step and (28)."""
    n = eta.shape[0]
    at_u, at_v, at_delta, at_eta, at_eta_dot, at_eta_ddot, at_theta, at_s, _ = out_layout(n, theta.shape[0])
    v_req, u, delta, eta_next = out[at_v:at_delta], out[at_u:at_v], out[at_delta:at_eta], out[at_eta:at_eta_dot]
    eta_dot_k, eta_ddot_k, theta_next = out[at_eta_dot:at_eta_ddot], out[at_eta_ddot:at_theta], out[at_theta:at_s]
    A, B, c_eta = reference_maps(Minv, C0, c.K, c.Psi0, eta)  # (16)
    eta_norm = norm(eta)
    zeta_bar = zeta_bound(A, B, eta_norm, c.b, c.Psi0_inv_max, c.loop_gain)
    zeta_p = zeta_bar if zeta_bar < zeta_hat else zeta_hat
    if zeta_p == 0.0:  # no robust term: v does not depend on Φ
        deficit, trial = np.empty(n), np.empty(n)
        for i in range(n):
            deficit[i] = u_free[i] - v_free[i]  # (17)
        eta_dot(A, c_eta, deficit, trial)  # (16)
        eta_ddot(B, trial, deficit)
        Phi = robust_signal(c.b, eta_norm, trial, deficit)  # (24)
        v_req[:] = v_free
        u[:] = u_free
    else:
        Phi = fixed_point(
            A, B, c_eta, z, v_free, eta_norm, zeta_p, Phi_last, c.Psi0_inv, c.limit, c.b, c.k4, c.k5,
            c.tolerance, c.max_iterations, v_req, u,
        )  # fmt: skip
    finite, delta_zero = True, True
    for i in range(n):
        delta[i] = u[i] - v_req[i]  # (17)
        delta_zero = delta_zero and delta[i] == 0.0
        finite = finite and math.isfinite(v_req[i])
    out[:n] = u
    if not finite:
        return NON_FINITE
    r = np.empty(n)
    for i in range(n):
        r[i] = z[i] + eta[i]
    eta_dot(A, c_eta, delta, eta_dot_k)  # (16) at this sample
    eta_ddot(B, eta_dot_k, eta_ddot_k)
    implicit_step(A, B, Y, r, eta, theta, delta, c.dt, c.leak, c.dt_Gamma_leak, c.Psi0_inv, eta_next, theta_next)
    zeta_next = zeta_step(z, Phi, zeta_p, zeta_bar, c.dt, c.k1, c.k2, c.k3, c.k4, c.k5)  # (28)
    out[at_s + _PHI], out[at_s + _ZETA], out[at_s + _ZETA_NEXT] = Phi, zeta_p, zeta_next
    out[at_s + _DELTA_ZERO] = 1.0 if delta_zero else 0.0
    out[at_s + _ETA_NORM], out[at_s + _ETA_DOT_NORM] = norm(eta_next), norm(eta_dot_k)
    for x in out[at_eta:at_s]:
        if not math.isfinite(x):
            return NON_FINITE
    return DONE if math.isfinite(zeta_next) else NON_FINITE
