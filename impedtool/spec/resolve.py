"""From a validated spec to the records the analyses take: defaults applied, groups resolved,
and what each analysis needs checked, with the spec position of what is missing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from impedtool.core.errors import SpecError, UsageError
from impedtool.core.records import (
    AXES,
    ArmDynamics,
    Axis,
    AxisTask,
    ContactLoop,
    Controller,
    DualArmLoop,
    EndEffectorOptions,
    Environment,
    Impedance,
    InsertionAxes,
    InsertionGeometry,
    RobotSetup,
    Span,
    TaskDesign,
    Tolerances,
    WorkspaceRegion,
)
from impedtool.spec.loader import LoadedSpec
from impedtool.spec.models import MAX_CONFIGURATIONS, MAX_REGION_POINTS

if TYPE_CHECKING:
    from impedtool.core.errors import SpecProblem as SpecProblemT


def designs(loaded: LoadedSpec) -> dict[Axis, Impedance]:
    """The spec's impedance design per axis (empty without an `impedance` section)."""
    return loaded.spec.impedance.impedances() if loaded.spec.impedance else {}


GEOMETRY_FIELDS = ("chamfer_angle", "friction", "lateral_misalignment", "chamfer_end_depth",
                   "slot_end_depth", "reference_final_depth")


def insertion_ranges(loaded: LoadedSpec
                     ) -> tuple[InsertionGeometry, dict[str, Span], InsertionAxes] | None:
    """The insertion at the low end of every range, the ranges themselves (the fields given as
    LO..HI), and its axes; None without `task.insertion`."""
    ins = loaded.spec.task.insertion if loaded.spec.task else None
    if ins is None:
        return None
    values = {name: getattr(ins, name) for name in GEOMETRY_FIELDS}
    spans = {name: v for name, v in values.items() if isinstance(v, Span)}
    base = InsertionGeometry(**{name: v.low if isinstance(v, Span) else v
                                for name, v in values.items()})
    return base, spans, InsertionAxes(Axis(ins.insertion_axis), Axis(ins.lateral_axis))


def task_design(loaded: LoadedSpec) -> TaskDesign:
    """Per-axis tasks and designs of a spec, defaults applied.

    The task's ``force_limit`` (``torque_limit`` on rotational axes) is the default
    F_M of every axis. With an insertion, the lateral axis's position error
    defaults to the lateral misalignment, and the insertion axis's to
    Z_R(t_f) - Z_D: the reference-position error at which the peg jams at D, the
    largest the task produces.
    """
    task = loaded.spec.task
    task_axes = task.axes.tasks() if task and task.axes else {}
    design = designs(loaded)
    ranged = insertion_ranges(loaded)
    geometry, spans, which = ranged if ranged else (None, {}, None)

    def largest(name: str) -> float:
        value = getattr(geometry, name)
        return spans[name].high if name in spans else float(value)

    def smallest(name: str) -> float:
        value = getattr(geometry, name)
        return spans[name].low if name in spans else float(value)
    inferred: dict[str, str] = {}
    named = set(task_axes) | set(design) | ({which.insertion, which.lateral} if which else set())
    tasks: dict[Axis, AxisTask] = {}
    for axis in sorted(named, key=AXES.index):
        given = task_axes.get(axis, AxisTask(None))
        force_limit = given.force_limit
        if force_limit is None and task is not None:
            default = task.torque_limit if axis.rotational else task.force_limit
            if default is not None:
                force_limit = default
                inferred[f"{axis}.force_limit"] = (
                    "task.torque_limit" if axis.rotational else "task.force_limit")
        position_error = given.max_position_error
        if geometry is not None and which is not None and position_error is None:
            # The largest error the ranges allow: the worst end for the force bounds.
            if axis == which.lateral:
                position_error = largest("lateral_misalignment")
                inferred[f"{axis}.max_position_error"] = "task.insertion.lateral_misalignment"
            elif axis == which.insertion:
                position_error = largest("reference_final_depth") - smallest("chamfer_end_depth")
                inferred[f"{axis}.max_position_error"] = (
                    "task.insertion.reference_final_depth - task.insertion.chamfer_end_depth")
        tasks[axis] = AxisTask(force_limit, position_error, given.max_velocity_error,
                               given.max_acceleration_error, given.response)
    return TaskDesign(tasks, design, geometry, inferred, which, spans)


