"""What a replay shows: the runs of its input, the robot of each run as it was simulated, and its meshes.

:func:`replay_runs` turns any input of :func:`~elbowsat.viz.replay.replay` (a run, runs by label,
a run folder, a comparison folder or a ``ComparisonResult``) into a title and the runs, in order;
:func:`run_robot` loads each run's robot with the same URDF, locked joints and tip frame;
:func:`chosen_mesh` and :func:`mesh_geometry` pick and load the meshes it is drawn with, or none
(spheres and cylinders) with a warning that names the missing file.
"""

from __future__ import annotations

import dataclasses
import json
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import pinocchio as pin

from elbowsat.exceptions import ElbowsatError, ReplayError, RunFileError
from elbowsat.models import meshes as mesh_files
from elbowsat.models.robots import ROBOTS, Robot, load_robot
from elbowsat.sim.result import RUN_FILE, SimulationResult, load_result
from elbowsat.viz.shapes import node_name

if TYPE_CHECKING:
    from elbowsat.compare import ComparisonResult

__all__ = ["ReplayRun", "RunSource", "chosen_mesh", "mesh_geometry", "replay_runs", "run_robot"]

#: What :func:`~elbowsat.viz.replay.replay` accepts besides a ``ComparisonResult``: a run, runs by label, or a folder.
RunSource = SimulationResult | Mapping[str, SimulationResult] | str | os.PathLike[str]


class ReplayRun(NamedTuple):
    """A run to replay: its scene node, its label, the run, and the folder it came from (or None).

    Attributes:
        node: Name of the robot's scene node.
        label: Text drawn above the robot.
        run: The run.
        origin: The folder the run was read from, or None for a run given in memory.
    """

    node: str
    label: str
    run: SimulationResult
    origin: Path | None


def replay_runs(source: RunSource | ComparisonResult) -> tuple[str, list[ReplayRun]]:
    """A title and the runs to replay, from any input :func:`~elbowsat.viz.replay.replay` accepts.

    Raises:
        ReplayError: If the input is empty, neither a run nor a comparison, or unreadable.
    """
    from elbowsat.compare import COMPARISON_FILE, ComparisonResult

    if isinstance(source, SimulationResult):
        return _title(source), [_single(source, None)]
    if isinstance(source, ComparisonResult):
        source = source.directory
    if isinstance(source, Mapping):
        if not source:
            raise ReplayError("nothing to replay: the mapping of runs is empty")
        runs = [ReplayRun(node_name(str(label)), str(label), run, None) for label, run in source.items()]
        return f"comparison ({', '.join(map(str, source))})", runs
    path = Path(source).expanduser()
    if (path / COMPARISON_FILE).is_file():
        return _comparison(path)
    run_file = path / RUN_FILE if path.is_dir() else path
    if not run_file.is_file() or run_file.suffix != ".npz":
        raise ReplayError(
            f"{path} is neither a run folder (no {RUN_FILE}) nor a comparison folder (no {COMPARISON_FILE});"
            " give a folder written by `elbowsat simulate` or `elbowsat compare`"
        )
    run = _load(run_file)
    return _title(run), [_single(run, run_file.parent)]


def _single(run: SimulationResult, origin: Path | None) -> ReplayRun:
    controller = str(run.info.controller or "run")
    return ReplayRun(node_name(controller), _title(run), run, origin)


def _comparison(folder: Path) -> tuple[str, list[ReplayRun]]:
    """The successful runs of a comparison folder, in the order of ``comparison.json``."""
    from elbowsat.compare import COMPARISON_FILE, read_comparison

    try:
        content, names = read_comparison(folder)
    except RunFileError as exc:
        raise ReplayError(str(exc)) from None
    found = [name for name in names if (folder / name).is_dir() and not (folder / name).is_symlink()]
    runs = [ReplayRun(node_name(name), name, _load(folder / name / RUN_FILE), folder / name) for name in found]
    if not runs:
        raise ReplayError(f"{folder} holds no successful run to replay (see its {COMPARISON_FILE})")
    robot = Path(str((content.get("scenario") or {}).get("robot", "robot"))).stem
    return f"{robot} comparison ({', '.join(found)})", runs


def _load(run_file: Path) -> SimulationResult:
    try:
        return load_result(run_file)
    except RunFileError as exc:  # it names the file and the fix already: said once
        raise ReplayError(str(exc)) from exc
    except (OSError, ValueError, KeyError) as exc:
        raise ReplayError(f"cannot read the run {run_file}: {exc}") from exc


def _title(run: SimulationResult) -> str:
    return f"{Path(run.info.robot or 'robot').stem} · {run.info.controller or 'run'}"


