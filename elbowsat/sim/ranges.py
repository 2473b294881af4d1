"""How long a run's joints spent outside their URDF ranges, and the one warning line that says so.

The plant lets a joint pass its range unless ``[plant] joint_limits = "stop"``
(:mod:`elbowsat.plants.end_stop`); either way the run reports it. Counted over the recorded samples
of q: ``outside_range_time_s`` in ``metrics.json`` is their number × dt × ``log_every``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

__all__ = ["outside_range", "range_warning"]


def outside_range(model: pin.Model, q: NDArray[np.float64]) -> dict[str, Any]:
    """The run's excursions past the ranges of ``model``'s one-coordinate joints with finite limits.

    Args:
        model: The arm's model (its position limits).
        q: The recorded configurations, shape (steps, nq).

    Returns:
        ``outside_range_samples``: recorded samples with some joint outside its range (past it by
        more than 10⁻⁹ of the range); ``range_excess``: for each joint that left its range, the
        furthest it went past it in rad (m for prismatic joints), and the range, by joint name.
    """
    excess: dict[str, dict[str, float]] = {}
    outside = np.zeros(len(q), dtype=bool)
    for i in range(1, model.njoints):
        if model.nqs[i] != 1 or model.nvs[i] != 1:
            continue
        k = model.idx_qs[i]
        lo, hi = float(model.lowerPositionLimit[k]), float(model.upperPositionLimit[k])
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi) or not len(q):
            continue
        x = q[:, k]
        past = np.maximum(x - hi, lo - x)  # [rad], > 0 outside
        slack = 1e-9 * max(1.0, hi - lo)
        beyond = past > slack
        if beyond.any():
            outside |= beyond
            excess[str(model.names[i])] = {"past_by": float(np.nanmax(past)), "lower": lo, "upper": hi}
    return {"outside_range_samples": int(outside.sum()), "range_excess": excess}


def range_warning(report: dict[str, Any], seconds: float) -> str | None:
    """One line naming the joints that left their range, how far and for how long; None if none did."""
    excess = report["range_excess"]
    if not excess:
        return None
    joints = ", ".join(
        f"{name!r} ({e['past_by']:.3g} past [{e['lower']:.3g}, {e['upper']:.3g}])" for name, e in excess.items()
    )
    return (
        f"joints left their URDF range for {seconds:.3g} s of the run: {joints}; the plant has no end stops,"
        ' [plant] joint_limits = "stop" adds them (the controllers are told nothing of either)'
    )
