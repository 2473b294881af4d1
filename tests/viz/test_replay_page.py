"""Replay pages: what the static page draws, and when, checked against Pinocchio's own kinematics.

The page's drawing commands are decoded (meshcat sends msgpack blobs, which the static page embeds
as base64; ``tests/replay_helpers.py`` decodes them) to check that the page is self-contained, that
it draws the robot, its ghost, the desired path and the label, that its animation plays on the run's
time base (each key a sample's, with the pose Pinocchio computes for it), that the desired tip follows
q_d, speed and loop, decimation and the page's size, comparison pages, simple shapes for missing
meshes, mesh storage and collision meshes, the Panda pages' size targets, the key samples, and the
report's tick labels (the page's own JavaScript run in ``node``, when it is installed). No browser
and no server: the shared runs and pages are fixtures of ``tests/conftest.py``.
"""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import child_env
from replay_helpers import _animation, _commands, _payload, _report, _save_run, _tracks

import elbowsat
from elbowsat.compare import ComparisonResult
from elbowsat.viz.scene import FPS

# --- the API -----------------------------------------------------------------------------------


def test_import_elbowsat_imports_no_meshcat(tmp_path):
    code = (
        "import sys, elbowsat\n"
        "from elbowsat.viz.replay import LiveReplay\n"
        "assert callable(elbowsat.replay)\n"
        "print('meshcat' in sys.modules)\n"
    )
    env = child_env()
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "False"


def test_replay_is_public():
    assert "replay" in elbowsat.__all__ and "ReplayError" in elbowsat.__all__
    assert elbowsat.replay is sys.modules["elbowsat.viz.replay"].replay
    assert issubclass(elbowsat.ReplayError, elbowsat.ElbowsatError) and issubclass(elbowsat.ReplayError, ValueError)


# --- the page ----------------------------------------------------------------------------------


def test_page_is_self_contained(page):
    text = page.read_text(encoding="utf-8")
    assert "MeshCat.Viewer" in text  # meshcat's viewer is inlined
    assert not re.search(r"<script[^>]*\bsrc\s*=", text, re.IGNORECASE)
    assert not re.search(r"<link\b", text, re.IGNORECASE)
    urls = set(re.findall(r"https?://[^\s\"'<>)]+", text))
    allowed = ("http://www.w3.org/", "https://github.com/leeoniya/uPlot")  # XML namespaces; uPlot's licence banner
    assert {url for url in urls if not url.startswith(allowed)} == set()
    assert "<title>planar_elbow · proposed · elbowsat replay</title>" in text


def test_page_draws_robot_ghost_path_and_label(page):
    drawn = {c["path"] for c in _commands(page.read_text(encoding="utf-8")) if c["type"] == "set_object"}
    visuals = {f"/meshcat/proposed/robot/visuals/{name}" for name in ("base_link_0", "link1_0", "link2_0")}
    assert visuals <= drawn
    assert {"/meshcat/proposed/ghost/shoulder/joint", "/meshcat/proposed/ghost/elbow/joint"} <= drawn
    assert {"/meshcat/proposed/desired_path", "/meshcat/proposed/desired_tip", "/meshcat/proposed/label"} <= drawn


def test_ghost_is_translucent(page):
    ghost = [
        c for c in _commands(page.read_text(encoding="utf-8")) if "/ghost/" in c["path"] and c["type"] == "set_object"
    ]
    assert ghost
    for command in ghost:
        (material,) = command["object"]["materials"]
        assert material["transparent"] and 0 < material["opacity"] < 1


