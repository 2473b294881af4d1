"""The meshcat scene of a replay: robots at q and ghosts at q_d, laid out, animated and framed.

:func:`make_actor` turns a run into the placements of its robot's body parts at the key frames;
:func:`draw` loads the robots into a meshcat visualizer (a live server's, or a recorder's for the
page), sets the animation and the camera. What each robot, ghost, path and label is drawn with
(meshes or simple shapes, materials, colours) is :mod:`~elbowsat.viz.shapes`. Key frames are the
samples nearest to every 1/fps s of run time, thinned where the motion is straight enough that
three.js's linear interpolation between the remaining keys stays within :data:`KEY_TOLERANCE` of
the run (:func:`key_samples`). meshcat is imported only inside the functions that draw.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from elbowsat.exceptions import ReplayError
from elbowsat.models.robots import Robot
from elbowsat.sim.result import SimulationResult
from elbowsat.viz.shapes import RADIUS_PER_REACH, draw_body, draw_ghost, draw_label, draw_path, label_width

__all__ = ["FPS", "KEY_TOLERANCE", "Actor", "View", "draw", "key_samples", "make_actor"]

#: Key frames per second of run time at most: the decimation of the animation.
FPS = 30.0
#: Largest joint-space error, in rad (or m for a prismatic joint), of the linear interpolation
#: between kept key frames; finer than a pixel for any arm on screen.
KEY_TOLERANCE = 1e-3
#: meshcat's default camera: vertical field of view in rad, and the aspect ratio assumed to frame.
_FOV = math.radians(75.0)
_ASPECT = 1.0  # the report page gives the 3D view about a square; a wider live window only adds margin


# --- motion ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Actor:
    """One robot of the scene: its model and its placements at the key frames.

    Attributes:
        node: Name of the robot's scene node.
        label: Text drawn above the robot.
        robot: The robot of the run.
        geometry: The meshes drawn (visual or collision), empty when drawn with simple shapes.
        keys: Key-frame times as frame numbers (run time × fps), shape (K,).
        body: Placements in the robot's base frame, shape (K, n, 4, 4): of the visuals, or of
            the joints when the meshes are missing.
        scales: Scale of each body part (the visuals' meshScale), shape (n, 3).
        ghost: Joint placements at q_d, shape (K, njoints − 1, 4, 4).
        tip_d: Desired end-effector position in m, shape (K, 3).
        meshes: Whether the robot is drawn with the meshes of its URDF.
        lower: Corner of the box swept by the robot, its ghost and its path, in m, shape (3,).
        upper: Opposite corner, in m, shape (3,).
    """

    node: str
    label: str
    robot: Robot
    geometry: pin.GeometryModel
    keys: NDArray[np.float64]
    body: NDArray[np.float64]
    scales: NDArray[np.float64]
    ghost: NDArray[np.float64]
    tip_d: NDArray[np.float64]
    meshes: bool
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]

    @property
    def radius(self) -> float:
        """Radius of the simple shapes in m, from the arm's reach."""
        return RADIUS_PER_REACH * _reach(self.robot)


def make_actor(
    node: str, label: str, run: SimulationResult, robot: Robot, fps: float, geometry: pin.GeometryModel
) -> Actor:
    """Key frames of one run and the placements of its robot and ghost at each of them.

    Args:
        node: Name of the robot's scene node.
        label: Text drawn above the robot.
        run: The run; its series ``t``, ``q`` and ``q_d`` are used.
        robot: The run's robot.
        fps: Key frames per second of run time, at most.
        geometry: The meshes to draw (visual or collision); empty for spheres and cylinders.
    """
    q, q_d, t = run.q, run.q_d, run.t
    finite = np.isfinite(q).all(axis=1) & np.isfinite(q_d).all(axis=1) & np.isfinite(t)
    if len(t) == 0:
        raise ReplayError(f"cannot replay {label}: the run has no samples")
    count = len(t) if finite.all() else int(np.argmin(finite))
    if count == 0:
        raise ReplayError(f"cannot replay {label}: its first sample is not finite")
    if count < len(t):
        warnings.warn(f"{label}: replaying the first {count} samples, before the state became non-finite", stacklevel=3)
    samples = key_samples(t[:count], fps, np.hstack([q[:count], q_d[:count]]))
    model, data = robot.model, robot.model.createData()
    meshes = geometry.ngeoms > 0
    geometry_data = geometry.createData()
    tip = model.getFrameId(robot.tip_frame) if robot.tip_frame else model.nframes - 1
    body, ghost, tip_d = [], [], []
    for i in samples:
        pin.framesForwardKinematics(model, data, q_d[i])
        ghost.append([data.oMi[j].homogeneous for j in range(1, model.njoints)])
        tip_d.append(data.oMf[tip].translation.copy())
        pin.forwardKinematics(model, data, q[i])
        if meshes:
            pin.updateGeometryPlacements(model, data, geometry, geometry_data)
            body.append([placement.homogeneous for placement in geometry_data.oMg])
        else:
            body.append([data.oMi[j].homogeneous for j in range(1, model.njoints)])
    if meshes:
        scales = np.array([g.meshScale for g in geometry.geometryObjects], dtype=float)
    else:
        scales = np.ones((model.njoints - 1, 3))
    arrays = np.array(body), np.array(ghost), np.array(tip_d)
    lower, upper = _swept_box(robot, geometry, *arrays, meshes=meshes)
    keys = (t[samples] - t[0]) * fps
    return Actor(node, label, robot, geometry, keys, arrays[0], scales, arrays[1], arrays[2], meshes, lower, upper)


def key_samples(
    t: NDArray[np.float64],
    fps: float,
    motion: NDArray[np.float64] | None = None,
    tolerance: float = KEY_TOLERANCE,
) -> NDArray[np.intp]:
    """Indices of the key-frame samples: no more than ``fps`` per second, and no more than needed.

    First the samples nearest to every 1/fps s of run time, and the last sample. Then, if
    ``motion`` is given, only those the motion needs: a Ramer–Douglas–Peucker pass drops every
    key whose values the straight line (in time) between its kept neighbours reproduces within
    ``tolerance``, so still or steady stretches of a run cost two keys.

    Args:
        t: Sample times in s, increasing, shape (N,).
        fps: Key frames per second of run time, at most.
        motion: Values the keys must reproduce, shape (N, d), for instance q and q_d side by side.
        tolerance: Largest error of the linear interpolation between kept keys, in the units of
            ``motion``.

    Returns:
        Increasing sample indices, the first and the last sample included.
    """
    if len(t) == 1:
        return np.zeros(1, dtype=np.intp)
    elapsed = t - t[0]
    targets = np.arange(0.0, elapsed[-1], 1.0 / fps)
    after = np.searchsorted(elapsed, targets).clip(1, len(t) - 1)
    before = after - 1
    nearest = np.where(targets - elapsed[before] <= elapsed[after] - targets, before, after)
    grid = np.unique(np.append(nearest, len(t) - 1)).astype(np.intp)
    if motion is None or len(grid) < 3:
        return grid
    x, times = np.asarray(motion, dtype=float)[grid], elapsed[grid]
    keep = np.zeros(len(grid), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(grid) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        inner = np.arange(a + 1, b)
        w = ((times[inner] - times[a]) / (times[b] - times[a]))[:, None]
        error = np.abs(x[inner] - ((1 - w) * x[a] + w * x[b])).max(axis=1)
        k = int(np.argmax(error))
        if error[k] > tolerance:
            keep[inner[k]] = True
            stack += [(a, int(inner[k])), (int(inner[k]), b)]
    return grid[keep]


def _reach(robot: Robot) -> float:
    """Sum of the distances between successive joints and to the tip, in m (at least 1 cm)."""
    model = robot.model
    lengths = [float(np.linalg.norm(model.jointPlacements[j].translation)) for j in range(1, model.njoints)]
    if robot.tip_frame is not None:
        lengths.append(float(np.linalg.norm(model.frames[model.getFrameId(robot.tip_frame)].placement.translation)))
    return max(sum(lengths), 0.01)


def _swept_box(
    robot: Robot,
    geometry: pin.GeometryModel,
    body: NDArray[np.float64],
    ghost: NDArray[np.float64],
    tip_d: NDArray[np.float64],
    *,
    meshes: bool,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Corners of the box around the robot, its ghost and the desired path over the run, in m."""
    radius = RADIUS_PER_REACH * _reach(robot)
    poses = np.unique(np.linspace(0, len(body) - 1, min(len(body), 60)).astype(int))  # enough to bound the motion
    points = [tip_d, ghost[poses, :, :3, 3].reshape(-1, 3), np.zeros((1, 3))]
    if meshes:
        for g, part in enumerate(geometry.geometryObjects):
            part.geometry.computeLocalAABB()
            box = part.geometry.aabb_local
            corners = _corners(np.asarray(box.min_), np.asarray(box.max_))  # (8, 3) in the visual's frame
            rotations, translations = body[poses, g, :3, :3], body[poses, g, :3, 3]
            points.append((corners @ rotations.transpose(0, 2, 1) + translations[:, None]).reshape(-1, 3))
    else:
        points.append(body[poses, :, :3, 3].reshape(-1, 3))
    cloud = np.concatenate(points)
    return cloud.min(axis=0) - radius, cloud.max(axis=0) + radius


# --- the scene ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class View:
    """Where the robots stand and where the camera looks from.

    Attributes:
        right: Horizontal unit vector along which the robots are lined up, pointing right on screen.
        back: Horizontal unit vector from the robots towards the camera.
        offsets: Position of each robot's base in m, shape (n, 3).
    """

    right: NDArray[np.float64]
    back: NDArray[np.float64]
    offsets: NDArray[np.float64]


def _layout(actors: list[Actor]) -> View:
    """Look across the thinnest horizontal side of the motion; line the robots up along the other.

    Up to three robots stand in one row. More stand in rows stacked one above the other (two rows
    for four to eight robots), so that each keeps a useful share of the view and its label stays
    readable: eight Pandas in one row were each an eighth of its width.
    """
    lower = np.min([a.lower for a in actors], axis=0)
    upper = np.max([a.upper for a in actors], axis=0)
    extent = upper - lower
    if extent[1] <= extent[0]:  # seen from −y: x to the right, z up
        right, back = np.array([1.0, 0.0, 0.0]), np.array([0.0, -1.0, 0.0])
    else:  # seen from +x: y to the right
        right, back = np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])
    if len(actors) == 1:  # a single robot stays where its URDF puts it
        return View(right=right, back=back, offsets=np.zeros((1, 3)))
    n = len(actors)
    rows = 1 if n <= 3 else math.ceil(math.sqrt(n / 2))
    columns = math.ceil(n / rows)
    spacing, rise = 1.25 * float(extent @ right), 1.4 * float(extent[2])  # [m] between columns, between rows
    middle = float((lower + upper) @ right) / 2
    offsets = []
    for i in range(n):  # left to right, then the next row down
        row, column = divmod(i, columns)
        in_row = min(columns, n - row * columns)
        across = right * ((column - (in_row - 1) / 2) * spacing - middle)
        offsets.append(across + np.array([0.0, 0.0, (rows - 1 - row) * rise]))
    return View(right=right, back=back, offsets=np.array(offsets))


def draw(visualizer: Any, actors: list[Actor], *, fps: float, speed: float, loop: bool) -> None:
    """Load the robots, their ghosts, paths and labels; set the animation and the camera."""
    from meshcat.animation import Animation

    view = _layout(actors)
    animation = Animation(default_framerate=fps * speed)  # key k plays at k / (fps · speed) s
    end = max(float(a.keys[-1]) for a in actors)
    visualizer["/Axes"].set_property("visible", False)
    for actor, offset in zip(actors, view.offsets, strict=True):
        root = visualizer[actor.node]
        root.set_transform(_translation(offset))
        tip_d = np.tile(np.eye(4), (len(actor.keys), 1, 1, 1))  # (K, 1, 4, 4)
        tip_d[:, 0, :3, 3] = actor.tip_d
        tracks = [
            (draw_body(visualizer, actor), actor.body, actor.scales),
            (draw_ghost(root["ghost"], actor), actor.ghost, None),
            (draw_path(root, actor), tip_d, None),
        ]
        draw_label(root, actor, view)
        for names, placements, scales in tracks:
            for n, name in enumerate(names):  # the pose at t = 0, and the scale the animation keeps
                scale = np.ones(3) if scales is None else scales[n]
                visualizer[name].set_transform(placements[0, n] @ np.diag([*scale, 1.0]))
            for key, frame in zip(actor.keys, placements, strict=True):
                _keyframe(animation, visualizer, float(key), names, frame)
            if actor.keys[-1] < end:  # hold the last pose, so that looping runs stay in step
                _keyframe(animation, visualizer, end, names, placements[-1])
    visualizer.set_animation(animation, play=True, repetitions=math.inf if loop else 1)
    _frame_camera(visualizer, actors, view)


def _keyframe(animation: Any, visualizer: Any, key: float, names: list[str], placements: NDArray[np.float64]) -> None:
    """Record the rigid ``placements`` of the nodes ``names`` at frame ``key`` (position and orientation)."""
    frame = animation.at_frame(visualizer, key)
    for name, placement in zip(names, placements, strict=True):
        frame[name].set_transform(placement)


def _frame_camera(visualizer: Any, actors: list[Actor], view: View) -> None:
    """Aim meshcat's camera at the middle of the scene, from just far enough to see all of it.

    Each corner c of the scene's box, relative to its centre, must fit in the field of view:
    with c_x, c_y across and up the image and c_z towards the camera, the distance D must satisfy
    D ≥ c_z + max(|c_x| / (a tan(φ/2)), |c_y| / tan(φ/2)), for the field of view φ and aspect a.
    """
    labels = [np.array([0.0, 0.0, 0.25 * label_width(a, view)]) for a in actors]  # text above each robot
    corners = np.concatenate(
        [offset + _corners(a.lower, a.upper + top) for a, offset, top in zip(actors, view.offsets, labels, strict=True)]
    )
    centre = (corners.min(axis=0) + corners.max(axis=0)) / 2
    # From a little to the right for depth (less with more robots, whose sizes it would skew), and above.
    towards = view.back + 0.3 / len(actors) * view.right + np.array([0.0, 0.0, 0.45])
    towards /= np.linalg.norm(towards)  # from the centre to the camera
    right = np.cross(-towards, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, -towards)
    local = corners - centre
    tan = math.tan(_FOV / 2)
    needed = local @ towards + np.maximum(np.abs(local @ right) / (_ASPECT * tan), np.abs(local @ up) / tan)
    position = towards * 1.05 * float(needed.max())
    # meshcat 0.3's orbit controls look at the world origin, so the scene and its grid move there
    # rather than the camera's target. The camera's position is given in the frame that meshcat
    # rotates by +90° about x (three.js is y-up): world (x, y, z) is (x, z, −y) there.
    visualizer.set_transform(_translation(-centre))
    visualizer["/Grid"].set_transform(_translation(-centre))
    visualizer["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(position[0]), float(position[2]), float(-position[1])]
    )


# --- helpers -----------------------------------------------------------------------------------


def _translation(offset: NDArray[np.float64]) -> NDArray[np.float64]:
    matrix = np.eye(4)
    matrix[:3, 3] = offset
    return matrix


def _corners(lower: NDArray[np.float64], upper: NDArray[np.float64]) -> NDArray[np.float64]:
    """The 8 corners of the box from ``lower`` to ``upper``, shape (8, 3)."""
    pick = np.array([[(i >> k) & 1 for k in range(3)] for i in range(8)], dtype=bool)
    return np.where(pick, upper, lower)
