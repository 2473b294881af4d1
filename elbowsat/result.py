"""Moved to :mod:`elbowsat.sim.result`; this name is an alias of that module, so that imports keep working.

``elbowsat.result`` *is* ``elbowsat.sim.result`` (the same module object), so its private names and
monkeypatching its functions work as before the move.
"""

import sys

from elbowsat.sim import result as _moved
from elbowsat.sim.result import *  # noqa: F403  (the public names, for readers and type checkers)

sys.modules[__name__] = _moved
