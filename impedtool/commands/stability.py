"""`impedtool stability`: (B, K) stability boundaries with delay, margins, sweeps, figures.

Request (options checked before any work), run (spec -> loops ->
:mod:`impedtool.analysis.stability.analysis`), and the rendering: tables and the figure, which draws
the curves the analysis computed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from impedtool.analysis.stability.analysis import (
    StabilityOptions,
    SweepSpec,
    analyse,
    judged,
)
from impedtool.analysis.stability.sweep import SWEEP_PARAMETERS
from impedtool.commands import options as opt
from impedtool.core.errors import UsageError
from impedtool.core.numbers import against
from impedtool.core.parallel import Progress
from impedtool.core.records import FILTERS, ArmDynamics, Axis, ContactLoop, Controller, Environment
from impedtool.core.result import CommandResult
from impedtool.spec import load_spec, resolve

if TYPE_CHECKING:
    from rich.console import Console

    from impedtool.analysis.workspace import WorkspaceStability
from impedtool.evaluation.robot import reading_notes
from impedtool.evaluation.stability import StabilityResult, design_findings, spec_analysis

# Built-in default: a manipulator like the report's testbed (Jm = 10 kg, Bm = 600 N*s/m,
# Km = 8000 N/m: natural frequency sqrt(Km/Jm) = 28.3 rad/s = 4.5 Hz) against the
# spring fixture of section 5.1.1 (50 lbf/in = 8756 N/m), with the testbed's 0.09 s delay.
DEFAULT_LOOP = ContactLoop(ArmDynamics(inertia=10.0, damping=600.0, stiffness=8000.0, delay=0.09),
                           Environment(stiffness=8756.35))
DEFAULT_AXIS = Axis.Z

MAX_DAMPINGS = 100_000
"""Rows of a boundary table (a damping range): bounded before any work. The analysis is
linear in them (about 4 us and a few hundred bytes each, the testbed loop); the bound keeps
the JSON report and the printed table to tens of megabytes."""
MAX_SWEEP = 5_000
"""Points of a sweep."""


@dataclass(frozen=True)
class StabilityRequest:
    spec: Path | None
    axis: Axis | None
    options: StabilityOptions
    plot: Path | None = None
    observed: Path | None = None
    """A CSV of measured (B, K, stable) points to compare with the boundary and draw."""
    sample_period: float | None = None
    """Overrides the spec's controller.sample_period (s)."""
    filter: str | None = None
    """Overrides the spec's controller.filter."""

    @classmethod
    def from_options(cls, spec: Path | None, axis: str | None = None, delay: str | None = None,
                     damping: str | None = None, damping_range: str | None = None,
                     sweep: str | None = None, jobs: int | None = None,
                     plot: str | None = None, sample_period: str | None = None,
                     filter_name: str | None = None,
                     observed: Path | None = None) -> StabilityRequest:
        delays = dampings = None
        period = None
        if sample_period is not None:
            values = opt.quantities(sample_period, "time", "--sample-period")
            if len(values) != 1 or not values[0] > 0:
                raise UsageError("--sample-period", f"expected one period > 0, got "
                                                    f"'{sample_period}'")
            period = values[0]
        if filter_name is not None and filter_name not in FILTERS:
            raise UsageError("--filter", f"expected one of {', '.join(FILTERS)}, got "
                                         f"'{filter_name}'")
        if delay is not None:
            delays = tuple(opt.quantities(delay, "time", "--delay"))
            if any(t < 0 for t in delays):
                raise UsageError("--delay", "expected delays >= 0")
        if damping is not None and damping_range is not None:
            raise UsageError("--damping", "give --damping or --damping-range, not both")
        if damping is not None:
            dampings = tuple(opt.quantities(damping, "damping", "--damping"))
        if damping_range is not None:
            lo, hi, n = opt.value_range(damping_range, "damping", "--damping-range")
            if lo <= 0:
                raise UsageError("--damping-range", "expected LO > 0 (B = 0 is the neutral edge)")
            if n > MAX_DAMPINGS:
                raise UsageError("--damping-range", f"expected at most {MAX_DAMPINGS} dampings, "
                                                    f"got {n}")
            dampings = tuple(float(v) for v in np.geomspace(lo, hi, n))
        if dampings is not None and any(b <= 0 for b in dampings):
            raise UsageError("--damping", "expected dampings > 0 (B = 0 is the neutral edge)")
        sweep_spec = None
        if sweep is not None:
            name, lo, hi, n = opt.sweep(sweep, {n: p.kind for n, p in SWEEP_PARAMETERS.items()})
            if lo < 0 or (name == "series_stiffness" and lo <= 0):
                raise UsageError("--sweep", f"expected {name} values "
                                            f"{'> 0' if name == 'series_stiffness' else '>= 0'}")
            if name == "delay" and delay is not None:
                raise UsageError("--sweep", "a delay sweep and --delay exclude each other")
            if n > MAX_SWEEP:
                raise UsageError("--sweep", f"expected at most {MAX_SWEEP} points, got {n}")
            sweep_spec = SweepSpec(name, lo, hi, n)
        plot_path = opt.output_path(plot, "--plot", opt.PLOT_SUFFIXES, inputs=[spec, observed])
        options = StabilityOptions(delays=delays, dampings=dampings, sweep=sweep_spec,
                                   jobs=opt.jobs(jobs), figure=plot_path is not None)
        return cls(spec, opt.axis(axis), options, plot_path, observed, period, filter_name)


