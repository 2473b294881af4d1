"""Exceptions raised by elbowsat.

Every error that elbowsat raises on purpose derives from :class:`ElbowsatError`. A subclass
also derives from the built-in exception it refines, so ``except ValueError`` keeps working.
Messages fit on one line, name the problem and, where possible, say how to fix it.
"""

from __future__ import annotations


class ElbowsatError(Exception):
    """Root of every error raised by elbowsat."""


class RobotError(ElbowsatError, ValueError):
    """A robot cannot be loaded or is not a fixed-base, fully actuated arm."""


class UnknownRobotError(RobotError, KeyError):
    """A robot name is neither registered nor a path to a URDF file."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class InvalidGainError(ElbowsatError, ValueError):
    """A gain is out of range or breaks one of the paper's conditions."""


class ShapeError(ElbowsatError, ValueError):
    """A vector or matrix has the wrong length or shape."""


class ActuatorError(ElbowsatError, ValueError):
    """An actuator bound ū or input scaling Ψ is invalid: wrong length, not finite or not positive."""


class NonFiniteError(ElbowsatError, FloatingPointError):
    """A state, reference or internal signal is not finite (inf or NaN)."""


class ScenarioError(ElbowsatError, ValueError):
    """A scenario file or dictionary is malformed: unknown key, wrong type or wrong length."""


class TrajectoryError(ElbowsatError, ValueError):
    """A trajectory's parameters are invalid (a non-positive duration, for instance)."""


class ReplayError(ElbowsatError, ValueError):
    """A replay cannot be made: the input is not a run or a comparison, or its robot cannot be loaded."""


class ElbowsatWarning(UserWarning):
    """Root of the warnings elbowsat issues: the run goes on, but something deserves a look."""


class SamplingMarginWarning(ElbowsatWarning):
    """A user-given gain breaks the sampled-loop margin of the default gain rule (it is kept)."""


class FeasibilityWarning(ElbowsatWarning):
    """The scenario asks for more torque than the bounds allow: holding q_f, or along the path."""


class OutputError(ElbowsatError, OSError):
    """An output folder cannot be used: not empty without ``--overwrite``, taken, or not writable."""

    def __str__(self) -> str:  # OSError would format (errno, strerror)
        return str(self.args[0]) if self.args else ""


class RunFileError(ElbowsatError, ValueError):
    """A saved run (``run.npz``) is missing, truncated or corrupt."""


class ResourceError(ElbowsatError, MemoryError):
    """A run would not fit in memory (its logs are estimated before they are allocated)."""


class OptionError(ElbowsatError, ValueError):
    """An option of a command or a call is out of range (``--workers 0``, for instance)."""


class MissingExtraError(ElbowsatError, ImportError):
    """An optional extra that a feature needs is not installed; the message names ``pip install 'elbowsat[EXTRA]'``."""


class SweepError(ElbowsatError, ValueError):
    """A sweep file is malformed: unknown key, zero combinations, unknown distribution, wrong output folder."""


class SchedulerError(ElbowsatError, ConnectionError):
    """The Dask scheduler of a sweep cannot be reached, or was lost while the sweep ran."""


class SweepAbortedError(ElbowsatError, RuntimeError):
    """A sweep stopped before its end (a worker process died, the scheduler was lost); rerunning it resumes."""


class KernelError(ElbowsatError, ValueError):
    """An unknown compute kernel was asked for (``kernel=`` or the ``ELBOWSAT_KERNEL`` variable)."""


class BenchmarkError(ElbowsatError, ValueError):
    """A benchmark spec is malformed: unknown controller or gain, an empty range, a zero budget or set size."""


class GainsFileError(ElbowsatError, ValueError):
    """A ``--gains`` file is malformed, or was tuned for another robot or controller."""
