"""Export of an impedance design to real controllers' parameters (pure; SI in, text out).

Targets:

* ``ros2-admittance``: ros2_controllers ``admittance_controller``; its ``admittance`` block takes
  6-element arrays (x, y, z, rx, ry, rz) ``selected_axes``, ``mass``, ``damping_ratio`` and
  ``stiffness``, and computes the damping as D = 2 * damping_ratio * sqrt(mass * stiffness).
  So B is carried by damping_ratio = B / (2 sqrt(M K)); J = 0 needs a minimum mass (the
  controller integrates M a = F - D v - K x, and bounds mass to [1e-4, 1e6]); K = 0 gives the
  controller no damping at all, which is refused.
* ``iiwa``: KUKA Sunrise ``CartesianImpedanceControlMode``: stiffness per Cartesian DOF in
  0..5000 N/m and 0..300 N*m/rad and a damping ratio (Lehr) in 0.1..1.0, relative to the
  robot's own effective mass; written as the Java calls of a Sunrise application.
* ``franka``: franka_ros ``cartesian_impedance_example_controller``: one translational
  (0..400 N/m) and one rotational (0..30 N*m/rad) stiffness, damping fixed at 2 sqrt(K)
  (critical for a unit mass); written as its dynamic_reconfigure parameters.

Each export reports, per axis, how far the exported K and B depart from the spec.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, MutableMapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, ClassVar

from impedtool.core.jsonfields import figure_data, flattened, omitted_when_none
from impedtool.core.records import AXES, AXIS_GROUPS, Axis, ContactLoop, Impedance

KUKA_DOF = {Axis.X: "X", Axis.Y: "Y", Axis.Z: "Z", Axis.RZ: "A", Axis.RY: "B", Axis.RX: "C"}
"""Sunrise's A, B, C are rotations about Z, Y and X."""
TARGETS = ("ros2-admittance", "iiwa", "franka", "crisp")


@dataclass(frozen=True)
class AxisDesign:
    """One axis's design as a target sees it: the impedance (unset terms 0) and the mass a
    damping ratio is relative to."""

    impedance: Impedance = flattened()
    effective_mass: float | None = None
    """For iiwa: the mass the damping ratio is relative to (the robot's, at this pose)."""

    @classmethod
    def of(cls, stiffness: float, damping: float, inertia: float = 0.0,
           effective_mass: float | None = None) -> AxisDesign:
        return cls(Impedance(stiffness, damping, inertia), effective_mass)

    @property
    def stiffness(self) -> float:
        return self.impedance.k

    @property
    def damping(self) -> float:
        return self.impedance.b

    @property
    def inertia(self) -> float:
        return self.impedance.j


@dataclass(frozen=True)
class Departure:
    axis: Axis
    stiffness_spec: float
    stiffness_exported: float
    damping_spec: float
    damping_exported: float
    inertia_spec: float
    inertia_exported: float | None
    """None where the target has no inertia parameter (its own dynamics apply)."""
    json_properties: ClassVar[tuple[str, ...]] = ("worst_relative",)

    @property
    def worst_relative(self) -> float:
        def rel(a: float, b: float) -> float:
            if a == b:
                return 0.0
            return abs(b - a) / abs(a) if a else math.inf
        return max(rel(self.stiffness_spec, self.stiffness_exported),
                   rel(self.damping_spec, self.damping_exported))


@dataclass(frozen=True)
class Export:
    """What a target will run: its parameter file's text, the parameters, and how far the
    behaviour departs from the spec."""

    target: str
    parameters: dict[str, object]
    departures: tuple[Departure, ...] = ()
    text: str = figure_data("")
    warnings: tuple[str, ...] = figure_data(())


class ExportRefusedError(ValueError):
    """The target cannot represent the design at all."""


def ros_float(value: float) -> str:
    """A float the ROS 2 parameter loader reads as a double: always with a decimal point."""
    text = f"{value:.12g}"
    mantissa, _, exponent = text.partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return f"{mantissa}e{exponent}" if exponent else mantissa


def _list(values: list[float]) -> str:
    return "[" + ", ".join(ros_float(v) for v in values) + "]"


