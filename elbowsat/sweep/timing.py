"""A controller's compute per sample, as a multiple of one ``pinocchio.rnea`` timed in the same instants.

A sweep with ``timing = true`` (and ``elbowsat benchmark``'s scoring) wraps each job's controller
in a :class:`ControllerTimer`: its ``prepare`` (a reference's offline solve) and every ``update``
are timed, and one ``pinocchio.rnea`` on the same model right after each ``update``. The ratio of
the two sums is robust to the machine's load, which changes during a run and between the jobs
of a sweep (a lone rnea timed in another process or at another time is not); the plant's step is
not counted. The run itself is unchanged: the wrapper returns what the controller returns.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pinocchio as pin

__all__ = ["TIMING_COLUMNS", "ControllerTimer"]

#: The columns that a timed job adds to its row.
TIMING_COLUMNS = ("controller_s_per_sample", "controller_rnea_ratio")


class ControllerTimer:
    """Times a controller's ``prepare`` and ``update`` calls, and one ``rnea`` after each update.

    The counts start again at each ``prepare`` (the simulator calls it once per run, after the
    warm-up sample that compiles a numba kernel).

    Args:
        controller: The controller; its ``prepare`` and ``update`` are replaced on the instance.
        model: The Pinocchio model the rnea runs on (the controller's robot), at q = neutral,
            q̇ = q̈ = 0.

    Attributes:
        seconds: Time in the controller's ``prepare`` and ``update`` calls, in s.
        rnea_seconds: Time in the rnea calls, one per ``update``, in s.
        calls: Number of ``update`` calls (samples).
    """

    def __init__(self, controller: Any, model: pin.Model) -> None:
        self.seconds, self.rnea_seconds, self.calls = 0.0, 0.0, 0
        update, prepare = controller.update, controller.prepare
        data = model.createData()
        q, zero = pin.neutral(model), np.zeros(model.nv)
        clock = time.perf_counter

        def timed_update(*args: Any) -> Any:
            tic = clock()
            out = update(*args)
            toc = clock()
            pin.rnea(model, data, q, zero, zero)
            self.rnea_seconds += clock() - toc
            self.seconds += toc - tic
            self.calls += 1
            return out

        def timed_prepare(*args: Any, **kwargs: Any) -> Any:
            # the run starts here: what came before (warm_up's compiling sample) is not counted
            self.seconds, self.rnea_seconds, self.calls = 0.0, 0.0, 0
            tic = clock()
            out = prepare(*args, **kwargs)
            self.seconds += clock() - tic
            return out

        controller.update = timed_update
        controller.prepare = timed_prepare

    @property
    def per_sample_s(self) -> float | None:
        """Controller time per sample in s (``prepare`` spread over the samples), None before any sample."""
        return self.seconds / self.calls if self.calls else None

    @property
    def rnea_ratio(self) -> float | None:
        """Controller time over rnea time: the compute per sample as a multiple of one rnea call."""
        return self.seconds / self.rnea_seconds if self.calls and self.rnea_seconds > 0 else None

    def row(self) -> dict[str, float | None]:
        """The :data:`TIMING_COLUMNS` of a job's row."""
        return dict(zip(TIMING_COLUMNS, (self.per_sample_s, self.rnea_ratio), strict=True))
