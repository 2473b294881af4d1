"""Checks of a URDF's text before Pinocchio parses it, and of the model Pinocchio reads from it.

Pinocchio's URDF parser (urdfdom underneath) trusts its input: a kinematic cycle crashes it
with a segmentation fault, and an element it cannot read (a NaN in an ``<inertial><origin>``) is
replaced by a default with a message on stderr only, so that the link silently weighs 0 kg.
:func:`check_urdf_text` reads the file with Python's XML parser first and refuses, in one line
naming the joint or the link,

- a tree that is not a tree: no root or several roots, a link with two parent joints, a cycle,
  a joint whose parent or child link does not exist, two links or joints of one name;
- a non-finite number (``nan``, ``inf``, or one too large for a double) in any numeric attribute.

:func:`check_parsed_masses` then compares the masses Pinocchio built with those of the text, per
moving body (a link plus the links fixed to it), so that no parser fallback passes unnoticed, and
:func:`check_fixed_base`, :func:`check_inertias` and :func:`check_limits` refuse a model that is not
a fixed-base arm with physical inertias and ordered joint limits. :func:`lock_mimic_joints` locks the
URDF's mimic joints, or refuses them (:data:`MIMIC_CHOICES`).
"""

from __future__ import annotations

import math
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from elbowsat._validation import format_choices
from elbowsat.exceptions import ElbowsatWarning, RobotError

__all__ = [
    "MIMIC_CHOICES",
    "UrdfTree",
    "check_fixed_base",
    "check_inertias",
    "check_limits",
    "check_parsed_masses",
    "check_urdf_text",
    "lock_mimic_joints",
]

#: Attributes of URDF elements that hold numbers (one, or several separated by spaces).
NUMERIC_ATTRIBUTES = frozenset(
    {
        "xyz", "rpy", "value", "ixx", "ixy", "ixz", "iyy", "iyz", "izz", "lower", "upper", "effort",
        "velocity", "damping", "friction", "multiplier", "offset", "size", "radius", "length", "scale",
        "rgba", "soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity", "rising", "falling",
        "reduction",
    }
)  # fmt: skip


@dataclass(frozen=True)
class UrdfTree:
    """The kinematic tree of a URDF, as its text gives it.

    Attributes:
        root: Name of the root link.
        parent: For each link but the root, ``(joint name, joint type, parent link)``.
        masses: Mass of each link's ``<inertial>``, in kg (0 without one).
    """

    root: str
    parent: dict[str, tuple[str, str, str]]
    masses: dict[str, float]


def _finite_or_raise(path: Path, element: ET.Element, owner: str) -> None:
    for key, text in element.attrib.items():
        if key not in NUMERIC_ATTRIBUTES:
            continue
        for token in text.split():
            try:
                number = float(token)
            except ValueError:
                continue  # not a number at all: urdfdom reports it itself
            if not math.isfinite(number):
                raise RobotError(
                    f"{path.name}: {owner} has the non-finite value {token!r} in <{element.tag} {key}=...>;"
                    " give a finite number"
                )


