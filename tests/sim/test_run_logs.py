"""The simulator's logs and the saved run (``simulation.py``, ``result.py``): decimation, stop, memory, load errors.

Truth: the undecimated run of the same scenario (the simulator is deterministic), the array sizes
numpy reports, and files damaged on purpose by the test.
"""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from conftest import child_env

import elbowsat
from elbowsat.exceptions import OptionError, ResourceError, RunFileError
from elbowsat.sim import simulation
from elbowsat.sim.simulation import log_bytes

#: Section 4 with the bounds binding (td = 0.5 s), cut to 0.4 s: 400 samples, saturated.
BINDING = {"duration": 0.4, "trajectory": {"td": 0.5}}


def _run(values: dict, **kwargs):
    scenario = elbowsat.Scenario.from_dict(values)
    return scenario.run(**kwargs) if kwargs else scenario.run()


@pytest.fixture(scope="module")
def full() -> elbowsat.SimulationResult:
    return _run(BINDING)


@pytest.mark.parametrize("every", [1, 7, 400, 1000])
def test_log_every_keeps_samples_0_N_2N_and_the_last(full, every):
    thin = _run({**BINDING, "output": {"log_every": every}})
    kept = sorted(set(range(0, full.steps, every)) | {full.steps - 1})
    assert thin.steps == len(kept)
    for name, array in full.arrays().items():
        np.testing.assert_array_equal(getattr(thin, name), array[kept], err_msg=name)
    a, b = full.metrics(), thin.metrics()
    for key in ("duration", "limit_violations", "saturated_fraction", "saturated_time_s", "final_tracking_error"):
        assert b[key] == a[key], key  # counted over every sample, whatever is logged
    assert a["saturated_time_s"] > 0  # the bounds bind: the counts are not trivially zero
    assert b["log_every"] == every and thin.info.simulated_steps == full.steps


def test_log_bytes_is_the_size_of_the_logs(full):
    nq, nv, n_theta = full.q.shape[1], full.v.shape[1], full.theta_hat.shape[1]
    assert log_bytes(nq, nv, n_theta, full.steps) == sum(array.nbytes for array in full.arrays().values())


def test_a_run_that_cannot_fit_in_memory_is_refused_before_allocating():
    with pytest.raises(ResourceError, match=r"log_every = \d+"):
        _run({"duration": 1e12})
    with pytest.raises(elbowsat.ScenarioError, match="finite"):
        _run({"duration": float("inf")})


def test_a_run_over_half_the_memory_warns(monkeypatch, full):
    need = log_bytes(2, 2, 6, full.steps + 1)
    monkeypatch.setattr(simulation, "available_memory", lambda: int(need * 1.5))
    with pytest.warns(UserWarning, match=r"over half of the .* available: \[output\] log_every = \d+"):
        _run(BINDING)
    monkeypatch.setattr(simulation, "available_memory", lambda: need - 1)
    with pytest.raises(ResourceError):
        _run(BINDING)


def test_the_cli_prints_the_memory_warning_in_one_line(monkeypatch, tmp_path, capsys, full):
    from elbowsat.cli import main

    need = log_bytes(2, 2, 6, full.steps + 1)
    monkeypatch.setattr(simulation, "available_memory", lambda: int(need * 1.5))
    scenario = tmp_path / "s.toml"
    scenario.write_text("duration = 0.4\n[trajectory]\ntd = 0.5\n", encoding="utf-8")
    assert main(["simulate", str(scenario), "--no-figures", "--out", str(tmp_path / "R")]) == 0
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert any(line.startswith("elbowsat: warning: this run will hold") for line in lines), lines
    assert all(line.startswith("elbowsat: ") for line in lines), lines


def test_stop_ends_the_run_with_the_samples_done():
    asked = []

    def stop() -> bool:
        asked.append(1)
        return len(asked) > 123

    result = _run(BINDING, stop=stop)
    assert result.steps == 123 and result.status == "interrupted"
    assert result.info.interrupted and result.info.interrupted_at_step == 123
    metrics = result.metrics()
    assert metrics["status"] == "interrupted" and metrics["interrupted_at_s"] == pytest.approx(0.123)


def test_keyboard_interrupt_returns_the_complete_samples():
    calls = []

    def progress(step: int, total: int) -> None:
        calls.append(step)
        if step >= 200:
            raise KeyboardInterrupt

    result = _run(BINDING, progress=progress)
    assert result.status == "interrupted" and result.steps == 200
    assert all(np.isfinite(array).all() for array in result.arrays().values())


def test_simulate_rejects_a_bad_log_every(elbow):
    setup = elbowsat.Scenario.from_dict({}).build()
    for bad in (0, -1, 1.5, True):
        with pytest.raises(OptionError):
            elbowsat.simulate(setup.controller, setup.plant, setup.trajectory, 0.01, log_every=bad)


def test_load_result_names_a_truncated_or_corrupt_run(tmp_path, full):
    full.save(tmp_path / "ok")
    data = (tmp_path / "ok" / "run.npz").read_bytes()
    cases = {
        "truncated": (data[: len(data) // 2], "truncated"),
        "empty": (b"", "truncated"),
        "text": (b"hello, not a zip\n" * 10, "corrupt"),
    }
    for name, (content, fragment) in cases.items():
        (tmp_path / name).mkdir()
        (tmp_path / name / "run.npz").write_bytes(content)
        with pytest.raises(RunFileError, match=fragment) as caught:
            elbowsat.load_result(tmp_path / name)
        assert "allow_pickle" not in str(caught.value) and "\n" not in str(caught.value)
    # a zip holding a pickled object array: never loaded, called corrupt
    (tmp_path / "objects").mkdir()
    np.savez(tmp_path / "objects" / "run.npz", meta=np.array("{}"), t=np.array([{"a": 1}], dtype=object))
    with pytest.raises(RunFileError, match="corrupt") as caught:
        elbowsat.load_result(tmp_path / "objects")
    assert "allow_pickle" not in str(caught.value)
    # a flipped byte inside a compressed member: a CRC or zlib error, called corrupt
    (tmp_path / "flipped").mkdir()
    damaged = bytearray(data)
    with zipfile.ZipFile(tmp_path / "ok" / "run.npz") as archive:
        info = archive.getinfo("q.npy")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + info.compress_size // 2
    damaged[start] ^= 0xFF
    (tmp_path / "flipped" / "run.npz").write_bytes(bytes(damaged))
    with pytest.raises(RunFileError, match=r"corrupt|truncated"):
        elbowsat.load_result(tmp_path / "flipped")
    with pytest.raises(RunFileError, match="no run found"):
        elbowsat.load_result(tmp_path / "absent")


def test_plant_refuses_a_non_positive_torque_limit(elbow):
    for bad in (-1.0, 0.0, [13.0, 0.0]):
        with pytest.raises(elbowsat.ActuatorError, match="torque_limit must be positive"):
            elbowsat.PinocchioPlant(elbow, torque_limit=bad)


def test_compare_is_reachable_after_a_plain_import():
    import subprocess
    import sys

    code = (
        "import sys, elbowsat; f = elbowsat.compare.compare; assert callable(f); assert 'matplotlib' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True, env=child_env())
