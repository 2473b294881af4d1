"""UR5 and Panda with an unknown 2 kg payload, built from the Python API without a scenario file.

The controller knows the URDF's inertias only (θ̂(0) and its nominal model come from them); the
true plant carries a 2 kg point mass at the robot's tip frame, scales the inputs by an unknown
Ψ ≠ I and adds disturbances |w_i| ≤ 0.01 N·m. Each arm moves along a cubic from q0 to qf (those of
``elbowsat/scenarios/<robot>.toml``) in 2 s, and the run lasts 8 s.

Run: ``python examples/payload.py [--robot ur5|panda] [--out DIR]`` (default: both robots). Prints
the final tracking error ‖p‖ and the number of samples that exceeded the torque bounds; exits
non-zero if ‖p(T)‖ > 0.02 rad or if any sample exceeded a bound.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import elbowsat

#: q0 and qf [rad] of each arm's move, and the diagonal of its true Ψ (unknown to the controller).
MOVES = {
    "ur5": (
        [0.0, -1.2, 1.2, -1.5, -1.5, 0.0],
        [0.6, -1.7, 1.9, -2.0, -0.9, 0.8],
        [1.2, 0.9, 1.1, 0.8, 1.2, 1.0],
    ),
    "panda": (
        [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
        [0.5, -0.385, -0.5, -1.856, 0.6, 2.071, 1.485],
        [1.2, 0.9, 1.1, 0.8, 1.2, 1.0, 0.9],
    ),
}
TOLERANCE = 0.02  # [rad] on the final ‖p‖


def run(name: str, out: Path | None) -> bool:
    """Run one arm; print its figures and return whether it met the tolerance without violation."""
    q0, qf, input_scaling = MOVES[name]
    robot = elbowsat.load_robot(name)
    controller = elbowsat.AdaptiveSaturatedController(robot)  # default gains, base-parameter regressor
    plant = elbowsat.PinocchioPlant(
        robot, input_scaling=input_scaling, payload=2.0, disturbance=0.01, rng=np.random.default_rng(0)
    )
    trajectory = elbowsat.Cubic(robot.model, q0, qf, td=2.0)
    result = elbowsat.simulate(controller, plant, trajectory, duration=8.0)

    metrics = result.metrics()
    final, violations = metrics["final_tracking_error"], metrics["limit_violations"]
    print(f"{name}, 2 kg payload: final ‖p‖ = {final:.2e} rad, max ‖p‖ = {metrics['max_tracking_error']:.2e} rad")
    print(
        f"  limit violations: {violations}, |u| max per joint [N·m]: {np.round(metrics['max_abs_torque'], 2).tolist()}"
    )
    print(f"  torque limit ū [N·m]: {robot.torque_limit.tolist()}")
    if out is not None:
        result.save(out / name)
    return not result.diverged and final <= TOLERANCE and violations == 0


def main(argv: list[str] | None = None) -> int:
    """Run the chosen arms and return 0 if all met the tolerance."""
    parser = argparse.ArgumentParser(description="UR5 and Panda with an unknown 2 kg payload.")
    parser.add_argument("--robot", choices=sorted(MOVES), action="append", help="arm to run (default: both)")
    parser.add_argument("--out", type=Path, help="directory for <robot>/run.npz and metrics.json (default: none)")
    args = parser.parse_args(argv)
    ok = all([run(name, args.out) for name in (args.robot or sorted(MOVES, reverse=True))])
    print("OK" if ok else f"FAILED: need final ‖p‖ ≤ {TOLERANCE} rad and no violation")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
