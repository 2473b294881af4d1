"""Section 4 with the paper's own 5-parameter regressor (54) instead of the base parameters.

``Scenario.from_dict({"controller": {"regressor": "paper"}})`` is the paper's Section 4 with the
``[controller]`` option ``regressor = "paper"``: Y of (54) (with ERRATA 2) and θ = (θ1, …, θ5) of
Table 1. The script prints θ̂(0) (half the true θ, as in the paper), θ̂(T) after the 10 s run, and
the true θ of the URDF. θ̂ need not converge to θ: (27) only drives the tracking error to zero, and
its leakage k2 pulls θ̂ towards 0.

Run: ``python examples/paper_regressor.py [--out DIR]``. Exits non-zero if the run diverged.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import elbowsat


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Section 4 with the paper's regressor (54).")
    parser.add_argument("--out", type=Path, help="directory for run.npz and metrics.json (default: write nothing)")
    args = parser.parse_args(argv)

    scenario = elbowsat.Scenario.from_dict({"controller": {"regressor": "paper"}})
    result = scenario.run()
    theta_hat = result.theta_hat  # (steps, 5): the θ̂ each sample used
    robot = elbowsat.load_robot(scenario.robot)
    theta = elbowsat.ElbowPaperRegressor(robot.model).parameters(robot.model)

    names = elbowsat.ElbowPaperRegressor.names
    print(f"Section 4 with the paper's regressor (54), {scenario.duration:g} s:")
    print(f"  {'':8s} {'θ̂(0)':>10s} {'θ̂(T)':>10s} {'θ (URDF)':>10s}")
    for name, start, end, true in zip(names, theta_hat[0], theta_hat[-1], theta, strict=True):
        print(f"  {name:8s} {start:10.4f} {end:10.4f} {true:10.4f}")
    metrics = result.metrics()
    print(
        f"  final ‖p‖ = {metrics['final_tracking_error']:.2e} rad, rms ‖p‖ = {metrics['rms_tracking_error']:.2e} rad,"
        f" violations = {metrics['limit_violations']}"
    )
    if args.out is not None:
        result.save(args.out)
        np.savetxt(args.out / "theta_hat.csv", theta_hat, delimiter=",", header=",".join(names), comments="")
    return 1 if result.diverged else 0


if __name__ == "__main__":
    sys.exit(main())
