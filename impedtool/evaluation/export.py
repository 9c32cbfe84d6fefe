"""A spec's design as a controller's parameters (:mod:`impedtool.analysis.export_targets`), with
the verdicts of the tool's own analyses on the design it exports."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from impedtool.analysis.export_targets import (
    FRANKA_RATE,
    FRANKA_ROS2_NOTE,
    RATE_MARGIN,
    AxisDesign,
    Departure,
    ExportRefusedError,
    TorqueLoopCheck,
    UpdateCheck,
    crisp,
    franka,
    iiwa,
    merge_into_base,
    ros2_admittance,
    torque_loop_checks,
)
from impedtool.analysis.stability.analysis import judged
from impedtool.core.errors import BoundError, SpecError, UsageError
from impedtool.core.jsonfields import figure_data, omitted_when_none
from impedtool.core.numbers import against
from impedtool.core.records import Axis, Impedance
from impedtool.core.result import CommandResult, Finding, overall
from impedtool.evaluation import robot as spec_robot
from impedtool.spec import LoadedSpec, resolve


@dataclass(frozen=True)
class ExportOptions:
    """How to export, from the command line: what `run` needs besides the spec."""

    target: str | None
    """None: the spec's export.target."""
    tolerance: float = 0.01
    min_mass: float = 0.1
    rate: float | None = None
    """The controller's update rate (Hz); None: the spec's (export.rate, controller period)."""
    base: Path | None = None
    controller_name: str | None = None


@dataclass(frozen=True)
class ExportInputs:
    target: str
    designs: dict[Axis, AxisDesign] | None = omitted_when_none()
    rate: float | None = omitted_when_none()
    """The controller's update rate (Hz) the export is judged at."""
    rate_source: str | None = omitted_when_none()
    """Where the rate came from: --rate, export.rate, controller.sample_period or the target."""
    base: str | None = omitted_when_none()
    """The user's parameter file the admittance block was merged into."""


@dataclass(frozen=True)
class DesignVerdict:
    """Whether the spec's design passes one of the tool's own analyses: an export of a design
    that fails them is a file that runs a failing design."""

    analysis: str
    reason: str
    passed: bool | None
    """None: not judged (``reason`` says why)."""


@dataclass(frozen=True)
class AdmittanceContactCheck:
    """One axis of the exported admittance file, as the controller runs it at the rate with
    its wrench filter: in free space and against each end of the spec's environment."""

    axis: Axis
    rate: float
    filter_coefficient: float
    filter_source: str
    servo: str
    """The position servo after the law: the spec's manipulator, or an ideal one."""
    free_space_radius: float
    contact_radius: float | None
    """The largest over the environment's ends (None: no environment on the axis)."""
    environment: dict[str, float] | None
    """The environment (SI) of the largest radius."""
    stable: bool | None


@dataclass(frozen=True)
class ExportResults:
    target: str
    parameters: dict[str, object]
    departures: tuple[Departure, ...]
    tolerance: float
    update: tuple[UpdateCheck, ...] = ()
    """ros2-admittance: the controller's integration step at the rate, per axis."""
    design: tuple[DesignVerdict, ...] = ()
    """The spec's design under derive and stability (and the torque loop for franka, iiwa)."""
    torque_loop: tuple[TorqueLoopCheck, ...] = ()
    """franka, iiwa: the exported gains on the spec's torque-based loop at the rate."""
    contact: tuple[AdmittanceContactCheck, ...] = ()
    """ros2-admittance: the written law, rate and wrench filter against the spec's
    environment (:mod:`impedtool.analysis.admittance`), per axis."""
    controller_name: str | None = omitted_when_none()
    missing_parameters: tuple[str, ...] = ()
    """ros2-admittance with --base: required controller parameters the merged file lacks."""
    changes: tuple[str, ...] = ()
    """ros2-admittance with --base: every value of the base file the merge changed."""
    text: str = figure_data("")
    """The parameter file the target loads."""


@dataclass(frozen=True)
class ExportRefusal:
    refused: str


ExportResult = CommandResult[ExportInputs, ExportResults | ExportRefusal]


