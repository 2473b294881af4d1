"""Replays in meshcat: the page and its animation, the live server, bad input, and a real browser.

The page's drawing commands are decoded (meshcat sends msgpack blobs, which the static page embeds
as base64) to check what is drawn and when, against Pinocchio's own kinematics. The browser tests
render the page in headless Chromium (Debian package ``chromium``) and compare screenshots: the
robot is drawn (the page differs from the same page emptied of its robots) and fills a good part
of the view, whatever its size, and it moves (two moments of the animation differ). Without
Chromium they skip, unless ``ELBOWSAT_REQUIRE_BROWSER=1`` (set by ``.ci/run``) turns the skip into
a failure. With ``ELBOWSAT_SAVE_SCREENSHOT=1`` the comparison's screenshot is saved into
``docs/figures/replay/`` for ``docs/replay.md``.
"""

from __future__ import annotations

import base64
import contextlib
import gzip
import json
import math
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import urllib.error
import urllib.request
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

import elbowsat
from elbowsat.cli import main
from elbowsat.compare import ComparisonResult, compare
from elbowsat.viz.replay import LiveReplay
from elbowsat.viz.scene import FPS

ROOT = Path(__file__).resolve().parent.parent
FIGURES = ROOT / "docs" / "figures" / "replay"
#: Chromium without a GPU: WebGL through SwiftShader, no network, no first-run chores.
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--no-first-run",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
)
#: A short Section 4 move: 1 s, the elbow reaching q_f within 0.5 s.
SHORT = {"duration": 1.0, "trajectory": {"td": 0.5}}
#: A 2R arm of link length {L} m whose meshes are missing.
MISSING_MESHES_URDF = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base_link">
    <visual><geometry><mesh filename="package://no_such_package/meshes/base.stl"/></geometry></visual>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0"/><axis xyz="0 -1 0"/>
    <limit effort="10" lower="-3.14" upper="3.14" velocity="10"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="{half} 0 0"/><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <visual><geometry><mesh filename="package://no_such_package/meshes/link1.stl"/></geometry></visual>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="{L} 0 0"/><axis xyz="0 -1 0"/>
    <limit effort="10" lower="-3.14" upper="3.14" velocity="10"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="{half} 0 0"/><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <visual><geometry><mesh filename="package://no_such_package/meshes/link2.stl"/></geometry></visual>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/><child link="tip"/><origin xyz="{L} 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
"""


# --- helpers -----------------------------------------------------------------------------------


def _payload(page: str) -> tuple[dict, bytes]:
    """The manifest and the inflated buffer of a report page."""
    manifest = json.loads(re.search(r'id="elbowsat-manifest">(.*?)</script>', page, re.S).group(1))
    payload = re.search(r'id="elbowsat-payload">(.*?)</script>', page, re.S).group(1)
    return manifest, gzip.decompress(base64.b64decode(payload))


def _commands(page: str) -> list[dict]:
    """The drawing commands embedded in a page, decoded, in drawing order."""
    import umsgpack

    manifest, buffer = _payload(page)
    return [umsgpack.unpackb(b"".join(buffer[o : o + n] for o, n in segments)) for segments in manifest["commands"]]


def _report(page: str) -> dict:
    """The plots' data of a report page."""
    manifest, buffer = _payload(page)
    offset, size = manifest["report"]
    return json.loads(buffer[offset : offset + size].decode("utf-8"))


def _animation(page: str) -> dict:
    (command,) = [c for c in _commands(page) if c["type"] == "set_animation"]
    return command


def _tracks(page: str) -> dict[str, dict[str, list]]:
    """Animation tracks by node path, then by property (".position", ".quaternion")."""
    return {
        entry["path"]: {track["name"]: track["keys"] for track in entry["clip"]["tracks"]}
        for entry in _animation(page)["animations"]
    }


