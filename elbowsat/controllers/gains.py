"""Gains of the adaptive saturated controller, frozen and validated when built."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from elbowsat._validation import as_vector, readonly
from elbowsat.configurations import configuration_from_unit, halton_points
from elbowsat.exceptions import InvalidGainError, ShapeError
from elbowsat.regressor import Regressor

__all__ = ["PAPER_MODEL_NAME", "AdaptiveSaturatedGains", "gain_values", "smallest_effective_inertia"]

#: Model name for which :meth:`AdaptiveSaturatedGains.for_model` returns the paper's own gains.
PAPER_MODEL_NAME = "planar_elbow"

#: Ratio of the default K_i to the smallest effective inertia of joint i: 60 s⁻¹ gives K = (14.8, 3.06)
#: on the elbow, the paper's (15, 3).
_K_PER_INERTIA = 60.0  # [1/s]
#: Configurations over which the effective inertias are taken (Halton points in the joint ranges).
_GAIN_SAMPLES = 64
#: Λ [1/s] and Γ of the defaults for models other than the elbow (see ``for_model``).
_GENERIC_LAMBDA = 5.0
_GENERIC_GAMMA = 3.0
#: Leakage rate Γ k2 of (27) in Section 4 (Γ = 0.2, k2 = 0.03), in 1/s; kept by the generic defaults.
_PAPER_LEAKAGE_RATE = 0.2 * 0.03
#: Floor on the default K_i, so that Lemma 1's 2 λmin(K) > λmax(Ψ0) holds with Ψ0 = I.
_K_FLOOR = 1.0  # [N·m·s/rad]


def gain_values(value: Any, name: str, scalar: bool = False) -> NDArray[np.float64]:
    """``value`` as floats; booleans, strings and other non-numbers raise naming ``name``."""
    flat = [value] if scalar else np.asarray(value, dtype=object).ravel()
    if not all(
        isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_)) for x in flat
    ):
        kind = "a number" if scalar else "a number or a list of numbers"
        raise InvalidGainError(f"gain {name} must be {kind}, got {value!r}")
    return np.asarray(value, dtype=float)


def positive_diagonal(value: Any, name: str) -> NDArray[np.float64]:
    """A positive diagonal gain as a read-only vector (a scalar stays a vector of length 1)."""
    array = np.atleast_1d(gain_values(value, name)).copy()
    if array.ndim != 1:
        raise ShapeError(f"{name} must be a scalar or a vector (its diagonal), got shape {array.shape}")
    if not np.all(np.isfinite(array)) or np.any(array <= 0):
        raise InvalidGainError(f"{name} must be positive, got {array.tolist()}")
    return readonly(array)


@dataclass(frozen=True, eq=False)
class AdaptiveSaturatedGains:
    r"""Gains of the adaptive saturated controller, eqs (5), (16), (24)–(28).

    Matrix gains are diagonal: give a scalar (the same on every joint) or the diagonal. Lengths
    are checked against the model when the controller is built.

    Attributes:
        Lambda: Λ of (5), in 1/s, scalar or shape (nv,).
        K: K of (16) and (26), in N·m·s/rad, scalar or shape (nv,).
        Gamma: Γ of (27), scalar or shape (ℓ,).
        Psi0: Nominal input scaling Ψ0 of (10), scalar or shape (nv,).
        k1: Adaptation gain of ζ̂ in (28).
        k2: Leakage of θ̂ in (27) and of ζ̂ in (28).
        k3: Extra leakage of ζ̂ in (28).
        k4: Numerator of ε = k4 / (Φ + k5).
        k5: Offset of ε = k4 / (Φ + k5), positive.
        b: Gain of Φ in (24), b ≥ 1.
        zeta_hat0: ζ̂(0), not given in the paper (ERRATA 11), default 0.
        theta_hat0: θ̂(0), shape (ℓ,); ``None`` takes ``theta_hat0_scale`` × the URDF's parameters.
        theta_hat0_scale: Fraction of the URDF's parameters used as θ̂(0) when ``theta_hat0`` is None.
            The paper's θ̂(0) is 0.5 θ.
        nominal_scale: Inertial parameters of the nominal model (D0, C0 of (16)) as a fraction of the
            URDF's (ERRATA 12).
        loop_gain: Bound c < 1 on the gain of the loop v → δ → Φ → v that ``proposed`` solves at
            each sample; ζ̂ is projected to keep it (not used by ``literal``).

    Raises:
        InvalidGainError: If a gain is not positive, b < 1, 2 λmin(K) ≤ λmax(Ψ0) (Lemma 1), or the
            loop-gain condition 0 < loop_gain < 1 fails.
    """

    Lambda: ArrayLike = 1.0
    K: ArrayLike = field(default_factory=lambda: (15.0, 3.0))
    Gamma: ArrayLike = 0.2
    Psi0: ArrayLike = 1.0
    k1: float = 1.0
    k2: float = 0.03
    k3: float = 5.0
    k4: float = 2.0
    k5: float = 0.1
    b: float = 2.0
    zeta_hat0: float = 0.0
    theta_hat0: ArrayLike | None = None
    theta_hat0_scale: float = 0.5
    nominal_scale: float = 0.75
    loop_gain: float = 0.5

    def __post_init__(self) -> None:
        for name in ("Lambda", "K", "Gamma", "Psi0"):
            object.__setattr__(self, name, positive_diagonal(getattr(self, name), name))
        for name in ("k1", "k2", "k3", "k4", "k5", "b", "zeta_hat0", "theta_hat0_scale", "nominal_scale", "loop_gain"):
            object.__setattr__(self, name, float(gain_values(getattr(self, name), name, scalar=True)))
        for name in ("k1", "k2", "k3", "k4", "k5", "nominal_scale"):
            value = float(getattr(self, name))
            if not (np.isfinite(value) and value > 0):
                raise InvalidGainError(f"{name} must be positive, got {value}")
            object.__setattr__(self, name, value)
        if not 0.0 < self.loop_gain < 1.0:
            raise InvalidGainError(
                f"the loop-gain condition needs 0 < loop_gain < 1 (a contraction), got {self.loop_gain}"
            )
        if not (np.isfinite(self.b) and self.b >= 1.0):
            raise InvalidGainError(f"b must be at least 1 (Lemma 2), got {self.b}")
        if not (np.isfinite(self.zeta_hat0) and self.zeta_hat0 >= 0):
            raise InvalidGainError(f"zeta_hat0 must be non-negative, got {self.zeta_hat0}")
        if not (np.isfinite(self.theta_hat0_scale) and self.theta_hat0_scale >= 0):
            raise InvalidGainError(f"theta_hat0_scale must be non-negative, got {self.theta_hat0_scale}")
        if self.theta_hat0 is not None:
            theta = np.atleast_1d(gain_values(self.theta_hat0, "theta_hat0")).copy()
            if theta.ndim != 1 or not np.all(np.isfinite(theta)):
                raise InvalidGainError(f"theta_hat0 must be a finite vector, got {self.theta_hat0}")
            object.__setattr__(self, "theta_hat0", readonly(theta))
        K, Psi0 = np.asarray(self.K), np.asarray(self.Psi0)
        if not 2.0 * K.min() > Psi0.max():
            raise InvalidGainError(
                f"Lemma 1 needs 2 λmin(K) > λmax(Ψ0), got 2·{K.min():g} ≤ {Psi0.max():g}: raise K or lower Psi0"
            )

    @classmethod
    def paper(cls, **overrides: Any) -> AdaptiveSaturatedGains:
        """The gains of Section 4: Λ = I, K = diag(15, 3), Γ = 0.2 I, Ψ0 = I, k1..k5 = 1, 0.03, 5, 2, 0.1, b = 2."""
        return cls(**overrides)

    @classmethod
    def for_model(cls, model: pin.Model, **overrides: Any) -> AdaptiveSaturatedGains:
        r"""Default gains for ``model``, scaled from its inertia.

        On the planar elbow (``model.name == "planar_elbow"``) these are the paper's gains. On any
        other model, θ̂(0) is the URDF's parameters (``theta_hat0_scale = 1``), Λ = 5 I s⁻¹ and
        Γ = 3 I, which track 2-kg payload moves on UR5 and Panda within 0.02 rad (the paper's
        Λ = I and Γ = 0.2 I are tuned to the elbow's light links). Γ = 3 I is where every adaptive
        law settles on unsaturated UR5 and Panda moves (with Γ = I, ``sadegh-horowitz`` keeps 0.09 rad
        on Panda). While the bounds bind, the adaptation and the model reference form a loop of about
        √(λ(Γ Yᵀ D0⁻¹ Ψ0 Y)) rad/s, a few hundred on Panda, which the implicit step of ``proposed``
        resolves at every period (a forward-Euler step of θ̂ diverged there at Γ = 3 I). k2 = 0.006 / Γ
        keeps the paper's leakage rate Γ k2 of (27); k1, k3, k4, k5 and b are the paper's; and

        .. math:: K_i = \max\Big(60\,\min_q \frac{1}{(D^{-1}(q))_{ii}},\ 1\Big)

        where 1/(D⁻¹)_ii is the effective inertia of joint i (the others free), minimised over
        64 Halton configurations in the joint ranges. On the elbow this rule gives (14.8, 3.06),
        the paper's (15, 3). Using the smallest effective inertia keeps the sampled r-loop
        D ṙ = −K r stable at 1 kHz near configurations where two joint axes align. The floor of
        1 N·m·s/rad keeps Lemma 1's condition with Ψ0 = I.

        Args:
            model: Pinocchio model.
            overrides: Gains that replace the defaults.
        """
        if model.name == PAPER_MODEL_NAME and model.nv == 2:
            return cls(**overrides)
        overrides.setdefault("theta_hat0_scale", 1.0)
        overrides.setdefault("Lambda", _GENERIC_LAMBDA)
        overrides.setdefault("Gamma", _GENERIC_GAMMA)
        # the leakage rate Γ k2 of (27) stays the paper's 0.2 × 0.03 = 0.006 s⁻¹
        overrides.setdefault("k2", _PAPER_LEAKAGE_RATE / float(np.max(np.atleast_1d(overrides["Gamma"]))))
        if "K" not in overrides:
            overrides["K"] = np.maximum(_K_PER_INERTIA * smallest_effective_inertia(model), _K_FLOOR)
        return cls(**overrides)

    def resolved(self, nv: int, n_params: int) -> dict[str, NDArray[np.float64]]:
        """Diagonal gains broadcast to the model's sizes: Λ, K, Ψ0 of shape (nv,), Γ of shape (ℓ,)."""
        out = {name: broadcast(getattr(self, name), nv, name) for name in ("Lambda", "K", "Psi0")}
        out["Gamma"] = broadcast(self.Gamma, n_params, "Gamma")
        return out

    def initial_estimate(self, regressor: Regressor, model: pin.Model) -> NDArray[np.float64]:
        """θ̂(0) for ``regressor``: ``theta_hat0``, else ``theta_hat0_scale`` × the parameters of ``model``.

        Raises:
            InvalidGainError: If ``theta_hat0`` does not have one entry per parameter.
        """
        if self.theta_hat0 is None:
            return readonly(self.theta_hat0_scale * regressor.parameters(model))
        theta0 = np.asarray(self.theta_hat0, dtype=float)
        if theta0.shape != (regressor.count,):
            raise InvalidGainError(
                f"theta_hat0 must have {regressor.count} entries for this regressor, got {theta0.size}"
            )
        return readonly(theta0.copy())

    def to_dict(self) -> dict[str, Any]:
        """The gains as plain Python values (lists for vectors), for JSON."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = value.tolist() if isinstance(value, np.ndarray) else value
        return out


def broadcast(value: Any, size: int, name: str) -> NDArray[np.float64]:
    """A diagonal gain broadcast to ``size`` entries, read-only; a length-1 gain is repeated."""
    array = np.asarray(value, dtype=float)
    return readonly(as_vector(array.ravel()[0] if array.size == 1 else array, size, name))


def smallest_effective_inertia(model: pin.Model, samples: int = _GAIN_SAMPLES) -> NDArray[np.float64]:
    """Min over configurations of 1 / (D⁻¹(q))_ii for each joint i, shape (nv,), in kg·m² (revolute).

    The configurations are deterministic Halton points in the joint ranges.
    """
    data = model.createData()
    smallest = np.full(model.nv, np.inf)
    for unit in halton_points(model.nv, samples):
        q = configuration_from_unit(model, unit)
        pin.computeMinverse(model, data, q)
        inverse_diag = np.diag(data.Minv).copy()
        smallest = np.minimum(smallest, 1.0 / inverse_diag)
    return smallest
