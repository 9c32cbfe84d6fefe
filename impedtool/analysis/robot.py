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
from dataclasses import dataclass, field, replace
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


@dataclass(frozen=True)
class ModelActuator:
    """One of the model's own actuators, as read. impedtool never runs it: the controller's
    law is the spec's, and two controllers on one joint would fight."""

    name: str
    target: str
    """The joint (or tendon, site, body) it acts on."""
    kind: str
    """'position servo', 'velocity servo', 'motor' or 'other' (from its gain and bias)."""
    stiffness: float | None = None
    """A position servo's joint-space Kp = gain * gear^2 (N*m/rad; N/m on a slide joint)."""
    damping: float | None = None
    """A position servo's joint-space Kv = -bias_2 * gear^2 (N*m*s/rad; N*s/m)."""
    prismatic: bool = False
    """It drives a slide joint (its gains in N/m and N*s/m)."""


@dataclass(frozen=True)
class LockedJoint:
    """A joint held still at one position: off the base-to-end-effector chain, or named so."""

    name: str
    value: float
    """rad for a hinge, m for a slide."""
    prismatic: bool
    source: str
    """Where the value came from: 'spec', 'configurations' or 'model qpos0'."""
    on_chain: bool


@dataclass(frozen=True)
class ModelReading:
    """What the tool did with the model file to use it for dynamics, for the reports' notes."""

    actuators: tuple[ModelActuator, ...] = ()
    """The model's own actuators: read, and removed from the model that is analysed and
    simulated (the spec's law drives the joints)."""
    locked: tuple[LockedJoint, ...] = ()
    missing_meshes: tuple[str, ...] = ()
    """Mesh files the model names that are not on disk: their geoms were dropped (every body
    that has one gives its inertia explicitly, so its dynamics do not depend on them)."""
    servos_from_model: tuple[str, ...] = ()
    """Joints whose position servo (Kp, Kd) is the model's position actuator's."""


def _parse(path: Path) -> mujoco.MjSpec:
    import mujoco

    try:
        if path.suffix.lower() == ".urdf":
            return mujoco.MjSpec.from_string(_urdf_without_meshes(path))
        return mujoco.MjSpec.from_file(str(path))
    except RobotModelError:
        raise
    except ValueError as exc:
        raise RobotModelError(f"MuJoCo cannot read it: {str(exc).strip()}") from None


def _compile(spec: mujoco.MjSpec) -> mujoco.MjModel:
    try:
        return spec.compile()
    except ValueError as exc:
        raise RobotModelError(f"MuJoCo cannot load it: {str(exc).strip()}") from None


def _drop_missing_meshes(spec: mujoco.MjSpec, path: Path) -> tuple[str, ...]:
    """Remove the geoms of every mesh whose file is not on disk, where their bodies' inertia is
    explicit; refuse where a body's inertia would come from such a mesh."""
    import mujoco

    directory = path.parent / (spec.meshdir or "")
    missing = {m.name or Path(m.file).stem: m.file for m in spec.meshes
               if m.file and not (directory / m.file).is_file()
               and not (path.parent / m.file).is_file()}
    if not missing:
        return ()
    from_geoms = spec.compiler.inertiafromgeom == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_TRUE
    for geom in list(spec.geoms):
        if geom.type != mujoco.mjtGeom.mjGEOM_MESH or geom.meshname not in missing:
            continue
        body = geom.parent
        if from_geoms or not body.explicitinertial:
            raise RobotModelError(
                f"body '{body.name}' takes its inertia from mesh file "
                f"'{missing[geom.meshname]}', which is not in {directory}: expected the "
                "mesh files beside the model, or an <inertial> on that body")
        spec.delete(geom)
    for mesh in list(spec.meshes):
        if mesh.file in missing.values() and (mesh.name or Path(mesh.file).stem) in missing:
            spec.delete(mesh)
    return tuple(sorted(set(missing.values())))


