r"""The input saturation (15) and its deficit δ (17), applied by every controller.

The compiled twin of :func:`saturate`, one entry at a time, is :func:`elbowsat.controllers.adaptive.kernel.saturate`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["saturate"]


def saturate(v: NDArray[np.float64], limit: NDArray[np.float64]) -> NDArray[np.float64]:
    r"""Saturation (15), with ERRATA 3 (the saturated branch is ū_i sgn v_i).

    .. math::
        u_i = \begin{cases} \bar u_i \,\mathrm{sgn}(v_i), & |v_i| \ge \bar u_i \\
                            v_i, & |v_i| < \bar u_i \end{cases}

    Args:
        v: Required control in N·m, shape (nv,).
        limit: Bound ū in N·m, positive, shape (nv,).

    Returns:
        u with |u_i| ≤ ū_i, shape (nv,). The deficit of (17) is δ = u − v.
    """
    return np.minimum(np.maximum(v, -limit), limit)  # np.clip, without its overhead