def run(request: StabilityRequest, progress: Progress | None = None) -> StabilityResult:
    """Boundaries, design margins, sweeps and the dual-arm analysis for one spec (or the default)."""
    if request.observed is not None:
        from impedtool.data.observations import load_observations

        request = replace(request, options=replace(
            request.options, observations=load_observations(request.observed)))
    if request.spec is None:
        loaded = None
        if request.options.sweep is not None and (
                request.options.sweep.parameter == "coupling_stiffness"):
            raise UsageError("--sweep", "coupling_stiffness is the dual arm's; the built-in "
                                        "default has no dual arm")
        if request.filter is not None and request.sample_period is None:
            raise UsageError("--filter", "a filter discretisation needs --sample-period")
        default = replace(DEFAULT_LOOP, controller=Controller(
            sample_period=request.sample_period, filter=request.filter or "backward-euler"))
        inputs, report = analyse({request.axis or DEFAULT_AXIS: default}, {},
                                 request.options, None, progress)
    else:
        loaded = load_spec(request.spec)
        control = resolve.controller(loaded, request.sample_period, request.filter)
        if request.filter is not None and control.sample_period is None:
            raise UsageError("--filter", "a filter discretisation needs a sample period "
                                         "(--sample-period or controller.sample_period)")
        sweep = request.options.sweep
        if sweep is not None and sweep.parameter == "coupling_stiffness" and (
                loaded.spec.dual_arm is None):
            raise UsageError("--sweep", "coupling_stiffness is the dual arm's; the spec has no "
                                        "dual_arm section")
        inputs, report = spec_analysis(loaded, request.axis, request.options, progress, control)
    notes = []
    for axis, entry in report.axes.items():
        if inputs.axes[axis].series_stiffness is not None:
            notes.append(f"{axis}: with a series compliance the Routh closed form (eq. 5-11) "
                         "does not apply; the zero-delay column is left empty")
        # With the whole arm's verdict, the nominal pose's per-axis loops explain it.
        explains = "" if report.per_axis_judged else " (per-axis loop at the nominal pose, " \
            "not the verdict: the whole arm's is)"
        notes += [f"{axis}{explains}: {p}" for d in judged(entry) for p in d.problems]
        disagree = [o for o in entry.observations if not o.agrees]
        if entry.observations:
            notes.append(f"{axis}: {len(entry.observations) - len(disagree)} of "
                         f"{len(entry.observations)} observed points agree with the model at "
                         f"T = {inputs.axes[axis].delays[0]:g} s" + (
                             "; the model disagrees at " + ", ".join(
                                 f"(B = {o.damping:.4g}, K = {o.stiffness:.4g}: seen "
                                 f"{'stable' if o.observed_stable else 'unstable'})"
                                 for o in disagree[:5])
                             + ": the verdicts rest on a model these measurements contradict"
                             if disagree else ""))
        if entry.sweep is not None and entry.sweep.delay is not None and len(
                inputs.axes[axis].delays) > 1:
            notes.append(f"{axis}: the sweep is computed at the first delay given, "
                         f"{entry.sweep.delay:g} s")
    if report.dual_arm is not None:
        notes += [f"dual arm {a}: {p}" for a, e in report.dual_arm.axes.items()
                  for d in judged(e) for p in d.problems]
    if report.robot is not None:
        notes += robot_notes(report.robot)
    if report.passed is None:
        notes.append("nothing judged: no axis has a design (impedance stiffness and damping) "
                     "to judge against these boundaries")
    return CommandResult("stability", loaded.file if loaded else None, inputs, report,
                         report.passed, tuple(notes), design_findings(report))


