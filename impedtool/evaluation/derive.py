"""A spec's force limits and jamming judged on its own design (the `derive` analyses), and
`design`'s recommendation reported beside it."""

from __future__ import annotations

import math
from dataclasses import replace

from impedtool.analysis.requirements import (
    RecommendedAxis,
    RequirementsReport,
    analyse,
    judged_geometry,
    range_notes,
)
from impedtool.core.records import Axis, TaskDesign
from impedtool.core.result import CommandResult, Finding
from impedtool.evaluation.response import spec_responses
from impedtool.evaluation.stability import judge_design_stability, require_analysable_delay
from impedtool.spec import LoadedSpec, resolve

DeriveResult = CommandResult[TaskDesign, RequirementsReport]


def derive_spec(loaded: LoadedSpec) -> DeriveResult:
    """Every derive analysis on one spec, with the verdict and the notes that explain it."""
    require_analysable_delay(loaded)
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
    if report.insertion is not None and report.insertion.capture is not None:
        capture = report.insertion.capture
        checks.append(capture.passed)
        if not capture.passed:
            notes.append(f"the chamfer does not capture the peg: {capture.shortfall()}: the "
                         "peg's corner lands on the flat face beside it, and no impedance guides "
                         "it in (figure 4-2); the jamming ratios below assume it is captured")
            findings.append(Finding("results.insertion.capture", notes[-1]))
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
    stability, verdict = judge_design_stability(loaded, notes, findings)
    if verdict is not None:
        checks.append(verdict)
    responses = spec_responses(loaded)
    undecided = False
    if responses.axes or responses.unjudged:
        notes.extend(responses.notes)
        axes = dict(report.axes)
        for axis, cases in responses.axes.items():
            axes[axis] = replace(axes[axis], response=cases)
            for case, judged in cases.items():
                checks.append(judged.passed is True)
                undecided = undecided or judged.passed is None
                if judged.passed is not True:
                    verdict_word = "undecided" if judged.passed is None else "not met"
                    notes.append(f"{axis} {case} response {verdict_word}: "
                                 + "; ".join(judged.problems))
                    if judged.passed is False:
                        findings.append(Finding(f"results.axes.{axis}.response.{case}",
                                                notes[-1]))
        if responses.unjudged:
            checks.append(False)
            undecided = True
        report = replace(report, axes=axes)
    report, design_notes = _recommendation(loaded, replace(report, stability=stability))
    notes.extend(design_notes)
    if not checks:
        notes.append("nothing judged: the spec gives no force limit with an error bound, no "
                     "insertion with a design on both of its axes, and no loop with a design")
    if checks and not all(checks) and not findings:
        findings.append(Finding("results", "no design meets the jamming conditions"))
    return CommandResult("derive", loaded.file, inputs, report, all(checks) if checks else None,
                         tuple(notes), tuple(findings),
                         inconclusive=undecided and not findings and not all(checks))


def _recommendation(loaded: LoadedSpec, report: RequirementsReport
                    ) -> tuple[RequirementsReport, list[str]]:
    """`design`'s recommendation (the largest smallest margin over every constraint, at the
    worst end of the ranges), as derive shows it; with the notes on what it could not do."""
    from impedtool.analysis.design import solve
    from impedtool.evaluation.design import build_problem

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