def _without_robots(page: str) -> str:
    """The same page with no robot, ghost, path or label, and no animation: an empty scene, same camera."""
    from elbowsat.viz.page import pack_commands

    manifest, buffer = _payload(page)
    offset, size = manifest["report"]
    kept = [
        c
        for c in _commands(page)
        if not (c["type"] == "set_object" and c["path"].startswith("/meshcat/")) and c["type"] != "set_animation"
    ]
    packed, new = pack_commands(kept)
    new["report"] = [len(packed), size]
    payload = base64.b64encode(gzip.compress(bytes(packed) + buffer[offset : offset + size])).decode("ascii")
    page = re.sub(
        r'(id="elbowsat-manifest">).*?(</script>)',
        lambda m: m.group(1) + json.dumps(new) + m.group(2),
        page,
        flags=re.S,
    )
    return re.sub(
        r'(id="elbowsat-payload">).*?(</script>)', lambda m: m.group(1) + payload + m.group(2), page, flags=re.S
    )


def _save_run(folder: Path, robot: str, q: np.ndarray, q_d: np.ndarray, dt: float, **meta: object) -> Path:
    """Save a run of the given motion (other series zero) as `elbowsat simulate` does."""
    steps, nv = q.shape
    zeros = np.zeros((steps, nv))
    series = {"t": np.arange(steps) * dt, "q": q, "q_d": q_d, "p": q - q_d, "u": zeros}
    info = {
        "robot": robot,
        "controller": "proposed",
        "dt": dt,
        "torque_limit": [10.0] * nv,
        "scenario": {"robot": robot},
    }
    elbowsat.SimulationResult(series=series, meta={**info, **meta}).save(folder)
    return folder


def _arm_without_meshes(folder: Path, length: float) -> Path:
    """A run of a 2R arm with links of ``length`` m whose URDF's meshes are missing."""
    folder.mkdir(parents=True)
    urdf = folder / "arm.urdf"
    urdf.write_text(MISSING_MESHES_URDF.format(L=length, half=length / 2))
    s = np.linspace(0.0, 1.0, 101)[:, None]
    q_d = np.array([0.2, 0.3]) + s * np.array([1.0, 1.5])
    return _save_run(folder / "run", str(urdf), q_d - 0.2 * np.sin(np.pi * s), q_d, 0.01, urdf_path=str(urdf))


def _get(url: str) -> int:
    with urllib.request.urlopen(url, timeout=10) as response:
        response.read()
        return int(response.status)


def _refused(url: str) -> bool:
    try:
        _get(url)
    except (urllib.error.URLError, ConnectionError, OSError):
        return True
    return False


def _port(url: str) -> int:
    match = re.match(r"http://127\.0\.0\.1:(\d+)/", url)
    assert match, url
    return int(match.group(1))


# --- fixtures ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    """A 1 s Section 4 run of the elbow, saved as `elbowsat simulate` saves it."""
    folder = tmp_path_factory.mktemp("replay") / "run"
    elbowsat.Scenario.from_dict(SHORT).run().save(folder)
    return folder


@pytest.fixture(scope="module")
def comparison_dir(tmp_path_factory) -> Path:
    """A 1 s comparison of three controllers on the elbow."""
    folder = tmp_path_factory.mktemp("replay") / "cmp"
    compare(elbowsat.Scenario.from_dict(SHORT), ["proposed", "slotine-li", "oracle"], folder, workers=2)
    return folder


@pytest.fixture(scope="module")
def page(run_dir, tmp_path_factory) -> Path:
    return elbowsat.replay(run_dir, html=tmp_path_factory.mktemp("page") / "replay.html")


@pytest.fixture(scope="module")
def comparison_page(comparison_dir, tmp_path_factory) -> Path:
    return elbowsat.replay(comparison_dir, html=tmp_path_factory.mktemp("page") / "comparison.html")


@pytest.fixture(scope="module")
def arms_without_meshes(tmp_path_factory) -> dict[str, Path]:
    """Pages of a 10 cm and a 10 m arm whose meshes are missing."""
    pages = {}
    for name, length in (("tiny", 0.05), ("big", 5.0)):
        run = _arm_without_meshes(tmp_path_factory.mktemp(name) / "arm", length)
        with pytest.warns(UserWarning) as caught:
            pages[name] = elbowsat.replay(run, html=run.parent / f"{name}.html")
        assert any("no meshes" in str(warning.message) for warning in caught)
    return pages


# --- the API -----------------------------------------------------------------------------------