def _actuators(model: mujoco.MjModel) -> tuple[ModelActuator, ...]:
    import mujoco

    names = {int(mujoco.mjtTrn.mjTRN_JOINT): mujoco.mjtObj.mjOBJ_JOINT,
             int(mujoco.mjtTrn.mjTRN_TENDON): mujoco.mjtObj.mjOBJ_TENDON,
             int(mujoco.mjtTrn.mjTRN_SITE): mujoco.mjtObj.mjOBJ_SITE,
             int(mujoco.mjtTrn.mjTRN_BODY): mujoco.mjtObj.mjOBJ_BODY}
    out = []
    for a in range(model.nu):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"actuator {a}"
        kind_of_target = names.get(int(model.actuator_trntype[a]))
        target = (mujoco.mj_id2name(model, kind_of_target, int(model.actuator_trnid[a, 0]))
                  if kind_of_target is not None else None) or "?"
        gain, bias = model.actuator_gainprm[a], model.actuator_biasprm[a]
        fixed = int(model.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
        plain = int(model.actuator_dyntype[a]) == int(mujoco.mjtDyn.mjDYN_NONE)
        affine = int(model.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_AFFINE)
        unbiased = int(model.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_NONE)
        g = float(gain[0])
        gear = float(model.actuator_gear[a, 0])
        on_joint = int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)
        if fixed and plain and affine and g > 0 and bias[0] == 0 \
                and math.isclose(-bias[1], g, rel_tol=1e-9) and on_joint:
            slide = int(model.jnt_type[model.actuator_trnid[a, 0]]) == int(
                mujoco.mjtJoint.mjJNT_SLIDE)
            out.append(ModelActuator(name, target, "position servo", g * gear**2,
                                     -float(bias[2]) * gear**2, slide))
        elif fixed and plain and affine and g > 0 and bias[0] == 0 and bias[1] == 0 \
                and math.isclose(-bias[2], g, rel_tol=1e-9):
            out.append(ModelActuator(name, target, "velocity servo"))
        elif fixed and unbiased:
            out.append(ModelActuator(name, target, "motor"))
        else:
            out.append(ModelActuator(name, target, "other"))
    return tuple(out)


def _chain_bodies(model: mujoco.MjModel, end_effector: str) -> set[int]:
    """The bodies from the end-effector's up to the world: those whose joints move it."""
    import mujoco

    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, end_effector)
    body = (int(model.site_bodyid[site]) if site >= 0
            else mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, end_effector))
    if body < 0:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, i) for i in range(model.nsite)]
        names += [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i)
                  for i in range(1, model.nbody)]
        raise RobotModelError(f"no site, body or link named '{end_effector}' (the model's: "
                              f"{', '.join(n for n in names if n)})")
    out = set()
    while body > 0:
        out.add(body)
        body = int(model.body_parentid[body])
    return out


def _fold_locked(spec: mujoco.MjSpec, model: mujoco.MjModel, names: tuple[str, ...],
                 values: dict[str, float]) -> None:
    """Hold each joint of ``values`` at its value by moving its body's frame there (as MuJoCo's
    kinematics would, a hinge about its anchor, a slide along its axis, in the body's joint
    order) and deleting the joint, with the equalities and tendons that name it."""
    import mujoco

    def turned(q: FloatArray, by: FloatArray) -> FloatArray:
        out = np.zeros(4)
        mujoco.mju_mulQuat(out, q, by)
        return out

    def matrix(q: FloatArray) -> FloatArray:
        out = np.zeros(9)
        mujoco.mju_quat2Mat(out, q / np.linalg.norm(q))
        return out.reshape(3, 3)

    hinge = int(mujoco.mjtJoint.mjJNT_HINGE)
    locked_ids = {names.index(n) for n in values}
    for body in sorted({int(model.jnt_bodyid[j]) for j in locked_ids}):
        joints = [j for j in range(model.njnt) if int(model.jnt_bodyid[j]) == body]
        free = [names[j] for j in joints if j not in locked_ids]
        if free:
            raise RobotModelError(
                f"joint {', '.join(names[j] for j in joints if j in locked_ids)} is locked but "
                f"shares its body with {', '.join(free)}: expected all of a body's joints "
                "locked, or none")
        body_spec = spec.body(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body))
        if body_spec.frame is not None:
            raise RobotModelError(f"body '{body_spec.name}' sits in a <frame>: a joint of it "
                                  "cannot be locked here; expected it outside any frame")
        pos = np.array(model.body_pos[body], dtype=float)
        quat = np.array(model.body_quat[body], dtype=float)
        for j in joints:
            turn = values[names[j]] - float(model.qpos0[model.jnt_qposadr[j]])
            axis, anchor = np.array(model.jnt_axis[j]), np.array(model.jnt_pos[j])
            rotation = matrix(quat)
            if int(model.jnt_type[j]) == hinge:
                local = np.concatenate([[math.cos(turn / 2)], math.sin(turn / 2) * axis])
                pos = pos + rotation @ (anchor - matrix(local) @ anchor)
                quat = turned(quat, local)
            else:
                pos = pos + rotation @ axis * turn
        body_spec.pos = pos
        body_spec.quat = quat
        body_spec.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    gone = set(values)
    tendons = {t.name for t in spec.tendons
               if any(w.type == mujoco.mjtWrap.mjWRAP_JOINT and w.target.name in gone
                      for w in t.path)}
    for equality in list(spec.equalities):
        if {equality.name1, equality.name2} & (gone | tendons):
            spec.delete(equality)
    for tendon in list(spec.tendons):
        if tendon.name in tendons:
            spec.delete(tendon)
    for joint in list(spec.joints):
        if joint.name in gone:
            spec.delete(joint)


