"""A spec's robot resolved: its model loaded, and the per-axis values the loops take from it.

The spec layer resolves everything a spec says by itself (:func:`impedtool.spec.resolve.
robot_setup`); the arm's values at a pose need its dynamics (:mod:`impedtool.analysis.robot`),
so the commands take the spec's arms and loops from here: with a robot, the nominal pose's
values; without one, `manipulator.axes` as :mod:`impedtool.spec.resolve` gives them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from functools import lru_cache

import numpy as np

from impedtool.analysis.robot import (
    IK_STARTS,
    Arm,
    ModelActuator,
    ModelReading,
    PoseDynamics,
    PoseSolution,
    RobotModelError,
    solve_region_point,
    starts,
)
from impedtool.core.errors import SpecError
from impedtool.core.records import (
    AXES,
    Axis,
    ContactLoop,
    Controller,
    Environment,
    Impedance,
    RobotSetup,
    Span,
)
from impedtool.spec import LoadedSpec, resolve
from impedtool.spec.resolve import controller, designs, environment_ranges


def manipulator_axes(loaded: LoadedSpec) -> dict[Axis, Impedance]:
    """The arm's Km, Bm, Jm per axis: with a `robot`, its values at the workspace's nominal
    pose (:func:`robot_axes`); else `manipulator.axes`."""
    arm = robot_arm(loaded)
    if arm is None:
        return resolve.manipulator_axes(loaded)
    setup = arm.setup
    pose = arm.pose(setup.configurations[setup.nominal])
    singular = pose.singular_axes(robot_loop_axes(loaded))
    if singular:
        raise SpecError([loaded.problem(("robot", "workspace", "nominal"), (
            f"the nominal pose {setup.nominal} is singular along {' '.join(singular)} (the "
            "joints can hardly move the end-effector along it there); expected a nominal pose "
            "whose loops can be analysed: name another configuration"))])
    return robot_axes(loaded, pose, setup.nominal)


def contact_loops(loaded: LoadedSpec, only: Axis | None, control: Controller | None = None,
                  environments: dict[Axis, Environment] | None = None
                  ) -> dict[Axis, ContactLoop]:
    """:func:`impedtool.spec.resolve.contact_loops` with the arm of :func:`manipulator_axes`."""
    arms = manipulator_axes(loaded) if loaded.spec.robot is not None else None
    return resolve.contact_loops(loaded, only, control, environments, arms)


def robot_loop_axes(loaded: LoadedSpec) -> tuple[Axis, ...]:
    """The axes a robot's loops are built on: those of the design and the environment."""
    named = set(designs(loaded)) | set(environment_ranges(loaded))
    return tuple(a for a in AXES if a in named)


def robot_axes(loaded: LoadedSpec, pose: PoseDynamics, index: int) -> dict[Axis, Impedance]:
    """The arm's per-axis values at ``pose`` (configuration ``index``); see
    :func:`robot_axes_of`."""
    return robot_axes_of(loaded)(pose, index)


def robot_axes_of(loaded: LoadedSpec) -> Callable[[PoseDynamics, int], dict[Axis, Impedance]]:
    """The arm's per-axis values at a pose (configuration ``index``), the spec's own checks
    made once, before any pose: along each axis of :func:`robot_loop_axes` its effective
    inertia, and for the torque-based architecture the joint friction there (no servo
    stiffness), for the position-based one the joint servos' stiffness and damping (friction
    included) as the end-effector sees them along that axis alone, 1 / (e^T J K^-1 J^T e).
    Values `manipulator.axes` also gives are refused: the model gives them."""
    control = controller(loaded)
    if control.admittance:
        raise SpecError([loaded.problem(("controller", "architecture"), (
            "expected torque-based or position-based with a robot model: the admittance "
            "controller's servo is not built from a robot's joints (give manipulator.axes for "
            "it)"))])
    position_based = not control.torque_based
    m = loaded.spec.manipulator
    given = m.axes.impedances() if m is not None and m.axes is not None else {}
    for axis, values in given.items():
        for name in ("inertia", "damping", "stiffness"):
            if getattr(values, name) is not None:
                assert m is not None and m.axes is not None
                raise SpecError([loaded.problem(("manipulator", "axes", *m.axes.source(axis, name)), (
                    f"expected no manipulator {name} on axis {axis} with a robot model: the "
                    "model gives the arm's inertia and friction at each pose of the workspace"))])
    axes = robot_loop_axes(loaded)

    def at(pose: PoseDynamics, index: int) -> dict[Axis, Impedance]:
        if position_based and (pose.servo_stiffness is None or pose.servo_damping is None):
            raise SpecError([loaded.problem(("robot", "joints"), (
                "expected robot.joints.<name>.servo (the joint's position loop Kp, Kd) on "
                "every joint with the position-based architecture: it commands those servos "
                "(report figures 3-4 to 3-9)"))])
        inertias, frictions = pose.along_axes(axes)
        out = {}
        for axis, inertia, friction in zip(axes, inertias, frictions, strict=True):
            if not math.isfinite(inertia):
                raise SpecError([loaded.problem(("robot", "workspace", "configurations", index), (
                    f"the arm cannot move its end-effector along {axis} at this pose (the "
                    "direction is singular or not among its joints' motions); expected the "
                    "task's axes to be ones the arm moves along"))])
            if position_based:
                stiffness, damping = pose.servo_along(axis)
                out[axis] = Impedance(stiffness, damping, float(inertia))
            else:
                out[axis] = Impedance(0.0, float(friction), float(inertia))
        return out

    return at


