"""Moved to :mod:`elbowsat.sim.simulation`; this name is an alias of that module, so that imports keep working.

``elbowsat.simulation`` *is* ``elbowsat.sim.simulation`` (the same module object), so its private names and
monkeypatching its functions work as before the move.
"""

import sys

from elbowsat.sim import simulation as _moved
from elbowsat.sim.simulation import *  # noqa: F403  (the public names, for readers and type checkers)

sys.modules[__name__] = _moved
