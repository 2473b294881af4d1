r"""Sampling-aware default gains: K, Λ and Γ from a model's inertia, its regressor and the period Δt.

Every controller runs at a period Δt with the torque held in between, and three of its loops are
sampled (the margins are those of a forward-Euler step of each loop, the worst case of the laws
here):

* the r-loop D ṙ = −K r of (5) and (26): per joint, with m_i the effective inertia of joint i
  (1 / (D⁻¹)_ii, the other joints free), r_{k+1} = (1 − Δt K_i/m_i) r_k, stable for
  Δt K_i/m_i < 2 and monotone below 1. The rule keeps

  .. math:: \Delta t\,K_i / m_{i,\min} \le 0.5

  at the lightest configuration of the joint and, with the joints coupled,

  .. math:: \Delta t\,\max_k \lambda_{\max}\big(D^{-1}(q_k)\,K\big) \le 0.8

  over the sampled configurations: inside the edge 1 of the monotone coupled loop
  r_{k+1} = (I − Δt D⁻¹K) r_k, for the robust term (24), which adds its own gain along r. The
  configurations are 1024: 64 missed the lightest poses of a light wrist (with the coupled bound
  at 1 over 64 of them, 6 of 24 random serial chains with light wrists did not settle or ran away;
  at 1 over 1024, 2 of 24; at 0.8 over 1024, none of 48);
* the sliding surface r = ṗ + Λp: Δt Λ_i ≤ 0.05;
* the adaptation loop of (27) (or Slotine–Li's θ̂): with D ṙ = Y θ̃ − K r and the estimate error
  moving as θ̃̇ = −Γ Yᵀ r, the two form an oscillator of frequency
  ω_a = √λmax(Γ Yᵀ D⁻¹ Y), which grows with the regressor's scale over the inertia. The rule
  keeps Δt ω_a ≤ 0.5 over 64 sampled states.

The defaults are then, per joint,

.. math::
    K_i = s\,m_{i,\min}\,\mathrm{clip}\Big(500\,\mathrm{s^{-1}},\ \frac{0.01\,\mathrm{s^{-1}}}{m_{i,\min}/m_{i,\max}},
          \ \frac{0.5}{\Delta t}\Big), \qquad
    \Gamma = \min\Big(3, \frac{0.5^2}{\Delta t^2\,\lambda^*}\Big),
    \quad \lambda^* = \max_k \lambda_{\max}\big(D^{-1} Y Y^\top\big)

with s ≤ 1 the largest factor that keeps the coupled bound, over Halton configurations in the
joint ranges (and, for λ*, q̇ = ω and ω̇ in [−1, 1] rad/s, rad/s²). The lower end of the clip
makes K useful at the heaviest configuration: K_i / m_i,max ≥ 0.01 s⁻¹, a time constant of at
most 100 s. Where the two ends cross (a joint whose effective inertia spans a ratio m_min/m_max
below Δt / 50 s, less where the coupled bound lowers K), no sampling-aware K exists: construction
fails, naming the joint and the largest Δt that works.

Λ depends on what the controller knows of the move before it starts (:func:`motion_lambda`): the
desired motion's peak torque demand d = max_i max_t |τ_i(q_d, q̇_d, q̈_d)| / ū_i on the nominal
model (d ≤ 1: the bounds allow the motion, as the controller sees it),

.. math::
    \Lambda = \min\Big(\frac{0.05}{\Delta t},\
        \mathrm{clip}\big(30\,\mathrm{s^{-1}} / \max(1, d)^3,\ 5\,\mathrm{s^{-1}},\ 30\,\mathrm{s^{-1}}\big)\Big),

and 5 s⁻¹ where the motion is not known (a controller built without a scenario). A steep surface
tracks a motion the bounds allow more tightly; once the bounds bind for long, it asks for a velocity
Λ‖p‖ the saturated arm cannot brake from, and overshoots. Measured with ``proposed`` (CHANGELOG,
issue 28): on the binding elbow family of docs/peers-study.md, Λ = 25 everywhere cost 2–3 × at ψ =
1.3 against Λ = 5; on the benchmark's held-out moves, Λ = 5 everywhere cost 2–4 × on free moves. The
demand rule keeps both. The free value, 30 s⁻¹, is a compromise inside the margin: on Panda with its
unknown 2 kg payload (whose moves bind only on the true plant, which d does not see), a fast move
(t_d = 0.4 s) keeps a joint saturated for most of the run from Λ = 30 on (not at 25), and Λ of 40–50
s⁻¹ cost the shipped ``panda_binding`` 5–10 × (measured with the coupled bound at 0.5); below 30 the
benchmark's free moves lose 5–25 %. The aim of K (500 s⁻¹, before the coupled bound) comes from
``elbowsat benchmark``'s tuning of the sliding-mode laws on training moves (docs/benchmark.md);
:meth:`AdaptiveSaturatedGains.paper` keeps the paper's gains, and on Panda and UR5 the rule keeps Γ
= 3.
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
    "motion_lambda",
]

#: Bandwidth K_i / m_i,min of the r-loop that the rule aims for [1/s].
K_PER_INERTIA = 500.0
#: Largest Δt K_i / m_i,min (the r-loop's margin, joint by joint).
K_MARGIN = 0.5
#: Largest Δt λmax(D⁻¹K) over the sampled configurations, inside the monotone coupled r-loop's 1.
COUPLED_MARGIN = 0.8
#: Configurations over which the effective inertias and D⁻¹ are taken (64 miss a light wrist's lightest poses).
INERTIA_SAMPLES = 1024
#: Smallest K_i / m_i,max [1/s]: the r-loop's time constant in the heaviest pose stays under 100 s.
USEFUL_BANDWIDTH = 0.01
#: Λ on a desired motion the bounds allow [1/s] (Δt Λ = 0.03 at 1 kHz, inside the margin 0.05).
LAMBDA_FREE = 30.0
#: Λ where the motion asks for 6^⅓ ≈ 1.8 × ū or more, and where the motion is not known [1/s].
LAMBDA_BINDING = 5.0
#: Largest Δt Λ.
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
    "Lambda", 1.0, 100.0, source="1/s; default 5–30 by the move's demand: to twice the margin 0.05/Δt at 1 kHz (log)"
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
        # the nonzero eigenvalues of Γ Yᵀ D⁻¹ Y are those of D⁻¹ Y Γ Yᵀ (nv × nv); Y's states are D⁻¹'s first
        loops = self.minv[: len(self.Y)] @ (weighted @ np.swapaxes(self.Y, 1, 2))
        return math.sqrt(max(float(np.linalg.eigvals(loops).real.max()), 0.0))


def gain_scales(
    model: pin.Model,
    regressor: Regressor | None = None,
    samples: int | None = None,
    adaptation_samples: int = SAMPLES,
) -> GainScales:
    """The effective inertias of ``model`` and its regressor's scale, over deterministic Halton states.

    The configurations are those of :func:`~elbowsat.models.effective_inertia.effective_inertias`;
    each state of the regressor's scale adds q̇ = ω and ω̇ in [−1, 1] (rad/s, rad/s²) from the next
    2 nv Halton coordinates, at the first ``adaptation_samples`` configurations (a Halton sequence's
    prefix: the same configurations as the first D⁻¹).

    Args:
        model: Pinocchio model (the URDF's parameters: the controller's prior).
        regressor: The controller's regressor; None skips the adaptation scale.
        samples: Number of configurations for D⁻¹ and the effective inertias; None: :data:`INERTIA_SAMPLES`.
        adaptation_samples: Number of states for the regressor's scale, at most ``samples``.

    Raises:
        InvalidGainError: If D(q) is singular at a sampled configuration (a joint that carries no
            inertia), naming the joint.
    """
    samples = INERTIA_SAMPLES if samples is None else samples
    inertias = effective_inertias(model, samples)
    nv = model.nv
    Ys = []
    if regressor is not None:
        for unit in halton_points(3 * nv, min(adaptation_samples, samples)):  # first nv: the configurations'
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


def motion_lambda(demand: float | None, dt: float) -> float:
    r"""Λ of the rule, in 1/s, for a desired motion whose peak torque demand is ``demand`` × ū.

    .. math:: \Lambda = \min\big(0.05/\Delta t,\ \mathrm{clip}(30 / \max(1, d)^3,\ 5,\ 30)\big)

    Args:
        demand: max_i max_t |τ_i| / ū_i of the desired motion on the controller's nominal model
            (:func:`elbowsat.sim.feasibility.path_demand`); None where the motion is not known,
            which takes the binding value 5 s⁻¹.
        dt: Control period in s.
    """
    if demand is None or not math.isfinite(demand):
        aim = LAMBDA_BINDING
    else:
        aim = min(LAMBDA_FREE, max(LAMBDA_BINDING, LAMBDA_FREE / max(1.0, demand) ** 3))
    return min(aim, LAMBDA_MARGIN / dt)


def default_gains(scales: GainScales, dt: float, joint_names: Sequence[str]) -> dict[str, NDArray[np.float64]]:
    """The sampling-aware K, Λ (shape (nv,)) and Γ (shape (1,)) of the module's rule.

    Λ is that of a motion not known (:func:`motion_lambda` with no demand); a scenario, which knows
    its desired motion, gives the controller its own (:meth:`elbowsat.sim.Scenario.build`).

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
    Lambda = np.full(scales.m_min.size, motion_lambda(None, dt))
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
        for i in np.flatnonzero(dt * Lambda > LAMBDA_MARGIN * _SLACK).tolist():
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
