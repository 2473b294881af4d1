"""The run record: the metrics contract, run.npz, the save/load round trip, and its typed fields.

Every series of ``SERIES`` is a typed read-only attribute of the documented shape (the elbow, the
Panda, and the continuous-joint elbow where nq ≠ nv); the metadata is a ``RunInfo`` that
round-trips through ``run.npz`` key for key, keeps the keys it does not know, and fills the
ones an older file lacks; ``metrics()`` is what the raw arrays and metadata give.
"""

from __future__ import annotations

import dataclasses
import json
import re
import typing
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import CONTINUOUS_ELBOW_URDF
from numpy.typing import NDArray

import elbowsat
from elbowsat.exceptions import RunFileError
from elbowsat.models.actuators import at_bound
from elbowsat.sim.result import DEFAULT_SETTLE_TOLERANCE, SERIES, SimulationResult
from elbowsat.sim.run_info import RunInfo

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
    return SimulationResult.from_arrays(series, RunInfo.from_dict(meta))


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
        assert list(loaded.arrays()) == list(short_result.arrays()) == list(SERIES)
        for name, array in short_result.arrays().items():
            np.testing.assert_array_equal(getattr(loaded, name), array, err_msg=name)
        assert loaded.info.to_dict() == json.loads(json.dumps(short_result.info.to_dict()))
        assert loaded.metrics() == short_result.metrics()


def test_loaded_arrays_are_read_only(short_result, tmp_path):
    short_result.save(tmp_path)
    loaded = elbowsat.load_result(tmp_path)
    for name, array in loaded.arrays().items():
        assert not array.flags.writeable, name
    with pytest.raises(ValueError, match="read-only"):
        loaded.q[0, 0] = 1.0


def test_save_overwrites(short_result, tmp_path):
    short_result.save(tmp_path)
    _synthetic().save(tmp_path)
    assert elbowsat.load_result(tmp_path).steps == 3
    assert json.loads((tmp_path / "metrics.json").read_text())["steps"] == 3


def test_no_other_attribute(short_result):
    with pytest.raises(AttributeError):
        _ = short_result.not_a_series
    assert not hasattr(short_result, "series") and not hasattr(short_result, "meta")


def test_empty_run_metrics():
    empty = SimulationResult.from_arrays(
        {name: np.zeros((0, 2)) for name in ("q", "v", "p", "u")} | {"t": np.zeros(0)},
        RunInfo(torque_limit=np.array([1.0, 1.0]), dt=0.001, diverged=True),
    )
    m = empty.metrics()
    assert m["steps"] == 0
    assert m["diverged"] is True
    assert np.isnan(m["final_tracking_error"])


# --- typed fields (issue 23) -------------------------------------------------------------------


@pytest.fixture(scope="module")
def runs(short_result, tmp_path_factory) -> dict[str, SimulationResult]:
    """Short runs by label: the elbow (nq = nv = 2), the Panda (7), the continuous elbow (nq = 4, nv = 2)."""
    folder = tmp_path_factory.mktemp("typed")
    urdf = folder / "continuous_elbow.urdf"
    urdf.write_text(CONTINUOUS_ELBOW_URDF)
    continuous = {"robot": str(urdf), "duration": 0.05, "plant": {"torque_limit": [13.0, 4.0]}}
    return {
        "elbow": short_result,
        "panda": elbowsat.Scenario.from_dict({"duration": 0.05}, robot="panda").run(),
        "continuous": elbowsat.Scenario.from_dict(continuous).run(),
    }


#: The sizes each run's series must have: (nq, nv).
SIZES = {"elbow": (2, 2), "panda": (7, 7), "continuous": (4, 2)}


def _documented(name: str) -> str:
    """The line of SimulationResult's docstring that documents ``name``."""
    doc = SimulationResult.__doc__ or ""
    found = re.search(rf"^ {{8}}{name}: (.*(?:\n {{12}}.*)*)", doc, re.M)
    assert found, f"{name} is not documented in SimulationResult's docstring"
    return " ".join(found.group(1).split())