RATE_NEEDED = ("the controller integrates the admittance with one explicit step per update, "
               "which diverges when the step is too long for the mass it is given")


def _base_parameters(request: ExportOptions) -> dict[str, Any]:
    """The --base file's controller node's ros__parameters, and the controller manager's
    under the key ``controller_manager`` ({} without a base or where it has none)."""
    if request.base is None:
        return {}
    from impedtool.spec.yamlpos import load_yaml

    try:
        data = load_yaml(request.base).data
    except SpecError as exc:
        raise UsageError("--base", f"{request.base}: {exc.problems[0].problem}") from None
    if not isinstance(data, dict):
        return {}
    out: dict[str, Any] = {}
    nodes = {str(k): v for k, v in data.items() if isinstance(v, dict)
             and isinstance(v.get("ros__parameters"), dict)}
    wanted = request.controller_name
    for key, node in nodes.items():
        leaf = key.rsplit("/", 1)[-1]
        if leaf == "controller_manager":
            out["controller_manager"] = node["ros__parameters"]
        elif wanted is None or leaf == wanted or key == wanted:
            out.setdefault("controller", node["ros__parameters"])
    return out


def _filter_coefficient(request: ExportOptions, base: dict[str, Any]) -> tuple[float, str]:
    """The wrench filter's coefficient the file will run with: the base file's
    ``ft_sensor.filter_coefficient`` (``base``: :func:`_base_parameters`), else the
    controller's default."""
    from impedtool.analysis.admittance import DEFAULT_FILTER_COEFFICIENT, UPSTREAM

    ros = base.get("controller", {})
    sensor = ros.get("ft_sensor") if isinstance(ros, dict) else None
    value = sensor.get("filter_coefficient") if isinstance(sensor, dict) else None
    if isinstance(value, int | float) and not isinstance(value, bool) and 0 < value <= 1:
        return float(value), f"{request.base}: ft_sensor.filter_coefficient"
    return DEFAULT_FILTER_COEFFICIENT, f"admittance_controller's default at {UPSTREAM}"


def _base_rate(request: ExportOptions, found: dict[str, Any]) -> tuple[float, str] | None:
    """The --base file's update_rate (``found``: :func:`_base_parameters`): the controller's
    own, else the controller manager's."""
    for key, label in (("controller", "the controller's update_rate"),
                       ("controller_manager", "controller_manager's update_rate")):
        section = found.get(key)
        value = section.get("update_rate") if isinstance(section, dict) else None
        if isinstance(value, int | float) and not isinstance(value, bool) and value > 0:
            return float(value), f"{request.base}: {label}"
    return None


def _target_and_rate(request: ExportOptions, loaded: LoadedSpec, base: dict[str, Any]
                     ) -> tuple[str, float | None, str | None]:
    section = loaded.spec.export
    target = request.target or (section.target if section is not None else None)
    if target is None:
        raise UsageError("--to", f"{loaded.file}: expected --to (ros2-admittance, iiwa or "
                                 "franka) or the spec's export.target")
    if request.rate is not None:
        return target, request.rate, "--rate"
    based = _base_rate(request, base) if target == "ros2-admittance" else None
    if based is not None:
        return target, based[0], based[1]
    if section is not None and section.rate is not None:
        return target, section.rate, "export.rate"
    if target == "franka":
        # The Franka Control Interface runs its loop at 1 kHz whatever the spec's controller
        # section says: the file runs there.
        return target, FRANKA_RATE, "the Franka Control Interface's 1 kHz loop"
    control = loaded.spec.controller
    if control is not None and control.sample_period is not None:
        return target, 1.0 / control.sample_period, "controller.sample_period"
    if target == "ros2-admittance":
        raise UsageError("--rate", f"{loaded.file}: ros2-admittance needs the controller's "
                                   "update rate (--rate HZ, the spec's export.rate or "
                                   "controller.sample_period): " + RATE_NEEDED)
    return target, None, None