def manipulator_axes(loaded: LoadedSpec) -> dict[Axis, Impedance]:
    """`manipulator.axes` as Km, Bm, Jm per axis (empty where not given). With a `robot`, the
    arm's values come from its model: :func:`impedtool.evaluation.robot.manipulator_axes`."""
    m = loaded.spec.manipulator
    return m.axes.impedances() if m is not None and m.axes is not None else {}


ENVIRONMENT_FIELDS = ("inertia", "damping", "stiffness")


def environment_ranges(loaded: LoadedSpec) -> dict[Axis, tuple[Environment, dict[str, Span]]]:
    """Per axis: the environment at the low end of its ranges, and the ranges."""
    env = loaded.spec.environment
    values = env.axes.values() if env is not None and env.axes is not None else {}
    out = {}
    for axis, given in values.items():
        spans = {k: v for k, v in given.items() if isinstance(v, Span)}
        low = {k: (v.low if isinstance(v, Span) else v) for k, v in given.items()}
        out[axis] = (Environment(**{k: float(low.get(k, 0.0)) for k in ENVIRONMENT_FIELDS}),
                     spans)
    return out


def environment_axes(loaded: LoadedSpec) -> dict[Axis, Environment]:
    """One environment per axis; a range is an error here (with its position): stability is
    judged for one environment, and `impedtool design` is the command that judges ranges."""
    out = {}
    for axis, (env, spans) in environment_ranges(loaded).items():
        if spans:
            name = sorted(spans)[0]
            assert loaded.spec.environment is not None and loaded.spec.environment.axes
            where = ("environment", "axes", *loaded.spec.environment.axes.source(axis, name))
            raise SpecError([loaded.problem(where, (
                f"a range ({spans[name].low:g}..{spans[name].high:g} SI): this command "
                "analyses one environment; `impedtool design` judges every end of a range "
                "(give one value here to analyse it)"))])
        out[axis] = env
    return out


def end_effector_axes(loaded: LoadedSpec) -> dict[Axis, EndEffectorOptions]:
    end = loaded.spec.end_effector
    if end is None or end.axes is None:
        return {}
    return {a: EndEffectorOptions(v.series_stiffness, v.added_inertia or 0.0)
            for a, v in end.axes.resolved().items()}


def arm(loaded: LoadedSpec, axis: Axis, values: Impedance, delay: float,
        path: tuple[str, ...]) -> ArmDynamics:
    """One arm's position dynamics on ``axis``; Jm must be positive (the report's analysis
    requires it)."""
    if not values.j > 0:
        raise SpecError([loaded.problem((*path, axis.value, "inertia"),
                         "expected a positive manipulator inertia Jm (the report's analysis "
                         f"requires Jm > 0), got {values.inertia}")])
    return ArmDynamics(values.j, values.b, values.k, delay)


def stability_design(loaded: LoadedSpec, axis: Axis) -> Impedance | None:
    """The design's (B, K) on ``axis`` when both are given; the position-based filter has no
    inertia, so an impedance inertia is an error here."""
    design = designs(loaded).get(axis)
    if design is None or design.damping is None or design.stiffness is None:
        return None
    if not design.damping > 0:
        where = ("impedance", *loaded.spec.impedance.source(axis, "damping")) \
            if loaded.spec.impedance else ("impedance",)
        raise SpecError([loaded.problem(where, "expected a positive damping B for `stability`: "
                                               "B = 0 is the neutral edge of the loop, where the "
                                               "analysis does not apply")])
    if design.inertia and not controller(loaded).admittance:
        raise SpecError([loaded.problem(("impedance", axis.value, "inertia"),
                         "expected no impedance inertia for `stability`: the report's position-"
                         "based filter is 1/(B s + K); model added inertia with "
                         "end_effector.axes.<axis>.added_inertia")])
    return design