# ros2_controllers admittance_controller, as of commit 94e74de35f9d04f313aca8f29df66c3a76004aa7
# (2026-08-18): admittance_rule_impl.hpp, calculate_admittance_rule, integrates per axis
#   a = (F - D v - K x) / M - joint_damping * v;  v += a * dt;  x += v * dt
# (semi-implicit Euler in joint space; identity kinematics taken here), with
# D = 2 damping_ratio sqrt(M K); admittance_controller_parameters.yaml bounds mass to
# [1e-4, 1e6] and defaults joint_damping to 5.
ROS2_MASS_BOUNDS = (1e-4, 1e6)
ROS2_STIFFNESS_BOUNDS = (0.0, 1e8)
# ros2_controllers, commit 94e74de35f9d04f313aca8f29df66c3a76004aa7,
# admittance_controller/src/admittance_controller_parameters.yaml: the parameters without a
# default value, which the controller refuses to configure without (besides the admittance
# block this export writes).
ROS2_REQUIRED = (
    "joints", "command_interfaces", "state_interfaces", "kinematics.plugin_name",
    "kinematics.plugin_package", "kinematics.base", "kinematics.tip", "ft_sensor.name",
    "ft_sensor.frame.id", "control.frame.id", "fixed_world_frame.frame.id",
    "gravity_compensation.frame.id", "gravity_compensation.CoG.pos")


def merge_into_base(base: Any, params: dict[str, Any], controller: str | None,
                    designed: Sequence[bool] | None = None
                    ) -> tuple[Any, str, tuple[str, ...], tuple[str, ...]]:
    """The user's parameter file ``base`` (parsed YAML: a dict, or a round-trip mapping whose
    comments and style are kept) with the admittance values of ``params`` written into it, in
    place; everything else kept. On the axes the spec does not design (``designed`` False) the
    base's own values stay. Returns the document, the controller's key (the one given, as
    written or as its last name: ``/**/admittance_controller`` is ``admittance_controller``;
    else the base's only node with ``ros__parameters`` besides the controller manager), the
    required parameters (:data:`ROS2_REQUIRED`) the merged file still lacks, and every value
    the merge changed (``admittance.mass[0]: 3.0 -> 1.0``).

    Raises ExportRefusedError when the base is not a parameter file or names no single
    controller."""
    if not isinstance(base, MutableMapping):
        raise ExportRefusedError("the base file is not a ROS 2 parameter file (a mapping of "
                                 "node names to ros__parameters)")
    nodes = [k for k, v in base.items() if isinstance(v, Mapping) and "ros__parameters" in v
             and str(k).rsplit("/", 1)[-1] != "controller_manager"]
    if controller is None:
        if len(nodes) != 1:
            raise ExportRefusedError(
                "the base file has " + (f"{len(nodes)} nodes with ros__parameters "
                                        f"({', '.join(map(str, nodes))})" if nodes else
                                        "no node with ros__parameters")
                + "; name the controller with --controller-name")
        key = nodes[0]
    else:
        matching = [k for k in nodes if str(k) == controller
                    or str(k).rsplit("/", 1)[-1] == controller.rsplit("/", 1)[-1]]
        key = matching[0] if matching else controller
    if key not in base or not isinstance(base[key], Mapping):
        base[key] = {"ros__parameters": {}}
    node = base[key]
    if not isinstance(node.get("ros__parameters"), Mapping):
        node["ros__parameters"] = {}
    ros = node["ros__parameters"]
    if not isinstance(ros.get("admittance"), Mapping):
        ros["admittance"] = {}
    admittance = ros["admittance"]
    mask = list(designed) if designed is not None else [True] * len(AXES)
    changes = []
    for name, given in params.items():
        # The values as the export writes them (ros_float's 12 digits), not their binary tails.
        value = ([float(ros_float(v)) if isinstance(v, float) else v for v in given]
                 if isinstance(given, list) else
                 float(ros_float(given)) if isinstance(given, float) else given)
        old = admittance.get(name)
        if isinstance(value, list) and isinstance(old, list) and len(old) == len(value):
            for i, new in enumerate(value):
                if mask[i] and old[i] != new:
                    changes.append(f"admittance.{name}[{i}] ({AXES[i]}): {old[i]!r} -> {new!r}")
                    old[i] = new
        elif old != value:
            changes.append(f"admittance.{name}: {'unset' if old is None else repr(old)} -> "
                           f"{value!r}")
            admittance[name] = value
    missing = []
    for dotted in ROS2_REQUIRED:
        here: object = ros
        for part in dotted.split("."):
            here = here.get(part) if isinstance(here, Mapping) else None
        if here is None:
            missing.append(dotted)
    return base, str(key), tuple(missing), tuple(changes)
