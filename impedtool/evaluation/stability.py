"""A spec's loops with its own requirements through :mod:`impedtool.analysis.stability`
(shared by `stability`, `check`, `export` and `design`)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from impedtool.analysis.stability.analysis import (
    Coupling,
    DualArmSetup,
    StabilityInputs,
    StabilityOptions,
    StabilityReport,
    analyse,
)
from impedtool.core.errors import BoundError, SpecError
from impedtool.core.parallel import Progress
from impedtool.core.records import Axis, Controller
from impedtool.core.result import CommandResult, Finding
from impedtool.evaluation import robot as spec_robot
from impedtool.spec import LoadedSpec, resolve

StabilityResult = CommandResult[StabilityInputs, StabilityReport]


def require_analysable_delay(loaded: LoadedSpec, control: Controller | None = None) -> None:
    """Refuse, before any work and at `manipulator.delay`'s position, a delay beyond what the
    stability analysis answers in bounded work (the bound `stability` applies): `derive`,
    `design`, `simulate`, `export` and `check` apply it too, so that none runs for minutes on a
    delay with a forgotten unit."""
    from impedtool.analysis.stability.analysis import require_bounded
    from impedtool.analysis.stability.models import contact_model

    spec = loaded.spec
    if spec.manipulator is None or spec.environment is None or (
            spec.manipulator.axes is None and spec.robot is None):
        return
    control = resolve.controller(loaded) if control is None else control
    try:
        loops = spec_robot.contact_loops(loaded, None, control)
    except SpecError:
        return  # incomplete models: each command says so where it needs them
    for axis, loop in loops.items():
        try:
            require_bounded(axis, contact_model(loop), (), control.sample_period)
        except BoundError as exc:
            delay = loop.arm.delay
            hint = (f"; a unit missing? {delay:g} with no unit is {delay:g} s (write "
                    f"'{delay:g} ms' for milliseconds)" if delay >= 1.0 else "")
            raise SpecError([loaded.problem(("manipulator", "delay"),
                                            f"{exc.message()}{hint}")]) from None


def spec_analysis(loaded: LoadedSpec, axis: Axis | None, options: StabilityOptions,
                  progress: Progress | None = None, control: Controller | None = None
                  ) -> tuple[StabilityInputs, StabilityReport]:
    """The stability analysis of a spec's loops with its own requirements (also `check`'s),
    under ``control`` (default: the spec's controller section)."""
    control = resolve.controller(loaded) if control is None else control
    require_analysable_delay(loaded, control)
    loops = spec_robot.contact_loops(loaded, axis, control)
    designs = {a: resolve.stability_design(loaded, a) for a in loops}
    st = loaded.spec.stability
    if st is not None:
        options = replace(options, required_stiffness_margin=st.required_stiffness_margin,
                          required_delay_margin=st.required_delay_margin,
                          spec_dampings=tuple(st.damping) if st.damping else None)
    dual = None
    if loaded.spec.dual_arm is not None:
        dual_loops = resolve.dual_arm_loops(loaded, axis)
        coupling = loaded.spec.dual_arm.coupling
        dual = DualArmSetup(Coupling(coupling.stiffness, coupling.damping), dual_loops,
                            {a: resolve.stability_design(loaded, a) for a in dual_loops},
                            unjudged=_dual_arm_unjudged(control))
    inputs, report = analyse(loops, designs, options, dual, progress)
    if loaded.spec.robot is not None:
        from impedtool.evaluation.workspace import spec_workspace

        report = replace(report, robot=spec_workspace(loaded, loops, designs, options, progress))
    return inputs, report


def _dual_arm_unjudged(control: Controller) -> str | None:
    if control.sampled:
        return ("the dual-arm loop is analysed in continuous time only; its sampled-data "
                "stability at the controller's period is not computed, so it is not judged as met")
    if control.torque_based:
        return ("the dual-arm loop is the report's position-based one; with a torque-based "
                "controller it is not judged as met")
    return None


def _failed_designs(report: StabilityReport) -> list[tuple[str, str, Any]]:
    """Every design that failed: its place in the JSON report, its axis as a reader names it
    ("x", "dual arm x"), and the design."""
    out = []
    sections: list[tuple[str, str, Any]] = [(f"results.axes.{a}", str(a), e)
                                            for a, e in report.axes.items()
                                            if report.per_axis_judged]
    if report.dual_arm is not None:
        sections += [(f"results.dual_arm.axes.{a}", f"dual arm {a}", e)
                     for a, e in report.dual_arm.axes.items()]
    for where, label, entry in sections:
        each = entry.design_at_each_delay
        designs = ([(f"{where}.design_at_each_delay[{i}]", d) for i, d in enumerate(each)]
                   if each is not None else [(f"{where}.design", entry.design)])
        out += [(path, label, d) for path, d in designs if d is not None and not d.passed]
    return out


def robot_findings(report: StabilityReport, prefix: str = "results") -> list[Finding]:
    """Every pose of a workspace where the design fails, and every coupled check that is not
    stable, at its place in the JSON report (under ``prefix``)."""
    robot = report.robot
    if robot is None:
        return []
    out = [Finding(f"{prefix}.robot.poses[{i}]", f"pose {p.index} "
                   f"({', '.join(f'{q:.4g}' for q in p.configuration)} rad): "
                   + ("; ".join(p.problems) or "the design fails"))
           for i, p in enumerate(robot.poses) if not p.passed]
    for i, c in enumerate(robot.coupled):
        if c.stable is not True:
            state = "undecided" if c.stable is None else "unstable"
            out.append(Finding(f"{prefix}.robot.coupled[{i}]", (
                f"pose {c.pose}: the coupled loop (the full Cartesian inertia) is {state} "
                f"({c.method})" + (f"; {c.note}" if c.note else ""))))
    return out


def design_findings(report: StabilityReport) -> tuple[Finding, ...]:
    """Every design that failed, at its place in the JSON report."""
    return tuple([Finding(path, "; ".join(d.problems) or "the design fails")
                  for path, _, d in _failed_designs(report)] + robot_findings(report))


def design_stability(loaded: LoadedSpec) -> StabilityReport | SpecError | None:
    """The spec's own design on its loops, at its own delay, rate and required margins: the one
    stability verdict `derive`, `check` and `export` give. None where the spec has no
    manipulator and design to analyse; the SpecError where its models are incomplete. A delay
    beyond the analysable bound raises its BoundError (bad input, refused before any work)."""
    from impedtool.analysis.stability.analysis import StabilityOptions

    spec = loaded.spec
    if ((spec.manipulator is None or spec.manipulator.axes is None) and spec.robot is None) \
            or spec.impedance is None:
        return None
    designs = resolve.designs(loaded)
    dampings = sorted({v.damping for v in designs.values()
                       if v.damping and v.stiffness is not None})
    if not dampings:
        return None
    try:
        return spec_analysis(loaded, None, StabilityOptions(dampings=tuple(dampings)))[1]
    except SpecError as exc:
        return exc


def judge_design_stability(loaded: LoadedSpec, notes: list[str], findings: list[Finding]
                      ) -> tuple[StabilityReport | None, bool | None]:
    """:func:`design_stability` as a command adds it to its verdict (`derive`, `simulate`,
    `design`): the report and its verdict, with a note and a finding (at its place under
    ``results.stability``) per failed requirement; (None, None) where the spec has no loop
    with a design, or models too incomplete for one (then a note says so)."""
    found = design_stability(loaded)
    if found is None:
        return None, None
    if isinstance(found, SpecError):
        # Models too incomplete for a loop (a manipulator with no environment): not a verdict
        # either way; `stability` refuses such a spec, and `check` reports where.
        notes += [f"stability not judged: {p.path}: {p.problem}" for p in found.problems]
        return None, None
    for where, label, design in _failed_designs(found):
        notes.append(f"{label}: the spec's design B = {design.damping:.4g}, K = "
                     f"{design.stiffness:.4g} fails on the loop: "
                     + ("; ".join(design.problems) or "unstable"))
        findings.append(Finding(where.replace("results.", "results.stability.", 1), notes[-1]))
    for finding in robot_findings(found, "results.stability"):
        notes.append(finding.message)
        findings.append(finding)
    return found, found.passed
