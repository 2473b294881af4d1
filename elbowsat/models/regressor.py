r"""The Slotine–Li regressor Y(q, q̇, ω, ω̇) of eq. (8).

.. math:: Y(q, \dot q, \omega, \dot\omega)\,\theta = D(q)\,\dot\omega + C(q, \dot q)\,\omega + G(q)

Pinocchio's ``computeJointTorqueRegressor`` gives the computed-torque regressor W(q, x, a) with
W π = D a + h(x, x) + G, where h(x, y) = Σ_jk c_ijk x_j y_k is the Christoffel form, symmetric
and bilinear in (x, y), with C(q, x) y = h(x, y). Polarization,

.. math:: h(\dot q, \omega) = h(\tfrac{\dot q + \omega}{2}, \tfrac{\dot q + \omega}{2})
          - h(\tfrac{\dot q - \omega}{2}, \tfrac{\dot q - \omega}{2}),

then gives the Slotine–Li regressor from two calls, the second on a gravity-free copy:

.. math:: Y = W(q, \tfrac{\dot q + \omega}{2}, \dot\omega) - W_{g=0}(q, \tfrac{\dot q - \omega}{2}, 0).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from elbowsat.exceptions import RobotError
from elbowsat.models.base_parameters import BaseParameters, base_parameters
from elbowsat.models.configurations import halton_points
from elbowsat.models.inertial import standard_parameter_names, standard_parameters, without_gravity

__all__ = ["REGRESSORS", "ElbowPaperRegressor", "Regressor", "SlotineLiRegressor", "make_regressor"]

#: Names accepted by :func:`make_regressor`.
REGRESSORS = ("base", "standard", "paper")


class Regressor(ABC):
    """A linear-in-the-parameters model Y(q, q̇, ω, ω̇) θ = D ω̇ + C(q, q̇) ω + G (eq. 8)."""

    #: Name of each parameter, length ℓ.
    names: tuple[str, ...]

    @property
    def count(self) -> int:
        """Number ℓ of parameters."""
        return len(self.names)

    @abstractmethod
    def __call__(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        omega: NDArray[np.float64],
        omega_dot: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Regressor Y of eq. (8), shape (nv, ℓ).

        Args:
            q: Configuration, shape (nq,).
            v: Velocity q̇ in rad/s, shape (nv,).
            omega: Reference velocity ω of eq. (7) in rad/s, shape (nv,).
            omega_dot: Its derivative ω̇ in rad/s², shape (nv,).
        """

    @abstractmethod
    def parameters(self, model: pin.Model) -> NDArray[np.float64]:
        """The parameter vector θ of ``model`` in this parameterisation, shape (ℓ,)."""


