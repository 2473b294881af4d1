"""The realism study's sweeps: every controller on the binding scenarios under one unmodelled effect at a time.

One sweep per robot: the robot's binding scenario (shortened to :data:`DURATIONS`) as the base,
the conditions as ``[cases]`` (friction, sensing, delay, then all together, on both engines),
the controllers of :data:`CONTROLLERS`; and one more per robot for ``proposed/no-robust``
(``proposed`` with the options :data:`NO_ROBUST`). :func:`measure` runs in the workers.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

from elbowsat.sim import Scenario, load_scenario
from elbowsat.sim.result import SimulationResult

#: The binding scenario of each robot, shortened to :data:`DURATIONS` (the moves last 0.5–0.6 s).
ROBOTS = {"planar_elbow": "planar_elbow_binding", "ur5": "ur5_binding", "panda": "panda_binding"}
DURATIONS = {"planar_elbow": 5.0, "ur5": 3.0, "panda": 3.0}
#: Controllers; ``proposed/no-robust`` is ``proposed`` with k1 = 1e-9 and ζ̂(0) = 0, so ζ̂ ≈ 0.
CONTROLLERS = (
    "proposed",
    "proposed/no-robust",
    "sadegh-horowitz",
    "slotine-li",
    "computed-torque",
    "pd-gravity",
    "oracle",
)
NO_ROBUST = {"k1": 1e-9, "zeta_hat0": 0.0}

#: Encoder models: 17-bit and 12-bit per turn, position noise, differenced velocity and its filter.
ENCODER = {
    "position_resolution": 2 * math.pi / 2**17,
    "position_noise": 2e-5,
    "velocity": "difference",
    "velocity_cutoff": 200.0,
}
COARSE = {
    "position_resolution": 2 * math.pi / 2**12,
    "position_noise": 2e-4,
    "velocity": "difference",
    "velocity_cutoff": 50.0,
}


def friction(level: float) -> dict[str, Any]:
    """Coulomb level ``level`` ū and viscous 0.2 ``level`` ū per rad/s, as ``[plant]`` keys (ū filled in later)."""
    return {"friction_level": level}


#: Conditions: name → (plant overrides, sensor table). ``friction_level`` is resolved against ū.
CONDITIONS: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {
    "ideal": ({}, {}),
    "friction 5 %": (friction(0.05), {}),
    "friction 10 %": (friction(0.10), {}),
    "friction 20 %": (friction(0.20), {}),
    "friction 10 %, MuJoCo": ({**friction(0.10), "engine": "mujoco"}, {}),
    "17-bit encoder": ({}, ENCODER),
    "12-bit encoder": ({}, COARSE),
    "delay 1": ({"delay": 1}, {}),
    "delay 2": ({"delay": 2}, {}),
    "delay 3": ({"delay": 3}, {}),
    "all (10 %, 17-bit, delay 1)": ({**friction(0.10), "delay": 1}, ENCODER),
    "all, MuJoCo": ({**friction(0.10), "delay": 1, "engine": "mujoco"}, ENCODER),
}


def _base(robot: str) -> dict[str, Any]:
    data = copy.deepcopy(load_scenario(ROBOTS[robot]).to_dict())
    data["duration"] = DURATIONS[robot]
    return data


def cases(robot: str) -> dict[str, dict[str, Any]]:
    """The conditions as the sweep's ``[cases]``: name → dotted keys (friction resolved against ū)."""
    data = _base(robot)
    given = data["plant"].get("torque_limit")
    limit = np.asarray(given if given is not None else Scenario.from_dict(data).build().robot.torque_limit)
    out: dict[str, dict[str, Any]] = {}
    for name, (plant, sensor) in CONDITIONS.items():
        plant = dict(plant)
        keys: dict[str, Any] = {}
        level = plant.pop("friction_level", 0.0)
        if level:
            keys["plant.coulomb_friction"] = (level * limit).tolist()
            keys["plant.viscous_friction"] = (0.2 * level * limit).tolist()
        keys.update({f"plant.{key}": value for key, value in plant.items()})
        keys.update({f"sensor.{key}": value for key, value in sensor.items()})
        out[name] = keys
    return out


def sweep(robot: str, no_robust: bool = False) -> dict[str, Any]:
    """The sweep of one robot: every condition × the controllers (or ``proposed/no-robust`` alone)."""
    base = _base(robot)
    base["controller_options"] = dict(NO_ROBUST) if no_robust else {}
    names = ["proposed"] if no_robust else [c for c in CONTROLLERS if "/" not in c]
    return {"base": base, "controllers": names, "cases": cases(robot), "analysis": "studies.realism:measure"}


def measure(scenario: Scenario, result: SimulationResult) -> dict[str, Any]:
    """What the page needs from one run beyond its metrics (runs in the sweep's workers)."""
    v_norm = np.linalg.norm(result.v_cmd, axis=1)
    robust = result.zeta_hat * result.Phi  # ≥ the robust term's norm (Ψ0 = I, ‖z‖/(‖z‖+ε) ≤ 1)
    meas_err = np.abs(result.q_meas - result.q).max() if result.q.size else float("nan")
    return {
        "robust_share": float(np.mean(robust) / max(float(np.mean(v_norm)), 1e-12)) if result.t.size else 0.0,
        "robust_max": float(np.max(robust)) if result.t.size else 0.0,
        "measure_error": float(meas_err),
    }