RATE_MARGIN = 2.0
"""The exported update must stay stable at 1/RATE_MARGIN of the rate: an overrun that doubles
one step's dt, or a controller configured at half the rate, must not make it diverge."""


@dataclass(frozen=True)
class UpdateCheck:
    """The controller's integration step on one axis at the export's rate."""

    axis: Axis
    rate: float
    """Update rate (Hz)."""
    mass: float
    spectral_radius: float
    """Of the step matrix at the rate (< 1: stable)."""
    spectral_radius_at_margin: float
    """At 1/RATE_MARGIN of the rate."""
    stable: bool
    matching_bandwidth: float | None
    """Frequency (Hz) up to which |Z| of the exported mass stays within 10 % of the spec's."""


def admittance_step(stiffness: float, damping: float, mass: float, dt: float,
                    joint_damping: float = 0.0) -> list[list[float]]:
    """The step matrix of (x, v) of admittance_controller's update with F = 0."""
    c = damping / mass + joint_damping
    return [[1.0 - dt * dt * stiffness / mass, dt * (1.0 - dt * c)],
            [-dt * stiffness / mass, 1.0 - dt * c]]


def spectral_radius(matrix: list[list[float]]) -> float:
    (a, b), (c, d) = matrix
    tr, det = a + d, a * d - b * c
    disc = tr * tr - 4.0 * det
    if disc >= 0:
        r = math.sqrt(disc)
        return max(abs((tr + r) / 2.0), abs((tr - r) / 2.0))
    return math.sqrt(det)


def min_stable_mass(stiffness: float, damping: float, dt: float) -> float:
    """The smallest mass with which the update, at step dt, is stable (joint_damping 0).

    With a = dt^2 K/M and b = dt B/M the step's characteristic polynomial is
    z^2 - (2 - a - b) z + (1 - b); Jury's conditions give 0 < b < 2 and a + 2 b < 4, so
    M > dt (dt K + 2 B) / 4 (which implies b < 2).
    """
    return dt * (dt * stiffness + 2.0 * damping) / 4.0


