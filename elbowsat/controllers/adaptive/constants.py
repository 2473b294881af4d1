r"""The numbers of ``proposed``'s law fixed when the controller is built, and the loop solve's own.

:class:`LawConstants` is the one record of them: the controller builds it from its gains
(:attr:`AdaptiveSaturatedController.constants
<elbowsat.controllers.adaptive.law.AdaptiveSaturatedController.constants>`), the numpy functions
of :mod:`~elbowsat.controllers.adaptive.robust` and :mod:`~elbowsat.controllers.adaptive.loop`
read it, and the compiled sample (:mod:`~elbowsat.controllers.adaptive.compiled`) hands it to the
numba kernel. numba is not imported here.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

__all__ = ["MAX_ITERATIONS", "REST_TOLERANCE", "TOLERANCE", "LawConstants"]

#: Iterations at most of the fixed-point solve of the loop (24) → (26) → (15), (17) → (16) at one sample.
MAX_ITERATIONS = 100
#: Relative tolerance of that solve: it stops when two iterates of Φ differ by at most TOLERANCE·(1 + Φ).
TOLERANCE = 1e-10
#: ‖η‖ (rad/s) and ‖η̇‖ (rad/s²) below which, with δ = 0, the model reference (16) is back at rest.
REST_TOLERANCE = 1e-15


class LawConstants(NamedTuple):
    r"""The gains of (5), (16), (26), (27) and (28) as the law uses them, resolved per joint and parameter.

    The vectors come first, then the scalars (:func:`~elbowsat.controllers.adaptive.compiled.pack`
    relies on that order). (27) is stepped implicitly:
    :math:`\hat\theta_{k+1} = M\big(\hat\theta_k - \Delta t\,\Gamma Y^\top z_{k+1}\big)` with
    :math:`M = (I + \Delta t\,\Gamma k_2)^{-1}`, diagonal, hence ``leak`` and ``dt_Gamma_leak``.

    Attributes:
        Lambda: Diagonal of Λ of (5), in 1/s, shape (nv,).
        K: Diagonal of K of (16) and (26), in N·m·s/rad, shape (nv,).
        Psi0: Diagonal of Ψ0, the nominal input scaling of (16) and (26), shape (nv,).
        Psi0_inv: Ψ0⁻¹, shape (nv,).
        limit: Bound ū of (15), in N·m, shape (nv,).
        leak: Diagonal of M, shape (ℓ,).
        dt_Gamma_leak: Diagonal of Δt Γ M, shape (ℓ,).
        dt: Control period Δt, in s.
        b: Gain b of Φ (24).
        k1: Gain k1 of (28).
        k2: Leakage k2 of (27) and (28).
        k3: Gain k3 of (28).
        k4: Numerator k4 of ε = k4 / (Φ + k5) in (26) and (28).
        k5: Offset k5 of ε.
        loop_gain: Bound c < 1 on the loop's gain that the projection ζ̂ ≤ ζ̄ ensures.
        Psi0_inv_max: max_i Ψ0⁻¹_i = ‖Ψ0⁻¹‖ (diagonal), for ζ̄.
        tolerance: :data:`TOLERANCE`.
        max_iterations: :data:`MAX_ITERATIONS`.
    """

    Lambda: NDArray[np.float64]
    K: NDArray[np.float64]
    Psi0: NDArray[np.float64]
    Psi0_inv: NDArray[np.float64]
    limit: NDArray[np.float64]
    leak: NDArray[np.float64]
    dt_Gamma_leak: NDArray[np.float64]
    dt: float
    b: float
    k1: float
    k2: float
    k3: float
    k4: float
    k5: float
    loop_gain: float
    Psi0_inv_max: float
    tolerance: float = TOLERANCE
    max_iterations: int = MAX_ITERATIONS