def robot_arm(loaded: LoadedSpec) -> Arm | None:
    """The spec's robot loaded (None without one), every problem at its place in the spec: the
    model, the end-effector, a joint name, a configuration of the wrong length or outside the
    model's joint range."""
    setup = resolve.robot_setup(loaded)
    if setup is None:
        return None
    try:
        arm = _loaded_arm(setup)
        if setup.region is not None:
            arm = _solved(loaded, arm, setup)
    except RobotModelError as exc:
        text = str(exc)
        where: tuple[str | int, ...] = ("robot", "model")
        if text.startswith("no site, body or link"):
            where = ("robot", "end_effector")
        elif "configuration" in text:
            where = ("robot", "workspace", "configurations")
        elif text.startswith(("no joint named", "no effort limit", "joint ")):
            where = ("robot", "joints") if loaded.spec.robot and loaded.spec.robot.joints \
                else ("robot",)
        raise SpecError([loaded.problem(where, text)]) from None
    setup = arm.setup
    problems = []
    ranges = arm.joint_ranges()
    for i, q in enumerate(setup.configurations):
        if len(q) != arm.dof:
            every = (f", or all {len(arm.file_joints)} of the file's"
                     if len(arm.file_joints) != arm.dof else "")
            problems.append(loaded.problem(("robot", "workspace", "configurations", i), (
                f"expected {arm.dof} joint positions ({', '.join(arm.joint_names)}{every}), "
                f"got {len(q)}")))
            continue
        for j, (value, limit) in enumerate(zip(q, ranges, strict=True)):
            if limit is not None and not limit[0] - 1e-9 <= value <= limit[1] + 1e-9:
                problems.append(loaded.problem(("robot", "workspace", "configurations", i, j), (
                    f"joint {arm.joint_names[j]} at {value:.6g} is outside the model's range "
                    f"{limit[0]:.6g} .. {limit[1]:.6g} rad")))
    if setup.nominal >= len(setup.configurations):
        problems.append(loaded.problem(("robot", "workspace", "nominal"), (
            f"expected an index of robot.workspace.configurations (0 to "
            f"{len(setup.configurations) - 1}), got {setup.nominal}")))
    if problems:
        raise SpecError(problems[:20])
    return arm


@lru_cache(maxsize=8)
def _loaded_arm(setup: RobotSetup) -> Arm:
    return Arm(setup)


def _solved(loaded: LoadedSpec, arm: Arm, setup: RobotSetup) -> Arm:
    """The arm whose configurations are the spec's and then the region's points, each solved
    by :func:`impedtool.analysis.robot.solve_region_point`."""
    solved = _region_solutions(setup)
    failed = [(i, p, s) for i, (p, s) in enumerate(solved) if s.configuration is None]
    if failed:
        i, point, miss = failed[0]
        limit = (f"; joint {miss.nearest_limit[0]} is {miss.nearest_limit[1]:.3g} from the end "
                 "of its range there" if miss.nearest_limit is not None else "")
        raise SpecError([loaded.problem(("robot", "workspace", "region"), (
            f"{len(failed)} of {len(solved)} positions have no solution within the joints' "
            f"ranges from the neighbour's solution, the nominal pose or any of "
            f"{IK_STARTS} fixed starts; the first, point {i} at "
            f"({', '.join(f'{v:.4g}' for v in point)}) m, is {miss.position_error:.3g} m and "
            f"{miss.angle_error:.3g} rad away at best (from the {miss.start}){limit}: outside "
            "the arm's reach"))])
    # In the form the spec's configurations take: every joint of the file where they list
    # every joint (the locked ones at their locks), else the chain's.
    whole = bool(setup.configurations) and len(setup.configurations[0]) == len(arm.file_joints)
    found = tuple(arm.file_configuration(s.configuration) if whole else s.configuration
                  for _, s in solved if s.configuration is not None)
    full = replace(setup, configurations=(*setup.configurations, *found), region=None)
    return _loaded_arm(full)