def test_animation_plays_on_the_runs_time_base(page, run_dir):
    """Key k plays at k / fps s; its time is a sample's, and its pose the sample's, by Pinocchio."""
    run = elbowsat.load_result(run_dir)
    text = page.read_text(encoding="utf-8")
    animation = _animation(text)
    assert animation["options"] == {"play": True, "repetitions": 1}
    fps = {entry["clip"]["fps"] for entry in animation["animations"]}
    assert fps == {FPS}
    tracks = _tracks(text)
    keys = tracks["/meshcat/proposed/robot/visuals/link2_0"][".position"]
    times = np.array([key["time"] for key in keys]) / FPS
    assert times[0] == 0.0 and times[-1] == pytest.approx(run.t[-1] - run.t[0], abs=1e-9)
    assert len(keys) <= 30 * (run.t[-1] - run.t[0]) + 2  # decimated from 1000 samples
    # never denser than fps, sparser where the motion is straight; the last key is the run's end, wherever it falls
    assert np.diff(times[:-1]).min() >= 1 / FPS - 0.0011 and times[-1] > times[-2]
    robot = elbowsat.load_robot("planar_elbow")
    model, data = robot.model, robot.model.createData()
    visual = robot.visual_model
    visual_data = visual.createData()
    g = visual.getGeometryId("link2_0")
    for time, key in zip(times[::7], keys[::7], strict=True):
        i = int(np.argmin(np.abs(run.t - run.t[0] - time)))
        assert run.t[i] - run.t[0] == pytest.approx(time, abs=1e-9)  # each key at a sample's own time
        pin.forwardKinematics(model, data, run.q[i])
        pin.updateGeometryPlacements(model, data, visual, visual_data)
        np.testing.assert_allclose(key["value"], visual_data.oMg[g].translation, atol=1e-9)
    assert not np.allclose(keys[0]["value"], keys[-1]["value"])  # the arm moves


def test_desired_tip_follows_q_d(page, run_dir):
    run = elbowsat.load_result(run_dir)
    keys = _tracks(page.read_text(encoding="utf-8"))["/meshcat/proposed/desired_tip"][".position"]
    robot = elbowsat.load_robot("planar_elbow")
    data = robot.model.createData()
    tip = robot.model.getFrameId("tip")
    for key in keys[::5]:
        i = int(np.argmin(np.abs(run.t - run.t[0] - key["time"] / 30.0)))
        pin.framesForwardKinematics(robot.model, data, run.q_d[i])
        np.testing.assert_allclose(key["value"], data.oMf[tip].translation, atol=1e-9)


def test_speed_and_loop(run_dir, tmp_path):
    text = elbowsat.replay(run_dir, html=tmp_path / "fast.html", speed=2.0, loop=True).read_text(encoding="utf-8")
    animation = _animation(text)
    assert {entry["clip"]["fps"] for entry in animation["animations"]} == {60.0}  # run time / 2
    assert animation["options"]["repetitions"] == math.inf
    report = _report(text)
    assert report["speed"] == 2.0 and report["loop"] is True  # the page's clock: run time × speed


def test_long_runs_are_decimated_and_the_page_stays_small(tmp_path):
    """A 60 s run sampled at 1 kHz: at most 30 key frames per second, and a page well under 4 MB."""
    steps = 60_001
    s = np.linspace(0.0, 1.0, steps)[:, None]
    q_d = np.hstack([np.sin(6 * np.pi * s), np.cos(4 * np.pi * s)])
    run = _save_run(tmp_path / "long", "planar_elbow", q_d + 0.01, q_d, 0.001)
    page = elbowsat.replay(run, html=tmp_path / "long.html")
    keys = _tracks(page.read_text(encoding="utf-8"))["/meshcat/proposed/robot/visuals/link1_0"][".position"]
    assert 60 <= len(keys) <= 60 * 30 + 2
    assert page.stat().st_size < 4e6
    report = _report(page.read_text(encoding="utf-8"))
    assert len(report["x"]) <= 2 * 800  # the plots' min-max decimation


@pytest.mark.slow
def test_comparison_has_one_labelled_robot_per_controller_on_one_time_base(comparison_page):
    commands = _commands(comparison_page.read_text(encoding="utf-8"))
    controllers = ("proposed", "slotine-li", "oracle")
    offsets = {}
    for name in controllers:
        (root,) = [c for c in commands if c["type"] == "set_transform" and c["path"] == f"/meshcat/{name}"]
        offsets[name] = np.array(root["matrix"]).reshape(4, 4).T[:3, 3]
        (label,) = [c for c in commands if c["type"] == "set_object" and c["path"] == f"/meshcat/{name}/label"]
        assert label["object"]["textures"][0]["text"] == name
    xs = [offsets[name][0] for name in controllers]
    assert xs == sorted(xs) and min(np.diff(xs)) > 0.5  # side by side, left to right, apart
    tracks = _tracks(comparison_page.read_text(encoding="utf-8"))
    ends = {path.split("/")[2]: keys[".position"][-1]["time"] for path, keys in tracks.items()}
    assert set(ends) == set(controllers) and len(set(ends.values())) == 1