def ros2_admittance(designs: dict[Axis, AxisDesign], source: str, rate: float,
                    controller: str = "admittance_controller", min_mass: float = 0.1,
                    min_rotational_mass: float = 0.01, rate_source: str | None = None
                    ) -> tuple[Export, tuple[UpdateCheck, ...]]:
    """Parameters of ros2_controllers' admittance_controller at update ``rate`` (Hz), and the
    check of its integration step on every axis.

    The mass is the design's J where it has one; else the smallest of the floor
    (``min_mass``) and the mass that keeps the update stable at 1/RATE_MARGIN of the rate.
    ``joint_damping`` is written as 0, so that the controller's damping is exactly the spec's B.
    Raises ExportRefusedError for K = 0 with B > 0 (D = 2 damping_ratio sqrt(M K) is then 0).
    """
    dt = 1.0 / rate
    selected, mass, ratio, stiffness = [], [], [], []
    departures, warnings, checks = [], [], []
    for axis in AXES:
        d = designs.get(axis)
        if d is None:
            selected.append(False)
            mass.append(1.0)
            ratio.append(1.0)
            stiffness.append(0.0)
            continue
        if d.stiffness <= 0 and d.damping > 0:
            raise ExportRefusedError(
                f"axis {axis}: K = 0 gives admittance_controller no damping at all "
                "(D = 2 damping_ratio sqrt(M K)); give the design a stiffness, or use another "
                "controller")
        if d.stiffness > ROS2_STIFFNESS_BOUNDS[1]:
            raise ExportRefusedError(
                f"axis {axis}: K = {d.stiffness:g} is beyond the controller's stiffness bound "
                f"{ROS2_STIFFNESS_BOUNDS[1]:g}")
        m = d.inertia
        floor = min_rotational_mass if axis.rotational else min_mass
        # 1 % above the boundary, so that the update is strictly stable at the margin too.
        needed = min_stable_mass(d.stiffness, d.damping, RATE_MARGIN * dt) * 1.01
        if needed > ROS2_MASS_BOUNDS[1]:
            raise ExportRefusedError(
                f"axis {axis}: at {rate:g} Hz the update needs a mass above {needed:.4g}, beyond "
                f"the controller's bound {ROS2_MASS_BOUNDS[1]:g}; raise the rate")
        if m < max(floor, needed):
            chosen = max(floor, needed, ROS2_MASS_BOUNDS[0])
            reason = (f"the mass that keeps the update stable at {rate / RATE_MARGIN:g} Hz"
                      if needed > floor else "the minimum mass")
            corner = _inertia_corner(d.stiffness, d.damping, chosen - m)
            warnings.append(
                f"axis {axis}: J = {m:g} is below {reason}; exported mass {chosen:.4g} "
                f"adds inertia (|Z| within 10 % of the spec below {corner:.3g} Hz)")
            m = chosen
        zeta = d.damping / (2.0 * math.sqrt(m * d.stiffness)) if d.stiffness > 0 else 0.0
        selected.append(True)
        mass.append(m)
        ratio.append(zeta)
        stiffness.append(d.stiffness)
        # What the controller will do with the written numbers (round-tripped through the text).
        m_w, z_w, k_w = float(ros_float(m)), float(ros_float(zeta)), float(ros_float(d.stiffness))
        d_w = 2.0 * z_w * math.sqrt(m_w * k_w)
        departures.append(Departure(axis, d.stiffness, k_w, d.damping, d_w, d.inertia, m_w))
        rho = spectral_radius(admittance_step(k_w, d_w, m_w, dt))
        rho_margin = spectral_radius(admittance_step(k_w, d_w, m_w, RATE_MARGIN * dt))
        added = m_w - d.inertia
        checks.append(UpdateCheck(axis, rate, m_w, rho, rho_margin, rho_margin < 1.0,
                                  _inertia_corner(d.stiffness, d.damping, added)
                                  if added > 0 else None))
    flags = "[" + ", ".join("true" if s else "false" for s in selected) + "]"
    text = (f"# ros2_controllers admittance_controller parameters, generated by impedtool from "
            f"{source}\n"
            f"# For an update rate of {rate:g} Hz"
            + (f" ({rate_source})" if rate_source else "")
            + f": in free space the integration step is stable there and at "
            f"{rate / RATE_MARGIN:g} Hz\n# (in contact: the verdict lines above, if any).\n"
            "# An overlay: load it after your controller's own parameters (joints, interfaces, "
            "kinematics,\n# frames), e.g. `spawner admittance_controller --param-file yours.yaml "
            "--param-file this.yaml`.\n"
            "# Axes x, y, z, rx, ry, rz; damping D = 2 * damping_ratio * sqrt(mass * stiffness); "
            "joint_damping 0\n# so that D is the spec's B.\n"
            f"{controller}:\n  ros__parameters:\n    admittance:\n"
            f"      selected_axes: {flags}\n      mass: {_list(mass)}\n"
            f"      damping_ratio: {_list(ratio)}\n      stiffness: {_list(stiffness)}\n"
            "      joint_damping: 0.0\n")
    params = {"selected_axes": selected, "mass": mass, "damping_ratio": ratio,
              "stiffness": stiffness, "joint_damping": 0.0}
    return (Export("ros2-admittance", params, tuple(departures), text, tuple(warnings)),
            tuple(checks))


def _inertia_corner(k: float, b: float, m: float) -> float:
    """Highest frequency (Hz) below which |m w^2| <= 10 % of |K + j w B|."""
    # m w^2 = 0.1 sqrt(K^2 + B^2 w^2): solve for w^2 = y: m^2 y^2 - 0.01 B^2 y - 0.01 K^2 = 0.
    a, bb, c = m * m, -0.01 * b * b, -0.01 * k * k
    y = (-bb + math.sqrt(bb * bb - 4 * a * c)) / (2 * a)
    return math.sqrt(y) / (2 * math.pi)


IIWA_LIMITS = {"translational": (0.0, 5000.0), "rotational": (0.0, 300.0)}
IIWA_DAMPING = (0.1, 1.0)