@lru_cache(maxsize=8)
def _region_solutions(setup: RobotSetup
                      ) -> list[tuple[tuple[float, float, float], PoseSolution]]:
    region = setup.region
    assert region is not None
    arm = Arm(replace(setup, region=None))
    rotation = (np.array(region.rotation).reshape(3, 3) if region.rotation is not None
                else None)
    seed = arm.chain_configuration(region.seed or ())
    if len(seed) != arm.dof:
        raise RobotModelError(f"the region's seed has {len(seed)} joint positions; expected "
                              f"{arm.dof} ({', '.join(arm.joint_names)})")
    nominal = np.array(seed, dtype=float)
    drawn = starts(arm)
    out = []
    neighbour: np.ndarray | None = None
    for point in region.positions():
        solution = solve_region_point(arm, point, rotation, neighbour, nominal, drawn)
        out.append((point, solution))
        if solution.configuration is not None:
            neighbour = np.array(solution.configuration)
    return out


def workspace_spans(loaded: LoadedSpec) -> dict[Axis, dict[str, Span]]:
    """Per axis of the robot's loops, the range over the workspace of the arm's effective
    inertia and friction (as `design` takes them: an uncertainty range whose every end it
    meets); empty without a robot."""
    arm = robot_arm(loaded)
    if arm is None:
        return {}
    values_at = robot_axes_of(loaded)
    values = [values_at(arm.pose(q), i) for i, q in enumerate(arm.setup.configurations)]
    out: dict[Axis, dict[str, Span]] = {}
    for axis in values[0]:
        inertias = [v[axis].j for v in values]
        dampings = [v[axis].b for v in values]
        spans = {}
        if max(inertias) > min(inertias):
            spans["inertia"] = Span(min(inertias), max(inertias))
        if max(dampings) > min(dampings):
            spans["damping"] = Span(min(dampings), max(dampings))
        out[axis] = spans
    return out


def reading_notes(reading: ModelReading) -> list[str]:
    """What a reader must know of how the model file was used (see
    :class:`impedtool.analysis.robot.ModelReading`)."""
    notes = []
    if reading.actuators:
        kinds: dict[str, int] = {}
        for a in reading.actuators:
            kinds[a.kind] = kinds.get(a.kind, 0) + 1
        notes.append(
            f"robot: the model's own {len(reading.actuators)} actuators ("
            + ", ".join(f"{n} {k}{'s' if n > 1 else ''}" for k, n in kinds.items())
            + f": {', '.join(a.name for a in reading.actuators[:8])}"
            + (" ..." if len(reading.actuators) > 8 else "")
            + ") are not run: the controller's law drives the joints (torque-based: its "
            "torques applied directly; position-based: the joint servos)")
    if reading.servos_from_model:
        servos = {a.target: a for a in reading.actuators if a.kind == "position servo"}
        notes.append("robot: joint servos where the spec gives none, from the model's "
                     "position actuators (Kp, Kv; used by the position-based architecture): "
                     + ", ".join(_servo_text(servos[n]) for n in reading.servos_from_model))
    if reading.locked:
        notes.append("robot: joints held still (" + ", ".join(sorted({
            "off the chain to the end-effector" if not lock.on_chain else "named locked"
            for lock in reading.locked})) + "): " + ", ".join(
            f"{lock.name} at {lock.value:.6g} {'m' if lock.prismatic else 'rad'} "
            f"({lock.source})" for lock in reading.locked))
    if reading.missing_meshes:
        files = reading.missing_meshes
        notes.append(f"robot: {len(files)} mesh files the model names are not on disk ("
                     + ", ".join(files[:4]) + (" ..." if len(files) > 4 else "")
                     + "): their geoms are dropped; every body with one gives its inertia "
                     "explicitly, so the dynamics do not depend on them")
    return notes


def _servo_text(a: ModelActuator) -> str:
    units = ("N/m", "N*s/m") if a.prismatic else ("N*m/rad", "N*m*s/rad")
    return f"{a.target} {a.stiffness:.4g} {units[0]}, {a.damping:.4g} {units[1]}"
