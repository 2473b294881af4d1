"""Gains of the adaptive saturated controller, frozen and validated when built."""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from elbowsat._validation import as_vector, readonly
from elbowsat.exceptions import InvalidGainError, SamplingMarginWarning, ShapeError
from elbowsat.models.effective_inertia import joint_names
from elbowsat.models.regressor import Regressor

__all__ = ["PAPER_GAINS", "AdaptiveSaturatedGains", "gain_values"]

#: The paper's Section 4 gains that differ from the defaults of :class:`AdaptiveSaturatedGains`.
PAPER_GAINS: Mapping[str, Any] = MappingProxyType(
    {"Lambda": 1.0, "K": (15.0, 3.0), "Gamma": 0.2, "k2": 0.03, "k3": 5.0, "theta_hat0_scale": 0.5}
)
#: Leakage rate Γ k2 of (27) in Section 4 (Γ = 0.2, k2 = 0.03), in 1/s; kept by the defaults.
_PAPER_LEAKAGE_RATE = 0.2 * 0.03
#: Leakage k2 k3 of ζ̂ in (28) in Section 4 (k2 = 0.03, k3 = 5), in 1/s; kept by the defaults.
_PAPER_ZETA_LEAKAGE = 0.03 * 5.0
#: Gains that :meth:`AdaptiveSaturatedGains.completed` chooses from the model when left at None.
_FROM_MODEL = ("Lambda", "K", "Gamma", "k2", "k3")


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
    """A positive diagonal gain as a read-only array: 0-d for a scalar (the same on every entry), else its diagonal."""
    array = np.array(gain_values(value, name), dtype=float)
    if array.ndim > 1 or (array.ndim == 1 and array.size == 0):
        raise ShapeError(f"{name} must be a scalar or a vector (its diagonal), got shape {array.shape}")
    if not np.all(np.isfinite(array)) or np.any(array <= 0):
        raise InvalidGainError(f"{name} must be positive, got {array.tolist()}")
    return readonly(array)


