"""SIGINT and SIGTERM as a stop request: a run ends at the next sample and saves what it has."""

from __future__ import annotations

import signal
import threading
from types import FrameType, TracebackType

__all__ = ["AbortRequested", "PeriodInterrupted", "StopOnSignal"]


class PeriodInterrupted(KeyboardInterrupt):
    """A stop request seen inside one control period (a long sub-step loop): the period is dropped.

    The simulator ends the run there, marked interrupted, with the samples completed before it.
    """


class AbortRequested(KeyboardInterrupt):
    """A second SIGINT or SIGTERM: the command stops at once and saves nothing.

    Attributes:
        signum: The signal's number (the exit status is 128 + it).
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


class StopOnSignal:
    """While active, SIGINT and SIGTERM set :attr:`signum` instead of killing the process.

    Call the object (``stop()``) to ask whether a stop was requested: the simulator asks it
    before every sample, and the plant inside a long period. A second signal raises
    :class:`AbortRequested`, which aborts the command without saving (a way out of a long save).
    The previous handlers come back on exit.
    Outside the main thread it does nothing (Python delivers signals to the main thread only).
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, object] = {}

    def __call__(self) -> bool:
        return self.signum is not None

    @property
    def name(self) -> str | None:
        """``"SIGINT"`` or ``"SIGTERM"`` once a signal was received, else None."""
        return signal.Signals(self.signum).name if self.signum is not None else None

    @property
    def exit_status(self) -> int:
        """128 + the signal number: 130 for SIGINT, 143 for SIGTERM (the shell's convention)."""
        return 128 + int(self.signum or 0)

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is not None:
            raise AbortRequested(signum)
        self.signum = signum

    def __enter__(self) -> StopOnSignal:
        if threading.current_thread() is threading.main_thread():
            for signum in self.SIGNALS:
                self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, traceback: TracebackType | None
    ) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)  # type: ignore[arg-type]
        self._previous.clear()
