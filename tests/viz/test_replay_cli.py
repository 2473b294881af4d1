"""The live replay and `elbowsat replay` on the command line: pages written, errors, warnings, signals.

The live replay's tests start meshcat's server through :func:`elbowsat.replay` with ``block=False``
and fetch its URL over HTTP on 127.0.0.1; a port in use is skipped. The command-line tests call
:func:`elbowsat.cli.main` in the test's process (pages written, bad input as one line and exit 2,
missing meshes as one-line warnings, ``--html`` into a folder), or start ``python -m elbowsat
replay`` as a real process: with ``--html`` in a fresh working folder and HOME, and live, where the
test reads the URL it prints, fetches it, sends it SIGINT (Ctrl-C) or SIGTERM and checks that it
exits 0 and its URL stops answering.
"""

from __future__ import annotations

import contextlib
import re
import signal
import socket
import subprocess
import sys
import urllib.error
import urllib.request

import pytest
from conftest import child_env
from replay_helpers import _animation, _arm_without_meshes

import elbowsat
from elbowsat.cli import main
from elbowsat.viz.replay import LiveReplay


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


@pytest.mark.slow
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


@pytest.mark.slow
@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "kill"])
def test_cli_live_serves_until_stopped(stop, run_dir):
    env = child_env()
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
    env = child_env(HOME=str(home), TMPDIR=str(tmp_path / "work"))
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
