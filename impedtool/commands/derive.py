"""`impedtool derive`: force-limit bounds, jamming conditions and a recommended design.

Request, run and rendering of the command; the analysis is :func:`impedtool.requirements.analyse`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from impedtool.commands.result import CommandResult, Finding
from impedtool.records import Axis, TaskDesign
from impedtool.requirements import RecommendedAxis, RequirementsReport, analyse
from impedtool.spec import LoadedSpec, load_specs, resolve

if TYPE_CHECKING:
    from rich.console import Console

DeriveResult = CommandResult[TaskDesign, RequirementsReport]


@dataclass(frozen=True)
class DeriveRequest:
    specs: tuple[Path, ...]


def run(request: DeriveRequest) -> list[DeriveResult]:
    return [derive_spec(loaded) for loaded in load_specs(request.specs)]


def derive_spec(loaded: LoadedSpec) -> DeriveResult:
    """Every derive analysis on one spec, with the verdict and the notes that explain it."""
    inputs = resolve.task_design(loaded)
    report = analyse(inputs)
    notes: list[str] = []
    findings: list[Finding] = []
    checks: list[bool] = []
    unjudged = []
    for axis, bounds in report.axes.items():
        task = inputs.task[axis]
        if bounds.within_force_limit is not None:
            checks.append(bounds.within_force_limit)
            if not bounds.within_force_limit:
                u = axis.units
                notes.append(f"{axis}: peak {u.force_name} {bounds.peak_force:.4g} {u.force} "
                             f"exceeds the limit {task.force_limit:.4g} {u.force} "
                             "(J da + B dv + K dx <= F, eq. 4-6)")
                findings.append(Finding(f"results.axes.{axis}", notes[-1]))
        elif axis in inputs.impedance:
            unjudged.append(axis)
    if unjudged:
        notes.append(f"{' '.join(unjudged)}: no force limit and error bound, so the design's "
                     "peak force is not judged there")
    if report.insertion is not None and inputs.insertion is not None:
        ins = report.insertion
        analysis = ins.analysis
        if analysis.min_stiffness_ratio is None:
            notes.append(
                f"friction {inputs.insertion.friction:g} >= cot(chamfer angle) = "
                f"{analysis.friction_limit:.4g}: every design jams on the chamfer")
            checks.append(False)
            findings.append(Finding("results.insertion", notes[-1]))
        if analysis.chamfer_ok is not None and analysis.slot_ok is not None:
            checks.extend([analysis.chamfer_ok, analysis.slot_ok])
            mu = inputs.insertion.friction
            if not analysis.chamfer_ok:
                notes.append(
                    f"jams on the chamfer: friction {mu:g} above the design's maximum "
                    f"{analysis.max_friction:.4g}; K_{ins.insertion_axis}/K_{ins.lateral_axis} = "
                    f"{analysis.stiffness_ratio:.4g} needs to be at least "
                    f"{analysis.min_stiffness_ratio or math.inf:.4g} (eq. 4-16)")
                findings.append(Finding("results.insertion", notes[-1]))
            if not analysis.slot_ok:
                notes.append(
                    f"jams in the slot: friction {mu:g} above the design's maximum "
                    f"{analysis.slot_max_friction:.4g}; K_{ins.insertion_axis}/"
                    f"K_{ins.lateral_axis} needs to be at least "
                    f"{analysis.min_slot_stiffness_ratio:.4g}")
                findings.append(Finding("results.insertion", notes[-1]))
        elif inputs.impedance:
            notes.append(f"the design needs stiffness on both {ins.insertion_axis} and "
                         f"{ins.lateral_axis} for the jamming checks")
    if not inputs.impedance:
        if report.recommended is None:
            checks.append(False)
        elif not report.recommended:
            notes.append("no axis has both a force limit and a position error: nothing to derive")
    if not checks:
        notes.append("nothing judged: the spec gives no force limit with an error bound, and "
                     "no insertion with a design on both of its axes")
    report, unstable = _judge_recommendation(loaded, report)
    for axis, rec in unstable.items():
        u = axis.units
        notes.append(f"{axis}: the recommended K = {rec.stiffness:.4g} {u.stiffness}, B = "
                     f"{rec.damping:.4g} {u.damping} is unstable with the spec's manipulator "
                     f"and environment (K_min = {rec.stiffness_min or 0:.4g} {u.stiffness} at "
                     "this B): not a usable recommendation; see `impedtool stability`")
    if checks and not all(checks) and not findings:
        findings.append(Finding("results", "no design meets the jamming conditions"))
    return CommandResult("derive", loaded.file, inputs, report, all(checks) if checks else None,
                         tuple(notes), tuple(findings))


def _judge_recommendation(loaded: LoadedSpec, report: RequirementsReport
                          ) -> tuple[RequirementsReport, dict[Axis, RecommendedAxis]]:
    """The recommended design on each axis against the spec's own loop (where it has one):
    the stiffest design within the force limits may be one the manipulator cannot hold."""
    from dataclasses import replace

    from impedtool.errors import SpecError
    from impedtool.stability.loops import contact_slices

    if not report.recommended or loaded.spec.manipulator is None:
        return report, {}
    try:
        loops = resolve.contact_loops(loaded, None)
    except SpecError:
        return report, {}
    judged = dict(report.recommended)
    unstable = {}
    for axis, rec in report.recommended.items():
        loop = loops.get(axis)
        if loop is None or not rec.damping > 0:
            continue
        # The labelled stable intervals at its damping decide it; no second root count.
        (slice_,) = contact_slices(loop, loop.arm.delay, [rec.damping])
        stable = any(lo <= rec.stiffness < hi for lo, hi in slice_.stable_intervals)
        judged[axis] = replace(rec, stable=stable, stiffness_min=slice_.stiffness_min)
        if not stable:
            unstable[axis] = judged[axis]
    return replace(report, recommended=judged), unstable


def render(results: Sequence[DeriveResult], console: Console) -> None:
    """Full tables for one spec; a summary row per spec for several."""
    from impedtool.report.console import render_summary

    if len(results) == 1:
        _render_one(results[0], console)
        return

    def insertion(name: str) -> Any:
        return lambda r: getattr(r.results.insertion.analysis, name) if r.results.insertion else None

    def force_ok(r: DeriveResult) -> bool | None:
        verdicts = [a.within_force_limit for a in r.results.axes.values()
                    if a.within_force_limit is not None]
        return all(verdicts) if verdicts else None

    render_summary(results, console, [
        ("force ok", force_ok),
        ("K_ins/K_lat", insertion("stiffness_ratio")),
        ("min ratio", insertion("required_stiffness_ratio")),
        ("max friction", insertion("max_friction")),
        ("chamfer ok", insertion("chamfer_ok")),
        ("slot ok", insertion("slot_ok")),
    ])


def _render_one(result: DeriveResult, console: Console) -> None:
    from impedtool.records import Impedance
    from impedtool.report.console import fmt, pairs_table, print_header, print_notes, table

    print_header(result, console)
    inputs, report = result.inputs, result.results
    # One table per kind of axis, so that every header carries its own units (torques on
    # rotational axes).
    for rotational in (False, True):
        axes = [a for a in report.axes if a.rotational == rotational]
        if not axes:
            continue
        u = axes[0].units
        rows = []
        for axis in axes:
            bounds = report.axes[axis]
            task = inputs.task[axis]
            design = inputs.impedance.get(axis, Impedance())
            rows.append([
                axis, fmt(task.force_limit), fmt(task.max_position_error),
                fmt(task.max_velocity_error), fmt(task.max_acceleration_error),
                fmt(bounds.stiffness_max), fmt(bounds.damping_max), fmt(bounds.inertia_max),
                fmt(design.stiffness), fmt(design.damping), fmt(design.inertia),
                fmt(bounds.peak_force), fmt(bounds.force_margin),
                fmt(bounds.within_force_limit)])
        kind = "Torque" if rotational else "Force"
        console.print(table(
            f"{kind}-limit bounds (eqs. 4-3 to 4-6), {'rotational' if rotational else 'translational'} axes",
            ["axis", f"{'T_M' if rotational else 'F_M'} [{u.force}]", f"dx [{u.position}]",
             f"dv [{u.velocity}]", f"da [{u.acceleration}]", f"K_max [{u.stiffness}]",
             f"B_max [{u.damping}]", f"J_max [{u.inertia}]", f"K [{u.stiffness}]",
             f"B [{u.damping}]", f"J [{u.inertia}]", f"peak [{u.force}]",
             f"margin [{u.force}]", "ok"],
            rows, console))
    if report.insertion is not None:
        ins, a = report.insertion, report.insertion.analysis
        console.print(pairs_table("Chamfered insertion (section 4.1.2)", [
            ("insertion / lateral axis", f"{ins.insertion_axis} / {ins.lateral_axis}"),
            ("geometry factor Y_mis/(Z_R-Z_D)", a.geometry_factor),
            ("friction limit cot(theta)", a.friction_limit),
            ("min K_ins/K_lat, chamfer (eq. 4-16)", a.min_stiffness_ratio),
            ("min K_ins/K_lat, slot", a.min_slot_stiffness_ratio),
            ("design K_ins/K_lat", a.stiffness_ratio),
            ("design max friction, chamfer", a.max_friction),
            ("design max friction, slot", a.slot_max_friction),
            ("chamfer margin F_T - F_mu [N]", a.chamfer_margin),
            ("slot margin [N]", a.slot_margin),
            ("chamfer ok", a.chamfer_ok),
            ("slot ok", a.slot_ok),
        ], console))
    rec = report.recommended
    if rec:
        console.print(table(
            "Recommended design: stiffest within force limits and jamming ratio",
            ["axis", "K", "B", "J", "peak", "margin", "limited by", "stable with the loop"],
            ([a, f"{fmt(r.stiffness)} {a.units.stiffness}", f"{fmt(r.damping)} {a.units.damping}",
              f"{fmt(r.inertia)} {a.units.inertia}",
              f"{fmt(r.peak_force)} {a.units.force}" if r.peak_force is not None else "-",
              f"{fmt(r.force_margin)} {a.units.force}" if r.force_margin is not None else "-",
              r.limited_by, fmt(r.stable)] for a, r in rec.items()), console))
    elif rec is None:
        console.print("Recommended design: none (no stiffness ratio avoids jamming)")
    print_notes(result, console)