def designs_of(loaded: LoadedSpec) -> dict[Axis, AxisDesign]:
    if loaded.spec.impedance is None:
        raise SpecError([loaded.problem(("impedance",), "expected an 'impedance' section to "
                                                        "export")])
    arms = spec_robot.manipulator_axes(loaded)
    # An axis whose stiffness the spec does not give (a group's damping reaching it, say) is
    # not selected in the export; a stiffness written as 0 is exported, or refused, as such.
    out = {axis: AxisDesign(v.filled(), arms.get(axis, Impedance()).inertia)
           for axis, v in resolve.designs(loaded).items() if v.stiffness is not None}
    if not out:
        raise SpecError([loaded.problem(("impedance",), "expected a stiffness on at least one "
                                                        "axis to export")])
    return out


def unexported_axes(loaded: LoadedSpec) -> list[Axis]:
    """Axes the spec's impedance reaches with no stiffness: not selected in the export."""
    return [a for a, v in resolve.designs(loaded).items()
            if v.stiffness is None and v.damping is not None]


def _design_verdicts(loaded: LoadedSpec) -> list[DesignVerdict]:
    """derive's and stability's verdicts on the spec, as those commands give them."""
    from impedtool.analysis.stability.analysis import StabilityOptions
    from impedtool.evaluation.derive import derive_spec
    from impedtool.evaluation.stability import spec_analysis

    out = []
    derived = derive_spec(loaded)
    out.append(DesignVerdict("derive", "; ".join(derived.notes) if derived.passed is not True
                             else "force limits and jamming met", derived.passed))
    if loaded.spec.manipulator is None:
        out.append(DesignVerdict("stability", "the spec has no manipulator model", None))
        return out
    try:
        _, report = spec_analysis(loaded, None, StabilityOptions())
    except (SpecError, BoundError) as exc:
        out.append(DesignVerdict("stability", str(exc).splitlines()[0], None))
        return out
    problems = [p for e in report.axes.values() for d in judged(e) for p in d.problems]
    if report.dual_arm is not None:
        problems += [p for e in report.dual_arm.axes.values() for d in judged(e)
                     for p in d.problems]
    reason = ("; ".join(problems) if problems else "stable with the required margins"
              if report.passed else "no axis has a design to judge")
    out.append(DesignVerdict("stability", reason, report.passed))
    return out


def _torque_loop(loaded: LoadedSpec, target: str, departures: Sequence[Departure],
                 rate: float | None) -> tuple[tuple[TorqueLoopCheck, ...], DesignVerdict]:
    """The exported gains on the spec's torque-based loop (franka, iiwa)."""
    name = f"{target} torque loop"
    control = resolve.controller(loaded)
    if not control.torque_based or loaded.spec.environment is None:
        return (), DesignVerdict(name, "the spec has no torque-based controller (controller."
                                 "architecture: torque-based, with the arm's Cartesian inertia) "
                                 "and environment to judge it against", None)
    if rate is None:
        return (), DesignVerdict(name, "no rate (--rate, export.rate or "
                                       "controller.sample_period)", None)
    loops = spec_robot.contact_loops(loaded, None, control)
    gains = {d.axis: (d.stiffness_exported, d.damping_exported) for d in departures}
    st = loaded.spec.stability
    required = st.required_stiffness_margin if st is not None else None
    arm = spec_robot.robot_arm(loaded)
    if arm is None:
        checks = torque_loop_checks(loops, gains, rate, required)
    else:
        # The exported gains at every pose of the workspace; per axis the tightest is reported.
        from impedtool.analysis.export_targets import tightest_checks
        from impedtool.analysis.workspace import pose_loops

        each = []
        values_at = spec_robot.robot_axes_of(loaded)
        for index, q in enumerate(arm.setup.configurations):
            values = values_at(arm.pose(q), index)
            each.append((index, torque_loop_checks(pose_loops(loops, values), gains, rate,
                                                   required)))
        checks = tightest_checks(each)
    if not checks:
        return (), DesignVerdict(name, "no exported axis has a loop", None)
    failing = [c for c in checks if not c.passed]
    reason = "; ".join(
        f"axis {c.axis}: K = {c.stiffness:.4g}, D = {c.damping:.4g} "
        + ("unstable" if not c.stable else f"stiffness margin {c.stiffness_margin:.4g} below "
           f"the required {c.required_stiffness_margin:g}") + f" at {rate:g} Hz"
        + ("" if c.pose is None else f" at pose {c.pose}")
        for c in failing) or f"every exported axis stable at {rate:g} Hz" + (
            "" if arm is None else f" at all {len(arm.setup.configurations)} poses")
    return checks, DesignVerdict(name, reason, not failing)


