"""Random serial chains as URDF text: arms of any size to check that nothing assumes a particular robot.

A chain of n revolute joints (3–8 by default), each link a rod along z whose mass is drawn
log-uniformly over two decades (0.05–5 kg), heaviest at the base, with a light wrist (the last link
0.01–0.05 kg), lengths 0.05–0.4 m and axes drawn from x, y and z (the first about z). The effort
limits are 2 × the largest |G_i| over random configurations, plus 0.5 N·m, so that every pose can be
held with room to move. The draws come from ``numpy.random.default_rng(seed)``: the same seed gives
the same URDF.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

__all__ = ["chain_urdf", "random_chain_urdf"]

#: Radius of every rod, in m.
_RADIUS = 0.02
#: Joint range of every joint, in rad.
_RANGE = 2.8


def _link(name: str, mass: float, length: float) -> str:
    radial = mass * length**2 / 12 + mass * _RADIUS**2 / 4
    axial = mass * _RADIUS**2 / 2
    return (
        f'<link name="{name}"><inertial><origin xyz="0 0 {length / 2}"/><mass value="{mass}"/>'
        f'<inertia ixx="{radial}" ixy="0" ixz="0" iyy="{radial}" iyz="0" izz="{axial}"/></inertial></link>'
    )


def chain_urdf(
    masses: Sequence[float],
    lengths: Sequence[float],
    axes: Sequence[str],
    efforts: Sequence[float],
    name: str = "chain",
) -> str:
    """A serial chain of revolute joints, one rod per link along z.

    Args:
        masses: Link masses in kg, shape (n,).
        lengths: Link lengths in m, shape (n,); the next joint sits at the end of its parent's rod.
        axes: Joint axes as URDF ``xyz`` text (``"0 1 0"``), shape (n,).
        efforts: Effort limits ū_i in N·m, shape (n,).
        name: The robot's name.
    """
    parts = [f'<robot name="{name}">', '<link name="base"/>']
    parent, offset = "base", 0.0
    for i, (mass, length, axis, effort) in enumerate(zip(masses, lengths, axes, efforts, strict=True)):
        parts.append(
            f'<joint name="j{i}" type="revolute"><parent link="{parent}"/><child link="l{i}"/>'
            f'<origin xyz="0 0 {offset}"/><axis xyz="{axis}"/>'
            f'<limit effort="{effort}" lower="{-_RANGE}" upper="{_RANGE}" velocity="10"/></joint>'
        )
        parts.append(_link(f"l{i}", float(mass), float(length)))
        parent, offset = f"l{i}", float(length)
    parts.append("</robot>")
    return "\n".join(parts)


def _gravity_bound(urdf: str, seed: int) -> np.ndarray:
    """Largest |G_i| over 200 random configurations, in N·m."""
    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    rng = np.random.default_rng(seed)
    worst = np.zeros(model.nv)
    for _ in range(200):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        worst = np.maximum(worst, np.abs(pin.computeGeneralizedGravity(model, data, q)))
    return worst


def random_chain_urdf(seed: int, joints: tuple[int, int] = (3, 8)) -> str:
    """The URDF of a random serial chain with a light wrist (see the module's text).

    Args:
        seed: Seed of every draw.
        joints: Smallest and largest number of joints, both included.
    """
    rng = np.random.default_rng(seed)
    n = int(rng.integers(joints[0], joints[1] + 1))
    masses = np.sort(np.exp(rng.uniform(np.log(0.05), np.log(5.0), n)))[::-1]
    masses[-1] = rng.uniform(0.01, 0.05)  # the light wrist
    lengths = rng.uniform(0.05, 0.4, n)
    axes = [("0 1 0", "1 0 0", "0 0 1")[int(k)] for k in rng.integers(0, 3, n)]
    axes[0] = "0 0 1"
    name = f"random_chain_{seed}"
    unbounded = chain_urdf(masses.tolist(), lengths.tolist(), axes, [1000.0] * n, name)
    efforts = 2.0 * _gravity_bound(unbounded, seed) + 0.5
    return chain_urdf(masses.tolist(), lengths.tolist(), axes, efforts.tolist(), name)
