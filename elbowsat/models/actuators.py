r"""The arm's actuators, one owner of their numbers: the bound ū of (2) and the input scaling Ψ of (1).

:class:`Actuators` is validated once, when it is built, with one error type
(:class:`~elbowsat.exceptions.ActuatorError`). It owns the clip of (2) and (15), :func:`saturate`;
the test of a torque at its bound, :func:`at_bound`; and the capacity ψ_i ū_i that the plant can
apply. The robot's record (:attr:`Robot.actuators <elbowsat.models.robots.Robot.actuators>`, Ψ = I)
comes from the URDF's ``effort`` or ``[plant] torque_limit``; the plant's carries the true Ψ
(``[plant] input_scaling``); the controllers read ū from the record they are given, and the
references and the MPC their Ψ. Crocoddyl's ``ActionModelAbstract``, the one owner of ``u_lb``,
``u_ub`` and ``has_control_limits``, is the model.

The compiled twins, in numba kernels that must stay self-contained for numba's disk cache, are
:func:`elbowsat.controllers.adaptive.kernel.saturate` and ``elbowsat.plants.rk4_kernel._actuate``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from elbowsat._validation import readonly
from elbowsat.exceptions import ActuatorError

__all__ = ["AT_BOUND", "Actuators", "at_bound", "saturate"]

#: |u_i| ≥ AT_BOUND ū_i counts as at the bound (saturated): ū less its last few bits of rounding.
AT_BOUND = 1.0 - 1e-9


def saturate(v: NDArray[np.float64], limit: NDArray[np.float64]) -> NDArray[np.float64]:
    r"""Saturation (15), with ERRATA 3 (the saturated branch is ū_i sgn v_i): the clip of (2).

    .. math::
        u_i = \begin{cases} \bar u_i \,\mathrm{sgn}(v_i), & |v_i| \ge \bar u_i \\
                            v_i, & |v_i| < \bar u_i \end{cases}

    Args:
        v: Required control in N·m, shape (nv,) (or (n, nv), row by row).
        limit: Bound ū in N·m, positive, shape (nv,).

    Returns:
        u with |u_i| ≤ ū_i, of the shape of ``v``. The deficit of (17) is δ = u − v.
    """
    return np.minimum(np.maximum(v, -limit), limit)  # np.clip's result, at a fifth of its cost


def at_bound(u: NDArray[np.float64], limit: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether each |u_i| is at its bound ū_i (to :data:`AT_BOUND`), of the shape of ``u``.

    Args:
        u: Applied torques in N·m, shape (nv,) or (n, nv).
        limit: Bound ū in N·m, shape (nv,).
    """
    return np.asarray(_at_or_above(u, limit * AT_BOUND))


def _at_or_above(u: NDArray[np.float64], threshold: NDArray[np.float64]) -> NDArray[np.bool_]:
    """The at-bound test, written once: |u_i| ≥ ``threshold``_i = ū_i :data:`AT_BOUND`.

    Args:
        u: Applied torques in N·m, shape (nv,) or (n, nv).
        threshold: ū :data:`AT_BOUND` in N·m, shape (nv,).
    """
    return np.abs(u) >= threshold


def _vector(value: ArrayLike, nv: int, name: str) -> NDArray[np.float64]:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ActuatorError(f"{name} must be a number or {nv} numbers, got {value!r}") from None
    if array.ndim == 0:
        array = np.full(nv, float(array))
    if array.shape != (nv,):
        raise ActuatorError(f"{name} must have {nv} entries, one per joint (nv = {nv}), got {array.size}")
    return array


def _checked_limit(limit: NDArray[np.float64]) -> NDArray[np.float64]:
    """``limit`` if every ū_i is positive and finite (the one check of ū)."""
    if not np.all(np.isfinite(limit) & (limit > 0)):
        raise ActuatorError(f"torque_limit must be positive finite numbers (ū in N·m), got {limit.tolist()}")
    return limit


