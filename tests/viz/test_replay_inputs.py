"""Replays of bad input: folders that are not runs, corrupt or diverged runs, robots that cannot load.

Each case calls :func:`elbowsat.replay` and expects a one-line :class:`elbowsat.ReplayError` that
names the problem (a folder that is neither a run nor a comparison, a corrupt ``run.npz``, an unknown
robot or a URDF that no longer exists, a run that does not fit its robot, a speed that is not a
positive number), or, for a run that diverged, a warning and a page up to its last finite sample.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from replay_helpers import _save_run, _tracks

import elbowsat

# --- bad input ---------------------------------------------------------------------------------


@pytest.mark.parametrize("make", ["empty", "other files"])
def test_a_folder_that_is_not_a_run(make, tmp_path):
    if make == "other files":
        (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(elbowsat.ReplayError, match="neither a run folder") as info:
        elbowsat.replay(tmp_path, html=tmp_path / "x.html")
    assert "\n" not in str(info.value)
    assert not (tmp_path / "x.html").exists()


def test_a_corrupt_run(tmp_path):
    (tmp_path / "run.npz").write_bytes(b"not an archive")
    with pytest.raises(elbowsat.ReplayError, match=r"run\.npz is corrupt .*rerun the simulation") as info:
        elbowsat.replay(tmp_path, html=tmp_path / "x.html")
    assert str(info.value).count("run.npz") == 1  # the file is named once, not once per layer


@pytest.mark.parametrize(
    ("robot", "fragment"), [("gone/arm.urdf", "URDF file not found"), ("nonexistent", "unknown robot")]
)
def test_a_run_whose_robot_cannot_be_loaded(robot, fragment, tmp_path):
    _save_run(tmp_path / "run", robot, np.zeros((3, 2)), np.zeros((3, 2)), 0.01)
    with pytest.raises(elbowsat.ReplayError, match=fragment) as info:
        elbowsat.replay(tmp_path / "run", html=tmp_path / "x.html")
    assert str(info.value).startswith(f"cannot replay {tmp_path / 'run'}") and "\n" not in str(info.value)


def test_a_run_that_does_not_fit_its_robot(tmp_path):
    _save_run(tmp_path / "run", "planar_elbow", np.zeros((3, 3)), np.zeros((3, 3)), 0.01)
    with pytest.raises(elbowsat.ReplayError, match="nq = 2"):
        elbowsat.replay(tmp_path / "run", html=tmp_path / "x.html")


@pytest.mark.parametrize("speed", [0.0, -1.0, math.nan, math.inf])
def test_speed_must_be_positive(speed, run_dir, tmp_path):
    with pytest.raises(elbowsat.ReplayError, match="speed must be a positive number"):
        elbowsat.replay(run_dir, html=tmp_path / "x.html", speed=speed)


def test_a_diverged_run_replays_up_to_its_last_finite_sample(tmp_path):
    s = np.linspace(0.0, 1.0, 101)[:, None]
    q = np.hstack([s, s])
    q[60:] = np.nan
    run = _save_run(tmp_path / "run", "planar_elbow", q, np.nan_to_num(q), 0.01)
    with pytest.warns(UserWarning, match="first 60 samples"):
        page = elbowsat.replay(run, html=tmp_path / "x.html")
    keys = _tracks(page.read_text(encoding="utf-8"))["/meshcat/proposed/robot/visuals/link2_0"][".position"]
    assert keys[-1]["time"] == pytest.approx(59 * 0.01 * 30)


def test_a_run_whose_urdf_was_deleted_names_the_path(tmp_path):
    urdf = tmp_path / "gone" / "arm.urdf"
    _save_run(tmp_path / "run", "arm", np.zeros((3, 2)), np.zeros((3, 2)), 0.01, urdf_path=str(urdf))
    with pytest.raises(elbowsat.ReplayError) as info:
        elbowsat.replay(tmp_path / "run", html=tmp_path / "x.html")
    message = str(info.value)
    assert str(urdf) in message and "no longer exists" in message and "\n" not in message