def render(results: Sequence[StabilityResult], console: Console, full: bool = False) -> None:
    from impedtool.report.console import fmt, print_header, print_notes

    for result in results:
        print_header(result, console)
        for axis, entry in result.results.axes.items():
            model = result.inputs.axes[axis]
            arm, env = model.manipulator, model.environment
            u = axis.units
            control = model.controller
            body = (f"torque-based arm, Cartesian inertia {fmt(arm.inertia)} {u.inertia}, "
                    f"Bm={fmt(arm.damping)} {u.damping}" if control.torque_based else
                    f"arm Jm={fmt(arm.inertia)} {u.inertia}, Bm={fmt(arm.damping)} "
                    f"{u.damping}, Km={fmt(arm.stiffness)} {u.stiffness}")
            title = (f"axis {axis}: {body}; environment "
                     f"Je={fmt(env.inertia)} {u.inertia}, Be={fmt(env.damping)} {u.damping}, "
                     f"Ke={fmt(env.stiffness)} {u.stiffness}")
            if model.series_stiffness:
                title += f"; series Ks={fmt(model.series_stiffness)} {u.stiffness}"
            if model.added_inertia:
                title += f"; added inertia {fmt(model.added_inertia)} {u.inertia}"
            if control.sample_period is not None:
                if control.admittance:
                    title += (f"; admittance_controller's law every "
                              f"{fmt(control.sample_period)} s (wrench filter_coefficient "
                              f"{fmt(control.filter_coefficient)}, the servo held)")
                else:
                    title += (f"; sampled every {fmt(control.sample_period)} s (zero-order "
                              "hold" + ("" if control.torque_based
                                        else f", {control.filter} filter") + ")")
            _render_axis(title, entry.boundaries, console, axis,
                         unconditional=entry.zero_delay_unconditionally_stable,
                         neutral=entry.neutral_stiffness_bound, full=full)
            _render_design_and_sweep(entry.design, entry.sweep, console, axis)
            _render_each_delay(entry.design_at_each_delay, console, axis)
        dual = result.results.dual_arm
        if dual:
            c = dual.coupling
            for axis, dual_entry in dual.axes.items():
                u = axis.units
                _render_axis(f"dual arm, axis {axis}: {dual.mode}, coupling "
                             f"Kc={fmt(c.stiffness)} {u.stiffness}, Bc={fmt(c.damping)} "
                             f"{u.damping}", dual_entry.boundaries, console, axis, full=full)
                _render_design_and_sweep(dual_entry.design, dual_entry.sweep, console, axis)
                _render_each_delay(dual_entry.design_at_each_delay, console, axis)
        if result.results.robot is not None:
            render_robot(result.results.robot, console, full)
        print_notes(result, console)


def robot_notes(robot: WorkspaceStability) -> list[str]:
    """What a reader of a workspace verdict must know: where the axes above come from, the
    limits the model gave, and each failed pose."""
    notes = [f"robot: the axes above are the loops at the nominal pose {robot.nominal}; the "
             f"design is judged at all {len(robot.poses)} poses of the workspace on "
             f"{robot.model} ({robot.engine}), each axis's arm its effective inertia "
             "1/(e^T Lambda^-1 e) and joint friction there"]
    if robot.torque_limits_from_model:
        notes.append("robot: effort limits taken from the model for "
                     + ", ".join(robot.torque_limits_from_model))
    notes += reading_notes(robot.reading)
    notes += whole_arm_notes(robot)
    failed = [p for p in robot.poses if not p.passed]
    if failed:
        notes.append(f"robot: the design fails at {len(failed)} of {len(robot.poses)} poses: "
                     + "; ".join(f"pose {p.index}: {p.problems[0] if p.problems else 'fails'}"
                                 for p in failed[:5]) + (" ..." if len(failed) > 5 else ""))
    for c in robot.coupled:
        if c.stable is None or not c.agrees:
            notes.append(f"robot: pose {c.pose}: the coupled loop is "
                         f"{'undecided' if c.stable is None else 'stable' if c.stable else 'unstable'}"
                         f" where the per-axis loops are "
                         f"{'stable' if c.per_axis_stable else 'unstable'}"
                         + (f" ({c.note})" if c.note else ""))
    return notes