@dataclass
class LoadedModel:
    """The model as analysed (off-chain joints locked, actuators removed, missing meshes
    dropped), the effort limits its file gives, and what was done to it."""

    model: mujoco.MjModel
    efforts: dict[str, float]
    reading: ModelReading
    prismatic: dict[str, bool]
    """Every joint of the file, by name: a slide joint (True) or a hinge."""
    all_joints: tuple[str, ...]
    """Every joint of the file, in its order (the chain's and the locked ones)."""


def load_model(path: Path, end_effector: str | None = None,
               locked: dict[str, tuple[float, str | None]] | None = None,
               configurations: tuple[tuple[float, ...], ...] = ()) -> LoadedModel:
    """Read a URDF (meshes dropped) or MJCF file for its dynamics.

    Its own actuators are read and removed, meshes whose files are missing dropped where the
    bodies' inertia is explicit, and the joints not on the path from the base to
    ``end_effector`` locked: at the spec's value (``locked``), else at their value in
    ``configurations`` where those list every joint of the file (the same in all), else at the
    model's qpos0. The effort limits are a URDF's <limit effort>, an MJCF joint's
    actuatorfrcrange or its actuator's forcerange times the gear."""
    import mujoco

    spec = _parse(path)
    missing = _drop_missing_meshes(spec, path) if path.suffix.lower() != ".urdf" else ()
    full = _compile(spec)
    allowed = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    bad = [{0: "a free joint", 1: "a ball joint"}.get(int(t), f"joint type {int(t)}")
           for t in full.jnt_type if int(t) not in allowed]
    if bad:
        raise RobotModelError(f"expected a fixed-base arm of hinge and slide joints; the model "
                              f"has {', '.join(sorted(set(bad)))}")
    if full.nv == 0:
        raise RobotModelError("the model has no joints")
    names = tuple(mujoco.mj_id2name(full, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"
                  for j in range(full.njnt))
    prismatic = {n: int(full.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_SLIDE)
                 for j, n in enumerate(names)}
    efforts = _urdf_efforts(path) if path.suffix.lower() == ".urdf" else _mjcf_efforts(full)
    actuators = _actuators(full)
    given = dict(locked or {})
    unknown = sorted(set(given) - set(names))
    if unknown:
        raise RobotModelError(f"no joint named {', '.join(unknown)} in the model (its joints: "
                              f"{', '.join(names)})")
    for name, (_, dimension) in given.items():
        expected = "length" if prismatic[name] else "angle"
        if dimension is not None and dimension != expected:
            raise RobotModelError(
                f"joint {name} is a {'slide' if prismatic[name] else 'hinge'} joint: expected "
                f"its locked position as {'a length' if prismatic[name] else 'an angle'}, got "
                f"{'a length' if dimension == 'length' else 'an angle'}")
    chain = (_chain_bodies(full, end_effector) if end_effector is not None
             else set(range(1, full.nbody)))
    off = [j for j in range(full.njnt) if int(full.jnt_bodyid[j]) not in chain]
    full_length = bool(configurations) and all(len(q) == full.njnt for q in configurations)
    values: dict[str, float] = {}
    locks = []
    for j, name in enumerate(names):
        if name in given:
            values[name], source = given[name][0], "spec"
            if full_length and any(not math.isclose(q[j], values[name], abs_tol=1e-12)
                                   for q in configurations):
                raise RobotModelError(
                    f"joint {name} is locked at {values[name]:.6g} by the spec, but a "
                    "configuration gives it another value: expected the same value, or "
                    "configurations of the chain's joints only")
        elif j in off and full_length:
            seen = {q[j] for q in configurations}
            if len(seen) > 1:
                raise RobotModelError(
                    f"joint {name} is off the chain to '{end_effector}' and so held still, but "
                    f"the configurations give it {len(seen)} different values: expected one "
                    f"(or robot.joints.{name}.locked)")
            values[name], source = float(next(iter(seen))), "configurations"
        elif j in off:
            values[name], source = float(full.qpos0[full.jnt_qposadr[j]]), "model qpos0"
        else:
            continue
        locks.append(LockedJoint(name, values[name], prismatic[name], source, j not in off))
    # Keyframes go too: their ctrl no longer fits without the actuators, nor their qpos
    # without the locked joints.
    for element in (*spec.actuators, *spec.sensors, *spec.keys):
        spec.delete(element)
    if values:
        _fold_locked(spec, full, names, values)
    model = _compile(spec)
    # The press's contact is the spec's environment, applied as a force: the model's own
    # geometry is for drawing, and its collisions would be a second, unmodelled contact.
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    return LoadedModel(model, efforts, ModelReading(actuators, tuple(locks), missing),
                       prismatic, names)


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

        loaded = load_model(Path(setup.model), setup.end_effector,
                            {n: (v, d) for n, v, d in setup.locked}, setup.configurations)
        self.model = model = loaded.model
        self.data = mujoco.MjData(self.model)
        self.joint_names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
                                 or f"joint{j}" for j in range(model.njnt))
        self.file_joints = loaded.all_joints
        """Every joint of the file, the locked ones too, in its order."""
        locked = {lock.name for lock in loaded.reading.locked}
        torques, forces = dict(setup.torque_limits), dict(setup.force_limits)
        given_friction = dict(setup.friction)
        servos = {name: (kp, kd) for name, kp, kd in setup.servos}
        named = set(torques) | set(forces) | set(given_friction) | set(servos)
        unknown = sorted(named - set(loaded.all_joints))
        if unknown:
            raise RobotModelError(f"no joint named {', '.join(unknown)} in the model (its "
                                  f"joints: {', '.join(loaded.all_joints)})")
        still = sorted(named & locked)
        if still:
            raise RobotModelError(
                f"joint {', '.join(still)} is locked (off the chain from the base to "
                f"'{setup.end_effector}', or named locked), so it takes no limit, friction or "
                "servo: expected none for it")
        for name in sorted(torques):
            if loaded.prismatic[name]:
                raise RobotModelError(f"joint {name} is a slide joint: its limit is a force; "
                                      f"expected robot.joints.{name}.force_limit, not "
                                      "torque_limit")
        for name in sorted(forces):
            if not loaded.prismatic[name]:
                raise RobotModelError(f"joint {name} is a hinge joint: its limit is a torque; "
                                      f"expected robot.joints.{name}.torque_limit, not "
                                      "force_limit")
        limits = {**loaded.efforts, **torques, **forces}
        missing = [n for n in self.joint_names if n not in limits]
        if missing:
            fields = sorted({"force_limit" if loaded.prismatic[n] else "torque_limit"
                             for n in missing})
            raise RobotModelError(f"no effort limit for joint {', '.join(missing)}: the model "
                                  "gives none; set robot.joints.<name>."
                                  + " or ".join(fields))
        self.torque_limits = np.array([limits[n] for n in self.joint_names])
        self.torque_limits_from_model = tuple(n for n in self.joint_names
                                              if n not in torques and n not in forces)
        self.friction = np.array([given_friction.get(n, float(model.dof_damping[j]))
                                  for j, n in enumerate(self.joint_names)])
        model_servos = {a.target: (a.stiffness, a.damping) for a in loaded.reading.actuators
                        if a.stiffness is not None and a.damping is not None}
        from_model = tuple(n for n in self.joint_names if n not in servos and n in model_servos)
        for name in from_model:
            servos[name] = model_servos[name]
        self.reading = replace(loaded.reading, servos_from_model=from_model)
        self.servo_stiffness = self.servo_damping = None
        if servos and all(n in servos for n in self.joint_names):
            self.servo_stiffness = np.array([servos[n][0] for n in self.joint_names])
            self.servo_damping = np.array([servos[n][1] for n in self.joint_names])
        self.site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, setup.end_effector)
        self.body = -1
        if self.site < 0:
            self.body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, setup.end_effector)
        self.rotation = np.array(setup.task_rotation, dtype=float).reshape(3, 3)
        self.setup = replace(setup, configurations=tuple(
            self.chain_configuration(q) for q in setup.configurations))

    def chain_configuration(self, configuration: tuple[float, ...] | FloatArray
                            ) -> tuple[float, ...]:
        """The chain's joints of a configuration that lists every joint of the file (the
        locked ones' values are the locks'); one of the chain's length as it is."""
        values = tuple(float(v) for v in configuration)
        if len(values) == len(self.file_joints) != self.dof:
            return tuple(v for v, n in zip(values, self.file_joints, strict=True)
                         if n in self.joint_names)
        return values

    def file_configuration(self, chain: tuple[float, ...] | FloatArray) -> tuple[float, ...]:
        """Every joint of the file: the chain's from ``chain``, the locked ones at their
        locks (the inverse of :meth:`chain_configuration`)."""
        locks = {lock.name: lock.value for lock in self.reading.locked}
        values = iter(float(v) for v in chain)
        return tuple(locks[n] if n in locks else next(values) for n in self.file_joints)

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

    def kinematics(self, configuration: tuple[float, ...] | FloatArray) -> None:
        """Positions, orientations and what the Jacobians need at ``configuration``, no
        dynamics (MuJoCo's mj_kinematics and mj_comPos)."""
        import mujoco

        self.data.qpos[:] = configuration
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)

    def jacobian(self) -> FloatArray:
        """The end-effector's 6 x n Jacobian at the last :meth:`forward` (or
        :meth:`kinematics`), in the task frame."""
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
IK_ITERATIONS = 200
"""The most steps one solve takes (a bound by count)."""
IK_DAMPING = (1e-9, 1e6)
"""The Levenberg-Marquardt damping's range (of the scale of J^T J)."""


