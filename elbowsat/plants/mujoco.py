r"""The MuJoCo plant: the same URDF through MuJoCo's own compiler, stepped by MuJoCo's RK4.

How the URDF is read (so that MuJoCo's model is the one Pinocchio reads, to round-off):

- ``<visual>`` and ``<collision>`` are dropped and contacts are disabled (the arm touches nothing),
  the compiler runs with ``inertiafromgeom="false"`` (the URDF's ``<inertial>`` is used, never the
  geometry), ``balanceinertia="false"`` and ``boundmass = boundinertia = 0`` (no inertia is altered
  or dropped), and ``fusestatic="true"``: a body welded to its parent is merged into it, its
  inertia added exactly (as Pinocchio's model does with fixed joints), which saves MuJoCo a
  quarter of its step on Panda; the mass matrices agree to 1e-12 (``tests/plants/test_mujoco.py``);
- joint limits are not constraints (``limited = false``), as in the Pinocchio plant, unless
  ``joint_limits = "stop"``: then every joint with a finite range is ``limited`` and MuJoCo's own
  limit constraint holds it (:mod:`elbowsat.plants.end_stop`);
- MuJoCo's auto-reset is off, so that a non-finite state reaches the simulator's divergence check
  instead of being silently reset to the home configuration;
- the joints the robot locks become ``fixed`` joints (at their neutral value 0, where Pinocchio's
  reduced model locks them);
- the unknown payload is a body of its own, a point mass at the tip frame (welded to the link);
- viscous friction is MuJoCo's joint ``damping``, the armature its ``armature`` and the Coulomb
  level its ``frictionloss``.

MuJoCo's dry friction is not the Pinocchio plant's tanh: ``frictionloss`` is a constraint that the
solver enforces every step, so the joint *sticks* while the other forces stay within ±f_c and
slides at exactly f_c otherwise, softened only by the constraint's impedance (solref, solimp). The
tanh model instead lets the joint creep below |q̇| ≈ v_s. Both dissipate f_c |q̇| when sliding fast.

The torque Ψu + w is applied as ``qfrc_applied``, held over the period; MuJoCo's classical RK4
integrator (``mjINT_RK4``) advances ``substeps`` steps of dt / substeps (default: one step per
control period).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Any

import numpy as np
from numpy.typing import NDArray

from elbowsat.exceptions import MissingExtraError, RobotError
from elbowsat.plants.base import Plant
from elbowsat.plants.end_stop import check_end_stops

__all__ = ["MissingExtraError", "MujocoPlant", "import_mujoco", "mujoco_spec"]


def import_mujoco() -> Any:
    """Import ``mujoco`` or raise a one-line error that says what to install."""
    try:
        import mujoco
    except ImportError as exc:
        raise MissingExtraError("engine = 'mujoco' needs MuJoCo: pip install 'elbowsat[mujoco]'") from exc
    return mujoco


def mujoco_spec(urdf_path: str, locked_joints: tuple[str, ...] = ()) -> Any:
    """The ``mujoco.MjSpec`` of a URDF, read as described in the module's docstring.

    Raises:
        RobotError: With MuJoCo's reason, when MuJoCo cannot parse the URDF.
    """
    mujoco = import_mujoco()
    try:
        root = ET.parse(urdf_path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise RobotError(f"MuJoCo cannot read {urdf_path}: {exc}") from exc
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    for joint in root.iter("joint"):
        if joint.get("name") in locked_joints:
            joint.set("type", "fixed")
    for element in root.findall("mujoco"):
        root.remove(element)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(
        extension,
        "compiler",
        fusestatic="true",
        discardvisual="true",
        inertiafromgeom="false",
        balanceinertia="false",
        boundmass="0",
        boundinertia="0",
        angle="radian",
    )
    try:
        return mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
    except ValueError as exc:
        raise RobotError(f"MuJoCo cannot compile {urdf_path}: {_one_line(exc)}") from exc


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


class MujocoPlant(Plant):
    """The true arm simulated by MuJoCo (see :class:`~elbowsat.plants.base.Plant` for the arguments).

    Raises:
        MissingExtraError: If MuJoCo is not installed.
        RobotError: If MuJoCo cannot compile the URDF (with MuJoCo's reason), or a joint is not a
            revolute, continuous or prismatic one.
    """

    engine = "mujoco"

    def __init__(self, *args: Any, joint_limits: str = "free", **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        check_end_stops(joint_limits, 0.0, 1)
        #: ``"free"`` (joints pass their URDF range) or ``"stop"`` (MuJoCo's limit constraint).
        self.joint_limits = joint_limits
        mujoco = import_mujoco()
        self._mujoco = mujoco
        robot, model = self.robot, self.robot.model
        spec = mujoco_spec(str(robot.urdf_path), tuple(robot.locked_joints))
        names = [str(model.names[i]) for i in range(1, model.njoints)]
        joints = {joint.name: joint for joint in spec.joints}
        missing = [name for name in names if name not in joints]
        if missing:
            raise RobotError(f"MuJoCo's model of {robot.urdf_path} lacks the joints {missing}")
        stops = joint_limits == "stop"
        for joint in spec.joints:
            ranged = stops and joint.range[0] < joint.range[1]
            joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE if ranged else mujoco.mjtLimited.mjLIMITED_FALSE
        for i, name in enumerate(names, start=1):
            k = model.idx_vs[i]
            joints[name].damping = [float(self.viscous_friction[k]), 0.0, 0.0]  # linear term only
            joints[name].armature = float(self.armature[k])
            joints[name].frictionloss = float(self.coulomb_friction[k])
        if self.payload:
            frame = model.frames[model.getFrameId(self.tip_frame)]
            parent = spec.joint(names[frame.parentJoint - 1]).parent  # the body the joint moves
            lever = np.array(frame.placement.translation)
            body = parent.add_body(name="elbowsat_payload", pos=lever)
            body.explicitinertial = True
            body.mass, body.ipos, body.inertia = self.payload, np.zeros(3), np.zeros(3)  # a point mass
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
        flags = mujoco.mjtDisableBit
        unused: tuple[str, ...] = ("mjDSBL_CONTACT", "mjDSBL_EQUALITY", "mjDSBL_ACTUATION", "mjDSBL_SENSOR")
        unused += () if stops else ("mjDSBL_LIMIT",)
        if not stops and not np.any(self.coulomb_friction > 0):  # frictionloss is the only constraint left
            unused += ("mjDSBL_CONSTRAINT",)
        # a non-finite state must reach the simulator's divergence check, not be reset to qpos0
        unused += ("mjDSBL_AUTORESET",) if hasattr(flags, "mjDSBL_AUTORESET") else ()
        for name in unused:
            spec.option.disableflags |= int(getattr(flags, name))
        spec.option.gravity = np.array(self.model.gravity.linear)
        try:
            self.mj_model = spec.compile()
        except ValueError as exc:
            raise RobotError(f"MuJoCo cannot compile {robot.urdf_path}: {_one_line(exc)}") from exc
        self.mj_data = mujoco.MjData(self.mj_model)
        self._map_joints(names)
        self._dt = 0.0

    def _map_joints(self, names: list[str]) -> None:
        model, mj = self.robot.model, self.mj_model
        qadr, vadr, circular = [], [], []
        for i, name in enumerate(names, start=1):
            joint = mj.joint(name)
            nq, nv = int(model.nqs[i]), int(model.nvs[i])
            if nv != 1 or nq not in (1, 2):
                raise RobotError(f"the MuJoCo plant supports revolute, continuous and prismatic joints, not {name!r}")
            qadr.append(int(joint.qposadr[0]))
            vadr.append(int(joint.dofadr[0]))
            circular.append(nq == 2)
        self._qadr, self._vadr = np.array(qadr), np.array(vadr)
        self._circular = np.array(circular)
        self._plain = not self._circular.any()
        n = len(names)
        self._whole = (  # MuJoCo's state is exactly Pinocchio's, in the same order: no index arrays
            self._plain
            and mj.nq == n
            and mj.nv == n
            and bool(np.all(self._qadr == np.arange(n)))
            and bool(np.all(self._vadr == np.arange(n)))
        )
        # Pinocchio's q index of each joint's first coordinate
        self._qidx = np.array([int(model.idx_qs[i]) for i in range(1, model.njoints)])

    def _to_mujoco(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        if self._plain:
            return q
        out = q[self._qidx].copy()
        c, s = q[self._qidx[self._circular]], q[self._qidx[self._circular] + 1]
        out[self._circular] = np.arctan2(s, c)
        return out

    def _from_mujoco(self, angles: NDArray[np.float64]) -> NDArray[np.float64]:
        if self._plain:
            return angles
        q = np.empty(self.robot.model.nq)
        q[self._qidx] = angles
        a = angles[self._circular]
        q[self._qidx[self._circular]], q[self._qidx[self._circular] + 1] = np.cos(a), np.sin(a)
        return q

    def _advance(
        self, q: NDArray[np.float64], v: NDArray[np.float64], tau: NDArray[np.float64], dt: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        m, d = self.mj_model, self.mj_data
        if dt != self._dt:
            m.opt.timestep = dt / self.substeps
            self._dt = dt
        if self._whole:
            d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q, v, tau
            self._mujoco.mj_step(m, d, self.substeps)
            return d.qpos.copy(), d.qvel.copy()
        d.qpos[self._qadr] = self._to_mujoco(q)
        d.qvel[self._vadr] = v
        d.qfrc_applied[self._vadr] = tau
        self._mujoco.mj_step(m, d, self.substeps)
        return self._from_mujoco(d.qpos[self._qadr].copy()), d.qvel[self._vadr].copy()

    def describe(self) -> dict[str, object]:
        """The base description, with MuJoCo's version and integration step."""
        info = super().describe()
        info["mujoco_version"] = str(self._mujoco.__version__)
        info["integrator"] = "RK4"
        info["joint_limits"] = self.joint_limits
        return info
