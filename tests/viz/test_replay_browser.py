"""Replay pages in a real browser: headless Chromium, started by the tests, renders them.

Each test's screenshots and DOM dumps come from ``chromium --headless`` processes that the
``screenshots`` fixture starts from the test, in parallel (WebGL through SwiftShader, no network,
each in its own process group, started afresh if it hangs), on the static pages of
``tests/conftest.py`` and on a live replay. The screenshots are compared: the robot is drawn (the
page differs from the same page emptied of its robots) and fills a good part of the view, whatever
its size, and it moves (two moments of the animation differ); the DOM says the page is ready, with
its plots and their time cursors. The eight-Panda comparison renders within a minute. The
``browser`` fixture finds Chromium (Debian package ``chromium``); without it the tests skip, unless
``ELBOWSAT_REQUIRE_BROWSER=1`` (set by ``.ci/run``) turns the skip into a failure. conftest marks
every test that asks for it ``browser`` and ``slow``. With ``ELBOWSAT_SAVE_SCREENSHOT=1`` the
comparison's screenshot is saved into ``docs/figures/replay/`` for ``docs/replay.md``.
"""

from __future__ import annotations

import base64
import contextlib
import gzip
import json
import os
import re
import shutil
import signal
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from replay_helpers import _commands, _payload

import elbowsat

ROOT = Path(__file__).resolve().parents[2]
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


# --- helpers -----------------------------------------------------------------------------------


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


# --- in a real browser -------------------------------------------------------------------------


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
