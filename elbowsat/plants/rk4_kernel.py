r"""The arithmetic of the Pinocchio plant's period, compiled with numba (``pip install 'elbowsat[fast]'``).

:class:`~elbowsat.plants.pinocchio.PinocchioPlant` runs one control period as: the actuators
(clipping to ±ū, Ψu + w), then classical RK4 with four ABA calls. Between those calls there is
only elementwise arithmetic on short vectors, which numpy runs as some thirty calls of about half
a microsecond each. These functions do the same operations, element by element and in the same
order (no fused multiply-add, no reordering: numba compiles without fast-math), so the result is
the same to the last bit as the numpy path (:meth:`PinocchioPlant._rk4_vector`, :meth:`Plant.step
<elbowsat.plants.base.Plant.step>`); ``tests/plants/test_plant_kernel.py`` checks it.

``rows`` is the RK4 work array of shape (4, 3 nv): row i holds (q_i, v_i, a_i), so that the stage
state x_i = (q_i, v_i) and its derivative k_i = (v_i, a_i) are both contiguous windows of it.
Compiled on first use and cached on disk (``cache=True``).
"""

from __future__ import annotations

from numba import njit

__all__: list[str] = []


_VECTOR = "float64[::1]"


@njit(f"boolean({_VECTOR}, {_VECTOR}, {_VECTOR}, {_VECTOR}, {_VECTOR}, boolean, {_VECTOR}, {_VECTOR})", cache=True)
def _actuate(u_cmd, lower, limit, scale, w, drawn, u, tau):  # pragma: no cover
    """The clipped torque u = min(max(u_cmd, −ū), ū) (NaN passes, as in numpy) and τ = Ψ u + w.

    The compiled twin of :meth:`elbowsat.plants.base.Plant._actuate`, whose clip is the actuators'
    (:func:`elbowsat.models.actuators.saturate`); ``lower``, ``limit`` and ``scale`` are copies of
    −ū, ū and Ψ from :attr:`Plant.actuators <elbowsat.plants.base.Plant.actuators>`.

    Without a draw (``drawn`` false) w = 0 u first, as the numpy path writes it. Returns whether
    some |u_cmd_i| > ū_i.
    """
    violated = False
    for i in range(u_cmd.shape[0]):
        x = u_cmd[i]
        if abs(x) > limit[i]:
            violated = True
        if x < lower[i]:
            x = lower[i]
        if x > limit[i]:
            x = limit[i]
        u[i] = x
        if not drawn:
            w[i] = 0.0 * x
        tau[i] = scale[i] * x + w[i]
    return violated


@njit("void(float64[:, ::1], float64[::1], float64[::1])", cache=True)
def _start(rows, q, v):  # pragma: no cover
    """x_1 = (q, v) into row 0."""
    n = v.shape[0]
    for i in range(n):
        rows[0, i] = q[i]
        rows[0, n + i] = v[i]


@njit("void(float64[:, ::1], int64, float64[::1], float64)", cache=True)
def _stage(rows, i, a, c):  # pragma: no cover
    """a_i into row i, then the next stage x_{i+1} = x_1 + c k_i into row i + 1."""
    n = a.shape[0]
    for j in range(n):
        rows[i, 2 * n + j] = a[j]
    for j in range(2 * n):
        rows[i + 1, j] = rows[0, j] + c * rows[i, n + j]


@njit("void(float64[:, ::1], float64[::1], float64, float64[::1])", cache=True)
def _finish(rows, a, h6, out):  # pragma: no cover
    """a_4 into row 3, then x_1 + (h/6)(k_1 + 2 k_2 + 2 k_3 + k_4) into ``out`` (shape (2 nv,))."""
    n = a.shape[0]
    for j in range(n):
        rows[3, 2 * n + j] = a[j]
    for j in range(2 * n):
        total = rows[0, n + j] + 2.0 * rows[1, n + j]
        total = total + 2.0 * rows[2, n + j]
        total = total + rows[3, n + j]
        out[j] = rows[0, j] + h6 * total
