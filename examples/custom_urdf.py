"""Bring your own URDF: the controller on a 3-joint arm that elbowsat does not register.

``examples/three_link.urdf`` is a plain URDF (a yaw joint and two pitch joints) whose ``<limit
effort=...>`` tags give the torque bounds ū. Any fixed-base URDF with effort limits loads the same
way, by its path. The script runs it twice:

1. through the Python API: ``load_robot(path)``, the controller with default gains, a plant with
   an unknown 0.5 kg payload at the ``tool`` frame and Ψ ≠ I, and a cubic move;
2. through a scenario, ``Scenario.from_dict({"robot": path, ...})``, whose default move for an
   unregistered URDF goes from the middle of the joint ranges by 0.5 rad per joint in 2 s.

Run: ``python examples/custom_urdf.py [--urdf FILE] [--out DIR]``. Exits non-zero if a run
diverged, exceeded a bound or ended farther than 0.02 rad from its goal.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

import elbowsat

URDF = Path(__file__).resolve().parent / "three_link.urdf"
TOLERANCE = 0.02  # [rad] on the final ‖p‖


def report(label: str, result: elbowsat.SimulationResult) -> bool:
    """Print the run's figures; True if it converged within :data:`TOLERANCE` without violations."""
    m = result.metrics()
    print(
        f"{label}: final ‖p‖ = {m['final_tracking_error']:.2e} rad, max ‖p‖ = {m['max_tracking_error']:.2e} rad,"
        f" violations = {m['limit_violations']}, |u| max [N·m] = {np.round(m['max_abs_torque'], 2).tolist()}"
    )
    return not result.diverged and m["final_tracking_error"] <= TOLERANCE and m["limit_violations"] == 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Run the controller on a URDF given by its path.")
    parser.add_argument("--urdf", type=Path, default=URDF, help=f"URDF file (default: {URDF.name})")
    parser.add_argument("--out", type=Path, help="directory for the two runs' files (default: write nothing)")
    args = parser.parse_args(argv)

    # 1. The Python API.
    robot = elbowsat.load_robot(args.urdf)
    print(
        f"{robot.name}: joints {list(robot.joint_names)}, ū = {robot.torque_limit.tolist()} N·m,"
        f" tip frame {robot.tip_frame!r}"
    )
    controller = elbowsat.AdaptiveSaturatedController(robot)
    print(f"  regressor: {controller.regressor.count} base parameters")
    plant = elbowsat.PinocchioPlant(
        robot, input_scaling=1.1, payload=0.5, disturbance=0.01, rng=np.random.default_rng(0)
    )
    q0 = pin.neutral(robot.model)  # q = 0 for revolute joints
    qf = pin.integrate(robot.model, q0, np.full(robot.nv, 0.6))  # 0.6 rad on every joint (⊕ handles nq ≠ nv)
    api = elbowsat.simulate(controller, plant, elbowsat.Cubic(robot.model, q0, qf, td=2.0), duration=5.0)
    ok = report("  API run (0.5 kg payload)", api)

    # 2. The same URDF through a scenario.
    scenario = elbowsat.Scenario.from_dict({"robot": str(args.urdf), "duration": 4.0})
    run = scenario.run()
    ok = report("  scenario run (default move)", run) and ok

    if args.out is not None:
        api.save(args.out / "api")
        run.save(args.out / "scenario")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
