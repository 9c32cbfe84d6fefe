"""The arm as a multi-body model: its Cartesian inertia, friction and force capacity per pose.

A fixed-base arm of hinge and slide joints is read from its URDF or MJCF by MuJoCo (one engine
for the model's dynamics and for the simulation of :mod:`impedtool.analysis.arm_simulation`).
At a configuration q, with J(q) the end-effector's 6 x n Jacobian in the task frame (rows
x y z rx ry rz) and M(q) the joint-space inertia (the model's rotor armature included),

    Lambda(q)^-1 = J M^-1 J^T                      (Khatib, "A unified approach for motion and
                                                    force control of robot manipulators: the
                                                    operational space formulation", 1987)

and along a task axis e, with the other directions free, the arm's effective inertia is
1 / (e^T Lambda^-1 e) (report section 2.2.2, the "Operational Space" approach). The joint
friction B_q seen along e is e^T Jbar^T B_q Jbar e, Jbar = M^-1 J^T Lambda the dynamically
consistent inverse. The force the joints allow along e, gravity held, is
min_i (tau_max,i - |g_i(q)|) / |(J^T e)_i|.

Nothing here prints or imports the command line's libraries; MuJoCo is imported on first use.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from impedtool.core.arrays import FloatArray
from impedtool.core.records import AXES, Axis, RobotSetup

if TYPE_CHECKING:
    import mujoco


class RobotModelError(ValueError):
    """The model file cannot be used: what is wrong, in a sentence (the spec says where)."""


def _urdf_without_meshes(path: Path) -> str:
    """The URDF's text with every mesh geometry removed (its visual and collision elements) and
    MuJoCo told to keep fixed links as bodies: dynamics need the links' inertias, not their
    shapes, and a `package://` mesh would not resolve here."""
    try:
        tree = ET.parse(path)
    except ET.ParseError as exc:
        raise RobotModelError(f"not a readable URDF ({exc})") from None
    root = tree.getroot()
    if root.tag != "robot":
        raise RobotModelError(f"expected a URDF <robot> element, found <{root.tag}>")
    for link in root.iter("link"):
        for kind in ("visual", "collision"):
            for element in list(link.findall(kind)):
                link.remove(element)
    for old in root.findall("mujoco"):
        root.remove(old)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(extension, "compiler", fusestatic="false", discardvisual="true",
                  angle="radian")
    return ET.tostring(root, encoding="unicode")


def _urdf_efforts(path: Path) -> dict[str, float]:
    """The URDF joints' effort limits (N*m or N), where given and positive."""
    out = {}
    for joint in ET.parse(path).getroot().iter("joint"):
        limit = joint.find("limit")
        if limit is not None and limit.get("effort") is not None:
            try:
                value = float(limit.get("effort", "0"))
            except ValueError:
                continue
            if value > 0 and math.isfinite(value):
                out[joint.get("name", "")] = value
    return out


def load_model(path: Path) -> tuple[mujoco.MjModel, dict[str, float]]:
    """The compiled model of a URDF (meshes dropped) or MJCF file, and the effort limits the
    file gives per joint name (a URDF's <limit effort>, an MJCF joint's actuatorfrcrange or its
    motor's forcerange)."""
    import mujoco

    suffix = path.suffix.lower()
    try:
        if suffix == ".urdf":
            model = mujoco.MjModel.from_xml_string(_urdf_without_meshes(path))
            efforts = _urdf_efforts(path)
        else:
            model = mujoco.MjModel.from_xml_path(str(path))
            efforts = _mjcf_efforts(model)
    except RobotModelError:
        raise
    except ValueError as exc:
        raise RobotModelError(f"MuJoCo cannot load it: {str(exc).strip()}") from None
    allowed = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    bad = [{0: "a free joint", 1: "a ball joint"}.get(int(t), f"joint type {int(t)}")
           for t in model.jnt_type if int(t) not in allowed]
    if bad:
        raise RobotModelError(f"expected a fixed-base arm of hinge and slide joints; the model "
                              f"has {', '.join(sorted(set(bad)))}")
    if model.nv == 0:
        raise RobotModelError("the model has no joints")
    return model, efforts