def iiwa(designs: dict[Axis, AxisDesign], source: str) -> Export:
    """Java calls for KUKA Sunrise's CartesianImpedanceControlMode."""
    lines = [f"// KUKA Sunrise CartesianImpedanceControlMode, generated by impedtool from {source}",
             "// Damping is Lehr's damping ratio relative to the effective mass stated per axis.",
             "CartesianImpedanceControlMode mode = new CartesianImpedanceControlMode();"]
    departures, warnings = [], []
    params: dict[str, object] = {}
    for axis in AXES:
        d = designs.get(axis)
        dof = KUKA_DOF[axis]
        if d is None:
            warnings.append(f"axis {axis} ({dof}): not in the spec; Sunrise keeps its default "
                            "(2000 N/m or 200 N*m/rad, damping 0.7)")
            continue
        lo, hi = IIWA_LIMITS["rotational" if axis.rotational else "translational"]
        k = min(max(d.stiffness, lo), hi)
        if k != d.stiffness:
            warnings.append(f"axis {axis} ({dof}): stiffness {d.stiffness:g} outside Sunrise's "
                            f"{lo:g}..{hi:g}; clipped to {k:g}")
        mass = d.inertia if d.inertia > 0 else d.effective_mass
        if mass is None or mass <= 0:
            raise ExportRefusedError(f"axis {axis}: the damping ratio needs the robot's effective mass; "
                                "give the design an inertia or manipulator.axes."
                                f"{axis}.inertia")
        zeta_exact = d.damping / (2.0 * math.sqrt(mass * k)) if k > 0 else math.inf
        zeta = min(max(zeta_exact, IIWA_DAMPING[0]), IIWA_DAMPING[1])
        if zeta != zeta_exact:
            warnings.append(f"axis {axis} ({dof}): damping ratio {zeta_exact:.3g} outside "
                            f"Sunrise's 0.1..1.0; clipped to {zeta:g}")
        zeta = round(zeta, 4)
        k = round(k, 4)
        lines.append(f"mode.parametrize(CartDOF.{dof}).setStiffness({k!r}).setDamping({zeta!r});"
                     f"  // {axis}, effective mass {mass:g}")
        params[dof] = {"stiffness": k, "damping": zeta, "effective_mass": mass}
        departures.append(Departure(axis, d.stiffness, k, d.damping,
                                    2.0 * zeta * math.sqrt(mass * k), d.inertia, None))
    return Export("iiwa", params, tuple(departures), "\n".join(lines) + "\n", tuple(warnings))


# franka_ros (ROS 1), commit c11f000c2737acc22ed8dfeff40555b2644a4294 (2024-03-28),
# franka_example_controllers/cfg/compliance_param.cfg: translational_stiffness 0..400 N/m,
# rotational_stiffness 0..30 N*m/rad; dynamic_reconfigure clamps a value beyond its range, so a
# larger one would run as the bound. cartesian_impedance_example_controller.cpp sets the damping
# to 2 sqrt(K) on both groups ("damping ratio = 1", for a unit mass).
FRANKA_LIMITS = {"translational": 400.0, "rotational": 30.0}


def _shared_value(values: list[float], top: float) -> float:
    """One value for several axes: the log-midpoint of their range (it halves the worst ratio),
    clipped to the target's range."""
    positive = [v for v in values if v > 0]
    if not positive:
        return 0.0
    mid = math.sqrt(min(positive) * max(positive))
    return min(mid, top)