def test_comparison_result_and_mapping_are_accepted(comparison_dir, tmp_path):
    result = ComparisonResult(directory=comparison_dir, rows=[], scenario={})
    assert elbowsat.replay(result, html=tmp_path / "a.html").is_file()
    runs = {"one": elbowsat.load_result(comparison_dir / "proposed")}
    assert "/meshcat/one/label" in {
        c["path"] for c in _commands(elbowsat.replay(runs, html=tmp_path / "b.html").read_text())
    }


# --- missing meshes ----------------------------------------------------------------------------


def test_missing_meshes_draw_simple_shapes(arms_without_meshes):
    drawn = {
        c["path"]
        for c in _commands(arms_without_meshes["big"].read_text(encoding="utf-8"))
        if c["type"] == "set_object"
    }
    assert {"/meshcat/proposed/robot/shoulder/joint", "/meshcat/proposed/robot/elbow/joint"} <= drawn
    assert "/meshcat/proposed/robot/shoulder/to_elbow" in drawn  # a cylinder between the joints
    assert not any("/visuals/" in path for path in drawn)


# --- key frames, meshes, sizes -----------------------------------------------------------------


def test_key_samples_are_no_denser_than_fps_and_reproduce_the_motion():
    """Linear interpolation between the kept keys stays within KEY_TOLERANCE of every 1/fps sample."""
    from elbowsat.viz.scene import KEY_TOLERANCE, key_samples

    t = np.arange(10_001) * 1e-3  # 10 s at 1 kHz: a 1 s move, then rest
    s = np.clip(t, 0.0, 1.0)[:, None]
    motion = np.hstack([np.sin(np.pi * s), 1.5 * s**2])
    keys = key_samples(t, 30.0, motion)
    grid = key_samples(t, 30.0)
    assert set(keys) <= set(grid) and keys[0] == 0 and keys[-1] == len(t) - 1
    assert len(keys) < 0.2 * len(grid)  # the 9 s at rest cost almost nothing
    for j in range(2):
        between = np.interp(t[grid], t[keys], motion[keys, j])
        assert np.abs(between - motion[grid, j]).max() <= KEY_TOLERANCE + 1e-12


@pytest.fixture(scope="module")
def ur5_by_path(tmp_path_factory) -> Path:
    """A short UR5 run whose URDF is a copy elsewhere, with its package://example-robot-data/ meshes."""
    from elbowsat.models.robots import load_robot

    folder = tmp_path_factory.mktemp("ur5")
    urdf = folder / "copy" / "ur5.urdf"
    urdf.parent.mkdir()
    shutil.copyfile(load_robot("ur5").urdf_path, urdf)
    steps = 31
    q_d = np.linspace(0.0, 0.5, steps)[:, None] * np.ones(6)
    return _save_run(folder / "run", str(urdf), q_d, q_d, 0.01, urdf_path=str(urdf))


def test_a_urdf_given_by_path_replays_with_its_package_meshes(ur5_by_path, tmp_path, recwarn):
    page = elbowsat.replay(ur5_by_path, html=tmp_path / "ur5.html")
    assert not [w for w in recwarn if "mesh" in str(w.message)]
    drawn = {c["path"] for c in _commands(page.read_text(encoding="utf-8")) if c["type"] == "set_object"}
    assert sum("/robot/visuals/" in path for path in drawn) >= 7  # base, shoulder, ..., wrist 3