def solve_pose(arm: Arm, position: tuple[float, float, float], rotation: FloatArray | None,
               seed: tuple[float, ...] | FloatArray) -> tuple[FloatArray, float, float]:
    """Joints that put the end-effector at ``position`` (m) with ``rotation`` (3 x 3; None:
    any), both in the base frame, within the joints' ranges, from ``seed``: damped least
    squares (Levenberg-Marquardt) on the position error and the rotation vector of the
    orientation error, its Jacobian MuJoCo's, each step projected into the ranges and kept
    only where it lowers the error (else the damping grows tenfold; after a kept step it falls
    tenfold). At most IK_ITERATIONS steps. Returns the joints and the remaining position (m)
    and angle (rad) errors.

    Near a solution the steps are Gauss-Newton's (quadratic convergence): on the published
    Panda's 27-point region each solve from its neighbour took 5 evaluations (median, 8 at
    most), where SciPy's bounded trust-region solver took about 125."""
    from scipy.spatial.transform import Rotation

    target = np.asarray(position, dtype=float)
    ranges = arm.joint_ranges()
    low = np.array([r[0] if r is not None else -np.inf for r in ranges])
    high = np.array([r[1] if r is not None else np.inf for r in ranges])
    rows = 6 if rotation is not None else 3

    def error(q: FloatArray) -> FloatArray:
        arm.kinematics(q)
        if rotation is None:
            return np.asarray(arm.end_position() - target, dtype=float)
        turned = Rotation.from_matrix(arm.end_rotation() @ rotation.T).as_rotvec()
        return np.concatenate([arm.end_position() - target, turned])

    def size(e: FloatArray) -> float:
        return float(e @ e)

    q = np.clip(np.asarray(seed, dtype=float), low, high)
    e = error(q)
    damping = 1e-3
    for _ in range(IK_ITERATIONS):
        if np.linalg.norm(e[:3]) <= IK_TOLERANCE * 1e-3 and (
                rotation is None or np.linalg.norm(e[3:]) <= IK_TOLERANCE * 1e-3):
            break
        task = arm.jacobian()  # at q: the last kinematics computed were q's
        jac = np.vstack([arm.rotation @ task[:3], arm.rotation @ task[3:]])[:rows]
        normal = jac.T @ jac
        scale = float(np.trace(normal)) / normal.shape[0] or 1.0
        step = np.linalg.solve(normal + damping * scale * np.eye(normal.shape[0]), -jac.T @ e)
        trial = np.clip(q + step, low, high)
        e_trial = error(trial)
        if size(e_trial) < size(e):
            q, e = trial, e_trial
            damping = max(damping / 10.0, IK_DAMPING[0])
        else:
            error(q)  # the kinematics back at q, for the next step's Jacobian
            if damping >= IK_DAMPING[1]:
                break
            damping = min(damping * 10.0, IK_DAMPING[1])
    turned = float(np.linalg.norm(e[3:])) if rotation is not None else 0.0
    return q, float(np.linalg.norm(e[:3])), turned


