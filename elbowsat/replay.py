"""Replays in meshcat; moved to :mod:`elbowsat.viz.replay`, re-exported here so that imports keep working."""

from elbowsat.viz.replay import MESHES, LiveReplay, RunSource, replay
from elbowsat.viz.scene import FPS

__all__ = ["FPS", "MESHES", "LiveReplay", "RunSource", "replay"]