@pytest.mark.slow
def test_each_distinct_mesh_is_stored_once(ur5_by_path, tmp_path):
    """Three robots with the same meshes make a page barely larger than one robot's."""
    run = elbowsat.load_result(ur5_by_path)
    one = elbowsat.replay({"a": run}, html=tmp_path / "one.html", mesh="visual").stat().st_size
    three = elbowsat.replay({"a": run, "b": run, "c": run}, html=tmp_path / "three.html", mesh="visual").stat().st_size
    assert three < 1.1 * one, (one, three)
    manifest, _ = _payload((tmp_path / "three.html").read_text(encoding="utf-8"))
    large = [tuple(s) for segments in manifest["commands"] for s in segments if s[1] > 100_000]
    assert large and len(large) == 3 * len(set(large))  # every large segment (a mesh) is shared by the 3 robots


def test_collision_meshes_make_a_lighter_page(ur5_by_path, tmp_path):
    visual = elbowsat.replay(ur5_by_path, html=tmp_path / "v.html").stat().st_size
    collision = elbowsat.replay(ur5_by_path, html=tmp_path / "c.html", mesh="collision").stat().st_size
    assert collision < visual


@pytest.mark.slow
def test_a_comparison_draws_collision_meshes_unless_asked(ur5_by_path, tmp_path):
    """mesh="auto" (the default): a run's visual meshes, a comparison's collision meshes (issue 22, item 8)."""
    run = elbowsat.load_result(ur5_by_path)

    def files(page: Path) -> set[str]:
        text = page.read_text(encoding="utf-8")
        return {c["path"].split("/")[-1] for c in _commands(text) if c["type"] == "set_object"}

    single = elbowsat.replay(run, html=tmp_path / "one.html")
    pair = elbowsat.replay({"a": run, "b": run}, html=tmp_path / "two.html")
    visual = elbowsat.replay({"a": run, "b": run}, html=tmp_path / "two-visual.html", mesh="visual")
    assert pair.stat().st_size < single.stat().st_size < visual.stat().st_size
    assert files(visual) != files(pair)


@pytest.mark.slow
def test_panda_pages_meet_their_size_targets(panda_pages):
    """A short Panda run: one run ≤ 8 MB, a comparison of 7 controllers ≤ 20 MB (docs/replay.md has full sizes)."""
    single, many = panda_pages["single"].stat().st_size, panda_pages["comparison"].stat().st_size
    assert single <= 8e6 and many <= 20e6, (single, many)


# --- the report's tick labels ------------------------------------------------------------------


def test_report_tick_labels_keep_their_meaning_at_any_scale():
    """The plots' y ticks: ‖p‖ ≈ 1e-5 rad once read "0" at every tick (issue 22, item 7). Runs the page's own JS."""
    node = shutil.which("node") or shutil.which("nodejs")
    if node is None:
        pytest.skip("node is not installed: the tick labels are checked in the browser tests only")
    source = (Path(elbowsat.__file__).parent / "viz" / "assets" / "report.js").read_text(encoding="utf-8")
    function = re.search(r"^function elbowsatTickLabels.*?^}$", source, re.S | re.M)
    assert function, "report.js lost elbowsatTickLabels"
    cases = [
        [0, 2e-6, 4e-6, 6e-6, 8e-6, 1e-5],
        [-3e-5, -1.5e-5, 0, 1.5e-5],
        [0, 0.5, 1, 1.5],
        [-10, 0, 10, 20],
        [0, 25000, 50000, 75000, 100000, 125000],
        [3.1, 3.2, 3.3],
        [0.001, 0.0015, 0.002],
    ]
    script = function.group(0) + f"\nconsole.log(JSON.stringify({json.dumps(cases)}.map(elbowsatTickLabels)));"
    out = subprocess.run([node, "-e", script], capture_output=True, text=True, timeout=60, check=True).stdout
    for ticks, labels in zip(cases, json.loads(out), strict=True):
        assert len(set(labels)) == len(labels), (ticks, labels)  # distinct ticks, distinct labels
        for value, label in zip(ticks, labels, strict=True):  # and each label reads as its value
            assert float(label.replace("−", "-")) == pytest.approx(value, rel=1e-9, abs=1e-12), (ticks, labels)
