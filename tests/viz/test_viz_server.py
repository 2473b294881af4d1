"""The live replay's web server listens on the loopback only, unless --host says otherwise.

The listening sockets of the server process are read from Linux's /proc: the socket inodes among
the process's open files (/proc/PID/fd), matched against the LISTEN rows of /proc/net/tcp and
/proc/net/tcp6. The server is started by the test (a real `elbowsat replay` or the API).
"""

from __future__ import annotations

import ipaddress
import os
import re
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from conftest import child_env

import elbowsat
from elbowsat.viz.server import is_loopback

pytestmark = pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux's /proc/net/tcp")


def _address(hex_address: str) -> tuple[str, int]:
    """A /proc/net/tcp{,6} local address ("0100007F:1B58") as (ip, port)."""
    host, port = hex_address.split(":")
    raw = bytes.fromhex(host)
    packed = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))  # each 32-bit word is little-endian
    return str(ipaddress.ip_address(packed)), int(port, 16)


def _listening(pid: int) -> list[tuple[str, int]]:
    """(ip, port) of every TCP socket that process ``pid`` listens on."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        with __import__("contextlib").suppress(OSError):
            match = re.fullmatch(r"socket:\[(\d+)\]", os.readlink(f"/proc/{pid}/fd/{fd}"))
            if match:
                inodes.add(match.group(1))
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table, encoding="ascii") as rows:
            next(rows)
            for row in rows:
                fields = row.split()
                if fields[3] == "0A" and fields[9] in inodes:  # 0A: LISTEN
                    found.append(_address(fields[1]))
    return found


def _children(pid: int) -> list[int]:
    out = []
    for task in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{task}/children", encoding="ascii") as handle:
            out += [int(c) for c in handle.read().split()]
    return out


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("server") / "run"
    s = np.linspace(0.0, 1.0, 51)[:, None]
    q = np.hstack([s, s])
    series = {"t": np.arange(51) * 0.02, "q": q, "q_d": q, "p": 0 * q, "u": 0 * q}
    meta = {"robot": "planar_elbow", "controller": "proposed", "dt": 0.02, "torque_limit": [10.0, 10.0]}
    info = elbowsat.RunInfo.from_dict({**meta, "scenario": {"robot": "planar_elbow"}})
    elbowsat.SimulationResult.from_arrays(series, info).save(folder)
    return folder


def test_address_decoding():
    assert _address("0100007F:1B58") == ("127.0.0.1", 7000)
    assert _address("00000000000000000000000001000000:1B58") == ("::1", 7000)


def test_every_listening_socket_of_a_live_replay_is_on_the_loopback(run_dir):
    with elbowsat.replay(run_dir, block=False) as live:
        sockets = _listening(live.pid)
        with urllib.request.urlopen(live.url, timeout=10) as response:
            assert response.status == 200
    ports = {port for _, port in sockets}
    assert len(sockets) >= 2 and int(live.url.rsplit(":", 1)[1].split("/")[0]) in ports  # the page and ZeroMQ
    assert all(is_loopback(ip) for ip, _ in sockets), sockets


@pytest.mark.slow
def test_cli_host_shares_on_purpose_with_a_warning(run_dir):
    """`elbowsat replay RUN --host 0.0.0.0` warns, and then its page server listens on every interface."""
    env = child_env()
    process = subprocess.Popen(
        [sys.executable, "-m", "elbowsat", "replay", str(run_dir), "--host", "0.0.0.0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        line = process.stdout.readline()
        assert "open http://" in line, (line, process.poll())
        servers = []
        for _ in range(50):
            servers = _children(process.pid)
            if servers:
                break
            time.sleep(0.1)
        (server,) = servers
        sockets = _listening(server)
        process.terminate()
        _, err = process.communicate(timeout=20)
    finally:
        if process.poll() is None:
            process.kill()
    assert "elbowsat: warning:" in err and "listens on 0.0.0.0" in err and "anyone" in err
    assert ("0.0.0.0", int(line.split(":")[-1].split("/")[0])) in sockets
    assert all(is_loopback(ip) for ip, port in sockets if ip != "0.0.0.0")  # ZeroMQ stays on 127.0.0.1