DIFFERENCE_NOTED = 0.01
"""A per-axis margin that differs from the whole arm's by more than this fraction is said."""


def whole_arm_notes(robot: WorkspaceStability) -> list[str]:
    """How the whole arm's verdict was reached, and where the per-axis loops, its explanation,
    differ from it by more than DIFFERENCE_NOTED."""
    judged = [p for p in robot.poses if p.coupled is not None]
    if not judged:
        reasons = sorted({p.coupled_not_computed for p in robot.poses if p.coupled_not_computed})
        return [f"robot: the verdict is the per-axis loops' at each pose ({'; '.join(reasons)})"]
    notes = [f"robot: the verdict at each of {len(judged)} poses is the whole arm's loop in "
             "joint space (every axis's impedance, every joint mode, sampled exactly: the "
             "eigenvalues of its one-period transition matrix); its stiffness margin is the "
             "factor on every stiffness at its edge, the per-axis margins explain it"]
    differ = []
    for p in judged:
        c = p.coupled
        assert c is not None
        stable = [a for a in p.stable if p.stable[a] and p.stiffness_margin[a] is not None]
        if not c.stable or c.stiffness_margin is None or not stable:
            continue
        axis = min(stable, key=lambda a: p.stiffness_margin[a] or math.inf)
        per = p.stiffness_margin[axis]
        assert per is not None
        if math.isfinite(per) and math.isfinite(c.stiffness_margin) and \
                abs(per / c.stiffness_margin - 1) > DIFFERENCE_NOTED:
            differ.append((p.index, axis, per, c.stiffness_margin))
    if differ:
        index, axis, per, whole = min(differ, key=lambda d: d[3])
        side = "optimistic" if per > whole else "pessimistic"
        notes.append(f"robot: at {len(differ)} of {len(judged)} poses the per-axis stiffness "
                     f"margin differs from the whole arm's by more than "
                     f"{DIFFERENCE_NOTED:.0%}; the most at stake, pose {index}: {per:.4g} on "
                     f"{axis} against the whole arm's {whole:.4g} (the per-axis loop "
                     f"{side} by {abs(per / whole - 1):.1%})")
    unjudged = [p.index for p in robot.poses if p.coupled is None]
    if unjudged:
        notes.append(f"robot: the whole arm's loop is not computed at {len(unjudged)} poses "
                     f"({robot.poses[unjudged[0]].coupled_not_computed}): their verdict is "
                     "the per-axis loops'")
    return notes


