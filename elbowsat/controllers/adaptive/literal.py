r"""The adaptive saturated law exactly as printed, with only the errata applied (``literal``).

It differs from ``proposed`` only in how the loop v → δ → η̇, η̈ → Φ → v is broken (ERRATA 9).
At sample k, with the saturation (15) and the deficit (17):

.. math::
    \Phi_k &= b\big(\|\dot\eta_{k-1}\| + \|\ddot\eta_{k-1}\|\,\|\eta_k\|\big), \qquad
    \ddot\eta_{k-1} = (\dot\eta_{k-1} - \dot\eta_{k-2}) / \Delta t \\
    v_k &= -\Psi_0^{-1}\Big(K r_k - Y_k\hat\theta_k + \frac{\hat\zeta_k\Phi_k z_k}{\|z_k\| + \varepsilon_k}\Big),
    \qquad u_k = \mathrm{sat}(v_k)

so Φ uses the previous sample's η̇, η̈ is a backward difference (the paper does not say how it is
obtained, ERRATA 11), and ζ̂ of (28) is not projected.

When the bounds bind, the loop gain of this sampled law, about b ζ̂ ‖D0⁻¹Ψ0‖ (1 + ‖η‖/dt), exceeds 1
and the run diverges within tens of milliseconds; the simulator then stops it, marks it diverged
and saves it. It is kept for study.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from elbowsat.controllers.adaptive.law import AdaptiveSaturatedController
from elbowsat.controllers.adaptive.loop import LoopSolution
from elbowsat.controllers.adaptive.model_reference import ReferenceMaps
from elbowsat.models.actuators import saturate

__all__ = ["LiteralAdaptiveSaturatedController"]


class LiteralAdaptiveSaturatedController(AdaptiveSaturatedController):
    """The printed law (4)–(28) with the errata, sampled as written; see the module docstring."""

    name = "literal"
    compiled_law = False  # its own _resolve_loop and _second_derivative: always the numpy path

    def _resolve_loop(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        r: NDArray[np.float64],
        z: NDArray[np.float64],
        Y: NDArray[np.float64],
    ) -> LoopSolution:
        """Φ from the previous sample, then v of (26) and u of (15): no solve (ERRATA 9), no projection of ζ̂."""
        Phi = self.robust_signal(self.eta, self.eta_dot, self.eta_ddot)  # (24), previous sample
        v_req = self.control(r, z, Y, Phi, self.zeta_hat)  # (26)
        return LoopSolution(Phi, v_req, saturate(v_req, self.torque_limit), None, math.inf)  # (15)

    def _second_derivative(self, maps: ReferenceMaps, eta_dot: NDArray[np.float64]) -> NDArray[np.float64]:
        """η̈ by the backward difference of η̇ over one period."""
        return (eta_dot - self.eta_dot) / self.dt