def check_urdf_text(path: Path) -> UrdfTree | None:
    """Check the tree and the numbers of the URDF at ``path`` before Pinocchio sees it.

    Args:
        path: The URDF file.

    Returns:
        Its :class:`UrdfTree`, or None if the file is not XML with a ``<robot>`` root (Pinocchio's
        parser then reports the error in its own words).

    Raises:
        RobotError: On a non-finite number, or a tree that is not one, naming the link or joint.
    """
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, UnicodeDecodeError, ValueError):
        return None
    if root.tag != "robot":
        return None
    links: dict[str, float] = {}
    for link in root.findall("link"):
        name = link.get("name")
        if name is None:
            raise RobotError(f"{path.name}: a <link> has no name attribute; name every link")
        if name in links:
            raise RobotError(f"{path.name}: two links are named {name!r}; give each link its own name")
        for element in link.iter():
            _finite_or_raise(path, element, f"link {name!r}")
        mass = link.find("inertial/mass")
        try:
            links[name] = float(mass.get("value", "0")) if mass is not None else 0.0
        except ValueError:
            links[name] = math.nan  # unreadable: urdfdom reports it
    parent: dict[str, tuple[str, str, str]] = {}
    joints: set[str] = set()
    for joint in root.findall("joint"):
        name = str(joint.get("name"))
        if name in joints:
            raise RobotError(f"{path.name}: two joints are named {name!r}; give each joint its own name")
        joints.add(name)
        for element in joint.iter():
            _finite_or_raise(path, element, f"joint {name!r}")
        ends: dict[str, str] = {}
        for end in ("parent", "child"):
            tag = joint.find(end)
            target = tag.get("link") if tag is not None else None
            if target is None:
                raise RobotError(f"{path.name}: joint {name!r} has no <{end} link=...>; add it")
            if target not in links:
                raise RobotError(
                    f"{path.name}: joint {name!r} names the {end} link {target!r}, which does not exist;"
                    " fix the joint or add the link"
                )
            ends[end] = target
        child = ends["child"]
        if child in parent:
            raise RobotError(
                f"{path.name}: link {child!r} is the child of two joints, {parent[child][0]!r} and {name!r};"
                " a URDF is a tree, each link has one parent joint at most"
            )
        parent[child] = (name, str(joint.get("type")), ends["parent"])
    if not links:
        return None
    roots = [link for link in links if link not in parent]
    if len(roots) > 1:
        raise RobotError(
            f"{path.name}: the links {roots[:5]} have no parent joint; a URDF has one root link, connect the"
            " others with joints"
        )
    if not roots:
        cycle = _cycle(parent, next(iter(links)))
        raise RobotError(
            f"{path.name}: joint {cycle!r} closes a kinematic cycle (every link has a parent); a URDF is a tree,"
            " remove the joint"
        )
    for name in links:  # with one root and one parent per link, a link the root does not reach is in a cycle
        seen: set[str] = set()
        link_name = name
        while link_name in parent:
            if link_name in seen:
                raise RobotError(
                    f"{path.name}: joint {_cycle(parent, link_name)!r} closes a kinematic cycle; a URDF is a tree,"
                    " remove the joint"
                )
            seen.add(link_name)
            link_name = parent[link_name][2]
    return UrdfTree(root=roots[0], parent=parent, masses=links)


def _cycle(parent: dict[str, tuple[str, str, str]], start: str) -> str:
    """A joint of the cycle that walking up from ``start`` enters."""
    seen: list[str] = []
    link = start
    while link not in seen:
        seen.append(link)
        link = parent[link][2]
    return parent[link][0]


def check_parsed_masses(model: pin.Model, tree: UrdfTree, path: Path) -> None:
    """Refuse a model whose bodies' masses differ from the URDF's text (a parser fallback).

    Pinocchio merges a link fixed to its parent into the parent's body; each moving body's mass
    must equal the sum over its links of their ``<mass value>``.

    Args:
        model: The model Pinocchio parsed from ``path`` (before any joint is locked).
        tree: The tree :func:`check_urdf_text` read from the same file.
        path: The URDF file, for the message.

    Raises:
        RobotError: Naming the links whose mass was lost or changed.
    """
    body: dict[str, str] = {}  # link -> the moving joint whose body it belongs to ("" for the base)

    def owner(link: str) -> str:
        chain = []
        while link not in body:
            if link not in tree.parent:
                body[link] = ""
                break
            joint, kind, up = tree.parent[link]
            if kind != "fixed":
                body[link] = joint
                break
            chain.append(link)
            link = up
        for fixed in chain:  # links fixed to a body belong to it
            body[fixed] = body[link]
        return body[chain[0] if chain else link]

    expected: dict[str, float] = {}
    members: dict[str, list[str]] = {}
    for link, mass in tree.masses.items():
        key = owner(link)
        expected[key] = expected.get(key, 0.0) + mass
        members.setdefault(key, []).append(link)
    for joint, mass in expected.items():
        if not joint or not model.existJointName(joint) or not math.isfinite(mass):
            continue
        parsed = float(model.inertias[model.getJointId(joint)].mass)
        if not math.isclose(parsed, mass, rel_tol=1e-9, abs_tol=1e-12):
            links = members[joint]
            which = f"link {links[0]!r} weighs" if len(links) == 1 else f"links {links} weigh"
            raise RobotError(
                f"{path.name}: {which} {mass:g} kg in the URDF but {parsed:g} kg as parsed (an <inertial>"
                " the parser could not read); fix its <inertial> element"
            )


#: Joint types that make a base floating: the paper needs a fixed-base, fully actuated arm.
_FLOATING_JOINTS = ("JointModelFreeFlyer", "JointModelPlanar")

#: What ``load_robot(mimic=...)`` does with the mimic joints it finds.
MIMIC_CHOICES = ("lock", "refuse")


def check_fixed_base(model: pin.Model, path: Path) -> None:
    """Refuse a model with a floating or planar joint, naming them.

    Args:
        model: The model Pinocchio parsed from ``path``.
        path: The URDF file, for the message.

    Raises:
        RobotError: If some joint is a free flyer or a planar joint.
    """
    floating = [str(model.names[i]) for i in range(1, model.njoints) if model.joints[i].shortname() in _FLOATING_JOINTS]
    if floating:
        raise RobotError(
            f"{path.name} has floating or planar joints {floating}: elbowsat needs a fixed-base,"
            " fully actuated arm (remove them or fix the base in the URDF)"
        )