def franka(designs: dict[Axis, AxisDesign], source: str) -> Export:
    """dynamic_reconfigure parameters of franka_ros' cartesian_impedance_example_controller."""
    warnings, departures = [], []
    groups = AXIS_GROUPS
    chosen: dict[str, float] = {}
    for group, axes in groups.items():
        present = [designs[a].stiffness for a in axes if a in designs]
        if not present:
            warnings.append(f"no {group} axes in the spec; the controller's default stays")
            continue
        value = _shared_value(present, FRANKA_LIMITS[group])
        if len(set(present)) > 1:
            warnings.append(f"{group} stiffnesses differ ({', '.join(f'{v:g}' for v in present)}); "
                            f"the controller has one: {value:.4g}")
        top = FRANKA_LIMITS[group]
        above = [f"{a} {designs[a].stiffness:.4g}" for a in axes
                 if a in designs and designs[a].stiffness > top]
        if above:
            how = (f"clipped to the range's end, {value:.4g}" if value >= top else
                   f"written as {value:.4g}, the log-midpoint of the group's stiffnesses, which "
                   "is inside the range")
            warnings.append(f"{group} stiffness {', '.join(above)} above the controller's range "
                            f"0..{top:g}; {how}, which is what it will run")
        chosen[group] = round(value, 4)
        for a in axes:
            if a in designs:
                d = designs[a]
                departures.append(Departure(a, d.stiffness, chosen[group], d.damping,
                                            2.0 * math.sqrt(chosen[group]), d.inertia, None))
    warnings.append("damping is fixed at 2 sqrt(K) (critical damping of a unit mass), whatever "
                    "the spec's B")
    lines = ["# franka_ros cartesian_impedance_example_controller dynamic_reconfigure parameters,",
             f"# generated by impedtool from {source}; load with `rosrun dynamic_reconfigure "
             "dynparam load <node> FILE`."]
    params: dict[str, object] = {}
    if "translational" in chosen:
        lines.append(f"translational_stiffness: {ros_float(chosen['translational'])}")
        params["translational_stiffness"] = chosen["translational"]
    if "rotational" in chosen:
        lines.append(f"rotational_stiffness: {ros_float(chosen['rotational'])}")
        params["rotational_stiffness"] = chosen["rotational"]
    return Export("franka", params, tuple(departures), "\n".join(lines) + "\n", tuple(warnings))


# crisp_controllers' Cartesian impedance controller for torque-controlled ROS 2 arms (Franka
# FR3 among them): utiasDSL/crisp_controllers, commit 809354897a2997530f10aa2516801180aee43dee,
# src/cartesian_impedance_controller.yaml (generate_parameter_library): task.k_pos_x .. k_rot_z,
# bounds [0, 5000]; task.d_pos_x .. d_rot_z, bounds [-1, 5000], a negative damping meaning
# 2 sqrt(stiffness).
CRISP_UPSTREAM = "utiasDSL/crisp_controllers, commit 809354897a2997530f10aa2516801180aee43dee"
CRISP_NODE = "cartesian_impedance_controller"
CRISP_STIFFNESS_BOUNDS = (0.0, 5000.0)
CRISP_DAMPING_BOUNDS = (-1.0, 5000.0)
CRISP_NAMES = {Axis.X: "pos_x", Axis.Y: "pos_y", Axis.Z: "pos_z", Axis.RX: "rot_x",
               Axis.RY: "rot_y", Axis.RZ: "rot_z"}


def crisp(designs: dict[Axis, AxisDesign], source: str) -> Export:
    """ROS 2 parameters of crisp_controllers' cartesian_impedance_controller: the design's own K
    and B per axis (``task.k_<axis>``, ``task.d_<axis>``), the axes the spec does not design
    left to the controller's defaults. A value outside the controller's bounds is refused, not
    clipped: the controller would refuse the file."""
    params: dict[str, object] = {}
    departures, warnings = [], []
    lines = [f"# crisp_controllers {CRISP_NODE} parameters, generated by impedtool from "
             f"{source}",
             f"# (names and bounds: {CRISP_UPSTREAM}, src/cartesian_impedance_controller.yaml).",
             "# An overlay: load it after your controller's own parameters (joints, frames).",
             f"{CRISP_NODE}:", "  ros__parameters:", "    task:"]
    for axis in AXES:
        d = designs.get(axis)
        if d is None:
            continue
        name = CRISP_NAMES[axis]
        for what, value, (low, high) in (("stiffness", d.stiffness, CRISP_STIFFNESS_BOUNDS),
                                         ("damping", d.damping, (0.0, CRISP_DAMPING_BOUNDS[1]))):
            if not low <= value <= high:
                u = axis.units
                unit = u.stiffness if what == "stiffness" else u.damping
                raise ExportRefusedError(
                    f"axis {axis}: {what} {value:.6g} {unit} is outside crisp_controllers' "
                    f"bounds [{low:g}, {high:g}] ({CRISP_UPSTREAM})")
        k, b = float(ros_float(d.stiffness)), float(ros_float(d.damping))
        params[f"task.k_{name}"] = k
        params[f"task.d_{name}"] = b
        lines += [f"      k_{name}: {ros_float(d.stiffness)}", f"      d_{name}: "
                  f"{ros_float(d.damping)}"]
        departures.append(Departure(axis, d.stiffness, k, d.damping, b, d.inertia, None))
    unset = [a for a in AXES if a not in designs]
    if unset:
        warnings.append(f"{' '.join(unset)}: not designed; the controller's defaults stay "
                        "(task.k_pos_* 500, k_rot_* 30, damping 2 sqrt(K))")
    return Export("crisp", params, tuple(departures), "\n".join(lines) + "\n",
                  tuple(warnings))


