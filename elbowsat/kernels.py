"""Which implementation runs ``proposed``'s per-sample math and the Pinocchio plant's step: numba or numpy.

It sits at the top of the package, beside the subpackages, because both the controllers and the
plants choose by it (neither imports the other). The choice is made when a controller or a plant is
built, from its ``kernel`` argument or, when that is None, from the environment variable
:data:`KERNEL_VARIABLE`:

- ``"auto"`` (default): the compiled kernel (:mod:`elbowsat.controllers.adaptive.kernel`, and the
  Pinocchio plant's :mod:`elbowsat.plants.rk4_kernel`) when numba is installed
  (``pip install 'elbowsat[fast]'``), numpy otherwise;
- ``"numba"``: the compiled kernel, or a one-line :class:`~elbowsat.exceptions.MissingExtraError`;
- ``"numpy"``: the numpy path (of :class:`~elbowsat.controllers.adaptive.law.AdaptiveSaturatedController`).

Both give the same torques: ``tests/controllers/test_sample_kernel.py`` holds ``proposed``'s two kernels within
1e-10 of each quantity's scale of each other and of a recorded run (measured: 2e-12 at most). numba
is imported only here, and only when a controller is built.
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import os
import threading
from collections.abc import Iterator

from elbowsat.exceptions import KernelError, MissingExtraError

__all__ = ["COMPILE_NOTICE", "KERNELS", "KERNEL_VARIABLE", "compiling", "numba_available", "resolve_kernel"]

#: Accepted kernel names.
KERNELS = ("auto", "numba", "numpy")
#: Environment variable read when no kernel is given.
KERNEL_VARIABLE = "ELBOWSAT_KERNEL"
#: What the ``elbowsat`` logger says, once per process, when compiling takes longer than a moment.
COMPILE_NOTICE = "compiling the numba kernels once (about 20 s); later runs load them from the cache"

_LOG = logging.getLogger("elbowsat")
_announced = threading.Event()


@contextlib.contextmanager
def compiling(after: float = 3.0) -> Iterator[None]:
    """A block that may compile numba code: past ``after`` s, log :data:`COMPILE_NOTICE` (once per process).

    The notice is an INFO record of the ``elbowsat`` logger, which the CLI prints as
    ``elbowsat: compiling ...``. numba is imported before the clock starts (1–1.5 s, more on a
    shared machine, and no compiling), so that a block that only loads the kernels from numba's
    cache (about 1 s) ends before the notice, and a compilation (15–20 s) is announced early in it.

    Args:
        after: Seconds the block may take before the notice, in s.
    """
    if numba_available():
        import numba  # noqa: F401  (importing it is not compiling)
    timer = threading.Timer(after, _announce)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()


def _announce() -> None:
    if not _announced.is_set():
        _announced.set()
        _LOG.info(COMPILE_NOTICE)


def numba_available() -> bool:
    """Whether numba can be imported (without importing it)."""
    return importlib.util.find_spec("numba") is not None


def resolve_kernel(kernel: str | None = None) -> str:
    """The kernel to use, ``"numba"`` or ``"numpy"``.

    Args:
        kernel: ``"auto"``, ``"numba"``, ``"numpy"``, or None for ``$ELBOWSAT_KERNEL`` (default ``"auto"``).

    Raises:
        KernelError: If the name is not one of :data:`KERNELS`.
        MissingExtraError: If ``"numba"`` is asked for and numba is not installed.
    """
    name = os.environ.get(KERNEL_VARIABLE, "auto").strip().lower() if kernel is None else kernel
    if name not in KERNELS:
        source = f"${KERNEL_VARIABLE}" if kernel is None else "kernel"
        raise KernelError(f"unknown {source} {name!r}: choose one of {', '.join(map(repr, KERNELS))}")
    if name == "auto":
        return "numba" if numba_available() else "numpy"
    if name == "numba" and not numba_available():
        raise MissingExtraError("the numba kernel needs numba: pip install 'elbowsat[fast]' (or use kernel='numpy')")
    return name