def render_robot(robot: WorkspaceStability, console: Console, full: bool = False) -> None:
    """The workspace: each axis's effective inertia over it, the worst poses, the coupled
    checks."""
    from impedtool.report.console import fmt, table

    held = {a: (min(p.held_inertia[a] for p in robot.poses),
                max(p.held_inertia[a] for p in robot.poses)) for a in robot.axes}
    console.print(table(
        f"  workspace: {len(robot.poses)} poses of {robot.model}, end-effector "
        f"{robot.end_effector} (nominal pose {robot.nominal}); the per-axis loops take the "
        "inertia with the other directions free, 1/(e^T Lambda^-1 e) (each axis alone); with "
        "the other task axes held it is e^T Lambda e",
        ["axis", "inertia, others free: least", "most", "others held: least", "most"],
        ([str(a), f"{fmt(lo)} {a.units.inertia}", f"{fmt(hi)} {a.units.inertia}",
          f"{fmt(held[a][0])} {a.units.inertia}", f"{fmt(held[a][1])} {a.units.inertia}"]
         for a, (lo, hi) in robot.inertia_range.items()), console))
    labels = {"coupled_stiffness_margin": "stiffness margin, whole arm",
              "coupled_delay_margin": "delay beyond T [s], whole arm",
              "stiffness_margin": "stiffness margin", "delay_margin": "delay beyond T [s]",
              "force_capacity": "force capacity", "force_capacity_over_need":
              "force capacity / need", "condition": "condition of Lambda"}

    def value(w: Any, v: float) -> str:
        if w.constraint == "force_capacity" and w.axis is not None:
            return f"{fmt(v)} {w.axis.units.force}"
        return fmt(v)

    console.print(table(
        "  worst poses", ["constraint", "axis", "pose", "joints [rad]", "value", "at nominal"],
        ([labels[w.constraint], str(w.axis) if w.axis else "all", str(w.pose),
          " ".join(f"{q:.3g}" for q in robot.poses[w.pose].configuration), value(w, w.value),
          value(w, w.nominal)] for w in robot.worst), console))
    console.print(table(
        "  coupled loop (full Cartesian inertia) at the worst poses",
        ["pose", "stable", "largest root", "per-axis verdict", "agrees", "method"],
        ([str(c.pose), fmt(c.stable),
          against(c.largest_root, 1.0 if c.method.startswith("sampled") else 0.0),
          fmt(c.per_axis_stable),
          fmt(c.agrees), c.method] for c in robot.coupled), console))
    whole = any(p.coupled is not None for p in robot.poses)
    rows = [[str(p.index), " ".join(f"{q:.3g}" for q in p.configuration),
             " ".join(f"{v:.3g}" for v in p.position),
             *(f"{fmt(p.effective_inertia[a])}" for a in robot.axes),
             *(fmt(p.stiffness_margin[a]) for a in robot.axes),
             *([fmt(p.coupled.stiffness_margin if p.coupled.stable else 0.0),
                fmt(p.coupled.delay_margin_excess)] if p.coupled is not None
               else ["-", "-"] if whole else []), fmt(p.passed)]
            for p in robot.poses]
    console.print(table(
        "  every pose", ["pose", "joints [rad]", "position [m]",
                         *(f"inertia {a} [{a.units.inertia}]" for a in robot.axes),
                         *(f"K margin {a}" for a in robot.axes),
                         *(["K margin, whole arm", "delay beyond T [s], whole arm"]
                           if whole else []), "ok"],
        elided(rows, console, full), console))


LONG_TABLE = 40
"""At a terminal, a table of more rows shows its first and last rows only (the JSON, or
--full, has every one)."""


def elided(rows: list[list[str]], console: Console, full: bool) -> list[list[str]]:
    if full or not console.is_terminal or len(rows) <= LONG_TABLE:
        return rows
    half = LONG_TABLE // 2
    gap = [f"... {len(rows) - 2 * half} rows: --full, or the JSON report"] + [""] * (
        len(rows[0]) - 1)
    return [*rows[:half], gap, *rows[-half:]]


def _render_axis(title: str, boundaries: Sequence[Any], console: Console, axis: Axis,
                 unconditional: bool | None = None, neutral: float | None = None,
                 full: bool = False) -> None:
    from impedtool.report.console import fmt, table

    first = boundaries[0]
    closed = first.stiffness_min_zero_delay_closed_form
    u = axis.units
    columns = [f"B [{u.damping}]"]
    if closed is not None:
        columns.append(f"K_min [{u.stiffness}] T=0, eq. 5-11")
    sampled = first.sample_period is not None
    columns += [f"K_min [{u.stiffness}] T={fmt(b.delay)} s" + (" sampled" if sampled else "")
                for b in boundaries]
    # The admittance loop has no continuous counterpart to show beside the sampled one.
    beside_shown = sampled and first.continuous_stiffness_min is not None
    if beside_shown:
        columns.append(f"K_min [{u.stiffness}] T={fmt(first.delay)} s continuous")
    columns.append(f"stable K [{u.stiffness}] at T={fmt(first.delay)} s")
    rows = []
    for i, damping in enumerate(first.damping):
        row = [fmt(damping)]
        if closed is not None:
            row.append(fmt(closed[i]))
        row += [fmt(b.stiffness_min[i]) if b.stiffness_min[i] is not None else "none"
                for b in boundaries]
        if beside_shown:
            assert first.continuous_stiffness_min is not None
            beside = first.continuous_stiffness_min[i]
            row.append(fmt(beside) if beside is not None else "none")
        intervals = first.stable_intervals[i]
        searched = (first.stiffness_searched_to[i] if first.stiffness_searched_to is not None
                    else None)
        row.append(" U ".join(f"[{fmt(lo)}, {fmt(hi)}" + (
            "] (searched to here)" if searched is not None and hi >= searched else ")")
            for lo, hi in intervals) or "none")
        rows.append(row)
    console.print(table(title, columns, elided(rows, console, full), console))
    if unconditional is not None:
        console.print("  every B, K > 0 stable at T = 0 (eq. 5-12 for all B): "
                      + fmt(unconditional))
    if neutral:
        smallest = first.stiffness_min[0] if first.stiffness_min else None
        if smallest is not None and smallest < neutral * (1 - 1e-6):
            # The bound holds only in the limit; saying "unstable" here would contradict the table.
            console.print(f"  B -> 0 edge: the neutral limit Km Je / Jeq = {fmt(neutral)} "
                          f"{u.stiffness} is approached only as B -> 0; at the table's smallest "
                          f"B = {fmt(first.damping[0])} {u.damping}, K_min is {fmt(smallest)} "
                          f"{u.stiffness}")
        else:
            console.print(f"  B -> 0 edge: K below {fmt(neutral)} {u.stiffness} is "
                          "unstable for small enough B (neutral limit Km Je / Jeq)")


