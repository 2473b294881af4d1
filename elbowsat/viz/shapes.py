"""What the meshcat scene draws: the robots' meshes or simple shapes, their ghosts, paths and labels.

Each ``draw_*`` function sends the objects of one part of an :class:`~elbowsat.viz.scene.Actor`
to a meshcat visualizer and returns the names of the nodes the animation moves
(:func:`~elbowsat.viz.scene.draw` sets their key frames). The colours, the materials and the size
of the simple shapes live here. meshcat is imported only inside the functions that draw.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

if TYPE_CHECKING:
    from elbowsat.viz.scene import Actor, View

__all__ = [
    "RADIUS_PER_REACH",
    "draw_body",
    "draw_ghost",
    "draw_label",
    "draw_path",
    "draw_skeleton",
    "label_width",
    "node_name",
]

#: Colours (0xRRGGBB) and opacity of the drawings.
_GHOST_COLOR, _GHOST_OPACITY = 0x2EB85C, 0.35
_SKELETON_COLOR = 0xE08A1E
_PATH_COLOR = 0x1C7A3E
#: Radius of the simple shapes (ghost, skeleton) as a fraction of the arm's reach.
RADIUS_PER_REACH = 0.025


def draw_body(visualizer: Any, actor: Actor) -> list[str]:
    """Load the robot's meshes with Pinocchio's meshcat loader, or simple shapes; return the nodes to move."""
    if not actor.meshes:
        return draw_skeleton(visualizer[actor.node]["robot"], actor, _material(_SKELETON_COLOR), tip=True)
    from pinocchio.visualize import MeshcatVisualizer

    loader = MeshcatVisualizer(actor.robot.model, None, actor.geometry)
    loader.initViewer(viewer=visualizer)
    loader.loadViewerModel(rootNodeName=f"{actor.node}/robot")  # nodes "<root>/visuals/<geometry name>"
    return [loader.getViewerNodeName(geometry, pin.GeometryType.VISUAL) for geometry in actor.geometry.geometryObjects]


def draw_ghost(node: Any, actor: Actor) -> list[str]:
    """The translucent arm at q_d: the skeleton in the ghost's colour; return its joint nodes to move."""
    return draw_skeleton(node, actor, _material(_GHOST_COLOR, _GHOST_OPACITY))


def draw_skeleton(node: Any, actor: Actor, material: Any, *, tip: bool = False) -> list[str]:
    """Spheres at the joints and cylinders between them; return the joint nodes to move, in joint order."""
    import meshcat.geometry as mg

    model, radius = actor.robot.model, actor.radius
    names = [node_name(str(model.names[j])) for j in range(model.njoints)]
    for j in range(1, model.njoints):
        node[names[j]]["joint"].set_object(mg.Sphere(radius), material)
        parent = node if model.parents[j] == 0 else node[names[model.parents[j]]]
        _segment(parent[f"to_{names[j]}"], model.jointPlacements[j].translation, radius, material)
    if tip and actor.robot.tip_frame is not None:
        frame = model.frames[model.getFrameId(actor.robot.tip_frame)]
        parent = node if frame.parentJoint == 0 else node[names[frame.parentJoint]]
        _segment(parent["to_tip"], frame.placement.translation, radius, material)
        parent["tip"].set_transform(frame.placement.homogeneous)
        parent["tip"].set_object(mg.Sphere(1.3 * radius), material)
    prefix = "/".join(node.path.entries[1:])  # relative to the visualizer's own "/meshcat"
    return [f"{prefix}/{names[j]}" for j in range(1, model.njoints)]


def _segment(node: Any, vector: NDArray[np.float64], radius: float, material: Any) -> None:
    """A cylinder from the node's origin to ``vector`` (in m); nothing if the two coincide."""
    import meshcat.geometry as mg

    length = float(np.linalg.norm(vector))
    if length < 1e-6:
        return
    rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), vector / length).toRotationMatrix()
    node.set_transform(pin.SE3(rotation, vector / 2).homogeneous)  # three.js cylinders lie along y
    node.set_object(mg.Cylinder(length, 0.6 * radius), material)


def draw_path(root: Any, actor: Actor) -> list[str]:
    """The desired end-effector path and a marker at the desired tip; return the marker's node."""
    import meshcat.geometry as mg

    points = mg.PointsGeometry(actor.tip_d.T.astype(np.float32))
    root["desired_path"].set_object(mg.Line(points, mg.LineBasicMaterial(color=_PATH_COLOR)))
    root["desired_tip"].set_object(mg.Sphere(1.4 * actor.radius), _material(_GHOST_COLOR, 0.7))
    return [f"{actor.node}/desired_tip"]


def draw_label(root: Any, actor: Actor, view: View) -> None:
    """The actor's label, on a plane above it that faces the camera."""
    import meshcat.geometry as mg

    width = label_width(actor, view)
    text = mg.GenericTexture({"type": "_text", "text": actor.label, "font_size": 40, "font_face": "sans-serif"})
    up = np.array([0.0, 0.0, 1.0])
    rotation = np.column_stack([np.cross(up, view.back), up, view.back])  # the plane's normal is `back`
    centre = (actor.lower + actor.upper) / 2
    centre[2] = actor.upper[2] + 0.05 * width
    root["label"].set_transform(pin.SE3(rotation, centre).homogeneous)
    root["label"].set_object(_plane_type()(width, width), mg.MeshBasicMaterial(map=text, transparent=True))


def label_width(actor: Actor, view: View) -> float:
    """Side of the square plane that carries the label, in m (the text is a band across its middle)."""
    return max(0.6 * float((actor.upper - actor.lower) @ view.right), 0.3 * actor.radius / RADIUS_PER_REACH)


def _material(color: int, opacity: float = 1.0) -> Any:
    import meshcat.geometry as mg

    return mg.MeshLambertMaterial(color=color, opacity=opacity, transparent=opacity < 1.0)


def node_name(name: str) -> str:
    """A label made safe as a meshcat path element (no "/")."""
    return name.replace("/", "_") or "_"


@functools.cache
def _plane_type() -> type:
    """A three.js plane geometry in its x–y plane (meshcat 0.3 ships none)."""
    import meshcat.geometry as mg

    class Plane(mg.Geometry):
        def __init__(self, width: float, height: float) -> None:
            super().__init__()
            self.width, self.height = width, height

        def lower(self, object_data: Any) -> dict[str, Any]:
            return {"uuid": self.uuid, "type": "PlaneGeometry", "width": self.width, "height": self.height}

    return Plane
