"""Helpers of the replay tests (``tests/viz/test_replay_*.py`` and their fixtures in ``tests/conftest.py``).

A replay page embeds meshcat's drawing commands (msgpack blobs) and the plots' data in one gzipped,
base64 payload described by a JSON manifest: :func:`_payload`, :func:`_commands`, :func:`_report`,
:func:`_animation` and :func:`_tracks` decode it. :func:`_save_run` saves a run of a given motion as
``elbowsat simulate`` does; :func:`_arm_without_meshes` saves one of a 2R arm whose URDF's meshes are
missing. The test modules import these by name, as other test modules import from ``conftest``:
pytest puts ``tests/`` on ``sys.path``.
"""

from __future__ import annotations

import base64
import gzip
import json
import re
from pathlib import Path

import numpy as np

import elbowsat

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
    elbowsat.SimulationResult.from_arrays(series, elbowsat.RunInfo.from_dict({**info, **meta})).save(folder)
    return folder


def _arm_without_meshes(folder: Path, length: float) -> Path:
    """A run of a 2R arm with links of ``length`` m whose URDF's meshes are missing."""
    folder.mkdir(parents=True)
    urdf = folder / "arm.urdf"
    urdf.write_text(MISSING_MESHES_URDF.format(L=length, half=length / 2))
    s = np.linspace(0.0, 1.0, 101)[:, None]
    q_d = np.array([0.2, 0.3]) + s * np.array([1.0, 1.5])
    return _save_run(folder / "run", str(urdf), q_d - 0.2 * np.sin(np.pi * s), q_d, 0.01, urdf_path=str(urdf))
