"""Replay runs in meshcat: live on localhost, or as one self-contained report page.

A replay draws the robot of a run with the meshes of its URDF, moving as the run's q. Beside it
is what the robot was asked to do: a translucent ghost of the arm at q_d, and the desired
end-effector path with a marker at the desired tip. A comparison folder (``elbowsat compare``)
draws one robot per controller, side by side and labelled, on one time base (see
:mod:`elbowsat.viz.scene`).

Live, the scene and its animation sit in a meshcat server (:mod:`elbowsat.viz.server`) that
listens on 127.0.0.1 only, unless ``host`` says otherwise, and plays them in every browser that
opens its URL. With ``html=``, no server is started: the drawing commands are recorded in order
and written with the run's plots into one page (:mod:`elbowsat.viz.page`), which works offline
from a file. Open it as ``page.html#t=2.5`` to hold the run at t = 2.5 s.

The runs, their robots and their meshes are found by :mod:`elbowsat.viz.runs`. A URDF whose
meshes cannot be found is drawn with spheres at its joints and cylinders between them, with a
warning that names the missing file. ``package://`` URIs resolve as ROS would
(:mod:`elbowsat.models.meshes`). meshcat is imported only when a replay is asked for.
"""

from __future__ import annotations

import contextlib
import io
import math
import numbers
import os
import time
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any, overload

import pinocchio as pin

from elbowsat._io import output_file
from elbowsat.exceptions import ReplayError
from elbowsat.models.robots import Robot
from elbowsat.viz.runs import RunSource, chosen_mesh, mesh_geometry, replay_runs, run_robot
from elbowsat.viz.scene import FPS, draw, make_actor
from elbowsat.viz.server import LOOPBACK, Server, start_server, stop_server

if TYPE_CHECKING:
    from elbowsat.compare import ComparisonResult

__all__ = ["FPS", "MESHES", "LiveReplay", "replay"]

#: What ``mesh=`` accepts: ``"auto"`` (visual for one robot, collision for several), the URDF's visual meshes,
#: its collision meshes, or simple shapes.
MESHES = ("auto", "visual", "collision", "none")


class LiveReplay:
    """A replay served by a meshcat server (on 127.0.0.1 unless asked otherwise), until :meth:`close`.

    Every browser that opens :attr:`url` plays the run from its start. The server picks free
    ports itself (the page from 7000 up, its ZeroMQ socket from 6000 up), so a port in use is
    skipped and two replays can run at once.
    """

    def __init__(self, visualizer: Any, server: Server) -> None:
        self._visualizer = visualizer
        self._server = server
        self._closed = False

    @property
    def url(self) -> str:
        """Address of the viewer page, for instance ``http://127.0.0.1:7000/static/``."""
        return self._server.web_url

    @property
    def pid(self) -> int:
        """Process id of the server."""
        return int(self._server.process.pid)

    @property
    def closed(self) -> bool:
        """Whether the server has been stopped."""
        return self._closed

    def wait(self) -> None:
        """Block until the server stops (Ctrl-C raises :class:`KeyboardInterrupt`)."""
        while not self._closed and self._server.process.poll() is None:
            time.sleep(0.2)

    def close(self) -> None:
        """Stop the server; the page at :attr:`url` stops answering."""
        if not self._closed:
            self._visualizer.window.zmq_socket.close(linger=0)
            stop_server(self._server)
            self._closed = True

    def __enter__(self) -> LiveReplay:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"LiveReplay({self.url!r}{', closed' if self._closed else ''})"


@overload
def replay(
    run_or_dir: RunSource | ComparisonResult,
    html: None = None,
    speed: float = 1.0,
    *,
    loop: bool = False,
    fps: float = FPS,
    block: bool = True,
    mesh: str = "auto",
    host: str = LOOPBACK,
) -> LiveReplay: ...


@overload
def replay(
    run_or_dir: RunSource | ComparisonResult,
    html: str | os.PathLike[str],
    speed: float = 1.0,
    *,
    loop: bool = False,
    fps: float = FPS,
    block: bool = True,
    mesh: str = "auto",
    host: str = LOOPBACK,
) -> Path: ...


