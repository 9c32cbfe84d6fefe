"""A spec's design as a controller's parameters (:mod:`impedtool.analysis.export_targets`), with
the verdicts of the tool's own analyses on the design it exports."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from impedtool.analysis.export_targets import (
    FRANKA_RATE,
    FRANKA_ROS2_NOTE,
    RATE_MARGIN,
    AxisDesign,
    Departure,
    ExportRefusedError,
    TorqueLoopCheck,
    UpdateCheck,
    franka,
    iiwa,
    merge_into_base,
    ros2_admittance,
    torque_loop_checks,
)
from impedtool.analysis.stability.analysis import judged
from impedtool.core.errors import BoundError, SpecError, UsageError
from impedtool.core.jsonfields import figure_data, omitted_when_none
from impedtool.core.records import Axis, Impedance
from impedtool.core.result import CommandResult, Finding, overall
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
    controller_name: str | None = omitted_when_none()
    missing_parameters: tuple[str, ...] = ()
    """ros2-admittance with --base: required controller parameters the merged file lacks."""
    text: str = figure_data("")
    """The parameter file the target loads."""


@dataclass(frozen=True)
class ExportRefusal:
    refused: str


ExportResult = CommandResult[ExportInputs, ExportResults | ExportRefusal]


RATE_NEEDED = ("the controller integrates the admittance with one explicit step per update, "
               "which diverges when the step is too long for the mass it is given")


def _target_and_rate(request: ExportOptions, loaded: LoadedSpec
                     ) -> tuple[str, float | None, str | None]:
    section = loaded.spec.export
    target = request.target or (section.target if section is not None else None)
    if target is None:
        raise UsageError("--to", f"{loaded.file}: expected --to (ros2-admittance, iiwa or "
                                 "franka) or the spec's export.target")
    if request.rate is not None:
        return target, request.rate, "--rate"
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
    arms = resolve.manipulator_axes(loaded)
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
    loops = resolve.contact_loops(loaded, None, control)
    gains = {d.axis: (d.stiffness_exported, d.damping_exported) for d in departures}
    st = loaded.spec.stability
    checks = torque_loop_checks(loops, gains, rate,
                                st.required_stiffness_margin if st is not None else None)
    if not checks:
        return (), DesignVerdict(name, "no exported axis has a loop", None)
    failing = [c for c in checks if not c.passed]
    reason = "; ".join(
        f"axis {c.axis}: K = {c.stiffness:.4g}, D = {c.damping:.4g} "
        + ("unstable" if not c.stable else f"stiffness margin {c.stiffness_margin:.4g} below "
           f"the required {c.required_stiffness_margin:g}") + f" at {rate:g} Hz"
        for c in failing) or f"every exported axis stable at {rate:g} Hz"
    return checks, DesignVerdict(name, reason, not failing)


def _header(verdicts: Sequence[DesignVerdict], comment: str) -> str:
    lines = []
    for v in verdicts:
        state = {True: "pass", False: "FAIL", None: "not judged"}[v.passed]
        lines.append(f"{comment} impedtool {v.analysis}: {state} ({v.reason})")
    if any(v.passed is False for v in verdicts):
        lines.insert(0, f"{comment} WARNING: the spec's design FAILS impedtool's analyses; this "
                        "file runs a failing design")
    return "".join(f"{line}\n" for line in lines)


def _merged_text(request: ExportOptions, export_text: str, params: dict[str, object]
                 ) -> tuple[str, str, tuple[str, ...]]:
    import yaml

    from impedtool.spec.yamlpos import load_yaml

    assert request.base is not None
    base = load_yaml(request.base).data
    merged, name, missing = merge_into_base(base, params, request.controller_name)
    header = "".join(line + "\n" for line in export_text.splitlines()
                     if line.startswith("#") and "overlay" not in line.lower()
                     and "--param-file" not in line)
    text = (header + f"# The admittance block of {request.base}, merged (its other parameters "
            "kept; its comments are not).\n" + yaml.safe_dump(merged, sort_keys=False))
    return text, name, missing


def export_spec(loaded: LoadedSpec, request: ExportOptions, judge_design: bool = True
                ) -> ExportResult:
    """:func:`run` on a loaded spec; ``judge_design`` False leaves out derive and stability
    (`check` judges them with its own rules)."""
    from impedtool.evaluation.stability import require_analysable_delay

    require_analysable_delay(loaded)
    designs = designs_of(loaded)
    target, rate, rate_source = _target_and_rate(request, loaded)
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
        else:
            export = franka(designs, source)
    except ExportRefusedError as exc:
        return CommandResult("export", loaded.file, ExportInputs(target),
                             ExportRefusal(str(exc)), False, (f"refused: {loaded.file}: {exc}",),
                             (Finding("results.refused", str(exc)),))
    verdicts = _design_verdicts(loaded) if judge_design else []
    torque: tuple[TorqueLoopCheck, ...] = ()
    if target in ("franka", "iiwa"):
        torque, torque_verdict = _torque_loop(loaded, target, export.departures, rate)
        verdicts.append(torque_verdict)
    text = export.text
    controller_name = request.controller_name if target == "ros2-admittance" else None
    missing: tuple[str, ...] = ()
    if request.base is not None:
        try:
            text, controller_name, missing = _merged_text(request, export.text,
                                                          export.parameters)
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
                     f"(spectral radius {u.spectral_radius_at_margin:.4g} with mass {u.mass:.4g})")
    findings = [Finding(f"results.departures[{export.departures.index(d)}]",
                        f"axis {d.axis}: departs from the spec by {d.worst_relative:.1%}")
                for d in failing]
    findings += [Finding(f"results.update[{update.index(u)}]",
                         f"axis {u.axis}: the update diverges at {u.rate / RATE_MARGIN:g} Hz")
                 for u in diverging]
    findings += [Finding(f"results.design[{i}]", f"{v.analysis}: {v.reason}")
                 for i, v in enumerate(verdicts) if v.passed is False]
    if missing:
        findings.append(Finding("results.missing_parameters", "the merged file lacks "
                                + ", ".join(missing)))
    faithful = not failing and not diverging and not missing
    passed = overall([faithful, *(v.passed for v in verdicts)])
    return CommandResult("export", loaded.file, inputs,
                         ExportResults(target, export.parameters, export.departures,
                                       request.tolerance, update, tuple(verdicts), torque,
                                       controller_name, missing, text),
                         passed, tuple(notes), tuple(findings))