def controller(loaded: LoadedSpec | None, sample_period: float | None = None,
               filter_name: str | None = None) -> Controller:
    """The spec's controller section (continuous position-based when absent), with a command
    line's sample period and filter overriding it."""
    section = loaded.spec.controller if loaded is not None else None
    architecture = section.architecture if section is not None else "position-based"
    period = sample_period if sample_period is not None else (
        section.sample_period if section is not None else None)
    spec_filter = section.filter if section is not None else None
    chosen = filter_name or spec_filter
    coefficient = section.filter_coefficient if section is not None else None
    if architecture == "admittance":
        if period is None:
            text = ("expected controller.sample_period with the admittance architecture: "
                    "admittance_controller integrates its law once per update, at its rate")
            if loaded is None or sample_period is not None:
                raise UsageError("--sample-period", text)
            raise SpecError([loaded.problem(("controller", "architecture"), text)])
        if chosen is not None:
            text = ("expected no filter with the admittance architecture: its wrench filter is "
                    "controller.filter_coefficient")
            if filter_name is not None or loaded is None:
                raise UsageError("--filter", text)
            raise SpecError([loaded.problem(("controller", "filter"), text)])
        return Controller(architecture, period, "backward-euler",
                          coefficient if coefficient is not None else 0.05)
    if coefficient is not None:
        assert loaded is not None
        raise SpecError([loaded.problem(("controller", "filter_coefficient"), (
            "expected filter_coefficient only with architecture: admittance (the wrench filter "
            f"of admittance_controller), got it with {architecture}"))])
    if architecture == "torque-based" and chosen is not None:
        text = ("expected no filter with a torque-based controller: it has no impedance filter "
                "(the wrench K (x_ref - x) - D v is computed from the sampled position and "
                "velocity)")
        if filter_name is not None or loaded is None:
            raise UsageError("--filter", text)
        raise SpecError([loaded.problem(("controller", "filter"), text)])
    return Controller(architecture, period, chosen or "backward-euler")


def contact_loops(loaded: LoadedSpec, only: Axis | None,
                  control: Controller | None = None,
                  environments: dict[Axis, Environment] | None = None,
                  arms_given: dict[Axis, Impedance] | None = None
                  ) -> dict[Axis, ContactLoop]:
    """The single-arm loops to analyse: one per axis with both manipulator and environment,
    under ``control`` (the spec's controller section when None); ``environments`` replaces the
    spec's (one end of its ranges, for `design`), ``arms_given`` its arm (a robot's pose)."""
    spec = loaded.spec
    control = controller(loaded) if control is None else control
    if (spec.manipulator is None or spec.manipulator.axes is None) and arms_given is None:
        raise SpecError([loaded.problem(("manipulator",),
                         "expected a 'manipulator' section with 'axes' for `stability`")])
    arms = manipulator_axes(loaded) if arms_given is None else dict(arms_given)
    envs = environment_axes(loaded) if environments is None else dict(environments)
    ends = end_effector_axes(loaded)
    if spec.dual_arm is not None:
        # The dual arm's coupling is the single arm's environment unless the spec names one.
        coupling = Environment(0.0, spec.dual_arm.coupling.damping,
                               spec.dual_arm.coupling.stiffness)
        envs = {a: envs.get(a, coupling) for a in arms}
    if only is not None:
        for section, table in (("manipulator", arms), ("environment", envs)):
            if only not in table:
                raise SpecError([loaded.problem(
                    (section, "axes"),
                    f"axis '{only}' has no {section} model; expected it under {section}.axes")])
        names = [only]
    else:
        names = [a for a in arms if a in envs]
        if not names:
            raise SpecError([loaded.problem(("environment",),
                             "expected at least one axis present in both manipulator.axes and "
                             f"environment.axes; manipulator has {sorted(arms) or 'none'}, "
                             f"environment has {sorted(envs) or 'none'}")])
    if control.torque_based:
        for name in names:
            if arms[name].stiffness:
                assert spec.manipulator is not None and spec.manipulator.axes is not None
                where = ("manipulator", "axes", *spec.manipulator.axes.source(name, "stiffness"))
                raise SpecError([loaded.problem(where, (
                    "expected no manipulator stiffness Km with a torque-based controller: the "
                    "arm has no position servo; its dynamics are its Cartesian inertia and "
                    f"damping (got Km = {arms[name].stiffness:g} on axis {name})"))])
    masses = {name: _admittance_mass(loaded, name) for name in names} if control.admittance \
        else {}
    delay = spec.manipulator.delay if spec.manipulator is not None else 0.0
    return {name: ContactLoop(arm(loaded, name, arms[name], delay, ("manipulator", "axes")),
                              envs[name], ends.get(name, EndEffectorOptions()), control,
                              masses.get(name, 0.0))
            for name in names}


def _admittance_mass(loaded: LoadedSpec, axis: Axis) -> float:
    """The admittance controller's mass on ``axis``: the design's inertia J, which it needs."""
    design = designs(loaded).get(axis)
    if design is None or not design.inertia or design.inertia <= 0:
        given = design is not None and design.inertia is not None
        where = (("impedance", *loaded.spec.impedance.source(axis, "inertia"))
                 if given and loaded.spec.impedance is not None else ("impedance", axis.value))
        raise SpecError([loaded.problem(where, (
            f"expected a positive impedance inertia on axis {axis} with the admittance "
            "architecture: it is the controller's mass M (a = (F - D v - K x) / M)"))])
    return design.inertia