def _admittance_in_contact(loaded: LoadedSpec, departures: Sequence[Departure], rate: float,
                           filter_coefficient: float, filter_source: str
                           ) -> tuple[tuple[AdmittanceContactCheck, ...], DesignVerdict]:
    """The written file's law at ``rate`` with its wrench filter, against the spec's
    environment at every end of its ranges and in free space (:mod:`~impedtool.analysis.
    admittance`): the verdict of what will run, where the controller's own check sees only
    free space."""
    from impedtool.analysis.admittance import AdmittanceGains, spectral_radius, transition
    from impedtool.core.records import Environment, span_corners

    name = "admittance loop in contact"
    envs = resolve.environment_ranges(loaded)
    control = resolve.controller(loaded)
    arms = spec_robot.manipulator_axes(loaded) if loaded.spec.manipulator is not None else {}
    checks = []
    for d in departures:
        assert d.inertia_exported is not None
        gains = AdmittanceGains(d.inertia_exported, d.damping_exported, d.stiffness_exported)
        servo = None
        if d.axis in arms and not control.torque_based:
            servo = spec_robot.contact_loops(loaded, d.axis,
                                             environments={d.axis: Environment()})[d.axis]
        described = ("the spec's manipulator as the position servo" if servo is not None else
                     "an ideal position servo, the position read one update later")
        free = spectral_radius(transition(gains, rate, filter_coefficient, Environment(), servo))
        worst, where = None, None
        if d.axis in envs:
            base, spans = envs[d.axis]
            for env, _ in span_corners(base, spans):
                radius = spectral_radius(transition(gains, rate, filter_coefficient, env, servo))
                if worst is None or radius > worst:
                    worst, where = radius, env
        stable = None if worst is None else (worst < 1.0 and free < 1.0)
        checks.append(AdmittanceContactCheck(
            d.axis, rate, filter_coefficient, filter_source, described, free, worst,
            None if where is None else {"stiffness": where.stiffness,
                                        "damping": where.damping, "inertia": where.inertia},
            stable))
    judged = [c for c in checks if c.stable is not None]
    if not judged:
        return tuple(checks), DesignVerdict(
            name, "the spec gives no environment on the exported axes: only free space is "
                  "judged", None)
    failing = [c for c in judged if not c.stable]
    reason = "; ".join(
        f"axis {c.axis}: spectral radius {against(c.contact_radius or 0.0, 1.0)} per update "
        f"at {rate:g} Hz "
        f"against {c.environment['stiffness']:.4g} {c.axis.units.stiffness} "  # type: ignore[index]
        f"(filter_coefficient {c.filter_coefficient:g}): diverges"
        for c in failing) or (
        f"every exported axis stable at {rate:g} Hz with filter_coefficient "
        f"{filter_coefficient:g} (largest spectral radius "
        f"{against(max(c.contact_radius or 0.0 for c in judged), 1.0)} in contact)")
    return tuple(checks), DesignVerdict(name, reason, not failing)


def _header(verdicts: Sequence[DesignVerdict], comment: str) -> str:
    lines = []
    for v in verdicts:
        state = {True: "pass", False: "FAIL", None: "not judged"}[v.passed]
        lines.append(f"{comment} impedtool {v.analysis}: {state} ({v.reason})")
    if any(v.passed is False for v in verdicts):
        lines.insert(0, f"{comment} WARNING: the spec's design FAILS impedtool's analyses; this "
                        "file runs a failing design")
    return "".join(f"{line}\n" for line in lines)