FRANKA_RATE = 1000.0
"""Hz: the Franka Control Interface's real-time loop, in which franka_ros' Cartesian impedance
example computes its torques (libfranka's documentation: "send real-time control values at
1 kHz"; also docs.rs/franka-rs: "the 1 kHz realtime protocol")."""
FRANKA_ROS2_NOTE = (
    "franka_ros2 (frankaemika/franka_ros2, commit 40cf08b6f0c2d66fa568b2a3336f1ac7971995ed) has "
    "no Cartesian impedance controller with a parameter file (its joint_impedance_example_"
    "controller takes joint-space k_gains and d_gains; its Cartesian examples command poses and "
    "velocities), and libfranka's examples/cartesian_impedance_control.cpp (frankaemika/"
    "libfranka, commit 155ddac80565975b58f53eb2feeb85b07a6b9e13) sets its gains as constants in "
    "code: this file is for franka_ros (ROS 1) only")


@dataclass(frozen=True)
class TorqueLoopCheck:
    """The exported gains on the spec's torque-based loop, sampled at the target's rate, against
    the spec's environment and delay."""

    axis: Axis
    stiffness: float
    damping: float
    rate: float
    """Hz."""
    delay: float
    """s."""
    stable: bool
    stable_interval: tuple[float, float] | None
    """The stable K interval at the exported damping that holds the exported K."""
    stiffness_margin: float | None
    """The nearer of K / K_lo and K_hi / K."""
    required_stiffness_margin: float | None
    passed: bool
    pose: int | None = omitted_when_none()
    """With a robot: the workspace's pose where this axis's check is tightest (its failing or
    smallest-margin pose)."""


def tightest_checks(each_pose: Sequence[tuple[int, tuple[TorqueLoopCheck, ...]]]
                    ) -> tuple[TorqueLoopCheck, ...]:
    """Per axis, the check at the pose where it is tightest: failing first, then the smallest
    stiffness margin (an unstable check counts as none), each marked with its pose."""
    worst: dict[Axis, TorqueLoopCheck] = {}
    for pose, checks in each_pose:
        for c in checks:
            key = (c.passed, c.stiffness_margin if c.stiffness_margin is not None else -1.0)
            held = worst.get(c.axis)
            if held is None or key < (held.passed, held.stiffness_margin
                                      if held.stiffness_margin is not None else -1.0):
                worst[c.axis] = replace(c, pose=pose)
    return tuple(worst.values())


def torque_loop_checks(loops: dict[Axis, ContactLoop], gains: dict[Axis, tuple[float, float]],
                       rate: float, required_margin: float | None = None
                       ) -> tuple[TorqueLoopCheck, ...]:
    """Each axis's exported (K, D) on its torque-based loop at ``rate`` (Hz): stable, and with
    the required stiffness margin where one is given."""
    from impedtool.analysis.stability.loops import contact_root_count, contact_slices

    out = []
    for axis, loop in loops.items():
        if axis not in gains:
            continue
        k, d = gains[axis]
        sampled = replace(loop, controller=replace(loop.controller, sample_period=1.0 / rate))
        delay = loop.arm.delay
        stable = contact_root_count(sampled, delay, d, k).unstable == 0 if d > 0 else False
        interval = margin = None
        if d > 0:
            (slice_,) = contact_slices(sampled, delay, [d])
            interval = next(((lo, hi) for lo, hi in slice_.stable_intervals if lo <= k <= hi),
                            None)
            if interval is not None and stable:
                lo, hi = interval
                margin = min(math.inf if lo == 0 else k / lo, math.inf if math.isinf(hi)
                             else hi / k)
        ok = stable and (required_margin is None or (margin is not None
                                                     and margin >= required_margin))
        out.append(TorqueLoopCheck(axis, k, d, rate, delay, stable, interval, margin,
                                   required_margin, ok))
    return tuple(out)
