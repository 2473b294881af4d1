"""The simulator against runs recorded before it was made faster (``tests/data/simulator_reference.npz``).

The fixture holds every series and the counts of short runs recorded on main before issue 14's
simulator changes (commit b959246, by ``tests/data/record_simulator_fixture.py``): the binding Panda,
the realistic Panda (friction, armature, a quantised noisy sensor with a filtered differenced
velocity, one period of delay), a continuous-joint elbow (nq ≠ nv) with a sensor, friction, a delay
of two periods and ``log_every = 3``, and a run of ``literal`` that diverges. Today's runs must give
the same numbers: to the last bit with the compiled kernels the recording used, within 1e-12 of
each series' scale otherwise.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import CONTINUOUS_ELBOW_URDF

import elbowsat
from elbowsat.plants.sensor import Sensor
from elbowsat.scenario import Scenario, load_scenario

FIXTURE = Path(__file__).parent / "data" / "simulator_reference.npz"
EXAMPLES = Path(__file__).parent.parent / "examples"
#: Counts of the run's metadata compared exactly.
COUNTS = ("simulated_steps", "limit_violations", "saturated_samples", "saturated_any_samples", "diverged", "log_every")
#: The recorded runs (see run_case).
CASES = ("panda_binding", "realistic_panda", "continuous_elbow", "elbow_literal_diverged")


def _shortened(scenario: Scenario, samples: int) -> Scenario:
    data = scenario.to_dict()
    data["duration"] = samples * float(data["dt"])
    return Scenario.from_dict(data)


def run_case(name: str, folder: Path) -> elbowsat.SimulationResult:
    """One recorded case, built from public APIs only (``folder`` receives the continuous elbow's URDF)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # feasibility and sampling-margin warnings
        if name == "panda_binding":
            return _shortened(load_scenario("panda_binding"), 250).run()
        if name == "realistic_panda":
            return _shortened(load_scenario(EXAMPLES / "realistic_panda.toml"), 150).run()
        if name == "elbow_literal_diverged":
            return load_scenario("planar_elbow_binding", controller="literal").run()
        path = folder / "continuous_elbow.urdf"
        path.write_text(CONTINUOUS_ELBOW_URDF)
        robot = elbowsat.load_robot(str(path), torque_limit=[13.0, 4.0])
        model = robot.model
        sensor = Sensor(
            model,
            position_resolution=1e-4,
            position_noise=1e-5,
            velocity="difference",
            velocity_cutoff=100.0,
            rng=np.random.default_rng(3),
        )
        plant = elbowsat.Plant(
            robot,
            input_scaling=1.3,
            disturbance=0.01,
            rng=np.random.default_rng(0),
            viscous_friction=0.3,
            coulomb_friction=0.2,
            armature=0.01,
            delay=2,
            sensor=sensor,
        )
        q0 = pin.neutral(model)
        trajectory = elbowsat.Quintic(model, q0, pin.integrate(model, q0, np.array([1.0, 2.0])), 0.5)
        return elbowsat.simulate(elbowsat.AdaptiveSaturatedController(robot), plant, trajectory, 0.6, log_every=3)


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    with np.load(FIXTURE) as archive:
        return {key: archive[key] for key in archive.files}


@pytest.mark.parametrize("name", CASES)
def test_run_is_the_recorded_one(name: str, reference: dict[str, np.ndarray], tmp_path: Path) -> None:
    result = run_case(name, tmp_path)
    recorded_meta = json.loads(str(reference[f"{name}/meta"]))
    assert {key: result.meta[key] for key in COUNTS} == {key: recorded_meta[key] for key in COUNTS}
    assert result.meta["divergence_reason"] == recorded_meta["divergence_reason"]
    names = sorted(key.split("/", 1)[1] for key in reference if key.startswith(f"{name}/") and key != f"{name}/meta")
    assert names == sorted(result.series)
    exact = os.environ.get("ELBOWSAT_KERNEL", "auto") != "numpy" and elbowsat.controllers.kernels.numba_available()
    for series in names:
        recorded, now = reference[f"{name}/{series}"], result.series[series]
        assert now.shape == recorded.shape, series
        if exact:  # the kernels of the recording: the same numbers to the last bit
            assert np.array_equal(now, recorded), (series, np.abs(now - recorded).max())
        else:
            scale = max(float(np.abs(recorded).max()), 1e-300)
            assert np.abs(now - recorded).max() <= 1e-12 * scale, series
