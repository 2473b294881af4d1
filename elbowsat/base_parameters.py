r"""Base-parameter reduction: the identifiable combinations of the standard inertial parameters.

The joint-torque regressor W(q, q̇, q̈) of a model, with W π = RNEA(q, q̇, q̈), has 10 columns per
body, but only its rank r of them are independent: some parameters never act (a body's mass
along its own joint axis, say) and others act only in fixed combinations. With the independent
columns I and the dependent ones J, W_J = W_I β for a constant β, hence

.. math:: W \pi = W_I (\pi_I + \beta\, \pi_J) = W_I\, \theta_b,

and θ_b = T π with T = [I β] (columns rearranged) are the *base parameters*. The reduction is
found numerically, from W stacked over a deterministic (Halton) set of states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg
from numpy.typing import NDArray

from elbowsat._validation import readonly
from elbowsat.configurations import configuration_from_unit, halton_points
from elbowsat.inertial import standard_parameter_names

__all__ = ["BaseParameters", "base_parameters"]


@dataclass(frozen=True, eq=False)
class BaseParameters:
    """The map from the standard to the base parameters.

    Attributes:
        columns: Indices of the independent standard columns, ascending, shape (r,).
        T: Map θ_b = T π from standard parameters π, shape (r, 10 N).
        names: Name of the standard parameter behind each base parameter, length r; a trailing
            ``+…`` marks a base parameter that combines it with others (its row of T).
    """

    columns: NDArray[np.intp]
    T: NDArray[np.float64]
    names: tuple[str, ...]

    @property
    def count(self) -> int:
        """Number r of base parameters."""
        return int(self.columns.size)

    def reduce(self, standard: NDArray[np.float64]) -> NDArray[np.float64]:
        """Base parameters θ_b = T π of a standard parameter vector π, shape (r,)."""
        return np.asarray(self.T @ standard)


def base_parameters(model: pin.Model, samples: int | None = None, rtol: float = 1e-9) -> BaseParameters:
    """Find the base parameters of ``model`` numerically.

    Args:
        model: Pinocchio model.
        samples: Number of states stacked; default ``max(40, 8 nv)``.
        rtol: Relative tolerance on the diagonal of the pivoted QR factor for the rank.

    Returns:
        The :class:`BaseParameters` of the model.
    """
    data = model.createData()
    n_std = 10 * (model.njoints - 1)
    count = samples or max(40, 8 * model.nv)
    points = halton_points(3 * model.nv, count)
    rows = []
    for point in points:
        q = configuration_from_unit(model, point[: model.nv])
        v = 4.0 * point[model.nv : 2 * model.nv] - 2.0  # [rad/s]
        a = 4.0 * point[2 * model.nv :] - 2.0  # [rad/s²]
        rows.append(np.array(pin.computeJointTorqueRegressor(model, data, q, v, a)).reshape(model.nv, -1))
    W = np.vstack(rows)
    scale = np.linalg.norm(W, axis=0)
    inert = scale <= 1e-10 * scale.max()  # parameters that never act (rounding noise only)
    W[:, inert] = 0.0
    scale[inert] = 1.0
    _, R, perm = scipy.linalg.qr(W / scale, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    rank = int(np.sum(diag > rtol * diag[0]))
    independent = np.sort(perm[:rank]).astype(np.intp)
    dependent = np.setdiff1d(np.arange(n_std), independent)
    beta, *_ = np.linalg.lstsq(W[:, independent], W[:, dependent], rcond=None)
    T = np.zeros((rank, n_std))
    T[:, independent] = np.eye(rank)
    T[:, dependent] = beta
    T[np.abs(T) < 1e-10] = 0.0
    names = standard_parameter_names(model)
    return BaseParameters(
        columns=readonly(independent),
        T=readonly(T),
        names=tuple(
            names[i] if np.count_nonzero(T[row]) == 1 else f"{names[i]}+…" for row, i in enumerate(independent)
        ),
    )
