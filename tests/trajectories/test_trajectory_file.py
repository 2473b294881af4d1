"""A planner's trajectory file (trajectories/from_file.py): CSV or NPZ of t, q[, v, a], at every control period."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import elbowsat
from elbowsat.exceptions import TrajectoryError
from elbowsat.trajectories import FileTrajectory

#: A planner's output at 20 Hz: q = (0.5 (1 − cos πt/2), sin t) for t in [0, 2] s.
T = np.linspace(0.0, 2.0, 41)


def _q(t):
    return np.column_stack([0.5 * (1 - np.cos(np.pi * t / 2)), np.sin(t)])


def _v(t):
    return np.column_stack([0.25 * np.pi * np.sin(np.pi * t / 2), np.cos(t)])


def _a(t):
    return np.column_stack([0.125 * np.pi**2 * np.cos(np.pi * t / 2), -np.sin(t)])


def _csv(path, *columns, header="t,q1,q2"):
    table = np.column_stack([T, *columns])
    path.write_text(header + "\n" + "\n".join(",".join(f"{x:.17g}" for x in row) for row in table) + "\n")
    return path


def test_csv_of_positions_gives_spline_derivatives(elbow, tmp_path):
    trajectory = FileTrajectory(elbow.model, _csv(tmp_path / "move.csv", _q(T)))
    fine = np.arange(0.0, 2.0, 0.001)  # the control period, not the file's 50 ms
    ref = trajectory.sample(fine)
    np.testing.assert_allclose(ref.q, _q(fine), atol=2e-5)
    np.testing.assert_allclose(ref.v[100:-100], _v(fine)[100:-100], atol=2e-3)  # the free ends cost a little
    np.testing.assert_allclose(ref.a[200:-200], _a(fine)[200:-200], atol=2e-2)
    np.testing.assert_allclose(trajectory.sample(T).q, _q(T), atol=1e-12)  # through every sample


def test_given_velocities_and_accelerations_are_met_at_the_samples(elbow, tmp_path):
    with_v = FileTrajectory(elbow.model, _csv(tmp_path / "v.csv", _q(T), _v(T), header="# t, q, v"))
    np.testing.assert_allclose(with_v.sample(T).v[:-1], _v(T)[:-1], atol=1e-12)
    path = tmp_path / "qva.npz"
    np.savez(path, t=T, q=_q(T), v=_v(T), a=_a(T))
    with_a = FileTrajectory(elbow.model, path)
    ref = with_a.sample(T[:-1])
    np.testing.assert_allclose(ref.v, _v(T)[:-1], atol=1e-12)
    np.testing.assert_allclose(ref.a, _a(T)[:-1], atol=1e-9)
    after = with_a.sample(np.array([2.0, 3.0]))  # then it holds the last sample at rest
    np.testing.assert_allclose(after.q, _q(T)[[-1, -1]], atol=1e-12)
    assert not after.v.any() and not after.a.any()


def test_bad_files_are_refused_in_one_line(elbow, tmp_path):
    cases = {
        "wide.csv": (lambda p: _csv(p, _q(T), _q(T)[:, :1]), r"wide.csv has 4 columns: give t, then nq = 2 positions"),
        "back.csv": (lambda p: p.write_text("0,0,0\n1,1,1\n0.5,1,1\n"), r"back.csv: times must increase: times\[2\]"),
        "nan.csv": (lambda p: p.write_text("0,0,0\n1,nan,1\n"), r"nan.csv: point 1 is not finite"),
        "text.csv": (lambda p: p.write_text("t,a,b\n0,0,0\n1,x,1\n"), r"text.csv: row 3 is not numbers"),
        "far.csv": (lambda p: p.write_text("0,0,0\n1,0,9\n"), r"far.csv: point 1 puts joint 'elbow' at 9, outside"),
        "late.csv": (lambda p: p.write_text("1,0,0\n2,0,1\n"), r"late.csv: the first time must be 0 s"),
        "noq.npz": (lambda p: np.savez(p, t=T), r"noq.npz has no array 'q'"),
        "vshape.npz": (lambda p: np.savez(p, t=T, q=_q(T), v=_v(T)[:, :1]), r"v must have one row of nv = 2"),
    }
    for name, (write, message) in cases.items():
        path = tmp_path / name
        write(path)
        with pytest.raises(TrajectoryError, match=message) as caught:
            FileTrajectory(elbow.model, path)
        assert "\n" not in str(caught.value), name
    with pytest.raises(TrajectoryError, match=r"trajectory file not found: .*missing\.csv"):
        FileTrajectory(elbow.model, tmp_path / "missing.csv")


def test_a_scenario_reads_the_file_relative_to_itself(tmp_path, monkeypatch):
    folder = tmp_path / "study"
    folder.mkdir()
    _csv(folder / "move.csv", _q(T))
    (folder / "planned.toml").write_text('duration = 3.0\n[trajectory]\nkind = "file"\npath = "move.csv"\n')
    monkeypatch.chdir(tmp_path)  # elsewhere: the path is the scenario file's, not the working folder's
    scenario = elbowsat.load_scenario(folder / "planned.toml")
    assert scenario.data["trajectory"] == {"kind": "file", "path": str((folder / "move.csv").resolve())}
    result = scenario.run()
    assert result.metrics()["status"] == "settled"
    np.testing.assert_allclose(result.q_d[::50][:40], _q(T)[:40], atol=1e-9)  # the file's samples, at k dt


def test_the_cli_refuses_a_bad_file_with_exit_2(tmp_path, capsys):
    from elbowsat.cli import main

    (tmp_path / "bad.csv").write_text("0,0,0\n0,1,1\n")
    (tmp_path / "bad.toml").write_text('[trajectory]\nkind = "file"\npath = "bad.csv"\n')
    assert main(["simulate", str(tmp_path / "bad.toml"), "--no-figures", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("elbowsat: error: bad.csv: times must increase") and "\n" not in err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("name", ["waypoints.toml", "planned_move.toml"])
def test_the_examples_settle(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    example = Path(__file__).resolve().parents[2] / "examples" / name
    assert elbowsat.load_scenario(example).run().metrics()["status"] == "settled"
