"""meshcat's web server, listening on one address only: 127.0.0.1 unless told otherwise.

meshcat 0.3's own ``meshcat-server`` binds its page server to every network interface (tornado's
``listen(port)`` with no address), so anyone who can reach the machine can watch a replay and open
websockets to it. :func:`start_server` runs meshcat's ``ZMQWebSocketBridge`` in a subprocess
(``python -m elbowsat.viz.server``) whose tornado application listens on ``host`` only. Its
ZeroMQ socket, through which Python sends the scene, is always on 127.0.0.1.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import warnings
from typing import IO, Any, NamedTuple

__all__ = ["LOOPBACK", "Server", "is_loopback", "main", "start_server"]

#: The default address of the page server.
LOOPBACK = "127.0.0.1"


class Server(NamedTuple):
    """A running server: its process, the ZeroMQ URL to send the scene to, and the page's URL."""

    process: subprocess.Popen[bytes]
    zmq_url: str
    web_url: str
    log: IO[bytes]


def is_loopback(host: str) -> bool:
    """Whether ``host`` names the loopback interface only (127.0.0.0/8, ::1 or localhost)."""
    return host == "localhost" or host.startswith("127.") or host == "::1"


def start_server(host: str = LOOPBACK) -> Server:
    """Start the page server on ``host`` (any free port from 7000 up) in a subprocess.

    Args:
        host: Address to listen on. Anything but the loopback shares the replay with the network,
            with a warning.

    Returns:
        The running :class:`Server`.

    Raises:
        RuntimeError: If the server process exits before it prints its URLs.
    """
    if not is_loopback(host):
        warnings.warn(
            f"the replay's web server listens on {host}: anyone who can reach this machine can watch it",
            stacklevel=3,
        )
    log = tempfile.TemporaryFile()  # the server's stderr (meshcat logs each websocket there)
    process = subprocess.Popen(
        [sys.executable, "-u", "-m", "elbowsat.viz.server", "--host", host],
        stdout=subprocess.PIPE,
        stderr=log,
        env={
            **os.environ,
            "PYTHONPATH": os.pathsep.join(filter(None, [_package_root(), os.environ.get("PYTHONPATH")])),
        },
        start_new_session=True,
    )
    assert process.stdout is not None
    urls: dict[str, str] = {}
    while len(urls) < 2:
        line = process.stdout.readline().decode("utf-8", errors="replace").strip()
        if not line and process.poll() is not None:
            log.seek(0)
            tail = log.read().decode("utf-8", errors="replace").strip().splitlines()[-1:]
            log.close()
            raise RuntimeError(f"the meshcat server exited with code {process.returncode}: {' '.join(tail)}")
        key, _, value = line.partition("=")
        if key in ("zmq_url", "web_url"):
            urls[key] = value
    return Server(process, urls["zmq_url"], urls["web_url"], log)


def stop_server(server: Server) -> None:
    """End the server process and close its pipes."""
    process = server.process
    if process.poll() is None:
        process.kill()
    process.wait()
    if process.stdout is not None:
        process.stdout.close()
    server.log.close()


def _package_root() -> str:
    """The folder holding the ``elbowsat`` package, so that the subprocess imports this one."""
    return os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _bridge(host: str) -> Any:
    """Meshcat's ZMQ-to-websocket bridge with its page server on ``host`` and ZeroMQ on 127.0.0.1."""
    with warnings.catch_warnings():  # meshcat 0.3 imports a deprecated pyzmq module
        warnings.simplefilter("ignore", DeprecationWarning)
        from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class Bridge(ZMQWebSocketBridge):
        def make_app(self) -> Any:
            app = super().make_app()
            listen = app.listen
            app.listen = lambda port, **kwargs: listen(port, address=host, **kwargs)
            return app

    bridge = Bridge(host=LOOPBACK)  # self.host names the ZeroMQ address and the page's URL
    shown = socket.gethostname() if host in ("", "0.0.0.0", "::") else host
    bridge.web_url = bridge.web_url.replace(f"//{LOOPBACK}:", f"//{shown}:", 1)
    return bridge


def main(argv: list[str] | None = None) -> int:
    """Serve until killed: print ``zmq_url=...`` and ``web_url=...``, then run the event loop."""
    parser = argparse.ArgumentParser(description="meshcat's server, listening on one address")
    parser.add_argument("--host", default=LOOPBACK, help="address of the page server (default: 127.0.0.1)")
    args = parser.parse_args(argv)
    bridge = _bridge(args.host)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