IK_STARTS = 32
"""Starts drawn within the joints' ranges (a fixed seed: the same on every machine) that a
region point tries after the neighbour's solution and the nominal pose fail."""
IK_SEED = 20261222


@dataclass(frozen=True)
class PoseSolution:
    """One region point's inverse kinematics: the joints, or the best miss."""

    configuration: tuple[float, ...] | None
    """The chain's joints within their ranges (None: no start reached the point)."""
    position_error: float
    """m, of the solution or of the best miss."""
    angle_error: float
    """rad, likewise."""
    start: str
    """Which start it came from: 'neighbour', 'nominal' or 'start k' (of IK_STARTS)."""
    nearest_limit: tuple[str, float] | None = None
    """A miss's joint nearest its range's end, and how far (rad or m)."""


def starts(arm: Arm) -> FloatArray:
    """IK_STARTS joint vectors drawn uniformly within the joints' ranges (an unbounded joint
    within -pi .. pi), from a fixed seed."""
    ranges = arm.joint_ranges()
    low = np.array([r[0] if r is not None else -math.pi for r in ranges])
    high = np.array([r[1] if r is not None else math.pi for r in ranges])
    drawn = np.random.default_rng(IK_SEED).random((IK_STARTS, arm.dof))
    out: FloatArray = low + (high - low) * drawn
    return out