def test_import_elbowsat_imports_no_meshcat(tmp_path):
    code = (
        "import sys, elbowsat\n"
        "from elbowsat.viz.replay import LiveReplay\n"
        "assert callable(elbowsat.replay)\n"
        "print('meshcat' in sys.modules)\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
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


# --- missing meshes and bad input ----------------------------------------------------------------


def test_missing_meshes_draw_simple_shapes(arms_without_meshes):
    drawn = {
        c["path"]
        for c in _commands(arms_without_meshes["big"].read_text(encoding="utf-8"))
        if c["type"] == "set_object"
    }
    assert {"/meshcat/proposed/robot/shoulder/joint", "/meshcat/proposed/robot/elbow/joint"} <= drawn
    assert "/meshcat/proposed/robot/shoulder/to_elbow" in drawn  # a cylinder between the joints
    assert not any("/visuals/" in path for path in drawn)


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


# --- live --------------------------------------------------------------------------------------


def test_live_replay_answers_on_localhost_and_stops(run_dir):
    live = elbowsat.replay(run_dir, block=False)
    assert isinstance(live, LiveReplay)
    try:
        assert live.url.startswith("http://127.0.0.1:")
        assert _get(live.url) == 200
    finally:
        live.close()
    assert live.closed and _refused(live.url)
    live.close()  # twice is fine


def test_a_port_in_use_is_skipped(run_dir):
    """meshcat's server tries 7000, 7001, ... for the page: a port in use is skipped, not fatal."""
    with contextlib.ExitStack() as stack:
        blocker = stack.enter_context(socket.socket())
        blocker.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # despite TIME_WAIT from earlier tests
        with contextlib.suppress(OSError):  # if 7000 is taken already, so much the better
            blocker.bind(("127.0.0.1", 7000))
            blocker.listen()
        first = stack.enter_context(elbowsat.replay(run_dir, block=False))
        second = stack.enter_context(elbowsat.replay(run_dir, block=False))
        ports = {_port(first.url), _port(second.url)}
        assert len(ports) == 2 and 7000 not in ports
        assert _get(first.url) == 200 and _get(second.url) == 200


# --- the command line --------------------------------------------------------------------------


def test_cli_writes_the_page(run_dir, tmp_path, capsys):
    out = tmp_path / "page.html"
    assert main(["replay", str(run_dir), "--html", str(out), "--speed", "0.5"]) == 0
    assert out.is_file() and f"wrote {out}" in capsys.readouterr().out
    assert {e["clip"]["fps"] for e in _animation(out.read_text(encoding="utf-8"))["animations"]} == {15.0}


@pytest.mark.parametrize("args", [["{tmp}"], ["{run}", "--speed", "0"], ["{tmp}/missing"]])
def test_cli_bad_input_is_one_line_and_exit_2(args, run_dir, tmp_path, capfd):
    argv = ["replay", *(a.format(tmp=tmp_path, run=run_dir) for a in args), "--html", str(tmp_path / "x.html")]
    assert main(argv) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("elbowsat: error: "), err


def test_cli_warns_about_missing_meshes_in_one_line(tmp_path, capfd):
    run = _arm_without_meshes(tmp_path / "arm", 0.5)
    assert main(["replay", str(run), "--html", str(tmp_path / "x.html")]) == 0
    err = capfd.readouterr().err.strip().splitlines()
    assert err and all(line.startswith("elbowsat: warning: ") for line in err), err
    assert any("no meshes" in line for line in err)


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "kill"])
def test_cli_live_serves_until_stopped(stop, run_dir):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    process = subprocess.Popen(
        [sys.executable, "-m", "elbowsat", "replay", str(run_dir), "--loop"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        line = process.stdout.readline()
        match = re.search(r"open (http://127\.0\.0\.1:\d+/static/) in a browser", line)
        assert match, (line, process.stderr.read() if process.poll() is not None else "")
        assert _get(match.group(1)) == 200
        process.send_signal(stop)
        _, err = process.communicate(timeout=20)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, err
    assert _refused(match.group(1))


# --- in a real browser ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def browser() -> str:
    """Chromium's executable, or a skip (a failure when ELBOWSAT_REQUIRE_BROWSER=1)."""
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    reason = "headless Chromium is not installed (Debian: apt-get install chromium): browser tests skipped"
    if os.environ.get("ELBOWSAT_REQUIRE_BROWSER") == "1":
        pytest.fail(f"{reason}, but ELBOWSAT_REQUIRE_BROWSER=1 requires them")
    pytest.skip(reason)


#: Wall time one headless Chromium gets, and how many times a hung one is started afresh. On a loaded
#: 2-core machine it has, rarely, hung for good after the page was ready (the process never exits,
#: whatever its virtual-time budget); a second process with a fresh profile renders the same page.
BROWSER_TIMEOUT, BROWSER_ATTEMPTS = 180, 2


def _browser_run(command: list[str], timeout: float = BROWSER_TIMEOUT) -> subprocess.CompletedProcess[str] | None:
    """Run headless Chromium in its own process group; None if it hung (the whole group is killed)."""
    process = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        stdout, stderr = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)  # its renderer and GPU processes too
        process.communicate()
        return None
    return subprocess.CompletedProcess(command, process.returncode, stdout, stderr)


def _chromium(browser: str, url: str, out: Path, size: tuple[int, int], budget: int, *, dom: bool = False) -> Any:
    """Render ``url`` in headless Chromium for ``budget`` ms of virtual time: its PNG as RGB, or its DOM."""
    from PIL import Image

    args = [
        browser,
        *CHROMIUM_FLAGS,
        f"--window-size={size[0]},{size[1]}",
        f"--virtual-time-budget={budget}",
        "--dump-dom" if dom else f"--screenshot={out}",
    ]
    if url.startswith("file:"):
        args.append("--host-resolver-rules=MAP * ~NOTFOUND")  # offline: the page must need no network
    for attempt in range(BROWSER_ATTEMPTS):
        proc = _browser_run([*args, f"--user-data-dir={out.with_suffix(f'.profile{attempt}')}", url])
        if proc is not None:
            break
    else:
        pytest.fail(f"headless Chromium hung {BROWSER_ATTEMPTS} times ({BROWSER_TIMEOUT} s each) on {url}")
    if dom:
        assert "<body" in proc.stdout, f"Chromium dumped no DOM of {url} (exit {proc.returncode}): {proc.stderr[-800:]}"
        return proc.stdout
    assert out.is_file(), f"Chromium wrote no screenshot of {url} (exit {proc.returncode}): {proc.stderr[-800:]}"
    return np.asarray(Image.open(out).convert("RGB"), dtype=int)


#: Window sizes of the screenshots (wide enough for the report's two columns), and the viewer's share.
SMALL, LARGE, VIEWER = (1100, 620), (1300, 700), 11 / 20


def _viewer(image: np.ndarray) -> np.ndarray:
    """The 3D view of a report page's screenshot (its left column)."""
    return image[:, : int(image.shape[1] * VIEWER) - 2]


def _plots(image: np.ndarray) -> np.ndarray:
    """The plots' column of a report page's screenshot."""
    return image[:, int(image.shape[1] * VIEWER) + 2 :]


def _state(dom: str) -> dict:
    """What the report page says about itself: body data-* attributes, and each time cursor's position."""
    (body,) = re.findall(r"<body([^>]*)>", dom)
    state = dict(re.findall(r'data-([a-z]+)="([^"]*)"', body))
    charts = re.findall(r'<figure class="chart" data-id="([a-z]+)"', dom)
    cursors = [float(x) for x in re.findall(r'class="time-cursor" data-left="([-0-9.]+)"', dom)]
    return {**state, "charts": charts, "cursors": cursors, "canvases": dom.count("<canvas")}


@pytest.fixture(scope="module")
def panda_pages(tmp_path_factory) -> dict[str, Path]:
    """A 0.6 s Panda run with its visual meshes: its page, and a page of it under 8 controllers' names."""
    folder = tmp_path_factory.mktemp("panda")
    run = elbowsat.Scenario.from_dict({"robot": "panda", "duration": 0.6}).run()
    names = ["proposed", "sadegh-horowitz", "slotine-li", "computed-torque", "pd-gravity", "oracle", "literal"]
    names.append("pid-antiwindup")  # the default Panda comparison without the mpc extra: 8 robots
    return {
        "single": elbowsat.replay(run, html=folder / "panda.html"),
        "comparison": elbowsat.replay(dict.fromkeys(names, run), html=folder / "cmp.html"),
    }


@pytest.fixture(scope="module")
def screenshots(browser, page, comparison_page, arms_without_meshes, panda_pages, run_dir, tmp_path_factory) -> dict:
    """Every screenshot and DOM the browser tests look at, taken in parallel: name → RGB array or DOM text."""
    from elbowsat.viz.server import start_server, stop_server

    folder = tmp_path_factory.mktemp("screenshots")
    jobs: dict[str, tuple[str, tuple[int, int], int, bool]] = {}  # name → (URL, window, virtual ms, DOM?)
    for name, path in {"elbow": page, "comparison": comparison_page, **arms_without_meshes}.items():
        empty = path.with_name(f"{path.stem}-empty.html")
        empty.write_text(_without_robots(path.read_text(encoding="utf-8")), encoding="utf-8")
        size, moment = (LARGE, "0.4") if name == "comparison" else (SMALL, "0")
        jobs[name] = (f"{path.as_uri()}#t={moment}", size, 3000, False)
        jobs[f"{name}-empty"] = (f"{empty.as_uri()}#t=0", size, 3000, False)
    jobs["elbow-moving"] = (f"{page.as_uri()}#t=0.4", SMALL, 3000, False)
    jobs["elbow-dom-0.4"] = (f"{page.as_uri()}#t=0.4", SMALL, 3000, True)
    jobs["elbow-dom-played"] = (page.as_uri(), SMALL, 6000, True)  # no #t=: it plays
    jobs["comparison-dom"] = (f"{comparison_page.as_uri()}#t=0.4", LARGE, 3000, True)
    for t in ("0.1", "0.5"):  # the heavy page: 10 MB of Collada meshes to parse before the moment holds
        jobs[f"panda-{t}"] = (f"{panda_pages['single'].as_uri()}#t={t}", SMALL, 8000, False)
    server = start_server()  # an empty live scene, to compare the live replay with
    try:
        with elbowsat.replay(run_dir, block=False) as live:
            jobs["live"] = (live.url, SMALL, 6000, False)  # the scene comes over a websocket, in real time
            jobs["live-empty"] = (server.web_url, SMALL, 6000, False)
            with ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 2)) as pool:
                futures = {  # the heavy Panda pages first, so that they do not finish last
                    name: pool.submit(_chromium, browser, url, folder / f"{name}.png", size, budget, dom=dom)
                    for name, (url, size, budget, dom) in sorted(jobs.items(), key=lambda job: "panda" not in job[0])
                }
                images = {name: future.result() for name, future in futures.items()}
    finally:
        stop_server(server)
    if os.environ.get("ELBOWSAT_SAVE_SCREENSHOT") == "1":
        FIGURES.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(folder / "comparison.png", FIGURES / "comparison.png")
    return images


