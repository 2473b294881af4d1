"""elbowsat.bench returns well-formed records; no timing is ever asserted."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from elbowsat.bench import BenchmarkRecord, format_scaling, format_table, run_benchmark, run_scaling, serial_chain

TIMES = ("regressor_us", "update_us", "update_ratio", "sim_real_time_factor", "slotine_li_us", "model_reference_us")
PARTS = ("pinocchio_us", "loop_solve_us", "implicit_step_us", "rest_us")


@pytest.fixture(scope="module")
def records() -> list[BenchmarkRecord]:
    messages: list[str] = []
    result = run_benchmark(
        robots=("planar_elbow",),
        repeats=3,
        batch=10,
        record_seconds=0.1,
        sim_seconds=0.1,
        sim_runs=1,
        progress=messages.append,
    )
    assert messages and all(m.startswith("planar_elbow: ") for m in messages)
    return result


def test_both_scenarios_with_positive_finite_times(records: list[BenchmarkRecord]) -> None:
    assert [r.scenario for r in records] == ["default", "binding"]
    for record in records:
        assert record.robot == "planar_elbow"
        assert record.nv == 2
        assert record.n_params > 0
        assert record.samples == 100
        assert record.kernel in ("numba", "numpy")
        for name in TIMES:
            value = getattr(record, name)
            assert isinstance(value, float) and math.isfinite(value) and value > 0, (name, value)
        assert record.update_ratio == pytest.approx(record.update_us / record.regressor_us)
        assert 0.0 <= record.saturated_fraction <= record.full_path_fraction <= 1.0


def test_regimes_and_breakdown(records: list[BenchmarkRecord]) -> None:
    default, binding = records
    assert default.full_path_fraction == 0.0 and default.breakdown_path == "shortcut"
    assert math.isfinite(default.shortcut_us) and math.isnan(default.binding_us) and math.isnan(default.recovery_us)
    assert default.loop_solve_us == 0.0 and default.implicit_step_us == 0.0
    assert binding.saturated_fraction > 0 and binding.breakdown_path == "full"  # the elbow binds at once
    assert math.isfinite(binding.binding_us) and binding.binding_us > 0
    for record in records:
        assert record.pinocchio_us > 0
        if record.kernel == "numba":
            assert all(math.isfinite(getattr(record, key)) for key in PARTS)


def test_format_table(records: list[BenchmarkRecord]) -> None:
    table = format_table(records)
    assert "planar_elbow" in table and "binding" in table
    assert "regressor µs" in table and "full path %" in table and "loop solve µs" in table
    assert "bind %" not in table


@pytest.mark.parametrize("kwargs", [{"repeats": 0}, {"batch": 0}, {"sim_runs": 0}, {"sim_seconds": 0.0}])
def test_bad_arguments(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        run_benchmark(robots=("planar_elbow",), **kwargs)  # type: ignore[arg-type]


def test_serial_chains_are_generated() -> None:
    for n in (1, 2, 5):
        model = serial_chain(n)
        assert model.nq == model.nv == n and len(model.inertias) == n + 1
        assert all(model.effortLimit > 0)
    with pytest.raises(ValueError):
        serial_chain(0)


def test_scaling_records() -> None:
    result = run_scaling((2, 3), kernels=("numpy",), samples=5, repeats=1)
    assert [(r.nv, r.kernel) for r in result] == [(2, "numpy"), (3, "numpy")]
    for r in result:
        assert r.pinocchio_full_us > r.regressor_us > 0 and r.update_full_us > 0 and r.update_shortcut_us > 0
        assert math.isfinite(r.overhead_full_us) and math.isfinite(r.overhead_shortcut_us)
    assert "overhead µs" in format_scaling(result)


@pytest.mark.slow
def test_cli_bench_json(tmp_path) -> None:
    """``elbowsat bench`` as a process: the JSON it writes holds one record per scenario."""
    out = tmp_path / "bench.json"
    code = (
        "import sys; from elbowsat import bench; from elbowsat.cli import main;"
        "bench.run_benchmark.__defaults__ = (bench.DEFAULT_ROBOTS, 2);"
        "bench.run_benchmark.__kwdefaults__.update(record_seconds=0.05, sim_seconds=0.05, sim_runs=1, batch=5);"
        f"sys.exit(main(['bench', '--robot', 'planar_elbow', '--kernel', 'numpy', '--json', {str(out)!r}]))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    rows = json.loads(out.read_text())
    assert [row["scenario"] for row in rows] == ["default", "binding"] and rows[0]["kernel"] == "numpy"


def test_import_elbowsat_does_not_import_bench() -> None:
    code = "import sys, elbowsat; sys.exit('elbowsat.bench' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