def dual_arm_loops(loaded: LoadedSpec, only: Axis | None) -> dict[Axis, DualArmLoop]:
    """The coupled two-arm loops of `dual_arm`, one per axis of the first arm's manipulator."""
    spec = loaded.spec
    dual = spec.dual_arm
    if dual is None or spec.manipulator is None or spec.manipulator.axes is None:
        raise SpecError([loaded.problem(("dual_arm",), "expected 'dual_arm' and 'manipulator.axes'")])
    first = manipulator_axes(loaded)
    second_manip = dual.second_arm.manipulator
    second = (second_manip.axes.impedances() if second_manip and second_manip.axes else first)
    second_delay = (second_manip.delay if second_manip and "delay" in
                    second_manip.model_fields_set else spec.manipulator.delay)
    fixed = dual.second_arm.impedance.impedances() if dual.second_arm.impedance else None
    coupling = Environment(0.0, dual.coupling.damping, dual.coupling.stiffness)
    out: dict[Axis, DualArmLoop] = {}
    for name in [only] if only is not None else list(first):
        if name not in first or name not in second:
            raise SpecError([loaded.problem(("dual_arm",),
                             f"axis '{name}' needs a manipulator model for both arms")])
        arm1 = arm(loaded, name, first[name], spec.manipulator.delay, ("manipulator", "axes"))
        arm2 = arm(loaded, name, second[name], second_delay, ("dual_arm", "second_arm"))
        second_impedance = None
        if fixed is not None:
            values = fixed.get(name, Impedance())
            if values.damping is None or values.stiffness is None:
                raise SpecError([loaded.problem(("dual_arm", "second_arm", "impedance"),
                                 f"expected stiffness and damping for axis '{name}'")])
            second_impedance = values
        out[name] = DualArmLoop(arm1, arm2, coupling, second_impedance)
    return out


def project_root(start: Path, markers: Sequence[str] = ("pyproject.toml",)) -> Path:
    """The nearest directory at or above ``start`` holding one of ``markers``, else ``start``."""
    here = start.resolve()
    for directory in (here, *here.parents):
        if any((directory / marker).exists() for marker in markers):
            return directory
    return here


def display_path(path: Path) -> str:
    """``path`` as a file written for others names it: relative to the repository's top level
    (the nearest ``.git``), else the project's (``pyproject.toml``), else its name alone; never
    absolute, so that two checkouts write the same text."""
    for markers in ((".git",), ("pyproject.toml",)):
        root = project_root(path.parent, markers)
        if any((root / m).exists() for m in markers):
            try:
                return path.resolve().relative_to(root).as_posix()
            except ValueError:
                continue
    return path.name


def _project_roots(loaded: LoadedSpec, allowed: Sequence[Path] = ()) -> list[Path]:
    """Where a spec may name files: its own directory tree, its project's (the nearest
    pyproject.toml above it), and each directory of ``allowed``."""
    base = Path(loaded.file).parent
    return [base.resolve(), project_root(base), *(Path(a).resolve() for a in allowed)]


def _outside(loaded: LoadedSpec, name: str, where: tuple[str | int, ...],
             roots: list[Path]) -> list[SpecProblemT]:
    """The problem of a file named by the spec that leaves ``roots`` (none if it does not)."""
    target = (Path(loaded.file).parent / name).resolve()
    if any(target == r or r in target.parents for r in roots):
        return []
    return [loaded.problem(where, (
        f"'{name[:60]}' leaves the project ({roots[1]}); a spec names files inside its "
        "project only (give --allow-path DIR to allow another directory)"))]


def measurement_paths(loaded: LoadedSpec, allowed: Sequence[Path] = ()) -> list[Path]:
    """The spec's `verification.measurements`, relative to the spec file's directory.

    A spec may name files only inside its project (the directory of the nearest
    pyproject.toml above the spec, or the spec's own directory tree): no absolute path, no
    '..' and no link that leaves them, unless a directory of ``allowed`` (`--allow-path`)
    holds the file. Otherwise a spec in a pull request could make the CI gate read, and
    quote, any file of the machine.
    """
    v = loaded.spec.verification
    if v is None or not v.measurements:
        return []
    base = Path(loaded.file).parent
    roots = _project_roots(loaded, allowed)
    out, problems = [], []
    for i, name in enumerate(v.measurements):
        problems += _outside(loaded, name, ("verification", "measurements", i), roots)
        out.append(base / name)
    if problems:
        raise SpecError(problems)
    return out