@pytest.mark.parametrize("name", SERIES)
def test_every_series_is_a_typed_documented_field(name):
    hints = typing.get_type_hints(SimulationResult)
    assert hints[name] == NDArray[np.float64], name
    assert name in {f.name for f in dataclasses.fields(SimulationResult)}
    line = _documented(name)
    shape = re.search(r"\((steps[^)]*)\)", SERIES[name])
    assert shape and f"shape ({shape.group(1)})" in line, (name, line)
    for unit in re.findall(r"\[(.+?)\]", SERIES[name]):
        assert unit in line, (name, unit, line)
    for equation in re.findall(r"\((\d+)\)", SERIES[name]):
        assert f"({equation})" in line, (name, equation, line)


@pytest.mark.parametrize("label", sorted(SIZES))
def test_every_series_has_its_documented_shape(label, runs):
    result = runs[label]
    nq, nv = SIZES[label]
    steps = result.steps
    ell = len(result.info.theta_true) if result.info.theta_true is not None else 0
    assert steps > 0 and ell > 0  # the proposed controller estimates θ
    sizes = {"nq": nq, "nv": nv, "ℓ": ell}
    for name, text in SERIES.items():
        array = getattr(result, name)
        assert isinstance(array, np.ndarray) and array.dtype == np.float64, name
        dims = re.search(r"\((steps[^)]*)\)", text).group(1).split(", ")
        expected = (steps, *(sizes[d] for d in dims[1:] if d))
        assert array.shape == expected, (label, name, array.shape, expected)
    assert result.info.torque_limit.shape == (nv,)
    assert result.info.joint_names is not None and len(result.info.joint_names) == nv
    assert list(result.arrays()) == list(SERIES)


