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
from impedtool.requirements import (
    RecommendedAxis,
    RequirementsReport,
    analyse,
    judged_geometry,
    range_notes,
)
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
    geometry = judged_geometry(inputs)
    notes: list[str] = (range_notes(inputs.insertion, inputs.insertion_ranges)
                        if inputs.insertion is not None else [])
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
    if report.insertion is not None and geometry is not None:
        ins = report.insertion
        analysis = ins.analysis
        if analysis.min_stiffness_ratio is None:
            notes.append(
                f"friction {geometry.friction:g} >= cot(chamfer angle) = "
                f"{analysis.friction_limit:.4g}: every design jams on the chamfer")
            checks.append(False)
            findings.append(Finding("results.insertion", notes[-1]))
        if analysis.chamfer_ok is not None and analysis.slot_ok is not None:
            checks.extend([analysis.chamfer_ok, analysis.slot_ok])
            mu = geometry.friction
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
    report, design_notes = _recommendation(loaded, report)
    notes.extend(design_notes)
    if not checks:
        notes.append("nothing judged: the spec gives no force limit with an error bound, and "
                     "no insertion with a design on both of its axes")
    if checks and not all(checks) and not findings:
        findings.append(Finding("results", "no design meets the jamming conditions"))
    return CommandResult("derive", loaded.file, inputs, report, all(checks) if checks else None,
                         tuple(notes), tuple(findings))


def _recommendation(loaded: LoadedSpec, report: RequirementsReport
                    ) -> tuple[RequirementsReport, list[str]]:
    """`design`'s recommendation (the largest smallest margin over every constraint, at the
    worst end of the ranges), as derive shows it; with the notes on what it could not do."""
    from dataclasses import replace

    from impedtool.commands.design import build_problem
    from impedtool.design import solve

    problem, _, _ = build_problem(loaded)
    # Only the axes something bounds from above (a force limit with a position error, an
    # export cap) and the insertion's: on another axis `design` gives no recommendation, and
    # its stability regions would cost a sampled loop seconds for nothing.
    pair = ((problem.jamming.axes.insertion, problem.jamming.axes.lateral)
            if problem.jamming is not None else ())
    kept = {a: p for a, p in problem.axes.items()
            if a in pair or p.stiffness_cap is not None or (
                p.task.force_limit is not None and p.task.max_position_error is not None)}
    if not kept:
        return report, []
    solution = solve(replace(problem, axes=kept), detail=False)
    out: dict[Axis, RecommendedAxis] = {}
    notes = []
    for axis, d in solution.axes.items():
        if d.recommended is None or d.margins is None:
            continue
        task = problem.axes[axis].task
        margin = (task.force_limit - d.peak_force
                  if task.force_limit is not None and d.peak_force is not None else None)
        out[axis] = RecommendedAxis(
            d.recommended.k, d.recommended.b, d.recommended.j, d.peak_force, margin,
            ", ".join(d.binding), d.smallest_margin,
            None if d.margins.stability is None else d.margins.stability >= 0,
            d.stiffness_min)
        if d.passed is False:
            failed = ", ".join(f"{n} {v:.3g}" for n, v in d.margins.present().items() if v < 0)
            notes.append(f"{axis}: no design meets every constraint; the best leaves {failed} "
                         "(normalised margins): not a usable recommendation; `impedtool "
                         "design` says what change would make the task feasible")
    if solution.jamming is not None and solution.jamming.required_stiffness_ratio is None:
        return replace(report, recommended=None), notes
    return replace(report, recommended=out), notes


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
            "Recommended design (`impedtool design`: the largest smallest margin)",
            ["axis", "K", "B", "J", "peak", "margin", "smallest margin", "binding",
             "stable with the loop"],
            ([a, f"{fmt(r.stiffness)} {a.units.stiffness}", f"{fmt(r.damping)} {a.units.damping}",
              f"{fmt(r.inertia)} {a.units.inertia}",
              f"{fmt(r.peak_force)} {a.units.force}" if r.peak_force is not None else "-",
              f"{fmt(r.force_margin)} {a.units.force}" if r.force_margin is not None else "-",
              fmt(r.smallest_margin), r.limited_by, fmt(r.stable)] for a, r in rec.items()),
            console))
    elif rec is None:
        console.print("Recommended design: none (no stiffness ratio avoids jamming)")
    print_notes(result, console)
