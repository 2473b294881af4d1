"""Mesh URIs of URDFs given by path: ``package://`` resolved as ROS would (elbowsat.models.meshes)."""

from __future__ import annotations

from pathlib import Path

import pytest

from elbowsat.models.meshes import mesh_uris, missing_meshes, package_dirs, resolve_mesh
from elbowsat.models.robots import example_robot_data_dir

URDF = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base"><visual><geometry><mesh filename="{uri}"/></geometry></visual></link>
</robot>
"""


def _urdf(folder: Path, uri: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "arm.urdf"
    path.write_text(URDF.format(uri=uri))
    return path


def test_package_uri_against_an_ancestor_named_as_the_package(tmp_path):
    mesh = tmp_path / "ws" / "my_arm" / "meshes" / "base.stl"
    mesh.parent.mkdir(parents=True)
    mesh.write_bytes(b"solid x\nendsolid x\n")
    urdf = _urdf(tmp_path / "ws" / "my_arm" / "urdf", "package://my_arm/meshes/base.stl")
    assert resolve_mesh("package://my_arm/meshes/base.stl", urdf) == mesh
    assert missing_meshes(urdf) == []
    assert tmp_path / "ws" in package_dirs(urdf)  # Pinocchio looks for <dir>/my_arm/meshes/base.stl


def test_package_uri_against_a_package_xml(tmp_path):
    """A package whose folder is not named as the package: found by its package.xml, as ROS does."""
    root = tmp_path / "checkout"
    (root / "meshes").mkdir(parents=True)
    (root / "meshes" / "base.stl").write_bytes(b"solid x\nendsolid x\n")
    (root / "package.xml").write_text("<package><name>fancy_arm</name></package>")
    urdf = _urdf(root / "urdf", "package://fancy_arm/meshes/base.stl")
    assert resolve_mesh("package://fancy_arm/meshes/base.stl", urdf) == root / "meshes" / "base.stl"


def test_example_robot_data_uri_from_a_copied_urdf(tmp_path):
    share = example_robot_data_dir()
    uri = "package://example-robot-data/robots/ur_description/meshes/ur5/visual/base.dae"
    urdf = _urdf(tmp_path / "elsewhere", uri)
    assert resolve_mesh(uri, urdf) == share / "example-robot-data/robots/ur_description/meshes/ur5/visual/base.dae"


def test_relative_and_file_uris_and_a_missing_one(tmp_path):
    (tmp_path / "m.stl").write_bytes(b"solid x\nendsolid x\n")
    urdf = _urdf(tmp_path, "m.stl")
    assert resolve_mesh("m.stl", urdf) == tmp_path / "m.stl"
    assert resolve_mesh(f"file://{tmp_path / 'm.stl'}", urdf) == tmp_path / "m.stl"
    assert resolve_mesh("package://nowhere/m.stl", urdf) is None
    missing = _urdf(tmp_path / "b", "package://nowhere/meshes/link.stl")
    assert missing_meshes(missing) == ["package://nowhere/meshes/link.stl"]


@pytest.mark.parametrize("kind", ["visual", "collision"])
def test_mesh_uris_of_panda(kind):
    urdf = example_robot_data_dir() / "example-robot-data/robots/panda_description/urdf/panda.urdf"
    uris = mesh_uris(urdf, kind)
    assert uris and all(uri.startswith("package://example-robot-data/") for uri in uris)
    assert all(uri.endswith(".dae" if kind == "visual" else ".stl") for uri in uris)
    assert missing_meshes(urdf, kind) == []


def test_robot_geometry_resolves_package_uris_as_the_replay_does(tmp_path, recwarn):
    """``Robot.visual_model`` finds the meshes of a copied URDF by the same rule (issue 22, item 4)."""
    import shutil

    import elbowsat

    copy = tmp_path / "elsewhere" / "ur5.urdf"
    copy.parent.mkdir()
    shutil.copy(example_robot_data_dir() / "example-robot-data/robots/ur_description/urdf/ur5_robot.urdf", copy)
    assert missing_meshes(copy) == []
    robot = elbowsat.load_robot(copy)
    assert robot.visual_model.ngeoms > 0
    assert not [w for w in recwarn if "meshes" in str(w.message)]
