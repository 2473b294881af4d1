"""Plants: the true arm the controllers drive, one engine per file, behind one base class.

- :class:`~elbowsat.plants.base.Plant`: the base class the simulator talks to (clipping to ±ū, Ψ,
  the disturbance w, and the unmodelled effects' settings);
- :class:`~elbowsat.plants.pinocchio.PinocchioPlant`: RK4 with Pinocchio's ABA (``engine = "pinocchio"``),
  its arithmetic compiled by :mod:`elbowsat.plants.rk4_kernel` when numba is there;
- :class:`~elbowsat.plants.mujoco.MujocoPlant`: the same URDF in MuJoCo (``engine = "mujoco"``);
- :class:`~elbowsat.plants.sensor.Sensor` and :class:`~elbowsat.plants.sensor.DelayLine`: what
  stands between the arm and the controller.
"""

from __future__ import annotations

from elbowsat.plants.base import DEFAULT_COULOMB_WIDTH, Plant, PlantStep
from elbowsat.plants.factory import ENGINES, build_plant
from elbowsat.plants.mujoco import MujocoPlant
from elbowsat.plants.pinocchio import PinocchioPlant
from elbowsat.plants.sensor import VELOCITY_MODES, DelayLine, Sensor

__all__ = [
    "DEFAULT_COULOMB_WIDTH",
    "ENGINES",
    "VELOCITY_MODES",
    "DelayLine",
    "MujocoPlant",
    "PinocchioPlant",
    "Plant",
    "PlantStep",
    "Sensor",
    "build_plant",
]
