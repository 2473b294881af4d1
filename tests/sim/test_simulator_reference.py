"""The simulator against runs recorded before it was made faster (``tests/data/simulator_reference.npz``).

The fixture holds every series and the counts of short runs recorded with the code of main before
issue 14's simulator changes (commit b959246, by ``tests/data/record_simulator_fixture.py``): the
binding Panda, the realistic Panda (friction, armature, a quantised noisy sensor with a filtered
differenced velocity, one period of delay), a continuous-joint elbow (nq ≠ nv) with a sensor,
friction, a delay of two periods and ``log_every = 3``, and a run of ``literal`` that diverges. The
fixture also records the versions and the CPU it was made with (its ``environment`` entry).

The cases give the recorded code's default Λ and K explicitly (``conftest.recorded_gains``: the
default rule has moved since). Today's runs must give the same counts exactly, and the same series
within :data:`RTOL` of each series' scale. Another numba, LLVM, NumPy or Pinocchio build rounds differently: across the
numba and numpy kernels and the library versions seen so far, the series differ by at most about
1e-13 of their scale after 250 closed-loop samples (round-off grows through the loop, as the
controller's adaptation integrates it). :data:`RTOL` leaves four orders of margin over that, and
is still 10⁴ times below the smallest physical quantity in the runs (the 4.8e-5 rad encoder step).
The diverging run is compared up to its divergence: the sample at which it stops, and each sample
of its finite prefix within :data:`RTOL` of that sample's own scale (its values grow by 10¹⁹⁰ in
seven samples, so no series-wide scale means anything there).

Bit-for-bit equality is an optional check for the one recorded environment:
``ELBOWSAT_EXACT_REFERENCE=1`` asks for it, and it runs only where :func:`environment` matches
the fixture's (it skips, naming the difference, elsewhere). CI does not set it.
"""

from __future__ import annotations

import json
import os
import platform
import warnings
from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import CONTINUOUS_ELBOW_URDF, recorded_gains

import elbowsat
from elbowsat.plants.sensor import Sensor
from elbowsat.sim import Scenario, load_scenario

FIXTURE = Path(__file__).parents[1] / "data" / "simulator_reference.npz"
EXAMPLES = Path(__file__).parents[2] / "examples"
#: Counts of the run's metadata compared exactly.
COUNTS = ("simulated_steps", "limit_violations", "saturated_samples", "saturated_any_samples", "diverged", "log_every")
#: The recorded runs (see run_case).
CASES = ("panda_binding", "realistic_panda", "continuous_elbow", "elbow_literal_diverged")
#: Series agree within this fraction of their scale (see the module's docstring for the margin).
RTOL = 1e-9
#: The distributions whose builds decide the last bits of a run.
DISTRIBUTIONS = ("numpy", "scipy", "pin", "numba", "llvmlite", "eigenpy")


def environment() -> dict[str, str]:
    """What decides the last bits of a run: Python, the numeric libraries' versions, the CPU, the kernel."""
    versions = {}
    for name in DISTRIBUTIONS:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "absent"
    try:
        from llvmlite import binding

        cpu = str(binding.get_host_cpu_name())
    except ImportError:
        cpu = platform.processor() or "unknown"
    compiled = os.environ.get("ELBOWSAT_KERNEL", "auto") != "numpy" and elbowsat.kernels.numba_available()
    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpu": cpu,
        "kernel": "numba" if compiled else "numpy",
        **versions,
    }


def _recorded(scenario: Scenario, samples: int | None = None) -> Scenario:
    data = scenario.to_dict()
    if samples is not None:
        data["duration"] = samples * float(data["dt"])
    model = scenario.build().robot.model
    data["controller_options"] = {**data.get("controller_options", {}), **recorded_gains(model)}
    return Scenario.from_dict(data)


