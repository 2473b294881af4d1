"""The trajectory interface and the reference record."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

__all__ = ["Reference", "Trajectory"]


class Reference(NamedTuple):
    """Desired motion at one instant.

    Attributes:
        q: Desired configuration q_d, shape (nq,).
        v: Desired velocity q̇_d in rad/s, shape (nv,).
        a: Desired acceleration q̈_d in rad/s², shape (nv,).
    """

    q: NDArray[np.float64]
    v: NDArray[np.float64]
    a: NDArray[np.float64]


class Trajectory(ABC):
    """A desired motion t ↦ (q_d, q̇_d, q̈_d), defined for every t ≥ 0."""

    #: Name under which scenarios select the trajectory.
    kind: str = ""

    @abstractmethod
    def __call__(self, t: float) -> Reference:
        """The reference at time ``t`` in s."""

    def sample(self, times: NDArray[np.float64]) -> Reference:
        """The references at every time of ``times`` at once, stacked by row (the simulator's grid).

        Row k is ``self(times[k])`` bit for bit. This default calls :meth:`__call__` at each time;
        a subclass may compute the rows together, as long as they stay the same.

        Args:
            times: Times in s, shape (n,), n ≥ 1.

        Returns:
            q_d of shape (n, nq), q̇_d and q̈_d of shape (n, nv), as a :class:`Reference` of arrays.
        """
        rows = [self(float(t)) for t in np.asarray(times, dtype=float)]
        return Reference(*(np.array([getattr(row, name) for row in rows], dtype=float) for name in Reference._fields))
