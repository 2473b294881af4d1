"""Record ``kernel_reference.npz``: inputs of update() and the torques it returned, for test_sample_kernel.py.

Usage (from the repository root, on the commit whose torques are the reference)::

    PYTHONPATH=. ELBOWSAT_KERNEL=numpy python tests/data/record_kernel_fixture.py

It runs the first seconds of ``panda_binding`` and ``planar_elbow_binding``, replays the recorded
(q, q̇, q_d, q̇_d, q̈_d) through a fresh controller and keeps ``SAMPLES`` samples of each, with u.
The file in the repository was recorded on commit f903090 (the sampling-aware default gains, before the
compiled kernel existed; the first recording, on 60459e4, predates the gains).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np

from elbowsat.sim import Scenario, load_scenario
from elbowsat.sim.simulation import simulate

#: Samples kept per scenario (the bounds bind in both, and the elbow's recover).
SAMPLES = {"panda_binding": 300, "planar_elbow_binding": 600}


def record(name: str, samples: int) -> dict[str, np.ndarray]:
    data = load_scenario(name).to_dict()
    data["duration"] = samples * float(data["dt"])
    scenario = Scenario.from_dict(data)
    setup = scenario.build()
    series = simulate(setup.controller, setup.plant, setup.trajectory, scenario.duration).arrays()
    inputs = {key: np.array(series[key][:samples]) for key in ("q", "v", "q_d", "v_d", "a_d")}
    setup.controller.reset()
    u = [setup.controller.update(*(inputs[key][k] for key in ("q", "v", "q_d", "v_d", "a_d"))) for k in range(samples)]
    return {f"{name}/{key}": value for key, value in {**inputs, "u": np.array(u)}.items()}


def main() -> None:
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    arrays: dict[str, np.ndarray] = {}
    for name, samples in SAMPLES.items():
        arrays.update(record(name, samples))
    np.savez_compressed(Path(__file__).with_name("kernel_reference.npz"), commit=np.array(commit), **arrays)


if __name__ == "__main__":
    main()
