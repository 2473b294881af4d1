"""The run record: the metrics contract, run.npz, and the save/load round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest

import elbowsat
from elbowsat.sim.result import SimulationResult

METRIC_KEYS = {
    "robot",
    "controller",
    "steps",
    "duration",
    "rms_tracking_error",
    "max_tracking_error",
    "final_tracking_error",
    "max_abs_torque",
    "torque_limit",
    "limit_violations",
    "saturated_fraction",
    "diverged",
    "wall_time_s",
}
RUN_ARRAYS = {"t", "q", "v", "q_d", "v_d", "u", "v_cmd", "delta", "eta", "theta_hat", "zeta_hat"}


@pytest.fixture(scope="module")
def short_result():
    return elbowsat.Scenario.from_dict({"duration": 0.2}).run()


def _synthetic():
    """Three samples of a 2-joint run with hand-picked errors and torques."""
    p = np.array([[3.0, 4.0], [0.0, 1.0], [0.6, 0.8]])  # norms 5, 1, 1
    u = np.array([[13.0, 0.0], [-2.0, -4.0], [1.0, 3.9]])
    zeros = np.zeros((3, 2))
    series = {
        "t": np.array([0.0, 0.01, 0.02]),
        "q": zeros, "v": zeros, "q_d": zeros, "v_d": zeros, "a_d": zeros,
        "p": p, "r": zeros, "u": u, "v_cmd": u, "delta": zeros, "eta": zeros,
        "theta_hat": np.zeros((3, 1)), "zeta_hat": np.zeros(3), "Phi": np.zeros(3), "w": zeros,
    }  # fmt: skip
    meta = {"robot": "planar_elbow", "controller": "proposed", "dt": 0.01, "torque_limit": [13.0, 4.0],
            "limit_violations": 2, "diverged": False, "wall_time_s": 0.5}  # fmt: skip
    return SimulationResult(series=series, meta=meta)


def test_metrics_have_the_contract_keys(short_result):
    metrics = short_result.metrics()
    assert METRIC_KEYS <= set(metrics)


def test_metrics_are_computed_from_the_series():
    m = _synthetic().metrics()
    assert m["robot"] == "planar_elbow" and m["controller"] == "proposed"
    assert m["steps"] == 3
    assert m["duration"] == pytest.approx(0.03)
    assert m["rms_tracking_error"] == pytest.approx(np.sqrt((25 + 1 + 1) / 3))
    assert m["max_tracking_error"] == pytest.approx(5.0)
    assert m["final_tracking_error"] == pytest.approx(1.0)
    assert m["max_abs_torque"] == pytest.approx([13.0, 4.0])
    assert m["torque_limit"] == [13.0, 4.0]
    assert m["limit_violations"] == 2
    assert m["saturated_fraction"] == pytest.approx([1 / 3, 1 / 3])
    assert m["diverged"] is False
    assert m["wall_time_s"] == 0.5


def test_metrics_of_a_real_run_agree_with_its_series(short_result):
    m = short_result.metrics()
    norms = np.linalg.norm(short_result.p, axis=1)
    assert m["steps"] == short_result.steps == 200
    assert m["duration"] == pytest.approx(0.2)
    assert m["rms_tracking_error"] == pytest.approx(np.sqrt(np.mean(norms**2)))
    assert m["max_tracking_error"] == pytest.approx(norms.max())
    assert m["final_tracking_error"] == pytest.approx(norms[-1])
    assert m["max_abs_torque"] == pytest.approx(np.abs(short_result.u).max(axis=0).tolist())
    assert m["torque_limit"] == [13.0, 4.0]
    assert m["robot"] == "planar_elbow" and m["controller"] == "proposed"
    assert isinstance(m["wall_time_s"], float)
    json.dumps(m)  # plain values only


def test_save_writes_both_files(short_result, tmp_path):
    run, metrics = short_result.save(tmp_path / "out")
    assert run == tmp_path / "out" / "run.npz"
    assert metrics == tmp_path / "out" / "metrics.json"
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["metrics.json", "run.npz"]  # no temporaries
    content = json.loads(metrics.read_text())
    assert METRIC_KEYS <= set(content)
    expected = short_result.metrics()
    for key in METRIC_KEYS:
        assert content[key] == pytest.approx(expected[key]), key


def test_run_npz_holds_the_series(short_result, tmp_path):
    run, _ = short_result.save(tmp_path)
    with np.load(run, allow_pickle=False) as archive:
        assert RUN_ARRAYS <= set(archive.files)
        assert "meta" in archive.files
        assert archive["q"].shape == (200, 2)
        assert archive["theta_hat"].shape == (200, 6)
        assert archive["zeta_hat"].shape == (200,)
        np.testing.assert_array_equal(archive["u"], short_result.u)


def test_round_trip(short_result, tmp_path):
    short_result.save(tmp_path)
    for target in (tmp_path, tmp_path / "run.npz"):
        loaded = elbowsat.load_result(target)
        assert set(loaded.series) == set(short_result.series)
        for name, array in short_result.series.items():
            np.testing.assert_array_equal(loaded.series[name], array, err_msg=name)
        assert loaded.meta == json.loads(json.dumps(short_result.meta))
        assert loaded.metrics() == short_result.metrics()


def test_loaded_arrays_are_read_only(short_result, tmp_path):
    short_result.save(tmp_path)
    loaded = elbowsat.load_result(tmp_path)
    for name, array in loaded.series.items():
        assert not array.flags.writeable, name
    with pytest.raises(ValueError, match="read-only"):
        loaded.q[0, 0] = 1.0


def test_save_overwrites(short_result, tmp_path):
    short_result.save(tmp_path)
    _synthetic().save(tmp_path)
    assert elbowsat.load_result(tmp_path).steps == 3
    assert json.loads((tmp_path / "metrics.json").read_text())["steps"] == 3


def test_series_as_attributes(short_result):
    assert short_result.q is short_result.series["q"]
    with pytest.raises(AttributeError):
        _ = short_result.not_a_series


def test_empty_run_metrics():
    empty = SimulationResult(
        series={name: np.zeros((0, 2)) for name in ("q", "v", "p", "u")} | {"t": np.zeros(0)},
        meta={"torque_limit": [1.0, 1.0], "dt": 0.001, "diverged": True},
    )
    m = empty.metrics()
    assert m["steps"] == 0
    assert m["diverged"] is True
    assert np.isnan(m["final_tracking_error"])