def _render_each_delay(designs: Sequence[Any] | None, console: Console, axis: Axis) -> None:
    from impedtool.report.console import fmt, table

    if not designs:
        return
    console.print(table("  design at each delay given (each one judged)",
                        ["delay T [s]", "stable", f"K_min [{axis.units.stiffness}]",
                         "stiffness margin",
                         "delay beyond T [s]", "ok"],
                        ([fmt(d.delay), fmt(d.stable), fmt(d.stiffness_min),
                          fmt(d.stiffness_margin), fmt(d.delay_margin_excess), fmt(d.passed)]
                         for d in designs), console))


def _render_design_and_sweep(design: Any, sweep: Any, console: Console, axis: Axis) -> None:
    from impedtool.report.console import fmt, table

    if design:
        pairs = [
            ("B, K", f"{fmt(design.damping)} {axis.units.damping}, {fmt(design.stiffness)} "
                     f"{axis.units.stiffness}"),
            ("stable at T = " + fmt(design.delay) + " s", fmt(design.stable)),
            ("rightmost root [rad/s]", f"{fmt(design.rightmost_root[0])} "
                                       f"{design.rightmost_root[1]:+.4g}j"),
            (f"K_min at this B [{axis.units.stiffness}]", fmt(design.stiffness_min)),
            ("stiffness margin, nearer edge", fmt(design.stiffness_margin)),
            ("K/K_lo, K_hi/K", f"{fmt(design.stiffness_margin_below)}, "
                               f"{fmt(design.stiffness_margin_above)}"),
            ("delay margin [s]", (f"not determined beyond {fmt(design.delay_margin_searched_to)}"
                                  " (a bounded scan)")
             if design.delay_margin_searched_to is not None else fmt(design.delay_margin)
             + ("" if design.delay_margin_exact else " (scan)")
             + ("" if design.delay_window is None else
                f"; stable only from {fmt(design.delay_window[0])} s up")),
            ("delay beyond nominal [s]", fmt(design.delay_margin_excess)
             + ("" if design.delay_margin_excess_below is None else
                f", below it {fmt(design.delay_margin_excess_below)}")),
            ("required margins (K, delay)", f"{fmt(design.required_stiffness_margin)}, "
                                            f"{fmt(design.required_delay_margin)}"),
            ("design ok", fmt(design.passed)),
        ]
        console.print(table("  design", ["quantity", "value"], ([k, v] for k, v in pairs),
                            console))
    if sweep:
        cols = [sweep.parameter, *(f"K_min [{axis.units.stiffness}] at B={fmt(b)} "
                                   f"{axis.units.damping}" for b in sweep.damping)]
        rows = [[fmt(v), *(fmt(k) if k is not None else "none" for k in row)]
                for v, row in zip(sweep.values, sweep.stiffness_min, strict=True)]
        at = f" at T = {fmt(sweep.delay)} s" if sweep.delay is not None else ""
        console.print(table(f"  sweep: {sweep.description}{at}", cols, rows, console))












