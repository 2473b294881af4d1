"""Controllers: a small base class and one implementation per file."""

from elbowsat.controllers.adaptive.law import AdaptiveSaturatedController
from elbowsat.controllers.adaptive.literal import LiteralAdaptiveSaturatedController
from elbowsat.controllers.base import Controller, ControllerState
from elbowsat.controllers.computed_torque import ComputedTorqueController
from elbowsat.controllers.gains import AdaptiveSaturatedGains
from elbowsat.controllers.mpc import MPCController, MPCOracleController
from elbowsat.controllers.optimal import OptimalController
from elbowsat.controllers.oracle import OracleController
from elbowsat.controllers.pd_gravity import PDGravityController
from elbowsat.controllers.pid_antiwindup import PIDAntiWindupController
from elbowsat.controllers.sadegh_horowitz import SadeghHorowitzController
from elbowsat.controllers.slotine_li import SlotineLiController

#: Controller classes by scenario name; ``oracle`` is a reference that knows the true plant, and
#: ``literal`` is the printed law, kept for study.
CONTROLLERS: dict[str, type[Controller]] = {
    cls.name: cls
    for cls in (
        AdaptiveSaturatedController,
        SadeghHorowitzController,
        SlotineLiController,
        ComputedTorqueController,
        PDGravityController,
        OracleController,
        LiteralAdaptiveSaturatedController,
        PIDAntiWindupController,
        MPCController,
        MPCOracleController,
        OptimalController,
    )
}

__all__ = [
    "CONTROLLERS",
    "AdaptiveSaturatedController",
    "AdaptiveSaturatedGains",
    "ComputedTorqueController",
    "Controller",
    "ControllerState",
    "LiteralAdaptiveSaturatedController",
    "MPCController",
    "MPCOracleController",
    "OptimalController",
    "OracleController",
    "PDGravityController",
    "PIDAntiWindupController",
    "SadeghHorowitzController",
    "SlotineLiController",
]