class SlotineLiRegressor(Regressor):
    """Slotine–Li regressor of eq. (8) for any Pinocchio model, from two regressor calls.

    Args:
        model: Pinocchio model.
        basis: Base-parameter reduction; ``None`` keeps the 10 standard parameters per body.
    """

    def __init__(self, model: pin.Model, basis: BaseParameters | None = None) -> None:
        self.model = model
        self.model_no_gravity = without_gravity(model)
        self._data = model.createData()
        self._data_no_gravity = self.model_no_gravity.createData()
        self._zero = np.zeros(model.nv)
        self.basis = basis
        self._columns = None if basis is None else basis.columns
        self.names = standard_parameter_names(model) if basis is None else basis.names

    def __call__(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        omega: NDArray[np.float64],
        omega_dot: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Regressor Y of eq. (8) by polarization, shape (nv, ℓ)."""
        half_sum = 0.5 * (v + omega)
        plus = pin.computeJointTorqueRegressor(self.model, self._data, q, half_sum, omega_dot)
        minus = pin.computeJointTorqueRegressor(
            self.model_no_gravity, self._data_no_gravity, q, half_sum - omega, self._zero
        )
        Y = np.reshape(plus - minus, (self.model.nv, -1))  # one joint: Pinocchio returns a 1-D row
        return Y if self._columns is None else Y[:, self._columns]

    def parameters(self, model: pin.Model) -> NDArray[np.float64]:
        """θ of ``model``: its standard parameters, reduced to base parameters if a basis is set."""
        standard = standard_parameters(model)
        return standard if self.basis is None else self.basis.reduce(standard)


class ElbowPaperRegressor(Regressor):
    r"""The paper's 5-parameter regressor (54) of the planar elbow, with ERRATA 2 applied.

    .. math::
        Y = \begin{bmatrix}
        \dot\omega_1 & 2c_2\dot\omega_1 + c_2\dot\omega_2 - s_2\dot q_2\omega_1
            - s_2(\dot q_1 + \dot q_2)\omega_2 & \dot\omega_2 & g\cos q_1 & g\cos(q_1+q_2) \\\\
        0 & c_2\dot\omega_1 + s_2\dot q_1\omega_1 & \dot\omega_1 + \dot\omega_2 & 0 & g\cos(q_1+q_2)
        \end{bmatrix}

    θ = (θ1, θ2, θ3, θ4, θ5) as in Table 1: θ1–θ3 in kg·m², θ4 and θ5 in kg·m (ERRATA 4).
    It is over-parameterised (θ2 = l1 θ5, ERRATA 7) but valid. Only for a planar 2R arm whose
    joint axes are horizontal and parallel and whose q = 0 is the horizontal arm.

    Args:
        model: The planar elbow's Pinocchio model (nq = nv = 2).
    """

    names = ("theta1", "theta2", "theta3", "theta4", "theta5")

    def __init__(self, model: pin.Model) -> None:
        if model.nq != 2 or model.nv != 2:
            raise RobotError(
                f"the paper's regressor (54) is for the 2-joint planar elbow, got nq={model.nq}, nv={model.nv}"
            )
        self.g = float(np.linalg.norm(model.gravity.linear))
        self._check_fits(model)

    def _check_fits(self, model: pin.Model) -> None:
        """Raise unless Y θ = D ω̇ + C ω + G holds for ``model`` (its kinematics must be (53)'s)."""
        data = model.createData()
        theta = self.parameters(model)
        for point in halton_points(8, 8):
            q, v, omega, omega_dot = (4.0 * point[k : k + 2] - 2.0 for k in (0, 2, 4, 6))
            D = pin.crba(model, data, q)
            D = np.triu(D) + np.triu(D, 1).T
            C = pin.computeCoriolisMatrix(model, data, q, v)
            truth = D @ omega_dot + C @ omega + pin.computeGeneralizedGravity(model, data, q)
            if not np.allclose(self(q, v, omega, omega_dot) @ theta, truth, rtol=1e-8, atol=1e-9):
                raise RobotError(
                    f"the paper's regressor (54) does not fit {model.name!r}: it needs the planar elbow's"
                    ' kinematics (horizontal parallel axes, links along x); use regressor = "base"'
                )

    def __call__(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        omega: NDArray[np.float64],
        omega_dot: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Regressor (54) with ERRATA 2, shape (2, 5)."""
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        g1, g12 = self.g * np.cos(q[0]), self.g * np.cos(q[0] + q[1])
        wd1, wd2 = omega_dot
        w1, w2 = omega
        y12 = 2 * c2 * wd1 + c2 * wd2 - s2 * v[1] * w1 - s2 * (v[0] + v[1]) * w2
        y22 = c2 * wd1 + s2 * v[0] * w1
        return np.array([[wd1, y12, wd2, g1, g12], [0.0, y22, wd1 + wd2, 0.0, g12]])

    def parameters(self, model: pin.Model) -> NDArray[np.float64]:
        """θ1..θ5 of a planar elbow model (Section 4), from its inertias.

        With l1 the distance between the joints, m2 c2 the first moment of link 2 about joint 2
        along the link and I_j the inertia of link j about its joint axis:
        θ1 = I_1 + I_2 + m2 l1², θ2 = l1 m2 c2, θ3 = I_2, θ4 = m1 c1 + m2 l1 and θ5 = m2 c2.
        """
        link1, link2 = model.inertias[1], model.inertias[2]
        l1 = float(np.linalg.norm(model.jointPlacements[2].translation))
        axis = np.array([0.0, 1.0, 0.0])
        inertia1 = float(axis @ (link1.inertia + link1.mass * _skew2(link1.lever)) @ axis)
        inertia2 = float(axis @ (link2.inertia + link2.mass * _skew2(link2.lever)) @ axis)
        first1 = link1.mass * float(link1.lever[0])
        first2 = link2.mass * float(link2.lever[0])
        return np.array(
            [inertia1 + inertia2 + link2.mass * l1**2, l1 * first2, inertia2, first1 + link2.mass * l1, first2]
        )


def _skew2(c: NDArray[np.float64]) -> NDArray[np.float64]:
    """−[c]×² = ‖c‖² I − c cᵀ, the parallel-axis term of a point at ``c``."""
    c = np.asarray(c, dtype=float)
    return np.asarray(float(c @ c) * np.eye(3) - np.outer(c, c))


def make_regressor(model: pin.Model, kind: str = "base") -> Regressor:
    """Build the regressor named ``kind``.

    Args:
        model: Pinocchio model.
        kind: ``"base"`` (Slotine–Li on the base parameters, the default), ``"standard"`` (all
            10 parameters per body) or ``"paper"`` (the elbow's 5-parameter (54)).
    """
    if kind == "base":
        return SlotineLiRegressor(model, base_parameters(model))
    if kind == "standard":
        return SlotineLiRegressor(model)
    if kind == "paper":
        return ElbowPaperRegressor(model)
    raise RobotError(f"unknown regressor {kind!r}: choose one of {', '.join(map(repr, REGRESSORS))}")
