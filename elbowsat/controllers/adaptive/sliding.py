r"""The tracking errors of eqs (4), (5) and (7), shared by every controller that has a Λ.

The compiled twin of :func:`sliding_errors` is :func:`elbowsat.controllers.adaptive.kernel.sliding_errors`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

__all__ = ["SlidingErrors", "sliding_errors"]


class SlidingErrors(NamedTuple):
    """The errors of one sample (or of a run, row by row).

    Attributes:
        p: Tracking error p = q ⊖ q_d of (4), in rad, shape (nv,).
        p_dot: ṗ = q̇ − q̇_d, in rad/s, shape (nv,).
        r: Sliding variable r = ṗ + Λp of (5), in rad/s, shape (nv,).
        omega: Reference velocity ω = q̇_d − Λp of (7), in rad/s, shape (nv,).
        omega_dot: ω̇ = q̈_d − Λṗ, in rad/s², shape (nv,).
    """

    p: NDArray[np.float64]
    p_dot: NDArray[np.float64]
    r: NDArray[np.float64]
    omega: NDArray[np.float64]
    omega_dot: NDArray[np.float64]


def sliding_errors(
    p: NDArray[np.float64],
    p_dot: NDArray[np.float64],
    v_d: NDArray[np.float64],
    a_d: NDArray[np.float64],
    Lambda: NDArray[np.float64] | float,
) -> SlidingErrors:
    r"""The sliding variable r of (5) and the reference velocity ω of (7), from p of (4) and ṗ.

    .. math:: r = \dot p + \Lambda p, \qquad \omega = \dot q_d - \Lambda p,
              \qquad \dot\omega = \ddot q_d - \Lambda\dot p

    Args:
        p: q ⊖ q_d, in rad, shape (nv,) or (n, nv).
        p_dot: q̇ − q̇_d, in rad/s, same shape.
        v_d: Desired velocity, in rad/s, same shape.
        a_d: Desired acceleration, in rad/s², same shape.
        Lambda: Diagonal of Λ, in 1/s, shape (nv,), or a scalar (0: r = ṗ).
    """
    Lambda_p = Lambda * p
    return SlidingErrors(p, p_dot, p_dot + Lambda_p, v_d - Lambda_p, a_d - Lambda * p_dot)