def _changed(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pixels that differ clearly between two screenshots."""
    return np.abs(a - b).max(axis=2) > 40


def _span(mask: np.ndarray) -> float:
    """The larger of the fractions of the image's width and height that the changed pixels span."""
    rows, columns = np.nonzero(mask)
    return max((np.ptp(rows) + 1) / mask.shape[0], (np.ptp(columns) + 1) / mask.shape[1])


@pytest.mark.parametrize("name", ["elbow", "tiny", "big"], ids=["elbow", "10 cm arm", "10 m arm"])
def test_browser_draws_the_robot_filling_the_view(name, screenshots):
    """The 3D view differs clearly from its empty scene, over a good part of it, whatever the arm's size."""
    drawn = _changed(_viewer(screenshots[name]), _viewer(screenshots[f"{name}-empty"]))
    assert drawn.mean() > 0.005, f"{name}: the robot covers {drawn.mean():.2%} of the view"
    assert _span(drawn) > 0.4, f"{name}: the robot spans {_span(drawn):.0%} of the view"


def test_browser_shows_the_robot_move(screenshots):
    moved = _changed(_viewer(screenshots["elbow"]), _viewer(screenshots["elbow-moving"]))
    assert moved.mean() > 0.005, f"t = 0 and t = 0.4 s differ in {moved.mean():.2%} of the pixels"


def test_browser_report_shows_the_plots(screenshots):
    """The page is ready offline, with the error and torque plots (among others) drawn on canvases."""
    state = _state(screenshots["elbow-dom-0.4"])
    assert state.get("ready") == "1" and "error" not in state, state
    assert {"positions", "error", "torque", "theta", "r", "eta"} <= set(state["charts"])
    assert state["canvases"] >= len(state["charts"])
    plots = _plots(screenshots["elbow-moving"])
    assert (np.abs(plots - 255).max(axis=2) > 60).mean() > 0.03  # curves, axes and text, not a blank column


def test_browser_cursor_moves_the_robot_and_the_plots_together(screenshots):
    """#t=0 and #t=0.4: the robot's pose changes, and the time cursor moves on every plot, to the same place."""
    at4, played = _state(screenshots["elbow-dom-0.4"]), _state(screenshots["elbow-dom-played"])
    assert at4["time"] == "0.4000" and at4["playing"] == "0"
    assert len(at4["cursors"]) == len(played["cursors"]) == len(at4["charts"])
    assert min(at4["cursors"]) > 50 and np.ptp(at4["cursors"]) < 1.0  # 0.4 s into a 1 s axis, on every plot
    if float(played["time"]) > 0.45:  # played past 0.4 s (see the next test): the cursors are further right
        assert (np.array(played["cursors"]) > np.array(at4["cursors"]) + 10).all()
    moved = _changed(_plots(screenshots["elbow"]), _plots(screenshots["elbow-moving"]))
    assert moved.mean() > 0.002  # the cursor lines and the legends' values changed
    assert _changed(_viewer(screenshots["elbow"]), _viewer(screenshots["elbow-moving"])).mean() > 0.005


def test_browser_playing_moves_the_cursor(screenshots):
    """Opened without #t=, the page plays on its own clock.

    Headless Chromium gives the page's animation frames only as its virtual time advances, and on a
    busy machine it sometimes gives none after the page is ready (2 of 4 clean-clone CI runs): the
    page must then still be playing; where it got frames, its time has moved on. That the cursor and
    the robot move together with the time is checked deterministically through #t= above.
    """
    played = _state(screenshots["elbow-dom-played"])
    assert played["ready"] == "1", played
    assert played["playing"] == "1" or float(played["time"]) > 0.45, played


def test_browser_heavy_page_holds_the_moment(screenshots):
    """The Panda page (Collada meshes) shows two different poses at #t=0.1 and #t=0.5."""
    moved = _changed(_viewer(screenshots["panda-0.1"]), _viewer(screenshots["panda-0.5"]))
    assert moved.mean() > 0.003, f"#t=0.1 and #t=0.5 differ in {moved.mean():.2%} of the view"


def test_browser_comparison_has_one_cursor_and_a_joint_chooser(screenshots):
    dom = screenshots["comparison-dom"]
    state = _state(dom)
    assert state.get("ready") == "1" and {"positions", "error", "torque"} <= set(state["charts"])
    assert len(set(state["cursors"])) == 1  # one time, at the same place on every plot
    assert (
        re.search(r'<label id="joint-choice">', dom)
        and re.search(r'<select id="joint">(.*?)</select>', dom, re.S).group(1).count("<option") == 2
    )  # 2 joints


def test_browser_draws_each_controller_of_a_comparison(screenshots):
    drawn = _changed(_viewer(screenshots["comparison"]), _viewer(screenshots["comparison-empty"]))
    thirds = np.array_split(drawn, 3, axis=1)
    assert all(third.mean() > 0.002 for third in thirds), [f"{third.mean():.2%}" for third in thirds]


def test_browser_draws_the_live_replay(screenshots):
    drawn = _changed(screenshots["live"], screenshots["live-empty"])
    assert drawn.mean() > 0.005, f"the live page differs from an empty scene in {drawn.mean():.2%} of the pixels"


# --- key frames, meshes, sizes -------------------------------------------------------------------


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


def test_panda_pages_meet_their_size_targets(panda_pages):
    """A short Panda run: one run ≤ 8 MB, a comparison of 7 controllers ≤ 20 MB (docs/replay.md has full sizes)."""
    single, many = panda_pages["single"].stat().st_size, panda_pages["comparison"].stat().st_size
    assert single <= 8e6 and many <= 20e6, (single, many)


# --- issue 10's replay items ---------------------------------------------------------------------


def test_a_run_whose_urdf_was_deleted_names_the_path(tmp_path):
    urdf = tmp_path / "gone" / "arm.urdf"
    _save_run(tmp_path / "run", "arm", np.zeros((3, 2)), np.zeros((3, 2)), 0.01, urdf_path=str(urdf))
    with pytest.raises(elbowsat.ReplayError) as info:
        elbowsat.replay(tmp_path / "run", html=tmp_path / "x.html")
    message = str(info.value)
    assert str(urdf) in message and "no longer exists" in message and "\n" not in message


def test_cli_html_into_a_folder_is_one_line_and_exit_2(run_dir, tmp_path, capfd):
    assert main(["replay", str(run_dir), "--html", str(tmp_path)]) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is a folder" in err[0] and err[0].startswith("elbowsat: error: "), err
    assert list(tmp_path.iterdir()) == []


def test_cli_html_writes_only_the_file_it_is_given(run_dir, tmp_path):
    """Run in a fresh working folder and HOME: afterwards the only new file anywhere there is the page."""
    work, home = tmp_path / "work", tmp_path / "home"
    work.mkdir()
    home.mkdir()
    before = {p for p in tmp_path.rglob("*")} | {p for p in run_dir.rglob("*")}
    snapshot = {p: p.stat().st_mtime_ns for p in run_dir.rglob("*")}
    env = {
        **os.environ,
        "HOME": str(home),
        "TMPDIR": str(tmp_path / "work"),
        "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
    }
    proc = subprocess.run(
        [sys.executable, "-m", "elbowsat", "replay", str(run_dir), "--html", "page.html"],
        cwd=work, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    after = {p for p in tmp_path.rglob("*")} | {p for p in run_dir.rglob("*")}
    assert after - before == {work / "page.html"}
    assert {p: p.stat().st_mtime_ns for p in run_dir.rglob("*")} == snapshot  # the run is left as it was


def test_missing_mesh_warning_names_the_file(tmp_path, capfd):
    run = _arm_without_meshes(tmp_path / "arm", 0.5)
    assert main(["replay", str(run), "--html", str(tmp_path / "x.html")]) == 0
    err = capfd.readouterr().err
    assert "package://no_such_package/meshes/base.stl" in err and "assimp" not in err.lower()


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


#: What the comparison page of eight Pandas may take in headless Chromium, in s of wall time: with their
#: Collada visual meshes it did not finish in 420 s; a comparison draws collision meshes (issue 22, item 8).
COMPARISON_RENDER_LIMIT = 60


@pytest.mark.slow
@pytest.mark.browser
def test_browser_renders_eight_pandas_within_a_minute_each_in_view(browser, panda_pages, tmp_path):
    """The default Panda comparison's page (8 robots) renders within a minute, every robot drawn, in two rows."""
    page = panda_pages["comparison"]
    commands = _commands(page.read_text(encoding="utf-8"))
    roots = [c for c in commands if c["type"] == "set_transform" and re.fullmatch(r"/meshcat/[\w-]+", c["path"])]
    heights = sorted({round(np.array(c["matrix"]).reshape(4, 4).T[2, 3], 6) for c in roots})
    assert len(roots) == 8 and len(heights) == 2  # two rows of four, one above the other
    empty = page.with_name("cmp-empty.html")
    empty.write_text(_without_robots(page.read_text(encoding="utf-8")), encoding="utf-8")
    images = {}
    for name, path in (("robots", page), ("empty", empty)):
        out = tmp_path / f"{name}.png"
        args = [browser, *CHROMIUM_FLAGS, f"--window-size={LARGE[0]},{LARGE[1]}", "--virtual-time-budget=8000"]
        args += [f"--screenshot={out}", f"--user-data-dir={tmp_path / name}", "--host-resolver-rules=MAP * ~NOTFOUND"]
        proc = _browser_run([*args, f"{path.as_uri()}#t=0.3"], timeout=COMPARISON_RENDER_LIMIT)
        assert proc is not None, f"headless Chromium did not render {path.name} within {COMPARISON_RENDER_LIMIT} s"
        from PIL import Image

        images[name] = np.asarray(Image.open(out).convert("RGB"), dtype=int)
    drawn = _changed(_viewer(images["robots"]), _viewer(images["empty"]))
    quarters = np.array_split(drawn, 4, axis=1)
    halves = np.array_split(drawn, 2, axis=0)
    assert all(part.mean() > 0.002 for part in quarters), [f"{part.mean():.2%}" for part in quarters]
    assert all(part.mean() > 0.002 for part in halves), [f"{part.mean():.2%}" for part in halves]
    edges = drawn[:, :3].mean(), drawn[:, -3:].mean()  # nobody cut off at the sides
    assert max(edges) < 0.05, edges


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
