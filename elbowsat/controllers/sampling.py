r"""Sampling-aware default gains: K, Λ and Γ from a model's inertia, its regressor and the period Δt.

Every controller runs at a period Δt with the torque held in between, and three of its loops are
sampled (the margins are those of a forward-Euler step of each loop, the worst case of the laws
here):

* the r-loop D ṙ = −K r of (5) and (26): per joint, with m_i the effective inertia of joint i
  (1 / (D⁻¹)_ii, the other joints free), r_{k+1} = (1 − Δt K_i/m_i) r_k, stable for
  Δt K_i/m_i < 2 and monotone below 1. The rule keeps

  .. math:: \Delta t\,K_i / m_{i,\min} \le 0.5

  at the lightest configuration of the joint and, with the joints coupled,

  .. math:: \Delta t\,\max_k \lambda_{\max}\big(D^{-1}(q_k)\,K\big) \le 1

  over the sampled configurations (the coupled loop r_{k+1} = (I − Δt D⁻¹K) r_k stays monotone;
  λmax(D⁻¹K) over max_i K_i/m_i measured 1.6–3.4 over example-robot-data, so the second bound
  lowers K on the more coupled arms: by 0.80 on UR5, 0.94 on Panda, none on the elbow);
* the sliding surface r = ṗ + Λp: Δt Λ_i ≤ 0.05;
* the adaptation loop of (27) (or Slotine–Li's θ̂): with D ṙ = Y θ̃ − K r and the estimate error
  moving as θ̃̇ = −Γ Yᵀ r, the two form an oscillator of frequency
  ω_a = √λmax(Γ Yᵀ D⁻¹ Y), which grows with the regressor's scale over the inertia. The rule
  keeps Δt ω_a ≤ 0.5 over the sampled states.

The defaults are then, per joint,

.. math::
    K_i = s\,m_{i,\min}\,\mathrm{clip}\Big(500\,\mathrm{s^{-1}},\ \frac{0.1\,\mathrm{s^{-1}}}{m_{i,\min}/m_{i,\max}},
          \ \frac{0.5}{\Delta t}\Big), \qquad
    \Lambda = \min\Big(25\,\mathrm{s^{-1}}, \frac{0.05}{\Delta t}\Big), \qquad
    \Gamma = \min\Big(3, \frac{0.5^2}{\Delta t^2\,\lambda^*}\Big),
    \quad \lambda^* = \max_k \lambda_{\max}\big(D^{-1} Y Y^\top\big)

with s ≤ 1 the largest factor that keeps the coupled bound, over 64 Halton configurations in the
joint ranges, with q̇ = ω and ω̇ in [−1, 1] (rad/s, rad/s²). The lower end of the clip makes K
useful at the heaviest configuration: K_i / m_i,max ≥ 0.1 s⁻¹, a time constant of at most 10 s.
Where the two ends cross (a joint whose effective inertia spans a ratio m_min/m_max below Δt / 5 s,
less where the coupled bound lowers K), no sampling-aware K exists: construction fails, naming the
joint and the largest Δt that works.

The aims (500 s⁻¹ for K/m, 25 s⁻¹ for Λ) come from ``elbowsat benchmark`` (docs/benchmark.md):
tuned on training moves with the same budget, the sliding-mode laws (this one, Slotine–Li and
Sadegh–Horowitz) chose K at 7–8 × the earlier rule's 60 s⁻¹ (Δt K/m ≈ 0.45) and Λ of 15–45 s⁻¹ on
the elbow, UR5 and Panda alike, and the rule above then lowered every buildable controller's ratio
to the optimum on the held-out moves of all three. On the elbow at 1 kHz it gives K = (123, 25.5),
8.3 × the paper's (15, 3) (which the earlier rule reproduced; :meth:`AdaptiveSaturatedGains.paper`
keeps the paper's); on Panda and UR5 it keeps Γ = 3.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from elbowsat.controllers.tunable import Tunable
from elbowsat.exceptions import InvalidGainError
from elbowsat.models.configurations import configuration_from_unit, halton_points
from elbowsat.models.effective_inertia import SAMPLES, effective_inertias
from elbowsat.models.regressor import Regressor

__all__ = [
    "COUPLED_MARGIN",
    "GAMMA_MARGIN",
    "GAMMA_TUNABLE",
    "K_MARGIN",
    "K_TUNABLE",
    "LAMBDA_MARGIN",
    "LAMBDA_TUNABLE",
    "GainScales",
    "default_gains",
    "gain_scales",
    "margin_warnings",
]

#: Bandwidth K_i / m_i,min of the r-loop that the rule aims for [1/s].
K_PER_INERTIA = 500.0
#: Largest Δt K_i / m_i,min (the r-loop's margin, joint by joint).
K_MARGIN = 0.5
#: Largest Δt λmax(D⁻¹K) over the sampled configurations (the coupled r-loop stays monotone).
COUPLED_MARGIN = 1.0
#: Smallest K_i / m_i,max [1/s]: the r-loop's time constant in the heaviest pose stays under 10 s.
USEFUL_BANDWIDTH = 0.1
#: Λ the rule aims for [1/s], and the largest Δt Λ.
LAMBDA = 25.0
LAMBDA_MARGIN = 0.05
#: Γ the rule aims for (Γ = 3 I settles every adaptive law on unsaturated UR5 and Panda moves), and the
#: largest Δt ω_a of the adaptation loop.
GAMMA = 3.0
GAMMA_MARGIN = 0.5
#: A gain on a margin to rounding (the rule's own, given back) does not break it.
_SLACK = 1.0 + 1e-9

#: The rule's gains as ``elbowsat benchmark`` may tune them, in every controller that takes them
#: (docs/benchmark.md). K is searched as a factor of the rule's value on the robot.
LAMBDA_TUNABLE = Tunable(
    "Lambda", 1.0, 100.0, source="1/s; default 25: ×1/25 to ×4, to twice the margin 0.05/Δt at 1 kHz (log)"
)
K_TUNABLE = Tunable(
    "K",
    0.05,
    3.0,
    relative=True,
    source="the sampling-aware default rule ×1/20 to ×3: from below the earlier rule's 60 s⁻¹ (×0.12) to Δt·K/m"
    " near 1.5 (log)",
)
GAMMA_TUNABLE = Tunable("Gamma", 0.03, 30.0, source="default 3: ×1/100 to ×10 (log)")


class GainScales(NamedTuple):
    """The scales of a model that the sampling-aware rule reads.

    Attributes:
        m_min: Smallest effective inertia 1/(D⁻¹)_ii of each joint over the sampled
            configurations, in kg·m² (kg for a prismatic joint), shape (nv,).
        m_max: Largest effective inertia of each joint, same units, shape (nv,).
        minv: D⁻¹ at each sampled state, shape (samples, nv, nv).
        Y: Regressor at each sampled state, shape (samples, nv, ℓ); empty without a regressor.
    """

    m_min: NDArray[np.float64]
    m_max: NDArray[np.float64]
    minv: NDArray[np.float64]
    Y: NDArray[np.float64]

    def loop_rate(self, K: NDArray[np.float64]) -> float:
        """Max over the configurations of λmax(D⁻¹ K), in 1/s: the fastest rate of the coupled r-loop.

        Args:
            K: Diagonal of K, shape (nv,).
        """
        # D⁻¹K is similar to K^½ D⁻¹ K^½ (symmetric, positive): its eigenvalues are real and positive
        root = np.sqrt(np.asarray(K, dtype=float))
        return float(np.linalg.eigvalsh(root[:, None] * self.minv * root[None, :]).max())

    def adaptation_frequency(self, Gamma: NDArray[np.float64] | float) -> float:
        r"""ω_a = max over the states of √λmax(Γ Yᵀ D⁻¹ Y), in rad/s (0 without a regressor).

        Args:
            Gamma: Diagonal of Γ, scalar or shape (ℓ,).
        """
        if not self.Y.size:
            return 0.0
        weighted = self.Y * np.asarray(Gamma, dtype=float)  # Y Γ, shape (samples, nv, ℓ)
        # the nonzero eigenvalues of Γ Yᵀ D⁻¹ Y are those of D⁻¹ Y Γ Yᵀ (nv × nv)
        loops = self.minv @ (weighted @ np.swapaxes(self.Y, 1, 2))
        return math.sqrt(max(float(np.linalg.eigvals(loops).real.max()), 0.0))


def gain_scales(model: pin.Model, regressor: Regressor | None = None, samples: int = SAMPLES) -> GainScales:
    """The effective inertias of ``model`` and its regressor's scale, over deterministic Halton states.

    The configurations are those of :func:`~elbowsat.models.effective_inertia.effective_inertias`;
    each state adds q̇ = ω and ω̇ in [−1, 1] (rad/s, rad/s²) from the next 2 nv Halton coordinates.

    Args:
        model: Pinocchio model (the URDF's parameters: the controller's prior).
        regressor: The controller's regressor; None skips the adaptation scale.
        samples: Number of states.

    Raises:
        InvalidGainError: If D(q) is singular at a sampled configuration (a joint that carries no
            inertia), naming the joint.
    """
    inertias = effective_inertias(model, samples)
    nv = model.nv
    Ys = []
    if regressor is not None:
        for unit in halton_points(3 * nv, samples):  # its first nv coordinates are the configurations'
            q = configuration_from_unit(model, unit[:nv])
            v = 2.0 * unit[nv : 2 * nv] - 1.0  # [rad/s]
            a = 2.0 * unit[2 * nv :] - 1.0  # [rad/s²]
            Ys.append(np.asarray(regressor(q, v, v, a), dtype=float).reshape(nv, -1))
    return GainScales(
        m_min=inertias.m_min,
        m_max=inertias.m_max,
        minv=inertias.minv,
        Y=np.stack(Ys) if Ys else np.zeros((0, nv, 0)),
    )


def default_gains(scales: GainScales, dt: float, joint_names: Sequence[str]) -> dict[str, NDArray[np.float64]]:
    """The sampling-aware K, Λ (shape (nv,)) and Γ (shape (1,)) of the module's rule.

    Args:
        scales: :func:`gain_scales` of the model.
        dt: Control period in s.
        joint_names: Names of the joints in velocity order, for the error message.

    Raises:
        InvalidGainError: If some joint has no K that is both within the margin in its lightest
            pose and useful in its heaviest; the message names the joint and the largest Δt.
    """
    ratio = scales.m_min / scales.m_max
    low = USEFUL_BANDWIDTH / ratio  # K_i / m_i,min for K_i / m_i,max ≥ 0.1 s⁻¹
    high = K_MARGIN / dt  # K_i / m_i,min within the r-loop's margin
    per_inertia = np.clip(K_PER_INERTIA, low, high)  # K_i / m_i,min (high where the two ends cross)
    coupled = dt * scales.loop_rate(scales.m_min * per_inertia)
    factor = min(1.0, COUPLED_MARGIN / coupled)  # the coupled loop within its margin too
    per_inertia = factor * per_inertia
    if np.any(per_inertia < low * (1.0 - 1e-12)):
        i = int(np.argmax(low / per_inertia))
        # at the margin K/m_min = factor·K_MARGIN/Δt, and factor does not change with Δt there
        largest_dt = factor * ratio[i] * K_MARGIN / USEFUL_BANDWIDTH
        raise InvalidGainError(
            f"no sampling-aware K exists at dt = {dt:g} s for joint {joint_names[i]!r}: its effective inertia spans"
            f" {scales.m_min[i]:.3g} to {scales.m_max[i]:.3g} kg·m², so Δt·K/m ≤ {factor * K_MARGIN:.3g} in its"
            f" lightest pose (the margin {K_MARGIN:g}, and the coupled loop's) leaves K/m < {USEFUL_BANDWIDTH:g} s⁻¹"
            f" in its heaviest; use dt ≤ {largest_dt:.3g} s"
        )
    K = scales.m_min * per_inertia
    Lambda = np.full(scales.m_min.size, min(LAMBDA, LAMBDA_MARGIN / dt))
    frequency = scales.adaptation_frequency(1.0)  # ω_a at Γ = I
    Gamma = GAMMA if frequency == 0.0 else min(GAMMA, (GAMMA_MARGIN / (dt * frequency)) ** 2)
    return {"K": K, "Lambda": Lambda, "Gamma": np.array([Gamma])}


def margin_warnings(
    scales: GainScales,
    dt: float,
    joint_names: Sequence[str],
    *,
    K: NDArray[np.float64] | None = None,
    Lambda: NDArray[np.float64] | None = None,
    Gamma: NDArray[np.float64] | None = None,
) -> list[str]:
    """Messages for the given gains that break the rule's margins (an empty list when all hold).

    Args:
        scales: :func:`gain_scales` of the model.
        dt: Control period in s.
        joint_names: Joint names in velocity order.
        K: Diagonal of K, shape (nv,), or None to skip.
        Lambda: Diagonal of Λ, shape (nv,), or None to skip.
        Gamma: Diagonal of Γ, shape (ℓ,), or None to skip.
    """
    out = []
    if K is not None:
        x = dt * K / scales.m_min
        for i in np.flatnonzero(x > K_MARGIN * _SLACK).tolist():
            m = scales.m_min[i]
            out.append(
                f"K = {K[i]:.3g} N·m·s/rad on joint {joint_names[i]!r} gives Δt·K/m = {x[i]:.3g} over the margin"
                f" {K_MARGIN:g} (smallest effective inertia m = {m:.3g} kg·m², dt = {dt:g} s): the sampled loop"
                f" may be unstable; use K ≤ {K_MARGIN * m / dt:.3g} or dt ≤ {K_MARGIN * m / K[i]:.3g} s"
            )
    rate = scales.loop_rate(K) if K is not None else 0.0
    if dt * rate > COUPLED_MARGIN * _SLACK:  # the rule's own K sits on the margin, to rounding
        out.append(
            f"K gives Δt·λmax(D⁻¹K) = {dt * rate:.3g} over the coupled r-loop's margin {COUPLED_MARGIN:g}"
            f" (dt = {dt:g} s): the sampled loop may oscillate or be unstable; scale K by"
            f" {COUPLED_MARGIN / (dt * rate):.3g} or use dt ≤ {COUPLED_MARGIN / rate:.3g} s"
        )
    if Lambda is not None:
        for i in np.flatnonzero(dt * Lambda > LAMBDA_MARGIN).tolist():
            largest_dt = LAMBDA_MARGIN / Lambda[i]
            out.append(
                f"Lambda = {Lambda[i]:.3g} 1/s on joint {joint_names[i]!r} gives Δt·Λ = {dt * Lambda[i]:.3g} over the"
                f" margin {LAMBDA_MARGIN:g}: use Lambda ≤ {LAMBDA_MARGIN / dt:.3g} or dt ≤ {largest_dt:.3g} s"
            )
    if Gamma is not None and scales.Y.size:
        frequency = scales.adaptation_frequency(Gamma)
        if dt * frequency > GAMMA_MARGIN:
            largest = float(np.max(Gamma)) * (GAMMA_MARGIN / (dt * frequency)) ** 2
            out.append(
                f"Gamma up to {float(np.max(Gamma)):.3g} makes the adaptation loop ω_a = {frequency:.3g} rad/s,"
                f" Δt·ω_a = {dt * frequency:.3g} over the margin {GAMMA_MARGIN:g} (dt = {dt:g} s): the sampled"
                f" adaptation may diverge; use Gamma ≤ {largest:.3g}"
            )
    return out