def robot_setup(loaded: LoadedSpec) -> RobotSetup | None:
    """The spec's `robot` as a record (None without one): its model file resolved against the
    spec under the path rules of measurements, the task frame as a rotation."""
    robot = loaded.spec.robot
    if robot is None:
        return None
    problems = _outside(loaded, robot.model, ("robot", "model"), _project_roots(loaded))
    path = (Path(loaded.file).parent / robot.model).resolve()
    if not problems and not path.is_file():
        problems = [loaded.problem(("robot", "model"), (
            f"expected a URDF or MJCF file, found no file '{robot.model[:60]}' (relative to "
            "the spec's directory)"))]
    if not problems and path.suffix.lower() not in (".urdf", ".xml", ".mjcf"):
        problems = [loaded.problem(("robot", "model"), (
            f"expected a .urdf or an MJCF .xml file, got '{path.name[:60]}'"))]
    if problems:
        raise SpecError(problems)
    roll, pitch, yaw = robot.task_frame.rpy if robot.task_frame is not None else (0.0, 0.0, 0.0)
    joints = robot.joints or {}
    workspace = robot.workspace
    if workspace.configurations is None and workspace.region is None:
        raise SpecError([loaded.problem(("robot", "workspace"), (
            "expected configurations (joint vectors) or a region (positions to solve), got "
            "neither"))])
    region = None
    if workspace.region is not None:
        r = workspace.region
        if any(hi < lo for lo, hi in zip(r.low, r.high, strict=True)):
            raise SpecError([loaded.problem(("robot", "workspace", "region", "high"), (
                f"expected each high at or above its low, got low {list(r.low)} and high "
                f"{list(r.high)} m"))])
        points = r.points[0] * r.points[1] * r.points[2]
        count = points + len(workspace.configurations or [])
        if points > MAX_REGION_POINTS or count > MAX_CONFIGURATIONS:
            raise SpecError([loaded.problem(("robot", "workspace", "region", "points"), (
                f"expected at most {MAX_REGION_POINTS} region points and {MAX_CONFIGURATIONS} "
                f"poses in all, got {points} points and {count} poses"))])
        if r.seed is None and workspace.configurations is None:
            raise SpecError([loaded.problem(("robot", "workspace", "region"), (
                "expected a seed (joint positions the first solve starts from) or a "
                "configuration to start from"))])
        seed = tuple(r.seed) if r.seed is not None else tuple(
            (workspace.configurations or [[]])[0])
        region = WorkspaceRegion(r.low, r.high, r.points,
                                 _rpy_matrix(*r.rpy) if r.rpy is not None else None, seed)
    return RobotSetup(
        str(path), robot.end_effector, _rpy_matrix(roll, pitch, yaw),
        torque_limits=tuple((n, j.torque_limit) for n, j in joints.items()
                            if j.torque_limit is not None),
        force_limits=tuple((n, j.force_limit) for n, j in joints.items()
                           if j.force_limit is not None),
        locked=tuple((n, *j.locked) for n, j in joints.items() if j.locked is not None),
        friction=tuple((n, j.friction) for n, j in joints.items() if j.friction is not None),
        servos=tuple((n, j.servo.stiffness, j.servo.damping) for n, j in joints.items()
                     if j.servo is not None),
        configurations=tuple(tuple(q) for q in workspace.configurations or ()),
        nominal=workspace.nominal, region=region)


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> tuple[float, ...]:
    """R = Rz(yaw) Ry(pitch) Rx(roll), row-major."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch),
                              math.sin(pitch), math.cos(yaw), math.sin(yaw))
    return (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
            sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
            -sp, cp * sr, cp * cr)


def tolerances(loaded: LoadedSpec | None) -> Tolerances:
    """The spec's `verification` tolerances (the defaults without a spec or section)."""
    v = loaded.spec.verification if loaded is not None else None
    if v is None:
        return Tolerances()
    return Tolerances(v.magnitude_tolerance_db,
                      math.degrees(v.phase_tolerance) if v.phase_tolerance is not None else None,
                      v.parameter_tolerance_percent, v.coherence_threshold)
