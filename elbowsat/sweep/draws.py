"""The distributions of a sweep's ``[random]`` table, drawn from the sweep's own seed.

A random key is written as a one-key table, ``{ uniform = [lo, hi] }``; for a vector key the
bounds may be given per entry, ``{ uniform = [[lo1, lo2], [hi1, hi2]] }``. Every draw comes
from ``numpy.random.default_rng([random].seed)``, key after key in the order of the file, so the
same file gives the same draws on any machine and with any number of workers.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from elbowsat._validation import format_choices
from elbowsat.exceptions import SweepError

__all__ = ["DISTRIBUTIONS", "MAX_JOBS", "Distribution", "check_jobs", "parse_distribution"]

#: Most jobs in one sweep (its draws, its plan and the set of its job ids are held in memory).
MAX_JOBS = 1_000_000
#: Memory one job takes in the driver before it runs, in bytes (its draw, its row): for the estimate.
BYTES_PER_JOB = 2048

#: The distributions a ``[random]`` key may use, with the form of their parameters.
DISTRIBUTIONS = {
    "uniform": "[lo, hi]: uniform on [lo, hi)",
    "loguniform": "[lo, hi] with 0 < lo ≤ hi: log-uniform on [lo, hi)",
    "normal": "[mean, std] with std ≥ 0: Gaussian",
    "choice": "[a, b, ...]: one of the values, each equally likely",
}


class Distribution(NamedTuple):
    """One random key: the distribution's name and its parameters.

    Attributes:
        key: Dotted scenario key, for messages.
        kind: One of :data:`DISTRIBUTIONS`.
        params: ``(lo, hi)`` or ``(mean, std)`` as float arrays of shape () or (n,), or the
            values of ``choice``.
    """

    key: str
    kind: str
    params: tuple[Any, ...]

    def draw(self, rng: np.random.Generator, n: int) -> list[Any]:
        """``n`` draws as plain values (floats, lists of floats, or the values of ``choice``)."""
        if self.kind == "choice":
            picks = rng.integers(0, len(self.params), size=n)
            return [self.params[int(i)] for i in picks]
        a, b = self.params
        shape = (n, *np.shape(a))
        values: NDArray[np.float64]
        if self.kind == "uniform":
            values = rng.uniform(a, b, size=shape)
        elif self.kind == "loguniform":
            values = np.exp(rng.uniform(np.log(a), np.log(b), size=shape))
        else:
            values = rng.normal(a, b, size=shape)
        return [row.tolist() if np.ndim(row) else float(row) for row in values]

    def to_dict(self) -> dict[str, Any]:
        """The table as written in the sweep file."""
        if self.kind == "choice":
            return {self.kind: list(self.params)}
        return {self.kind: [np.asarray(p).tolist() for p in self.params]}


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _pair(key: str, kind: str, value: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    form = f"{key} = {{ {kind} = {DISTRIBUTIONS[kind].split(':')[0]} }}"
    if not (isinstance(value, list) and len(value) == 2):
        raise SweepError(f"random key {key!r} must be {form}, got {value!r}")
    a, b = value
    if _number(a) and _number(b):
        pa, pb = np.asarray(float(a)), np.asarray(float(b))
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b) > 0 and all(_number(x) for x in [*a, *b]):
        pa, pb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    else:
        raise SweepError(f"random key {key!r}: {kind} needs two numbers or two lists of the same length, got {value!r}")
    if not (np.all(np.isfinite(pa)) and np.all(np.isfinite(pb))):
        raise SweepError(f"random key {key!r}: the parameters of {kind} must be finite, got {value!r}")
    if kind in ("uniform", "loguniform") and np.any(pa > pb):
        raise SweepError(f"random key {key!r}: {kind} needs lo ≤ hi entry by entry, got {value!r}")
    if kind == "loguniform" and np.any(pa <= 0):
        raise SweepError(f"random key {key!r}: loguniform needs lo > 0, got {value!r}")
    if kind == "normal" and np.any(pb < 0):
        raise SweepError(f"random key {key!r}: normal needs std ≥ 0, got {value!r}")
    return pa, pb


def parse_distribution(key: str, table: Any) -> Distribution:
    """Validate the ``[random]`` entry of ``key``.

    Args:
        key: Dotted scenario key.
        table: Its value in the file, a one-key table such as ``{"uniform": [0.0, 2.0]}``.

    Raises:
        SweepError: On anything but one documented distribution with valid parameters.
    """
    choices = format_choices(sorted(DISTRIBUTIONS))
    if not isinstance(table, Mapping) or len(table) != 1:
        raise SweepError(
            f"random key {key!r} must be a one-key table such as {{ uniform = [lo, hi] }} (distributions: {choices}),"
            f" got {table!r}"
        )
    ((kind, value),) = table.items()
    if kind not in DISTRIBUTIONS:
        raise SweepError(f"unknown distribution {kind!r} for random key {key!r}: choose one of {choices}")
    if kind == "choice":
        if not isinstance(value, list) or not value:
            raise SweepError(f"random key {key!r}: choice needs a non-empty list of values, got {value!r}")
        return Distribution(key, kind, tuple(value))
    return Distribution(key, kind, _pair(key, kind, value))


def check_jobs(jobs: int, what: str) -> None:
    """Refuse a sweep of more than :data:`MAX_JOBS` jobs before anything of it is drawn or allocated."""
    if jobs > MAX_JOBS:
        estimate = jobs * BYTES_PER_JOB / 2**30
        raise SweepError(
            f"{what} makes {jobs:.3g} jobs, above the limit of {MAX_JOBS:,}: their draws and rows would take"
            f" about {estimate:.3g} GiB; lower [random] n, the seeds or the grid, or split the sweep"
        )
