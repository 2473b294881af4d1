"""The Pinocchio plant, under its historical name (the plants now live in :mod:`elbowsat.plants`).

``from elbowsat.plant import Plant`` keeps working: :class:`Plant` here is
:class:`elbowsat.plants.PinocchioPlant`; the base class every engine derives from is
:class:`elbowsat.plants.Plant`.
"""

from __future__ import annotations

from elbowsat.plants.base import PlantStep
from elbowsat.plants.pinocchio import PinocchioPlant as Plant

__all__ = ["Plant", "PlantStep"]