def _merged_text(request: ExportOptions, export_text: str, params: dict[str, object],
                 designed: Sequence[bool]) -> tuple[str, str, tuple[str, ...], tuple[str, ...]]:
    """The --base file with the exported admittance values written into it, round-trip: its
    comments, order, flow style and quoting kept (ruamel.yaml), read as ROS 2 reads a
    parameter file (YAML 1.1: ``yes`` is a bool, and stays one), the spec's undesigned axes
    left as the file has them. Returns the text, the controller's key, the required
    parameters still missing, and every value changed."""
    import io

    from ruamel.yaml import YAML
    from ruamel.yaml.error import YAMLError

    from impedtool.spec.yamlpos import MAX_FILE_BYTES, read_regular_file

    assert request.base is not None
    # Read again for the round trip, once _base_parameters has held it to the loader's bounds
    # (size, depth, aliases).
    raw = read_regular_file(request.base, MAX_FILE_BYTES)
    reader = YAML()
    reader.version = (1, 1)  # as rcl_yaml_param_parser (libyaml): yes/no/on/off are bools
    reader.preserve_quotes = True
    try:
        document = reader.load(raw)
    except YAMLError as exc:
        raise ExportRefusedError(f"not YAML: {str(exc).splitlines()[0]}") from None
    merged, name, missing, changes = merge_into_base(document, params,
                                                     request.controller_name, designed)
    writer = YAML()  # no %YAML directive written: bools are written true/false
    writer.preserve_quotes = True
    writer.width = 4096
    out = io.StringIO()
    writer.dump(merged, out)
    header = "".join(line + "\n" for line in export_text.splitlines()
                     if line.startswith("#") and "overlay" not in line.lower()
                     and "--param-file" not in line)
    text = (header + f"# The admittance block of {resolve.display_path(request.base)}, "
            "merged: its other parameters and comments kept, each changed value listed by "
            "`impedtool export`.\n" + out.getvalue())
    return text, name, missing, changes


