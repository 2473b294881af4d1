"""Robots: load a fixed-base arm from a registered name or a URDF path.

Registered names are ``planar_elbow`` (the paper's Section 4 arm, bundled in ``robots/``),
``ur5`` and ``panda`` (from the installed ``example-robot-data`` distribution). Any other
fixed-base URDF loads from its path.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import importlib.resources
import os
import tempfile
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from elbowsat._validation import format_choices
from elbowsat.exceptions import RobotError, UnknownRobotError
from elbowsat.models.actuators import Actuators
from elbowsat.models.urdf_check import (
    check_fixed_base,
    check_inertias,
    check_limits,
    check_parsed_masses,
    check_urdf_text,
    lock_mimic_joints,
)

__all__ = ["ROBOTS", "Robot", "RobotSpec", "example_robot_data_dir", "load_robot", "robots_dir"]


@dataclass(frozen=True)
class RobotSpec:
    """How to find and prepare a registered robot.

    Attributes:
        urdf: Path of the URDF, relative to its root (``robots/`` or example-robot-data's share).
        source: ``"bundled"`` for elbowsat's ``robots/``, ``"example-robot-data"`` otherwise.
        locked_joints: Passive joints (fingers) locked at their neutral value.
        tip_frame: Frame at which a payload is attached and the end effector is drawn.
    """

    urdf: str
    source: str
    locked_joints: tuple[str, ...] = ()
    tip_frame: str | None = None


#: The registered robots.
ROBOTS: dict[str, RobotSpec] = {
    "planar_elbow": RobotSpec("planar_elbow.urdf", "bundled", tip_frame="tip"),
    "ur5": RobotSpec(
        "example-robot-data/robots/ur_description/urdf/ur5_robot.urdf",
        "example-robot-data",
        tip_frame="tool0",
    ),
    "panda": RobotSpec(
        "example-robot-data/robots/panda_description/urdf/panda.urdf",
        "example-robot-data",
        locked_joints=("panda_finger_joint1", "panda_finger_joint2"),
        tip_frame="panda_hand_tcp",
    ),
}


def robots_dir() -> Path:
    """Directory holding elbowsat's bundled URDF files.

    In an installed wheel the files live in ``elbowsat/_robots``; in a source checkout they are
    the top-level ``robots/`` folder.
    """
    packaged = Path(str(importlib.resources.files("elbowsat"))) / "_robots"
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parents[2] / "robots"


def example_robot_data_dir() -> Path:
    """The ``share`` directory of the installed example-robot-data distribution.

    Its wheels ship data only, without a Python loader, so the files are located through the
    distribution's metadata. Mesh URIs ``package://example-robot-data/...`` resolve against it.

    Raises:
        RobotError: If example-robot-data is not installed.
    """
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise RobotError("example-robot-data is not installed: pip install example-robot-data") from exc
    for file in dist.files or ():
        parts = Path(str(file)).parts
        if "example-robot-data" in parts and "robots" in parts:
            index = parts.index("example-robot-data")
            return Path(str(dist.locate_file(Path(*parts[:index]))))
    raise RobotError("example-robot-data is installed but ships no robots/ folder")


@contextlib.contextmanager
def _captured_stderr() -> Iterator[list[str]]:
    """Capture what C++ code writes to file descriptor 2 (urdfdom's parse errors)."""
    lines: list[str] = []
    with tempfile.TemporaryFile(mode="w+b") as sink:
        saved = os.dup(2)
        os.dup2(sink.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            lines.extend(sink.read().decode(errors="replace").splitlines())


@dataclass(frozen=True, eq=False)
class Robot:
    """A fixed-base arm ready for control.

    Attributes:
        name: Registered name, or the URDF's file stem.
        model: Pinocchio model with passive joints locked.
        actuators: The arm's actuators (:class:`~elbowsat.models.actuators.Actuators`): the bound ū per
            joint, in N·m, shape (nv,), from the URDF's ``effort`` or the ``torque_limit`` override,
            and Ψ = I (the true Ψ is the plant's).
        urdf_path: Path of the URDF file.
        package_dirs: Directories against which ``package://`` mesh URIs resolve.
        locked_joints: Names of the joints locked at their neutral value.
        tip_frame: Name of the end-effector frame (payloads attach here), or None.
    """

    name: str
    model: pin.Model
    actuators: Actuators
    urdf_path: Path
    package_dirs: tuple[Path, ...] = ()
    locked_joints: tuple[str, ...] = ()
    tip_frame: str | None = None
    _geometry: dict[str, pin.GeometryModel] = field(default_factory=dict, repr=False)

    @property
    def torque_limit(self) -> NDArray[np.float64]:
        """The bound ū per joint, in N·m, shape (nv,), read-only (``actuators.limit``)."""
        return self.actuators.limit

    @property
    def nq(self) -> int:
        """Dimension of the configuration vector."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Dimension of the velocity vector (number of actuated joints)."""
        return int(self.model.nv)

    @cached_property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the actuated joints, in velocity order."""
        return tuple(str(n) for n in list(self.model.names)[1:])

    @property
    def visual_model(self) -> pin.GeometryModel:
        """Visual geometry, loaded on first access (meshes may take a moment)."""
        return self._load_geometry(pin.GeometryType.VISUAL)

    @property
    def collision_model(self) -> pin.GeometryModel:
        """Collision geometry, loaded on first access."""
        return self._load_geometry(pin.GeometryType.COLLISION)

    def _load_geometry(self, kind: pin.GeometryType) -> pin.GeometryModel:
        key = str(kind)
        if key not in self._geometry:
            from elbowsat.models.meshes import package_dirs  # the one package:// rule, the replay's too

            full = pin.buildModelFromUrdf(str(self.urdf_path))
            dirs = [str(d) for d in (*self.package_dirs, *package_dirs(self.urdf_path))]
            try:
                with _captured_stderr():
                    geometry = pin.buildGeomFromUrdf(full, str(self.urdf_path), kind, package_dirs=dirs)
            except (ValueError, RuntimeError, OSError) as exc:
                warnings.warn(
                    f"{self.name}: cannot load {key.lower()} meshes ({exc}); using no geometry",
                    stacklevel=3,
                )
                geometry = pin.GeometryModel()
            if self.locked_joints:
                ids = [full.getJointId(n) for n in self.locked_joints]
                _, geometry = pin.buildReducedModel(full, geometry, ids, pin.neutral(full))
            self._geometry[key] = geometry
        return self._geometry[key]


def load_robot(
    name_or_path: str | os.PathLike[str],
    *,
    torque_limit: ArrayLike | None = None,
    locked_joints: Sequence[str] | None = None,
    tip_frame: str | None = None,
    mimic: str = "lock",
) -> Robot:
    """Load a registered robot or any fixed-base URDF arm.

    Args:
        name_or_path: A registered name (see :data:`ROBOTS`) or a path to a ``.urdf`` file.
        torque_limit: Override of the input bound ū in N·m, scalar or shape (nv,). Required when
            the URDF gives no effort limit for some joint.
        locked_joints: Passive joints (fingers, for instance) to lock at their neutral value. For a
            registered robot, the default is its own list.
        tip_frame: End-effector frame, for payloads. Default: the registered one, else the last
            frame of the model.
        mimic: What to do with the URDF's mimic joints that are not locked already: ``"lock"``
            them at their neutral value, with one :class:`~elbowsat.ElbowsatWarning` naming them
            (the default), or ``"refuse"`` the URDF with a :class:`RobotError`.

    Returns:
        The loaded :class:`Robot`.

    Raises:
        UnknownRobotError: If the name is not registered and is not a path to a file.
        RobotError: If the URDF cannot be parsed, has a floating base, or lacks effort limits.
    """
    key = str(name_or_path)
    package_dirs: tuple[Path, ...] = ()
    if key in ROBOTS:
        spec = ROBOTS[key]
        if spec.source == "bundled":
            urdf_path = robots_dir() / spec.urdf
            package_dirs = (robots_dir(),)
        else:
            share = example_robot_data_dir()
            urdf_path = share / spec.urdf
            package_dirs = (share,)
        name = key
        locked = tuple(spec.locked_joints if locked_joints is None else locked_joints)
        tip = tip_frame or spec.tip_frame
    else:
        urdf_path = Path(key).expanduser()
        looks_like_path = urdf_path.suffix.lower() == ".urdf" or os.sep in key or "/" in key
        if not looks_like_path:
            raise UnknownRobotError(
                f"unknown robot {key!r}: registered robots are {format_choices(sorted(ROBOTS))},"
                " or give a path to a .urdf file"
            )
        if not urdf_path.is_file():
            raise RobotError(f"URDF file not found: {urdf_path}")
        urdf_path = urdf_path.resolve()
        package_dirs = (urdf_path.parent, urdf_path.parent.parent)
        name = urdf_path.stem
        locked = tuple(locked_joints or ())
        tip = tip_frame

    tree = check_urdf_text(urdf_path)  # before Pinocchio: a cycle would crash its parser
    model = _parse_urdf(urdf_path)
    if tree is not None:
        check_parsed_masses(model, tree, urdf_path)
    check_fixed_base(model, urdf_path)
    locked = lock_mimic_joints(urdf_path, locked, mimic)
    check_inertias(model, urdf_path)
    check_limits(model, urdf_path)
    if locked:
        twice = sorted({n for n in locked if locked.count(n) > 1})
        if twice:
            raise RobotError(f"locked_joints names {twice} more than once: name each joint once")
        unknown = [n for n in locked if not model.existJointName(n)]
        if unknown:
            joints = list(model.names)[1:]
            raise RobotError(f"cannot lock unknown joints {unknown}: the model's joints are {joints}")
        ids = [model.getJointId(n) for n in locked]
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    if model.nv == 0:
        raise RobotError(f"{urdf_path.name} has no actuated joint")
    actuators = _actuators(model, torque_limit, urdf_path)
    if tip is None:
        tip = str(model.frames[model.nframes - 1].name)
    elif not model.existFrame(tip):
        raise RobotError(f"unknown tip frame {tip!r} in {urdf_path.name}")
    return Robot(
        name=name,
        model=model,
        actuators=actuators,
        urdf_path=urdf_path,
        package_dirs=package_dirs,
        locked_joints=locked,
        tip_frame=tip,
    )


def _parse_urdf(urdf_path: Path) -> pin.Model:
    with _captured_stderr() as messages:
        try:
            model = pin.buildModelFromUrdf(str(urdf_path))
        except (ValueError, RuntimeError) as exc:
            error = exc
        else:
            return model
    detail = next((m.strip() for m in messages if m.strip().startswith("Error:")), str(error))
    detail = detail.removeprefix("Error:").strip()
    raise RobotError(f"cannot parse {urdf_path}: {detail}") from error


def _actuators(model: pin.Model, override: ArrayLike | None, urdf_path: Path) -> Actuators:
    """The arm's actuators from ``override`` (ū, validated by :class:`Actuators`) or the URDF's efforts."""
    if override is not None:
        return Actuators.of(model.nv, override)
    limit = np.array(model.effortLimit, dtype=float)
    missing = [
        str(model.names[i])
        for i in range(1, model.njoints)
        for k in range(model.idx_vs[i], model.idx_vs[i] + model.nvs[i])
        if not (np.isfinite(limit[k]) and limit[k] > 0)
    ]
    if missing:
        raise RobotError(
            f"{urdf_path.name}: joints {sorted(set(missing))} have no effort limit;"
            " add <limit effort=...> to the URDF, or give torque_limit (plant.torque_limit in a scenario)"
        )
    return Actuators.of(model.nv, limit)