def _checked_scaling(scaling: NDArray[np.float64]) -> NDArray[np.float64]:
    """``scaling`` if every ψ_i is positive and finite (Assumption 1, the one check of Ψ)."""
    if not np.all(np.isfinite(scaling) & (scaling > 0)):
        raise ActuatorError(
            f"input_scaling must be positive finite numbers (Ψ of Assumption 1), got {scaling.tolist()}"
        )
    return scaling


@dataclass(frozen=True, eq=False)
class Actuators:
    r"""The actuators of an arm: the bound ū of (2) and the input scaling Ψ of (1), diagonal.

    Build it with :meth:`of` (a scalar is broadcast to every joint). Both arrays are read-only
    copies; a new scaling is a new record (:meth:`with_scaling`).

    Attributes:
        limit: Bound ū_i of (2) per joint, in N·m (N for a prismatic joint), positive and finite, shape (nv,).
        scaling: Diagonal of Ψ, τ = Ψ u + w in (1), dimensionless, positive and finite (Assumption 1),
            shape (nv,).

    Raises:
        ActuatorError: If an entry is not finite or not positive, or the shapes differ.
    """

    limit: NDArray[np.float64]
    scaling: NDArray[np.float64]

    def __post_init__(self) -> None:
        limit, scaling = np.array(self.limit, dtype=float), np.array(self.scaling, dtype=float)
        if limit.ndim != 1 or scaling.shape != limit.shape:
            raise ActuatorError(
                f"torque_limit and input_scaling must be vectors of one length, got shapes {limit.shape} and"
                f" {scaling.shape}"
            )
        object.__setattr__(self, "limit", readonly(_checked_limit(limit)))
        object.__setattr__(self, "scaling", readonly(_checked_scaling(scaling)))

    @classmethod
    def of(cls, nv: int, limit: ArrayLike, scaling: ArrayLike = 1.0, *, where: str = "") -> Actuators:
        """The actuators of an arm with ``nv`` joints, from ū and Ψ given as numbers or one per joint.

        Args:
            nv: Number of joints (of velocity coordinates).
            limit: Bound ū in N·m, scalar or shape (nv,).
            scaling: Diagonal of Ψ, scalar or shape (nv,); default 1 (Ψ = I).
            where: Prefix of the names in an error message, such as ``"plant."`` in a scenario.

        Raises:
            ActuatorError: One line naming ``{where}torque_limit`` or ``{where}input_scaling``.
        """
        try:
            return cls(_vector(limit, nv, "torque_limit"), _vector(scaling, nv, "input_scaling"))
        except ActuatorError as exc:
            raise ActuatorError(f"{where}{exc}") from None

    @property
    def nv(self) -> int:
        """Number of joints."""
        return int(self.limit.shape[0])

    @property
    def capacity(self) -> NDArray[np.float64]:
        """ψ_i ū_i, the largest torque each joint applies, in N·m, shape (nv,)."""
        return self.scaling * self.limit

    def with_scaling(self, scaling: ArrayLike, *, where: str = "") -> Actuators:
        """The same bound with the input scaling Ψ = diag(``scaling``), scalar or shape (nv,).

        ū is not validated again: the new record shares this one's read-only ``limit``.

        Raises:
            ActuatorError: If ``scaling`` is invalid, naming ``{where}input_scaling``.
        """
        try:
            checked = readonly(_checked_scaling(_vector(scaling, self.nv, "input_scaling")))
        except ActuatorError as exc:
            raise ActuatorError(f"{where}{exc}") from None
        record = object.__new__(Actuators)
        object.__setattr__(record, "limit", self.limit)
        object.__setattr__(record, "scaling", checked)
        return record

    def clip(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        """The clip of (2) to ±ū, u = sat(v) of (15) (:func:`saturate`), in N·m."""
        return saturate(v, self.limit)

    @cached_property
    def _threshold(self) -> NDArray[np.float64]:
        return self.limit * AT_BOUND

    def at_bound(self, u: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether each |u_i| is at ū_i: :func:`at_bound`, with its threshold computed once (the simulator's loop)."""
        return _at_or_above(u, self._threshold)