def replay(
    run_or_dir: RunSource | ComparisonResult,
    html: str | os.PathLike[str] | None = None,
    speed: float = 1.0,
    *,
    loop: bool = False,
    fps: float = FPS,
    block: bool = True,
    mesh: str = "auto",
    host: str = LOOPBACK,
) -> LiveReplay | Path:
    """Replay a run, or the runs of a comparison side by side, in meshcat.

    Args:
        run_or_dir: A run folder (``run.npz``), a comparison folder (``comparison.json``), a
            :class:`~elbowsat.SimulationResult`, a ``ComparisonResult``, or runs by label.
        html: Write a self-contained report page (the replay and the run's plots on one time
            cursor) to this file instead of serving the replay live. Nothing else is written.
        speed: Playback speed, 1 for real time.
        loop: Play the run again and again instead of once.
        fps: Key frames per second of run time, at most; three.js interpolates between them.
        block: Live only. If true, print the URL and serve until Ctrl-C; if false, return at once
            with the server running.
        mesh: ``"visual"`` (the URDF's visual meshes), ``"collision"`` (its collision meshes,
            usually far lighter), ``"none"`` (spheres and cylinders), or ``"auto"``: visual for one
            robot, collision for several (eight Pandas' Collada meshes kept headless Chromium busy
            for minutes; their STL collision meshes render in seconds), visual where a URDF has no
            collision geometry.
        host: Live only. Address the page server listens on; anything but the loopback shares
            the replay with the network, with a warning.

    Returns:
        The path of the page when ``html`` is given, else the :class:`LiveReplay` (already closed
        when ``block`` is true).

    Raises:
        ReplayError: If the input is not a run or a comparison, its robot cannot be loaded,
            ``speed`` or ``fps`` is not positive, ``html`` is a folder, or meshcat cannot start.
    """
    for name, value in (("speed", speed), ("fps", fps)):
        if not (isinstance(value, numbers.Real) and math.isfinite(value) and value > 0):
            raise ReplayError(f"{name} must be a positive number, got {value!r}")
    if mesh not in MESHES:
        raise ReplayError(f"unknown mesh {mesh!r}: choose one of {', '.join(MESHES)}")
    page_path = None if html is None else _page_path(html)
    title, runs = replay_runs(run_or_dir)
    robots: dict[str, Robot] = {}
    geometries: dict[tuple[int, str], pin.GeometryModel] = {}
    actors = []
    for run in runs:  # a loop, not a comprehension: warnings point at the caller
        robot = run_robot(run.run, run.origin, robots)
        geometry = mesh_geometry(robot, chosen_mesh(robot, mesh, len(runs)), geometries)
        actors.append(make_actor(run.node, run.label, run.run, robot, fps, geometry))
    if page_path is not None:
        from elbowsat.viz.page import write_page

        recorder = _Recorder()
        draw(_visualizer(recorder), actors, fps=fps, speed=speed, loop=loop)
        return write_page(page_path, recorder.commands, title, [(r.label, r.run) for r in runs], speed=speed, loop=loop)
    visualizer, server = _start_live(host)
    try:
        draw(visualizer, actors, fps=fps, speed=speed, loop=loop)
    except BaseException:
        visualizer.window.zmq_socket.close(linger=0)
        stop_server(server)
        raise
    live = LiveReplay(visualizer, server)
    if block:
        with live:
            print(f"elbowsat: replaying {title} at {live.url} (Ctrl-C to stop)", flush=True)
            with contextlib.suppress(KeyboardInterrupt):
                live.wait()
    return live


def _page_path(html: str | os.PathLike[str]) -> Path:
    """The page's path, checked before anything is computed: not a folder, in an existing folder."""
    path = Path(html).expanduser()
    if path.is_dir():
        raise ReplayError(f"--html {path} is a folder: give the path of the page to write, e.g. {path / 'replay.html'}")
    path = output_file(path)  # a link's target; a device or a FIFO is refused
    if not path.parent.is_dir():
        raise ReplayError(f"cannot write {path}: the folder {path.parent} does not exist; create it first")
    if not os.access(path.parent, os.W_OK | os.X_OK):
        raise ReplayError(f"cannot write {path}: the folder {path.parent} is read-only; chmod u+w it or choose another")
    return path


# --- meshcat -----------------------------------------------------------------------------------


class _Recorder:
    """A stand-in for meshcat's window that records the drawing commands, in order, for the page."""

    def __init__(self) -> None:
        self.commands: list[dict[str, Any]] = []

    def send(self, command: Any) -> None:
        self.commands.append(command.lower())


def _meshcat() -> Any:
    try:
        with warnings.catch_warnings():  # meshcat 0.3 imports a deprecated pyzmq module
            warnings.simplefilter("ignore", DeprecationWarning)
            import meshcat
    except ImportError as exc:
        raise ReplayError("replay needs meshcat: pip install meshcat") from exc
    return meshcat


def _visualizer(window: Any) -> Any:
    return _meshcat().Visualizer(window=window)


def _start_live(host: str) -> tuple[Any, Server]:
    """Start the page server on ``host`` and connect a visualizer to it."""
    meshcat = _meshcat()
    try:
        server = start_server(host)
    except (RuntimeError, OSError) as exc:
        raise ReplayError(f"cannot start the meshcat server: {exc}") from exc
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL
            return meshcat.Visualizer(zmq_url=server.zmq_url), server
    except BaseException:
        stop_server(server)
        raise