def _mjcf_efforts(model: mujoco.MjModel) -> dict[str, float]:
    import mujoco

    out: dict[str, float] = {}
    for j in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint {j}"
        if model.jnt_actfrclimited[j]:
            out[name] = float(np.max(np.abs(model.jnt_actfrcrange[j])))
    for a in range(model.nu):
        if int(model.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
            continue
        j = int(model.actuator_trnid[a, 0])
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint {j}"
        if name not in out and model.actuator_forcelimited[a]:
            gear = abs(float(model.actuator_gear[a, 0])) or 1.0
            out[name] = float(np.max(np.abs(model.actuator_forcerange[a]))) * gear
    return out


SINGULAR_RATIO = 1e-9
"""An axis whose inverse effective inertia is below this fraction of the largest of its kind
is singular at that pose (:meth:`PoseDynamics.singular_axes`)."""


@dataclass(frozen=True)
class PoseDynamics:
    """The arm at one configuration (SI, the task frame): what the per-axis analysis takes."""

    configuration: tuple[float, ...]
    """Joint positions (rad for hinges, m for slides), in the model's joint order."""
    position: tuple[float, float, float]
    """The end-effector's position in the base frame (m)."""
    jacobian: FloatArray = field(metadata={"json": "skip"})
    """6 x n: rows x y z rx ry rz of the task frame."""
    mass_matrix: FloatArray = field(metadata={"json": "skip"})
    gravity: FloatArray = field(metadata={"json": "skip"})
    """The joint torques that hold the arm against gravity at rest."""
    torque_limits: FloatArray = field(metadata={"json": "skip"})
    friction: FloatArray = field(metadata={"json": "skip"})
    """Viscous joint friction (N*m*s/rad, N*s/m)."""
    servo_stiffness: FloatArray | None = field(default=None, metadata={"json": "skip"})
    """Each joint's position servo Kp (the position-based architecture), else None."""
    servo_damping: FloatArray | None = field(default=None, metadata={"json": "skip"})
    """Each joint's servo Kd."""

    def _rows(self, axes: tuple[Axis, ...]) -> FloatArray:
        return self.jacobian[[AXES.index(a) for a in axes], :]

    def inverse_inertia(self, axes: tuple[Axis, ...] = AXES) -> FloatArray:
        """J M^-1 J^T over ``axes``: Lambda^-1 (m/N*s^2 and rad/N*m*s^2 blocks)."""
        rows = self._rows(axes)
        return rows @ np.linalg.solve(self.mass_matrix, rows.T)

    def cartesian_inertia(self, axes: tuple[Axis, ...]) -> FloatArray:
        """Lambda over ``axes`` (the other directions free): (J M^-1 J^T)^-1."""
        return np.linalg.inv(self.inverse_inertia(axes))

    def along_axes(self, axes: tuple[Axis, ...]) -> tuple[FloatArray, FloatArray]:
        """Each axis alone, the other task directions free: the effective inertia
        1 / (e^T J M^-1 J^T e) (kg, kg*m^2; inf where the joints cannot move the end-effector
        along it) and the joint friction seen along it, Jbar^T B_q Jbar with the dynamically
        consistent Jbar = M^-1 J^T Lambda (N*s/m, N*m*s/rad); one solve for all axes."""
        rows = self._rows(axes)
        through = np.linalg.solve(self.mass_matrix, rows.T)  # M^-1 J^T, one column per axis
        inverse = np.einsum("kj,jk->k", rows, through)
        singular = inverse <= 1e-300
        inertia = np.where(singular, math.inf, 1.0 / np.where(singular, 1.0, inverse))
        if not np.any(self.friction):
            return inertia, np.zeros(len(axes))
        seen = np.einsum("j,jk->k", self.friction, through**2)
        return inertia, np.where(singular, math.inf, inertia**2 * seen)

    def effective_inertia(self, axis: Axis) -> float:
        """1 / (e^T Lambda^-1 e) along ``axis`` (:meth:`along_axes`)."""
        return float(self.along_axes((axis,))[0][0])

    def effective_damping(self, axis: Axis) -> float:
        """The joint friction seen along ``axis`` alone (:meth:`along_axes`)."""
        return float(self.along_axes((axis,))[1][0])

    def singular_axes(self, axes: tuple[Axis, ...]) -> tuple[Axis, ...]:
        """The axes along which the arm can hardly move its end-effector here: e^T Lambda^-1 e
        below SINGULAR_RATIO of the largest over the task's axes of the same kind (translational
        or rotational, so that units do not mix). Their effective inertia is unbounded in the
        limit, and any number for it is rounding."""
        inverse = np.diag(self.inverse_inertia(axes))
        out = []
        for i, axis in enumerate(axes):
            same = [inverse[j] for j, a in enumerate(axes) if a.rotational == axis.rotational]
            if not inverse[i] > SINGULAR_RATIO * max(same):
                out.append(axis)
        return tuple(out)

    def _through_joints(self, axes: tuple[Axis, ...], joint: FloatArray) -> FloatArray:
        """(J diag(joint)^-1 J^T)^-1 over ``axes``: a joint-space diagonal gain as the
        end-effector sees it with no force along the other directions (its compliance
        mapped, J K^-1 J^T, inverted)."""
        rows = self._rows(axes)
        return np.linalg.inv(rows @ (rows.T / joint[:, None]))

    def cartesian_servo(self, axes: tuple[Axis, ...]) -> tuple[FloatArray, FloatArray]:
        """The joint servos as Cartesian stiffness Kx = (J Kp^-1 J^T)^-1 and damping
        Bx = (J (Kd + B_q)^-1 J^T)^-1 over ``axes`` (exact for a square Jacobian, where they
        are J^-T Kp J^-1 and J^-T (Kd + B_q) J^-1: the Cartesian form of J G_joint(s) J^-1)."""
        assert self.servo_stiffness is not None and self.servo_damping is not None
        return (self._through_joints(axes, self.servo_stiffness),
                self._through_joints(axes, self.servo_damping + self.friction))

    def servo_along(self, axis: Axis) -> tuple[float, float]:
        """(Km, Bm) of the joint servos along ``axis`` alone: 1 / (e^T J K^-1 J^T e)."""
        stiffness, damping = self.cartesian_servo((axis,))
        return float(stiffness[0, 0]), float(damping[0, 0])

    def condition(self, axes: tuple[Axis, ...]) -> float:
        """Lambda's condition number over ``axes`` (2-norm; inf at a singular pose)."""
        values = np.linalg.eigvalsh(self.inverse_inertia(axes))
        return math.inf if values[0] <= 1e-15 * values[-1] else float(values[-1] / values[0])

    def singular_value(self, axes: tuple[Axis, ...]) -> float:
        """The smallest singular value of the task Jacobian's rows ``axes``: zero at a singular
        pose (m/rad on translational rows, dimensionless on rotational ones)."""
        return float(np.linalg.svd(self._rows(axes), compute_uv=False)[-1])

    def force_capacity(self, axis: Axis) -> float:
        """The largest force (N, or torque N*m on a rotational axis) along ``axis`` that every
        joint's torque limit allows with gravity held: min_i (tau_max,i - |g_i|) / |J_i,axis|
        (0 where gravity alone takes a joint to its limit)."""
        column = np.abs(self._rows((axis,))[0])
        headroom = np.maximum(self.torque_limits - np.abs(self.gravity), 0.0)
        used = column > 1e-12
        return float(np.min(headroom[used] / column[used])) if np.any(used) else math.inf


def full_inertia(model: mujoco.MjModel, data: mujoco.MjData) -> FloatArray:
    """M(q), dense, at the last mj_forward (MuJoCo 4's mj_fullM(m, d, dst), or 3's
    mj_fullM(m, dst, d.qM))."""
    import mujoco

    mass = np.zeros((model.nv, model.nv))
    try:
        mujoco.mj_fullM(model, data, mass)
    except TypeError:
        mujoco.mj_fullM(model, mass, data.qM)
    return mass


class Arm:
    """A loaded model with its end-effector, task frame and joints' limits: poses on demand.

    Not a record (it holds MuJoCo's model and data); :meth:`pose` returns frozen ones.
    """

    def __init__(self, setup: RobotSetup) -> None:
        import mujoco

        self.setup = setup
        self.model, efforts = load_model(Path(setup.model))
        self.data = mujoco.MjData(self.model)
        model = self.model
        self.joint_names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
                                 or f"joint{j}" for j in range(model.njnt))
        given_limits, given_friction = dict(setup.torque_limits), dict(setup.friction)
        servos = {name: (kp, kd) for name, kp, kd in setup.servos}
        unknown = sorted((set(given_limits) | set(given_friction) | set(servos))
                         - set(self.joint_names))
        if unknown:
            raise RobotModelError(f"no joint named {', '.join(unknown)} in the model (its "
                                  f"joints: {', '.join(self.joint_names)})")
        limits = {**efforts, **given_limits}
        missing = [n for n in self.joint_names if n not in limits]
        if missing:
            raise RobotModelError(f"no torque limit for joint {', '.join(missing)}: the model "
                                  "gives none; set robot.joints.<name>.torque_limit")
        self.torque_limits = np.array([limits[n] for n in self.joint_names])
        self.torque_limits_from_model = tuple(n for n in self.joint_names
                                              if n not in given_limits)
        self.friction = np.array([given_friction.get(n, float(model.dof_damping[j]))
                                  for j, n in enumerate(self.joint_names)])
        self.servo_stiffness = self.servo_damping = None
        if servos and all(n in servos for n in self.joint_names):
            self.servo_stiffness = np.array([servos[n][0] for n in self.joint_names])
            self.servo_damping = np.array([servos[n][1] for n in self.joint_names])
        self.site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, setup.end_effector)
        self.body = -1
        if self.site < 0:
            self.body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, setup.end_effector)
        if self.site < 0 and self.body < 0:
            names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, i)
                     for i in range(model.nsite)]
            names += [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i)
                      for i in range(1, model.nbody)]
            raise RobotModelError(f"no site, body or link named '{setup.end_effector}' (the "
                                  f"model's: {', '.join(n for n in names if n)})")
        self.rotation = np.array(setup.task_rotation, dtype=float).reshape(3, 3)

    @property
    def dof(self) -> int:
        return int(self.model.nv)

    def joint_ranges(self) -> list[tuple[float, float] | None]:
        return [tuple(map(float, self.model.jnt_range[j])) if self.model.jnt_limited[j]
                else None for j in range(self.model.njnt)]  # type: ignore[misc]

    def forward(self, configuration: tuple[float, ...] | FloatArray) -> None:
        """Kinematics and dynamics at ``configuration``, at rest (MuJoCo's mj_forward)."""
        import mujoco

        self.data.qpos[:] = configuration
        self.data.qvel[:] = 0.0
        self.data.qacc[:] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def jacobian(self) -> FloatArray:
        """The end-effector's 6 x n Jacobian at the last :meth:`forward`, in the task frame."""
        import mujoco

        jacp = np.zeros((3, self.dof))
        jacr = np.zeros((3, self.dof))
        if self.site >= 0:
            mujoco.mj_jacSite(self.model, self.data, jacp, jacr, self.site)
        else:
            mujoco.mj_jacBody(self.model, self.data, jacp, jacr, self.body)
        return np.vstack([self.rotation.T @ jacp, self.rotation.T @ jacr])

    def end_position(self) -> FloatArray:
        if self.site >= 0:
            return np.array(self.data.site_xpos[self.site])
        return np.array(self.data.xpos[self.body])

    def end_rotation(self) -> FloatArray:
        if self.site >= 0:
            return np.array(self.data.site_xmat[self.site]).reshape(3, 3)
        return np.array(self.data.xmat[self.body]).reshape(3, 3)

    def pose(self, configuration: tuple[float, ...] | FloatArray) -> PoseDynamics:
        self.forward(configuration)
        mass = full_inertia(self.model, self.data)
        position = self.end_position()
        return PoseDynamics(
            tuple(float(v) for v in configuration),
            (float(position[0]), float(position[1]), float(position[2])),
            self.jacobian(), mass, np.array(self.data.qfrc_bias), self.torque_limits,
            self.friction, self.servo_stiffness, self.servo_damping)