def run_robot(run: SimulationResult, origin: Path | None, cache: dict[str, Robot]) -> Robot:
    """Load the robot of ``run`` as it was simulated: the same URDF, locked joints and tip frame.

    Args:
        run: The run; its metadata name the robot (registered name or URDF path).
        origin: The run's folder, against which a relative URDF path is also tried.
        cache: Robots loaded so far, reused across the runs of a comparison.

    Raises:
        ReplayError: If the robot cannot be loaded or does not match the run's q.
    """
    info = run.info
    scenario = info.scenario or {}
    name = info.robot or scenario.get("robot")
    where = origin if origin is not None else f"the run of {info.controller or '?'}"
    if not name:
        raise ReplayError(f"cannot replay {where}: its metadata name no robot")
    target: str | Path = str(name)
    if name not in ROBOTS:  # a URDF: where it was simulated, or as given, or beside the run
        candidates = [Path(str(p)).expanduser() for p in (info.urdf_path, name) if p]
        if origin is not None:
            candidates.append(origin / str(name))
        found = next((p for p in candidates if p.is_file()), None)
        if found is None and info.urdf_path:
            raise ReplayError(
                f"cannot replay {where}: its URDF {info.urdf_path} (from the run's metadata) no longer exists;"
                " put the URDF back there, or beside the run"
            )
        target = found if found is not None else str(name)
    locked, tip = scenario.get("locked_joints"), scenario.get("tip_frame")
    key = json.dumps([str(target), locked, tip])
    if key not in cache:
        try:
            cache[key] = load_robot(target, locked_joints=locked, tip_frame=tip)
        except (ElbowsatError, OSError) as exc:
            raise ReplayError(f"cannot replay {where}: {exc}") from exc
    robot = cache[key]
    q, q_d = run.q, run.q_d
    if q.ndim != 2 or q.shape[1] != robot.nq or q_d.ndim != 2 or q_d.shape[1] != robot.nq:
        shape = q.shape
        raise ReplayError(f"cannot replay {where}: it needs t, q and q_d with nq = {robot.nq}; q has shape {shape}")
    return robot


def chosen_mesh(robot: Robot, mesh: str, robots: int) -> str:
    """``mesh``, with ``"auto"`` resolved: visual for one robot, collision for several (where the URDF has some).

    Args:
        robot: The run's robot.
        mesh: One of :data:`~elbowsat.viz.replay.MESHES`.
        robots: Number of robots in the scene.
    """
    if mesh != "auto":
        return mesh
    if robots > 1 and (mesh_files.mesh_uris(robot.urdf_path, "collision") or robot.collision_model.ngeoms):
        return "collision"
    return "visual"


def mesh_geometry(robot: Robot, mesh: str, cache: dict[tuple[int, str], pin.GeometryModel]) -> pin.GeometryModel:
    """The meshes to draw for ``robot``: visual, collision, or none (an empty model), with a warning if missing.

    ``package://`` URIs are resolved by :mod:`elbowsat.models.meshes` (ROS_PACKAGE_PATH,
    example-robot-data's share folder, the URDF's ancestors). A mesh file that resolves to no file
    is named in the warning, and the robot is drawn with spheres and cylinders.
    """
    key = (id(robot), mesh)
    if key in cache:
        return cache[key]
    geometry = pin.GeometryModel()
    if mesh != "none":
        missing = mesh_files.missing_meshes(robot.urdf_path, mesh)
        if missing:
            more = f" and {len(missing) - 1} more" if len(missing) > 1 else ""
            warnings.warn(
                f"{robot.name}: mesh file not found: {missing[0]}{more} (in {robot.urdf_path});"
                " no meshes drawn, spheres at its joints and cylinders between them instead",
                stacklevel=3,
            )
        else:
            dirs = (*mesh_files.package_dirs(robot.urdf_path), *robot.package_dirs)
            resolved = dataclasses.replace(robot, package_dirs=dirs, _geometry={})
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                geometry = resolved.visual_model if mesh == "visual" else resolved.collision_model
            if caught or (geometry.ngeoms == 0 and mesh_files.mesh_uris(robot.urdf_path, mesh)):
                uris = mesh_files.mesh_uris(robot.urdf_path, mesh)
                warnings.warn(
                    f"{robot.name}: cannot load the {mesh} meshes of {robot.urdf_path}"
                    f" ({uris[0] if uris else 'no mesh file'}, ...); no meshes drawn, spheres and cylinders instead",
                    stacklevel=3,
                )
                geometry = pin.GeometryModel()
    cache[key] = geometry
    return geometry