def solve_region_point(arm: Arm, position: tuple[float, float, float],
                       rotation: FloatArray | None, neighbour: FloatArray | None,
                       nominal: FloatArray, drawn: FloatArray) -> PoseSolution:
    """The joints for one region point: :func:`solve_pose` from the neighbour's solution and
    from the nominal pose, the solution nearest the nominal kept (joint-space distance); where
    both miss, from each of ``drawn`` in order until one reaches it. Bounded by count: at most
    2 + len(drawn) solves of IK_ITERATIONS steps each."""
    tried: list[tuple[str, FloatArray, float, float]] = []
    for label, seed in (("neighbour", neighbour), ("nominal", nominal)):
        if seed is not None:
            tried.append((label, *solve_pose(arm, position, rotation, seed)))
    found = [(label, q, dp, dr) for label, q, dp, dr in tried
             if dp <= IK_TOLERANCE and dr <= IK_TOLERANCE]
    if not found:
        for k, seed in enumerate(drawn):
            label, (q, dp, dr) = f"start {k}", solve_pose(arm, position, rotation, seed)
            tried.append((label, q, dp, dr))
            if dp <= IK_TOLERANCE and dr <= IK_TOLERANCE:
                found = [(label, q, dp, dr)]
                break
    if found:
        label, q, dp, dr = min(found, key=lambda f: float(np.linalg.norm(f[1] - nominal)))
        return PoseSolution(tuple(float(v) for v in q), dp, dr, label)
    label, q, dp, dr = min(tried, key=lambda f: f[2] + f[3])
    nearest = None
    ends = [(arm.joint_names[j], min(q[j] - r[0], r[1] - q[j]))
            for j, r in enumerate(arm.joint_ranges()) if r is not None]
    if ends:
        nearest = min(ends, key=lambda e: e[1])
    return PoseSolution(None, dp, dr, label, nearest)


def describe_engine() -> dict[str, Any]:
    """Which engine computed the dynamics, for the report's inputs."""
    import mujoco

    return {"engine": "MuJoCo", "version": mujoco.__version__}