IK_TOLERANCE = 1e-7
"""A solved pose is accepted within this distance (m) and angle (rad) of its target."""
IK_EVALUATIONS = 200
"""The most residual evaluations one solve takes (a bound by count)."""


def solve_pose(arm: Arm, position: tuple[float, float, float], rotation: FloatArray | None,
               seed: tuple[float, ...] | FloatArray) -> tuple[FloatArray, float, float]:
    """Joints that put the end-effector at ``position`` (m) with ``rotation`` (3 x 3; None:
    any), both in the base frame, within the joints' ranges: SciPy's least_squares
    (trust-region reflective) on the position error and the rotation vector of the
    orientation error, its Jacobian MuJoCo's, from ``seed``. Returns the joints and the
    remaining position (m) and angle (rad) errors."""
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    target = np.asarray(position, dtype=float)
    ranges = arm.joint_ranges()
    low = np.array([r[0] if r is not None else -np.inf for r in ranges])
    high = np.array([r[1] if r is not None else np.inf for r in ranges])
    start = np.clip(np.asarray(seed, dtype=float), low + 1e-9, high - 1e-9)

    rows = 6 if rotation is not None else 3

    def residual(q: FloatArray) -> FloatArray:
        arm.forward(q)
        if rotation is None:
            return np.asarray(arm.end_position() - target, dtype=float)
        turned = Rotation.from_matrix(arm.end_rotation() @ rotation.T).as_rotvec()
        return np.concatenate([arm.end_position() - target, turned])

    def jacobian(q: FloatArray) -> FloatArray:
        arm.forward(q)
        task = arm.jacobian()
        world = np.vstack([arm.rotation @ task[:3], arm.rotation @ task[3:]])
        return world[:rows]

    found = least_squares(residual, start, jac=jacobian, bounds=(low, high), method="trf",
                          xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=IK_EVALUATIONS)
    error = residual(found.x)
    turned = float(np.linalg.norm(error[3:])) if rotation is not None else 0.0
    return found.x, float(np.linalg.norm(error[:3])), turned


def describe_engine() -> dict[str, Any]:
    """Which engine computed the dynamics, for the report's inputs."""
    import mujoco

    return {"engine": "MuJoCo", "version": mujoco.__version__}