def run_case(name: str, folder: Path) -> elbowsat.SimulationResult:
    """One recorded case, built from public APIs only (``folder`` receives the continuous elbow's URDF)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # feasibility and sampling-margin warnings
        if name == "panda_binding":
            return _recorded(load_scenario("panda_binding"), 250).run()
        if name == "realistic_panda":
            return _recorded(load_scenario(EXAMPLES / "realistic_panda.toml"), 150).run()
        if name == "elbow_literal_diverged":
            return _recorded(load_scenario("planar_elbow_binding", controller="literal")).run()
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
        plant = elbowsat.PinocchioPlant(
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
        gains = elbowsat.AdaptiveSaturatedGains(**recorded_gains(model))
        controller = elbowsat.AdaptiveSaturatedController(robot, gains=gains)
        return elbowsat.simulate(controller, plant, trajectory, 0.6, log_every=3)


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    with np.load(FIXTURE) as archive:
        return {key: archive[key] for key in archive.files}


def _assert_close(name: str, series: str, now: np.ndarray, recorded: np.ndarray, diverged: bool) -> None:
    """``now`` within :data:`RTOL` of ``recorded``'s scale: the series' own, or each sample's in a diverging run."""
    assert now.shape == recorded.shape, (name, series, now.shape, recorded.shape)
    error = np.abs(now.astype(float) - recorded.astype(float)).reshape(len(recorded), -1)
    magnitude = np.abs(recorded.astype(float)).reshape(len(recorded), -1)
    if diverged:  # the finite prefix, sample by sample: the scale grows by orders of magnitude per sample
        scale = np.maximum.accumulate(magnitude.max(axis=1))[:, None]
    else:
        scale = np.full((len(recorded), 1), magnitude.max())
    bound = RTOL * np.maximum(scale, 1e-300)
    worst = int(np.argmax((error / bound).max(axis=1)))
    assert np.all(error <= bound), (name, series, f"sample {worst}", float(error[worst].max()), float(bound[worst, 0]))


@pytest.mark.parametrize("name", CASES)
def test_run_is_the_recorded_one(name: str, reference: dict[str, np.ndarray], tmp_path: Path) -> None:
    result = run_case(name, tmp_path)
    recorded_meta = json.loads(str(reference[f"{name}/meta"]))
    # the counts, and for the diverging run the sample at which it stops, exactly
    assert {key: result.info.to_dict()[key] for key in COUNTS} == {key: recorded_meta[key] for key in COUNTS}
    assert result.info.divergence_reason == recorded_meta["divergence_reason"]
    names = sorted(key.split("/", 1)[1] for key in reference if key.startswith(f"{name}/") and key != f"{name}/meta")
    assert names == sorted(result.arrays())
    for series in names:
        recorded, now = reference[f"{name}/{series}"], np.asarray(getattr(result, series))
        assert np.isfinite(recorded).all() and np.isfinite(now).all(), series  # a stopped run keeps its finite prefix
        _assert_close(name, series, now, recorded, bool(recorded_meta["diverged"]))


def test_runs_are_the_recorded_ones_to_the_bit(reference: dict[str, np.ndarray], tmp_path: Path) -> None:
    """Optional (``ELBOWSAT_EXACT_REFERENCE=1``): in the fixture's own environment, the same bits."""
    if os.environ.get("ELBOWSAT_EXACT_REFERENCE") != "1":
        pytest.skip("bit-for-bit only on request: ELBOWSAT_EXACT_REFERENCE=1, in the fixture's environment")
    recorded_environment = json.loads(str(reference["environment"]))
    differ = {k: (v, recorded_environment.get(k)) for k, v in environment().items() if recorded_environment.get(k) != v}
    if differ:
        pytest.skip(f"not the fixture's environment (now, recorded): {differ}")
    for name in CASES:
        result = run_case(name, tmp_path)
        for key in (k for k in reference if k.startswith(f"{name}/") and k != f"{name}/meta"):
            series = key.split("/", 1)[1]
            assert np.array_equal(np.asarray(getattr(result, series)), reference[key]), (name, series)


def test_the_fixture_records_its_environment(reference: dict[str, np.ndarray]) -> None:
    recorded = json.loads(str(reference["environment"]))
    assert set(recorded) == set(environment()), "re-record with tests/data/record_simulator_fixture.py"
    assert str(reference["commit"]) == "b959246"