def test_fields_are_read_only(runs):
    result = runs["elbow"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.q = np.zeros((1, 2))  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.info = RunInfo()  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.info.dt = 1.0  # type: ignore[misc]
    for name, array in result.arrays().items():
        assert not array.flags.writeable, name
    for array in (result.info.torque_limit, result.info.theta_true):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0


def test_given_arrays_are_held_read_only_without_a_copy():
    t = np.arange(3) * 0.01
    q = np.zeros((3, 2))
    result = SimulationResult.from_arrays({"t": t, "q": q, "zeta_hat": [1, 2, 3]})
    assert q.flags.writeable and t.flags.writeable  # the caller's arrays are left as they were
    assert not result.q.flags.writeable and np.shares_memory(result.q, q)
    assert result.zeta_hat.dtype == np.float64 and result.zeta_hat.tolist() == [1.0, 2.0, 3.0]
    # a series the mapping lacks: steps rows, no column (NaN for the one-value series)
    assert result.w.shape == (3, 0) and result.theta_hat.shape == (3, 0)
    assert result.Phi.shape == (3,) and np.isnan(result.Phi).all()


def test_run_info_has_a_field_for_every_key_a_scenario_run_writes(runs):
    for label, result in runs.items():
        info = result.info
        assert info.extra == {}, label  # simulate and Scenario.run write only named keys
        names = {f.name for f in dataclasses.fields(RunInfo)} - {"extra"}
        assert set(info.to_dict()) <= names
        assert info.robot and info.controller == "proposed" and info.dt == 0.001
        assert info.simulated_steps == info.planned_steps == result.steps
        assert info.scenario is not None and info.versions is not None and info.feasibility is not None
        assert info.urdf_path and info.seed == 0 and info.reference is False


def test_run_info_round_trips_through_save_and_load(runs, tmp_path):
    for label, result in runs.items():
        result.save(tmp_path / label)
        with np.load(tmp_path / label / "run.npz", allow_pickle=False) as archive:
            stored = json.loads(str(archive["meta"]))
        assert list(stored) == list(result.info.to_dict())
        assert stored == json.loads(json.dumps(result.info.to_dict()))
        loaded = elbowsat.load_result(tmp_path / label).info
        assert json.dumps(loaded.to_dict()) == json.dumps(result.info.to_dict())
        assert RunInfo.from_dict(loaded.to_dict()).to_dict() == loaded.to_dict()
        for item in dataclasses.fields(RunInfo):
            ours, theirs = getattr(result.info, item.name), getattr(loaded, item.name)
            if isinstance(ours, np.ndarray):
                assert isinstance(theirs, np.ndarray) and np.array_equal(ours, theirs), item.name
            else:
                assert ours == theirs, (label, item.name)


def _raw_metrics(meta: dict[str, Any], series: dict[str, np.ndarray]) -> dict[str, Any]:
    """``metrics()`` as it was computed from the raw mapping and arrays before RunInfo (issue 23)."""
    p, u = series["p"], series["u"]
    limit = np.asarray(meta["torque_limit"], dtype=float)
    norms = np.linalg.norm(p, axis=1) if p.size else np.zeros(0)
    finite = norms[np.isfinite(norms)]
    steps = int(series["t"].shape[0])
    bound = at_bound(u, limit)
    dt = float(meta.get("dt", 0.0))
    simulated = int(meta.get("simulated_steps", steps))
    if "saturated_samples" in meta:
        fraction = (np.asarray(meta["saturated_samples"], dtype=float) / simulated).tolist() if simulated else []
        saturated_time = float(meta["saturated_any_samples"]) * dt
    else:
        fraction = bound.mean(axis=0).tolist() if steps else []
        saturated_time = (bound.any(axis=1).sum() * dt).item() if steps else 0.0
    truth, theta = meta.get("theta_true"), series.get("theta_hat")
    error = None
    if truth is not None and theta is not None and theta.size and steps and not meta.get("diverged", False):
        true = np.asarray(truth, dtype=float)
        error = float(np.linalg.norm(theta[-1] - true) / max(float(np.linalg.norm(true)), 1e-12))
    tolerance = float(meta.get("settle_tolerance", DEFAULT_SETTLE_TOLERANCE))
    final = float(norms[-1]) if steps else float("nan")
    status = "interrupted" if meta.get("interrupted") else "diverged" if meta.get("diverged") else None
    status = status or ("settled" if final <= tolerance else "not_settled")
    metrics = {
        "robot": meta.get("robot"),
        "controller": meta.get("controller"),
        "steps": steps,
        "duration": float(simulated * dt),
        "rms_tracking_error": float(np.sqrt(np.mean(finite**2))) if finite.size else float("nan"),
        "max_tracking_error": float(finite.max()) if finite.size else float("nan"),
        "final_tracking_error": final,
        "max_abs_torque": np.abs(u).max(axis=0).tolist() if steps else [],
        "torque_limit": limit.tolist(),
        "limit_violations": int(meta.get("limit_violations", 0)),
        "saturated_fraction": fraction,
        "saturated_time_s": saturated_time,
        "parameter_error": error,
        "feasibility": meta.get("feasibility"),
        "status": status,
        "settle_tolerance": tolerance,
        "diverged": bool(meta.get("diverged", False)),
        "divergence_reason": meta.get("divergence_reason"),
        "diverged_at_s": meta.get("diverged_at_s"),
        "wall_time_s": float(meta.get("wall_time_s", float("nan"))),
        "compile_time_s": float(meta.get("compile_time_s", 0.0)),
        "interrupted": bool(meta.get("interrupted", False)),
        "interrupted_at_s": meta.get("interrupted_at_s"),
        "log_every": int(meta.get("log_every", 1)),
        "outside_range_time_s": float(meta.get("outside_range_time_s", 0.0)),
        "range_excess": meta.get("range_excess", {}),
    }
    if "controller_statistics" in meta:
        metrics["controller_statistics"] = meta["controller_statistics"]
    return metrics


def _raw(folder: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    with np.load(folder / "run.npz", allow_pickle=False) as archive:
        return json.loads(str(archive["meta"])), {n: archive[n] for n in archive.files if n != "meta"}


def test_metrics_are_those_of_the_raw_arrays_and_metadata(runs, tmp_path):
    for label, result in runs.items():
        result.save(tmp_path / label)
        expected = json.dumps(_raw_metrics(*_raw(tmp_path / label)))  # NaN compares equal as text
        assert json.dumps(result.metrics()) == expected, label
        assert json.dumps(elbowsat.load_result(tmp_path / label).metrics()) == expected, label
        assert (tmp_path / label / "metrics.json").read_text() == json.dumps(json.loads(expected), indent=2) + "\n"


#: Keys of today's metadata that older files lack, and series they lack.
NEWER_KEYS = ("outside_range_samples", "range_excess", "outside_range_time_s", "compile_time_s", "feasibility",
              "settle_tolerance", "saturated_samples", "saturated_any_samples", "simulated_steps")  # fmt: skip
NEWER_SERIES = ("q_meas", "v_meas", "w")


def test_a_file_of_another_version_loads_and_keeps_what_it_does_not_know(short_result, tmp_path):
    short_result.save(tmp_path / "now")
    meta, series = _raw(tmp_path / "now")
    for key in NEWER_KEYS:
        del meta[key]
    for name in NEWER_SERIES:
        del series[name]
    meta["from_the_future"] = {"a": [1, 2]}
    series["future_series"] = np.arange(short_result.steps, dtype=np.int32)
    (tmp_path / "other").mkdir()
    np.savez(tmp_path / "other" / "run.npz", meta=np.array(json.dumps(meta)), **series)

    loaded = elbowsat.load_result(tmp_path / "other")
    info = loaded.info
    assert info.extra == {"from_the_future": {"a": [1, 2]}}
    assert list(loaded.extra_series) == ["future_series"] and loaded.extra_series["future_series"].dtype == np.int32
    assert info.saturated_samples is None and info.feasibility is None and info.settle_tolerance is None
    assert info.range_excess == {} and info.outside_range_time_s == 0.0 and info.compile_time_s == 0.0
    assert loaded.settle_tolerance == DEFAULT_SETTLE_TOLERANCE
    assert loaded.w.shape == (short_result.steps, 0) and loaded.q_meas.shape == (short_result.steps, 0)
    np.testing.assert_array_equal(loaded.p, short_result.p)
    assert json.dumps(loaded.metrics()) == json.dumps(_raw_metrics(meta, series))
    # written back: the unknown key after the known ones, the unknown array after the series
    loaded.save(tmp_path / "again")
    again, arrays = _raw(tmp_path / "again")
    assert list(again)[-1] == "from_the_future" and again["from_the_future"] == {"a": [1, 2]}
    assert list(arrays)[-1] == "future_series" and arrays["future_series"].dtype == np.int32


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("dt", "fast", "'dt' must be a number"),
        ("torque_limit", "x", "'torque_limit' must be a list of numbers"),
        ("diverged", 1, "'diverged' must be true or false"),
        ("log_every", 2.5, "'log_every' must be an integer"),
        ("plant", [1], "'plant' must be a table"),
    ],
)
def test_a_key_of_the_wrong_type_is_one_error(key, value, expected, short_result, tmp_path):
    short_result.save(tmp_path / "now")
    meta, series = _raw(tmp_path / "now")
    meta[key] = value
    (tmp_path / "bad").mkdir()
    np.savez(tmp_path / "bad" / "run.npz", meta=np.array(json.dumps(meta)), **series)
    with pytest.raises(RunFileError, match=expected):
        elbowsat.load_result(tmp_path / "bad")
    with pytest.raises(RunFileError, match=expected):
        RunInfo.from_dict(meta)


def test_an_interrupted_run_gets_its_signal_last(short_result):
    info = dataclasses.replace(short_result.info, signal="SIGINT")
    data = info.to_dict()
    assert list(data)[-1] == "signal" and data["signal"] == "SIGINT"
    assert "signal" not in short_result.info.to_dict()
    assert RunInfo.from_dict(data).signal == "SIGINT"


def test_every_field_of_run_info_is_checked_when_read():
    from elbowsat.sim.run_info import _KINDS

    assert set(_KINDS) == {f.name for f in dataclasses.fields(RunInfo)} - {"extra"}
    for item in dataclasses.fields(RunInfo):
        assert re.search(rf"^ {{8}}{item.name}: ", RunInfo.__doc__ or "", re.M), f"{item.name} is not documented"