def lock_mimic_joints(path: Path, locked: tuple[str, ...], mimic: str) -> tuple[str, ...]:
    """``locked`` with the URDF's unlocked mimic joints added (said in one warning), or a refusal.

    Each joint of the paper's arm has its own actuator; a joint that mimics another has none.

    Args:
        path: The URDF file, read for its ``<mimic>`` tags.
        locked: Names of the joints locked already.
        mimic: One of :data:`MIMIC_CHOICES`: ``"lock"`` the mimic joints, or ``"refuse"`` the URDF.

    Returns:
        ``locked`` followed by the mimic joints it lacks (non-fixed joints with a ``<mimic>`` tag).

    Raises:
        RobotError: If ``mimic`` is not a choice, or is ``"refuse"`` and the URDF has mimic joints.
    """
    if mimic not in MIMIC_CHOICES:
        raise RobotError(f"mimic must be one of {format_choices(MIMIC_CHOICES)}, got {mimic!r}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError:  # Pinocchio parsed it; leave its own reading in charge
        return locked
    found = [
        str(joint.get("name"))
        for joint in root.iter("joint")
        if joint.find("mimic") is not None and joint.get("name") not in locked and joint.get("type") != "fixed"
    ]
    if not found:
        return locked
    if mimic == "refuse":
        raise RobotError(
            f"{path.name} has mimic joints {found}: elbowsat needs independently actuated joints;"
            f' lock them (locked_joints = {found}, or mimic_joints = "lock") or remove their <mimic> tags'
        )
    warnings.warn(
        f"{path.name}: locked its mimic joints {found} at their neutral value (a joint that mimics another"
        f' has no actuator of its own); mimic_joints = "refuse" refuses such a URDF instead',
        ElbowsatWarning,
        stacklevel=3,
    )
    return (*locked, *found)


def _link_of(model: pin.Model, joint: int) -> str:
    """Name of the first link that ``joint`` moves (the body Pinocchio attached to it)."""
    for frame in model.frames:
        if frame.parentJoint == joint and frame.type == pin.FrameType.BODY:
            return str(frame.name)
    return str(model.names[joint])


def check_inertias(model: pin.Model, path: Path) -> None:
    """Refuse a negative mass or a rotational inertia that is not positive semi-definite, naming the link.

    Args:
        model: The model Pinocchio parsed from ``path``.
        path: The URDF file, for the message.

    Raises:
        RobotError: If a body's mass (kg) is negative or not finite, or its 3×3 inertia (kg·m²) has an
            eigenvalue below zero beyond rounding.
    """
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        mass = float(inertia.mass)
        if not (np.isfinite(mass) and mass >= 0):
            raise RobotError(f"{path.name}: link {_link_of(model, j)!r} has mass {mass:g} kg; a mass must be ≥ 0")
        rotational = np.asarray(inertia.inertia, dtype=float)
        eigenvalues = np.linalg.eigvalsh(0.5 * (rotational + rotational.T))
        tolerance = 1e-9 * float(np.abs(eigenvalues).max()) + 1e-12  # [kg·m²]: rounding of a zero inertia
        if not np.all(np.isfinite(eigenvalues)) or eigenvalues.min() < -tolerance:
            raise RobotError(
                f"{path.name}: the inertia of link {_link_of(model, j)!r} is not positive semi-definite"
                f" (eigenvalues {np.round(eigenvalues, 6).tolist()} kg·m²); fix its <inertia> in the URDF"
            )


def check_limits(model: pin.Model, path: Path) -> None:
    """Refuse a joint whose lower position limit is above its upper one, naming it.

    Args:
        model: The model Pinocchio parsed from ``path``.
        path: The URDF file, for the message.

    Raises:
        RobotError: If a joint whose configuration is its velocity (revolute, prismatic) has
            ``lower > upper`` (rad or m).
    """
    lower = np.asarray(model.lowerPositionLimit, dtype=float)
    upper = np.asarray(model.upperPositionLimit, dtype=float)
    for j in range(1, model.njoints):
        iq, nq = model.idx_qs[j], model.nqs[j]
        if nq == model.nvs[j] and np.any(lower[iq : iq + nq] > upper[iq : iq + nq]):
            raise RobotError(
                f"{path.name}: joint {str(model.names[j])!r} has lower limit {lower[iq]:g} above upper"
                f" limit {upper[iq]:g}; swap them in its <limit>"
            )
