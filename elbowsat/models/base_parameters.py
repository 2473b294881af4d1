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

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg
from numpy.typing import NDArray

from elbowsat._validation import readonly
from elbowsat.exceptions import ResourceError
from elbowsat.models.configurations import configuration_from_unit, halton_points
from elbowsat.models.inertial import standard_parameter_names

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


#: Relative torque below which a direction of the parameters counts as not identifiable (see below).
RANK_TOLERANCE = 1e-10


def base_parameters(model: pin.Model, samples: int | None = None, rtol: float = RANK_TOLERANCE) -> BaseParameters:
    r"""Find the base parameters of ``model`` numerically.

    The rank is decided on the regressor in physical units: each standard column j is scaled by
    the size s_j of its parameter on the model (a body's mass m, first moments m·ℓ and inertias
    m·ℓ², with ℓ its distance scale, the norm of its centre of mass or of its joint placement), so
    that W diag(s) is the torque each parameter makes at its own size. A direction of the
    parameters is kept when the torque it makes is at least ``rtol`` times the largest. In these
    units, over every arm of example-robot-data (up to 48 joints), the directions that only
    rounding moves sit below 10⁻¹³ and the smallest real ones above 3·10⁻⁸ (tiago; 3·10⁻⁷ on
    talos_left_arm); the default 10⁻¹⁰ sits between them, two orders or more from each. Scaled by
    the columns' norms instead (the earlier rule), rounding directions reached 10⁻¹⁰ … 3·10⁻¹² on
    kinova and so100, next to a fixed 10⁻⁹.

    Which columns form the base set is chosen among the columns scaled to unit norm (the first
    ``rank`` pivots there), as before the physical tolerance, so that the base parameters, and the
    adaptation gain Γ that acts on them, stay those of earlier rounds.

    The pivoted QRs run single-threaded (``threadpoolctl``): on these small, tall matrices the
    threads of a multi-threaded BLAS cost more than they save (Panda: 100 ms median, 0.9 s worst
    multi-threaded, 9.5 ms single-threaded).

    Args:
        model: Pinocchio model.
        samples: Number of states stacked; default ``max(40, 8 nv)``.
        rtol: Relative torque below which a direction counts as not identifiable.

    Returns:
        The :class:`BaseParameters` of the model.
    """
    from threadpoolctl import threadpool_limits

    n_std = 10 * (model.njoints - 1)
    count = samples or max(40, 8 * model.nv)
    with threadpool_limits(limits=1):
        check_cost(model.nv, count * model.nv, n_std)
        blocks = _regressor_blocks(model, count, max(1, n_std // max(model.nv, 1)))
        if count * model.nv * n_std * 8 <= DIRECT_BYTES:
            W = np.vstack(list(blocks))
        else:  # streamed: W = Q R with Q orthonormal, so R has W's column norms, pivots and least squares
            W = np.zeros((0, n_std))
            for block in blocks:
                W = scipy.linalg.qr(np.vstack([W, block]), mode="r", check_finite=False)[0][:n_std]
        norms = np.linalg.norm(W, axis=0)
        inert = norms <= 1e-10 * norms.max()  # parameters that never act (rounding noise only)
        W[:, inert] = 0.0
        norms[inert] = 1.0
        # the rank, on torques in physical units
        _, R, _ = scipy.linalg.qr(W * parameter_scales(model), mode="economic", pivoting=True)
        diag = np.abs(np.diag(R))
        rank = int(np.sum(diag > rtol * diag[0]))
        # which columns: the first pivots of the columns scaled to unit norm (each parameter's
        # sensitivity), so that the base set, and Γ acting on it, does not depend on the units
        _, _, perm = scipy.linalg.qr(W / norms, mode="economic", pivoting=True)
        independent = np.sort(perm[:rank]).astype(np.intp)
        dependent = np.setdiff1d(np.arange(n_std), independent)
        beta, *_ = np.linalg.lstsq(W[:, independent], W[:, dependent], rcond=None)
    T = np.zeros((rank, n_std))  # θ_b = T π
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


#: Largest stacked regressor, in bytes, built whole; a larger one is reduced block by block to its R factor.
DIRECT_BYTES = 256 * 2**20
#: Flop rates of the reduction, measured (see :func:`estimate_seconds`): the whole regressor, and block by block.
DIRECT_RATE = 2e9
STREAMED_RATE = 12e9
#: Longest base-parameter reduction allowed, in s of estimated wall time: a larger model is refused.
MAX_SECONDS = 600.0


def _regressor_blocks(model: pin.Model, count: int, per_block: int) -> Iterator[NDArray[np.float64]]:
    """W(q, q̇, q̈) at ``count`` Halton states, ``per_block`` states stacked at a time, shape (·, 10 N)."""
    data = model.createData()
    points = halton_points(3 * model.nv, count)
    for start in range(0, count, per_block):
        rows = []
        for point in points[start : start + per_block]:
            q = configuration_from_unit(model, point[: model.nv])
            v = 4.0 * point[model.nv : 2 * model.nv] - 2.0  # [rad/s]
            a = 4.0 * point[2 * model.nv :] - 2.0  # [rad/s²]
            rows.append(np.array(pin.computeJointTorqueRegressor(model, data, q, v, a)).reshape(model.nv, -1))
        yield np.vstack(rows)


def estimate_seconds(rows: int, columns: int) -> float:
    """Wall time of the reduction of a ``rows`` × ``columns`` regressor, in s: 4 m n² flops at a measured rate.

    The cost is that of Householder QRs, 4 m n² flops (m rows, n columns; as nv⁴, since m = 8 nv²
    and n = 10 nv). The rates are what serial chains reached on the 2-core development machine,
    single-threaded and shared: :data:`DIRECT_RATE` for the whole regressor's two pivoted QRs
    (nv = 40, 60), :data:`STREAMED_RATE` block by block (nv = 80 to 120, 12–20 Gflop/s), where the big
    factorisation has no pivoting. A fixed rate makes the limit the same on every run (a rate timed
    on a busy machine moved it tenfold); a faster machine finishes sooner than estimated.
    """
    rate = DIRECT_RATE if rows * columns * 8 <= DIRECT_BYTES else STREAMED_RATE
    return 4.0 * rows * columns**2 / rate


def check_cost(nv: int, rows: int, columns: int) -> None:
    """Refuse a reduction estimated above :data:`MAX_SECONDS`, before any regressor is stacked.

    Its memory is bounded: at most :data:`DIRECT_BYTES` for a whole regressor, else the blocks and
    an n × n factor (32 MB for nv = 200).

    Raises:
        ResourceError: With the estimate, the limit and the fix.
    """
    seconds = estimate_seconds(rows, columns)
    if seconds > MAX_SECONDS:
        raise ResourceError(
            f"nv = {nv}: the base-parameter reduction would factor a {rows:,} × {columns:,} regressor, about"
            f" {seconds:.3g} s, above the limit of {MAX_SECONDS:.0f} s (it grows as nv⁴): lock joints"
            ' (locked_joints), set [controller] regressor = "standard" (no reduction), or use a controller'
            " without a regressor (pd-gravity, computed-torque)"
        )


def parameter_scales(model: pin.Model) -> NDArray[np.float64]:
    """The physical size of each standard parameter of ``model``, shape (10 N,), in their units.

    Per body, in Pinocchio's order (m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz): its mass
    m, then m ℓ for the first moments and m ℓ² for the inertias, with ℓ the larger of the norm of its
    centre of mass and of its joint's placement (1 mm at least). A massless body gets the scales of the
    arm's mean body, so that its columns, which never act, stay out of the rank.
    """
    sizes = []
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        length = max(float(np.linalg.norm(inertia.lever)), float(np.linalg.norm(model.jointPlacements[j].translation)))
        sizes.append((float(inertia.mass), max(length, 1e-3)))
    masses = np.array([m for m, _ in sizes])
    mean = float(masses[masses > 0].mean()) if np.any(masses > 0) else 1.0
    out = []
    for mass, length in sizes:
        m = mass if mass > 0 else mean
        out.extend([m] + [m * length] * 3 + [m * length**2] * 6)
    return np.asarray(out)