@dataclass(frozen=True, eq=False)
class AdaptiveSaturatedGains:
    r"""Gains of the adaptive saturated controller, eqs (5), (16), (24)–(28).

    Matrix gains are diagonal: give a scalar (the same on every joint) or the whole diagonal, one
    entry per joint (per parameter for Γ); a list of another length is refused when the controller
    is built. Λ, K, Γ, k2 and k3 left at None are chosen by the controller from its model and
    period (:meth:`completed`, with the sampling-aware rule of :mod:`elbowsat.controllers.sampling`);
    the paper's Section 4 values are :meth:`paper`.

    Attributes:
        Lambda: Λ of (5), in 1/s, scalar or shape (nv,); None: 5 (no motion known); a scenario gives
            the rule's Λ for its move, 5–30 s⁻¹ (:func:`~elbowsat.controllers.sampling.motion_lambda`).
        K: K of (16) and (26), in N·m·s/rad, scalar or shape (nv,); None: from the effective inertias.
        Gamma: Γ of (27), scalar or shape (ℓ,); None: from the adaptation loop's frequency.
        Psi0: Nominal input scaling Ψ0 of (10), scalar or shape (nv,).
        k1: Adaptation gain of ζ̂ in (28).
        k2: Leakage of θ̂ in (27) and of ζ̂ in (28); None: 0.002, the paper's leakage rate Γ k2 = 0.006 s⁻¹
            at the rule's Γ = 3 (less where the rule lowers Γ, so that adaptation still outweighs it).
        k3: Extra leakage of ζ̂ in (28); None: 0.15 / k2, the paper's k2 k3.
        k4: Numerator of ε = k4 / (Φ + k5).
        k5: Offset of ε = k4 / (Φ + k5), positive.
        b: Gain of Φ in (24), b ≥ 1.
        zeta_hat0: ζ̂(0), not given in the paper (ERRATA 11), default 0.
        theta_hat0: θ̂(0), shape (ℓ,); ``None`` takes ``theta_hat0_scale`` × the URDF's parameters.
        theta_hat0_scale: Fraction of the URDF's parameters used as θ̂(0) when ``theta_hat0`` is None;
            default 1 (the URDF's own values). The paper's θ̂(0) is 0.5 θ.
        nominal_scale: Inertial parameters of the nominal model (D0, C0 of (16)) as a fraction of the
            URDF's (ERRATA 12).
        loop_gain: Bound c < 1 on the gain of the loop v → δ → Φ → v that ``proposed`` solves at
            each sample; ζ̂ is projected to keep it (not used by ``literal``).

    Raises:
        InvalidGainError: If a gain is not positive (Lemma 1 needs only K ≻ 0, ERRATA 14), b < 1,
            or the loop-gain condition 0 < loop_gain < 1 fails.
    """

    Lambda: ArrayLike | None = None
    K: ArrayLike | None = None
    Gamma: ArrayLike | None = None
    Psi0: ArrayLike = 1.0
    k1: float = 1.0
    k2: float | None = None
    k3: float | None = None
    k4: float = 2.0
    k5: float = 0.1
    b: float = 2.0
    zeta_hat0: float = 0.0
    theta_hat0: ArrayLike | None = None
    theta_hat0_scale: float = 1.0
    nominal_scale: float = 0.75
    loop_gain: float = 0.5

    def __post_init__(self) -> None:
        for name in ("Lambda", "K", "Gamma", "Psi0"):  # K ≻ 0 is all that Lemma 1 needs (ERRATA 14)
            if getattr(self, name) is not None:
                object.__setattr__(self, name, positive_diagonal(getattr(self, name), name))
        scalars = ("k1", "k2", "k3", "k4", "k5", "b", "zeta_hat0", "theta_hat0_scale", "nominal_scale", "loop_gain")
        for name in scalars:
            if getattr(self, name) is not None:
                object.__setattr__(self, name, float(gain_values(getattr(self, name), name, scalar=True)))
        for name in ("k1", "k2", "k3", "k4", "k5", "nominal_scale"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value > 0):
                raise InvalidGainError(f"{name} must be positive, got {value}")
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

    @classmethod
    def paper(cls, **overrides: Any) -> AdaptiveSaturatedGains:
        """The gains of Section 4: :data:`PAPER_GAINS` over the defaults of the others.

        Λ = I, K = diag(15, 3), Γ = 0.2 I, Ψ0 = I, k1..k5 = 1, 0.03, 5, 2, 0.1, b = 2, θ̂(0) = 0.5 θ.
        They are the elbow's own (K has two entries). The shipped ``planar_elbow`` scenario spells
        the same values out in its ``[controller]`` table (``tests/controllers/test_gains.py`` holds the two equal).
        """
        return cls(**{**PAPER_GAINS, **overrides})

    @property
    def complete(self) -> bool:
        """Whether every gain is set (none left for :meth:`completed` to choose)."""
        return all(getattr(self, name) is not None for name in _FROM_MODEL)

    def given(self) -> dict[str, Any]:
        """The gains that are set, by name (those left at None are missing)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}

    @classmethod
    def for_model(
        cls, model: pin.Model, *, dt: float = 0.001, regressor: Regressor | None = None, **overrides: Any
    ) -> AdaptiveSaturatedGains:
        """Default gains for ``model`` at the period ``dt``: ``cls(**overrides).completed(model, dt, regressor)``.

        Args:
            model: Pinocchio model.
            dt: Control period in s.
            regressor: The controller's regressor (for Γ); default: the base-parameter one.
            overrides: Gains that replace the defaults.
        """
        return cls(**overrides).completed(model, dt=dt, regressor=regressor)

    def completed(self, model: pin.Model, *, dt: float, regressor: Regressor | None = None) -> AdaptiveSaturatedGains:
        """These gains with Λ, K, Γ, k2 and k3 chosen from ``model`` and ``dt`` where they are None.

        The rule is that of :mod:`elbowsat.controllers.sampling` (the same for every model, the
        elbow included, and shared by every controller). k2 = 0.002 gives the paper's leakage rate
        Γ k2 = 0.006 s⁻¹ of (27) at the rule's Γ = 3, and k3 = 0.15 / k2 the paper's leakage k2 k3 of
        ζ̂ in (28). (A leakage rate kept at 0.006 s⁻¹ where the rule lowers Γ would outweigh the
        adaptation and pull θ̂ toward 0 unopposed, 4 % in 6 s.) A given
        K, Λ or Γ that breaks the rule's margin is kept, with a
        :class:`~elbowsat.exceptions.SamplingMarginWarning` that gives the figures.

        Args:
            model: Pinocchio model with the URDF's parameters.
            dt: Control period in s.
            regressor: The controller's regressor; default: the base-parameter one of ``model``.

        Raises:
            InvalidGainError: If no sampling-aware K exists at ``dt`` (see
                :func:`~elbowsat.controllers.sampling.default_gains`), or D(q) is singular.
        """
        from elbowsat.controllers import sampling
        from elbowsat.models.regressor import make_regressor

        if not (np.isfinite(dt) and dt > 0):
            raise InvalidGainError(f"dt must be a positive period in s, got {dt}")
        regressor = regressor if regressor is not None else make_regressor(model, "base")
        names = joint_names(model)
        scales = sampling.gain_scales(model, regressor)
        values = self.given()
        if not self.complete:
            defaults = sampling.default_gains(scales, dt, names)
            for name in ("Lambda", "K", "Gamma"):
                values.setdefault(name, defaults[name] if name != "Gamma" else float(defaults[name][0]))
        values.setdefault("k2", _PAPER_LEAKAGE_RATE / sampling.GAMMA)
        values.setdefault("k3", _PAPER_ZETA_LEAKAGE / float(values["k2"]))
        gains = type(self)(**values)
        given = self.given()
        # a Γ of another length than this regressor's is for the controller to refuse (pd-gravity has none)
        gamma = given.get("Gamma")
        fits = gamma is not None and np.size(gamma) in (1, regressor.count)
        for message in sampling.margin_warnings(
            scales,
            dt,
            names,
            K=broadcast(gains.K, model.nv, "K") if "K" in given else None,
            Lambda=broadcast(gains.Lambda, model.nv, "Lambda") if "Lambda" in given else None,
            Gamma=broadcast(gains.Gamma, regressor.count, "Gamma") if fits else None,
        ):
            warnings.warn(message, SamplingMarginWarning, stacklevel=3)
        return gains

    def resolved(self, nv: int, n_params: int) -> dict[str, NDArray[np.float64]]:
        """Diagonal gains broadcast to the model's sizes: Λ, K, Ψ0 of shape (nv,), Γ of shape (ℓ,).

        Raises:
            InvalidGainError: If a gain is still None (see :meth:`completed`).
            ShapeError: If a diagonal has neither one value nor one entry per joint (parameter).
        """
        missing = [name for name in _FROM_MODEL if getattr(self, name) is None]
        if missing:
            raise InvalidGainError(f"gains {missing} are not set: complete them with .completed(model, dt=...)")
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
    """A diagonal gain as ``size`` entries, read-only: a scalar is repeated, a list must have ``size`` entries.

    Raises:
        ShapeError: If a list has another length (a one-entry list is not broadcast).
    """
    array = np.asarray(value, dtype=float)
    if array.ndim == 1 and array.size != size:
        raise ShapeError(
            f"{name} must be a scalar or have {size} entries (one per joint or parameter), got {array.size}:"
            f" give {name} = {float(array.ravel()[0]) if array.size else 1.0:g} for the same value everywhere"
        )
    return readonly(as_vector(array, size, name))
