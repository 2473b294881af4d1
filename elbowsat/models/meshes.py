"""Where the meshes of a URDF are: ``package://`` URIs resolved as ROS would, and the files missing.

A URDF names its meshes ``package://NAME/path/in/package.stl``, ``file:///abs/path.dae`` or by a
path relative to the URDF. ROS finds package ``NAME`` on its package path. Here the package path
is, in this order: the folders of ``ROS_PACKAGE_PATH``, example-robot-data's share folder (so that
``package://example-robot-data/...`` works wherever the URDF was copied), and every ancestor of
the URDF's folder. In each of them, ``NAME`` is a sub-folder called ``NAME``, or the folder itself
when its ``package.xml`` says ``<name>NAME</name>``.

:func:`package_dirs` gives the folders to hand to Pinocchio's ``buildGeomFromUrdf`` (which looks
for ``<dir>/NAME/path``); :func:`resolve_mesh` resolves one URI; :func:`missing_meshes` lists the
mesh URIs of a URDF that resolve to no file.
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ElementTree
from collections.abc import Iterable
from pathlib import Path
from urllib.parse import unquote, urlparse

__all__ = ["mesh_uris", "missing_meshes", "package_dirs", "resolve_mesh"]

_PACKAGE_NAME = re.compile(r"<name>\s*([^<\s]+)\s*</name>")


def _search_path(urdf_path: Path) -> list[Path]:
    """The package path of ``urdf_path``: ROS_PACKAGE_PATH, example-robot-data, the URDF's ancestors."""
    dirs = [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    try:
        from elbowsat.models.robots import example_robot_data_dir

        dirs.append(example_robot_data_dir())
    except Exception:
        pass
    folder = Path(urdf_path).resolve().parent
    dirs.extend([folder, *folder.parents])
    unique: list[Path] = []
    for d in dirs:
        if d not in unique:
            unique.append(d)
    return unique


def package_dirs(urdf_path: str | os.PathLike[str]) -> tuple[Path, ...]:
    """Folders against which Pinocchio resolves the ``package://`` URIs of ``urdf_path``.

    Args:
        urdf_path: Path of the URDF file.

    Returns:
        The package path (see the module's docstring), plus the parent of every folder whose
        ``package.xml`` names a package that the URDF uses, existing folders only.
    """
    urdf = Path(urdf_path)
    dirs = _search_path(urdf)
    extra = []
    for uri in mesh_uris(urdf):
        found = resolve_mesh(uri, urdf)
        parsed = urlparse(uri)
        if found is not None and parsed.scheme == "package":
            root = _package_root(parsed.netloc, dirs)
            if root is not None and root.name != parsed.netloc:
                extra.append(root)  # named by package.xml only: Pinocchio cannot find it by name
    return tuple(d for d in [*dirs, *extra] if d.is_dir())


def _package_root(name: str, dirs: Iterable[Path]) -> Path | None:
    """The folder of package ``name`` on the package path ``dirs``, or None."""
    for d in dirs:
        if (d / name).is_dir():
            return d / name
        manifest = d / "package.xml"
        if manifest.is_file():
            match = _PACKAGE_NAME.search(manifest.read_text(encoding="utf-8", errors="replace"))
            if match and match.group(1) == name:
                return d
    return None


def resolve_mesh(uri: str, urdf_path: str | os.PathLike[str]) -> Path | None:
    """The file that a URDF's mesh ``filename`` names, or None when there is none.

    Args:
        uri: The ``filename`` attribute: ``package://NAME/rest``, ``file://...``, or a path
            (relative paths are taken from the URDF's folder).
        urdf_path: Path of the URDF that holds it.

    Returns:
        The existing file, or None.
    """
    urdf = Path(urdf_path)
    parsed = urlparse(uri)
    if parsed.scheme == "package":
        rest = unquote(parsed.path).lstrip("/")
        for d in _search_path(urdf):
            root = _package_root(parsed.netloc, [d])
            if root is not None and (root / rest).is_file():
                return root / rest
        return None
    path = Path(unquote(parsed.path)) if parsed.scheme == "file" else Path(uri)
    if not path.is_absolute():
        path = urdf.resolve().parent / path
    return path if path.is_file() else None


def mesh_uris(urdf_path: str | os.PathLike[str], kind: str = "visual") -> list[str]:
    """The mesh ``filename`` attributes of the ``<visual>`` (or ``<collision>``) elements, in order.

    Args:
        urdf_path: Path of the URDF file.
        kind: ``"visual"`` or ``"collision"``.

    Returns:
        The URIs as written, each once; empty if the URDF cannot be parsed.
    """
    try:
        root = ElementTree.parse(urdf_path).getroot()
    except (OSError, ElementTree.ParseError):
        return []
    uris: list[str] = []
    for element in root.iter(kind):
        for mesh in element.iter("mesh"):
            uri = mesh.get("filename")
            if uri and uri not in uris:
                uris.append(uri)
    return uris


def missing_meshes(urdf_path: str | os.PathLike[str], kind: str = "visual") -> list[str]:
    """The mesh URIs of ``urdf_path`` that :func:`resolve_mesh` finds no file for."""
    return [uri for uri in mesh_uris(urdf_path, kind) if resolve_mesh(uri, urdf_path) is None]