def export_spec(loaded: LoadedSpec, request: ExportOptions, judge_design: bool = True
                ) -> ExportResult:
    """:func:`run` on a loaded spec; ``judge_design`` False leaves out derive and stability
    (`check` judges them with its own rules)."""
    from impedtool.evaluation.stability import require_analysable_delay

    require_analysable_delay(loaded)
    designs = designs_of(loaded)
    # The --base file read once, its bounds and positions checked: the rate and the filter
    # coefficient come from it, and the merge writes into it.
    base = _base_parameters(request)
    target, rate, rate_source = _target_and_rate(request, loaded, base)
    update: tuple[UpdateCheck, ...] = ()
    inputs = ExportInputs(target, designs, rate, rate_source,
                          str(request.base) if request.base is not None else None)
    # The spec as the file names it: relative to its repository, the same from any checkout.
    source = resolve.display_path(Path(loaded.file))
    try:
        if target == "ros2-admittance":
            assert rate is not None
            export, update = ros2_admittance(
                designs, source, rate, rate_source=rate_source, min_mass=request.min_mass,
                controller=request.controller_name or "admittance_controller")
        elif target == "iiwa":
            export = iiwa(designs, source)
        elif target == "crisp":
            export = crisp(designs, source)
        else:
            export = franka(designs, source)
    except ExportRefusedError as exc:
        return CommandResult("export", loaded.file, ExportInputs(target),
                             ExportRefusal(str(exc)), False, (f"refused: {loaded.file}: {exc}",),
                             (Finding("results.refused", str(exc)),))
    verdicts = _design_verdicts(loaded) if judge_design else []
    torque: tuple[TorqueLoopCheck, ...] = ()
    if target in ("franka", "iiwa", "crisp"):
        torque, torque_verdict = _torque_loop(loaded, target, export.departures, rate)
        verdicts.append(torque_verdict)
    contact: tuple[AdmittanceContactCheck, ...] = ()
    filter_note = None
    if target == "ros2-admittance":
        assert rate is not None
        coefficient, filter_source = _filter_coefficient(request, base)
        contact, contact_verdict = _admittance_in_contact(loaded, export.departures, rate,
                                                          coefficient, filter_source)
        verdicts.append(contact_verdict)
        filter_note = f"wrench filter_coefficient {coefficient:g} ({filter_source})"
    text = export.text
    controller_name = request.controller_name if target == "ros2-admittance" else None
    missing: tuple[str, ...] = ()
    changes: tuple[str, ...] = ()
    if request.base is not None:
        flags = export.parameters.get("selected_axes")
        designed = [bool(v) for v in flags] if isinstance(flags, list) else None
        try:
            text, controller_name, missing, changes = _merged_text(
                request, export.text, export.parameters, designed or [True] * 6)
        except ExportRefusedError as exc:
            raise UsageError("--base", f"{request.base}: {exc}") from None
    comment = "//" if target == "iiwa" else "#"
    text = _header(verdicts, comment) + text
    notes = list(export.warnings)
    skipped = unexported_axes(loaded)
    if skipped:
        notes.append(f"{' '.join(skipped)}: the spec gives no stiffness there, so the export "
                     f"leaves {'them' if len(skipped) > 1 else 'it'} unselected (the controller's "
                     "own value stays)")
    if target == "franka":
        notes.append(FRANKA_ROS2_NOTE)
    if rate_source is not None:
        notes.append(f"judged at {rate:g} Hz ({rate_source})")
    if filter_note is not None:
        notes.append(filter_note)
    notes += [f"--base: {c}" for c in changes]
    if missing:
        notes.append("the merged file still lacks parameters the controller requires: "
                     + ", ".join(missing))
    for v in verdicts:
        if v.passed is False:
            notes.append(f"{v.analysis} fails: {v.reason}")
        elif v.passed is None:
            notes.append(f"{v.analysis} not judged: {v.reason}")
    failing = [d for d in export.departures if d.worst_relative > request.tolerance]
    for d in failing:
        notes.append(f"axis {d.axis}: exported K {d.stiffness_exported:.4g} (spec "
                     f"{d.stiffness_spec:.4g}), B {d.damping_exported:.4g} (spec "
                     f"{d.damping_spec:.4g}): departs by {d.worst_relative:.1%}")
    diverging = [u for u in update if not u.stable]
    for u in diverging:
        notes.append(f"axis {u.axis}: the controller's update diverges at {u.rate / RATE_MARGIN:g} Hz "
                     f"(spectral radius {against(u.spectral_radius_at_margin, 1.0)} with mass "
                     f"{u.mass:.4g})")
    findings = [Finding(f"results.departures[{export.departures.index(d)}]",
                        f"axis {d.axis}: departs from the spec by {d.worst_relative:.1%}")
                for d in failing]
    findings += [Finding(f"results.update[{update.index(u)}]",
                         f"axis {u.axis}: the update diverges at {u.rate / RATE_MARGIN:g} Hz")
                 for u in diverging]
    findings += [Finding(f"results.design[{i}]", f"{v.analysis}: {v.reason}")
                 for i, v in enumerate(verdicts) if v.passed is False]
    # A torque-controller target whose loop cannot be judged from the spec (a position-based
    # design, no environment) runs gains nobody has shown stable: not a pass.
    unjudged = [(i, v) for i, v in enumerate(verdicts)
                if v.passed is None and v.analysis.endswith("torque loop")]
    for i, v in unjudged:
        notes.append(f"{v.analysis}: the exported gains' loop is not shown stable, so the "
                     "export does not pass")
        findings.append(Finding(f"results.design[{i}]", f"{v.analysis} not judged: {v.reason}"))
    if missing:
        findings.append(Finding("results.missing_parameters", "the merged file lacks "
                                + ", ".join(missing)))
    faithful = not failing and not diverging and not missing
    passed = False if unjudged else overall([faithful, *(v.passed for v in verdicts)])
    return CommandResult("export", loaded.file, inputs,
                         ExportResults(target, export.parameters, export.departures,
                                       request.tolerance, update, tuple(verdicts), torque,
                                       contact, controller_name, missing, changes, text),
                         passed, tuple(notes), tuple(findings))


