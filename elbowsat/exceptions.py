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


class NonFiniteError(ElbowsatError, FloatingPointError):
    """A state, reference or internal signal is not finite (inf or NaN)."""


class ScenarioError(ElbowsatError, ValueError):
    """A scenario file or dictionary is malformed: unknown key, wrong type or wrong length."""


class TrajectoryError(ElbowsatError, ValueError):
    """A trajectory's parameters are invalid (a non-positive duration, for instance)."""


class ReplayError(ElbowsatError, ValueError):
    """A replay cannot be made: the input is not a run or a comparison, or its robot cannot be loaded."""


class MissingExtraError(ElbowsatError, ImportError):
    """An optional extra is needed but not installed; the message names ``pip install 'elbowsat[EXTRA]'``."""


class KernelError(ElbowsatError, ValueError):
    """An unknown compute kernel was asked for (``kernel=`` or the ``ELBOWSAT_KERNEL`` variable)."""
