"""`impedtool stability`: (B, K) stability boundaries with delay, margins, sweeps, figures.

Request (options checked before any work), run (spec -> loops ->
:mod:`impedtool.stability.analysis`), and the rendering: tables and the figure, which draws
the curves the analysis computed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from impedtool.commands import options as opt
from impedtool.commands.result import CommandResult, Finding
from impedtool.errors import UsageError
from impedtool.parallel import Progress
from impedtool.records import FILTERS, ArmDynamics, Axis, ContactLoop, Controller, Environment
from impedtool.spec import LoadedSpec, load_spec, resolve
from impedtool.stability.analysis import (
    Coupling,
    DualArmSetup,
    StabilityInputs,
    StabilityOptions,
    StabilityReport,
    SweepSpec,
    analyse,
    judged,
)
from impedtool.stability.sweep import SWEEP_PARAMETERS

if TYPE_CHECKING:
    from rich.console import Console

# Built-in default: a manipulator like the report's testbed (Jm = 10 kg, Bm = 600 N*s/m,
# Km = 8000 N/m: natural frequency sqrt(Km/Jm) = 28.3 rad/s = 4.5 Hz) against the
# spring fixture of section 5.1.1 (50 lbf/in = 8756 N/m), with the testbed's 0.09 s delay.
DEFAULT_LOOP = ContactLoop(ArmDynamics(inertia=10.0, damping=600.0, stiffness=8000.0, delay=0.09),
                           Environment(stiffness=8756.35))
DEFAULT_AXIS = Axis.Z

StabilityResult = CommandResult[StabilityInputs, StabilityReport]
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


def spec_analysis(loaded: LoadedSpec, axis: Axis | None, options: StabilityOptions,
                  progress: Progress | None = None, control: Controller | None = None
                  ) -> tuple[StabilityInputs, StabilityReport]:
    """The stability analysis of a spec's loops with its own requirements (also `check`'s),
    under ``control`` (default: the spec's controller section)."""
    control = resolve.controller(loaded) if control is None else control
    loops = resolve.contact_loops(loaded, axis, control)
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
    return analyse(loops, designs, options, dual, progress)


def _dual_arm_unjudged(control: Controller) -> str | None:
    if control.sampled:
        return ("the dual-arm loop is analysed in continuous time only; its sampled-data "
                "stability at the controller's period is not computed, so it is not judged as met")
    if control.torque_based:
        return ("the dual-arm loop is the report's position-based one; with a torque-based "
                "controller it is not judged as met")
    return None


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
        notes += [f"{axis}: {p}" for d in judged(entry) for p in d.problems]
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
    if report.passed is None:
        notes.append("nothing judged: no axis has a design (impedance stiffness and damping) "
                     "to judge against these boundaries")
    return CommandResult("stability", loaded.file if loaded else None, inputs, report,
                         report.passed, tuple(notes), design_findings(report))


def design_findings(report: StabilityReport) -> tuple[Finding, ...]:
    """Every design that failed, at its place in the JSON report."""
    out = []
    sections: list[tuple[str, Any]] = [(f"results.axes.{a}", e) for a, e in report.axes.items()]
    if report.dual_arm is not None:
        sections += [(f"results.dual_arm.axes.{a}", e) for a, e in report.dual_arm.axes.items()]
    for where, entry in sections:
        each = entry.design_at_each_delay
        designs = ([(f"{where}.design_at_each_delay[{i}]", d) for i, d in enumerate(each)]
                   if each is not None else [(f"{where}.design", entry.design)])
        out += [Finding(path, "; ".join(d.problems) or "the design fails")
                for path, d in designs if d is not None and not d.passed]
    return tuple(out)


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
                title += (f"; sampled every {fmt(control.sample_period)} s (zero-order hold"
                          + ("" if control.torque_based else f", {control.filter} filter")
                          + ")")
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
        print_notes(result, console)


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
    if sampled:
        columns.append(f"K_min [{u.stiffness}] T={fmt(first.delay)} s continuous")
    columns.append(f"stable K [{u.stiffness}] at T={fmt(first.delay)} s")
    rows = []
    for i, damping in enumerate(first.damping):
        row = [fmt(damping)]
        if closed is not None:
            row.append(fmt(closed[i]))
        row += [fmt(b.stiffness_min[i]) if b.stiffness_min[i] is not None else "none"
                for b in boundaries]
        if sampled:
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


def draw(result: StabilityResult, path: Path) -> None:
    """(B, K) boundaries with the unstable regions shaded and the design marked (figs. 5-2 to
    5-5); with a sweep, beside them the family of boundaries over the swept values and K_min
    against the parameter with the design's place on it. Draws the curves the analysis
    computed for exactly the table's delays."""
    from impedtool.report.figures import pyplot, save

    plt = pyplot()
    report = result.results
    panels = [e.figure for e in report.axes.values() if e.figure is not None]
    if report.dual_arm is not None:
        panels += [e.figure for e in report.dual_arm.axes.values() if e.figure is not None]
    sweeps = {str(a): e.sweep for a, e in report.axes.items() if e.sweep}
    ncols = 3 if sweeps else 1
    fig, axes = plt.subplots(len(panels), ncols, figsize=(6.0 * ncols, 4.8 * len(panels)),
                             squeeze=False, layout="constrained")
    for row, panel in enumerate(panels):
        _draw_boundary(axes[row][0], panel, plt)
        if sweeps:
            sweep = sweeps.get(panel.title)
            if sweep is None:
                axes[row][1].axis("off")
                axes[row][2].axis("off")
                continue
            _draw_family(axes[row][1], panel, plt)
            _draw_sweep(axes[row][2], panel, sweep)
    fig.suptitle(f"impedtool stability: {result.spec or 'built-in default'}", fontsize=10)
    save(fig, path)
    plt.close(fig)


HATCHES = ("", "//", "\\\\", "xx", "..")
"""One hatch per delay, so that overlapping shaded regions stay apart."""


def _units(panel: Any) -> Any:
    from impedtool.records import TRANSLATIONAL_UNITS

    return panel.axis.units if panel.axis is not None else TRANSLATIONAL_UNITS


def _draw_boundary(ax: Any, panel: Any, plt: Any) -> None:
    u = _units(panel)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    grid = np.asarray(panel.grid)
    lo, hi = float(grid[0]), float(grid[-1])
    top = 0.0
    uppers: list[tuple[np.ndarray, str, str]] = []
    for i, delay in enumerate(panel.delays):
        kmin = np.asarray(panel.stiffness_min[i])
        colour, hatch = colours[i % len(colours)], HATCHES[i % len(HATCHES)]
        ax.fill_between(grid, 0, kmin, facecolor=colour, alpha=0.15, hatch=hatch,
                        edgecolor=colour, lw=0)
        ax.plot(grid, kmin, color=colour, lw=2, label=f"K_min, T = {delay:g} s")
        for j, (b_curve, k_curve) in enumerate(panel.crossing_curves[i]):
            keep = (b_curve >= lo) & (b_curve <= hi) & (k_curve > 0)
            ax.plot(np.where(keep, b_curve, np.nan), np.where(keep, k_curve, np.nan),
                    color=colour, lw=0.6, ls=":",
                    label="crossing curves (a root on the stability boundary)"
                    if i == 0 and j == 0 else None)
        if np.any(np.isfinite(kmin)):
            top = max(top, float(np.nanmax(kmin)))
        kmax = np.asarray(panel.stiffness_max[i]) if panel.stiffness_max else None
        if kmax is not None and np.any(np.isfinite(kmax)):
            ax.plot(grid, kmax, color=colour, lw=2, ls="--",
                    label=f"K_max, T = {delay:g} s (unstable above)")
            uppers.append((kmax, colour, hatch))
            top = max(top, float(np.nanmax(kmax)))
    if panel.zero_delay is not None:
        zero = np.asarray(panel.zero_delay)
        ax.plot(grid, zero, color="k", lw=1, ls="-.", label="K_min, T = 0 (eq. 5-11)")
        if np.any(np.isfinite(zero)):
            top = max(top, float(np.nanmax(zero)))
    if panel.design is not None:
        ax.plot([panel.design.damping], [panel.design.stiffness], marker="*", ms=14,
                color="k", ls="none", label="design")
        top = max(top, panel.design.stiffness)
    for stable, marker, colour, name in ((True, "o", "tab:green", "observed stable"),
                                         (False, "x", "tab:red", "observed unstable")):
        points = [p for p in panel.observed if p.observed_stable == stable]
        if points:
            ax.plot([p.damping for p in points], [p.stiffness for p in points], marker=marker,
                    ls="none", color=colour, ms=6, mfc="none" if stable else colour, label=name)
            top = max(top, max(p.stiffness for p in points))
    ax.set_xlim(lo, hi)
    ax.set_ylim(0, top * 1.3 if top > 0 else 1.0)
    for kmax, colour, hatch in uppers:
        ax.fill_between(grid, kmax, top * 1.3, facecolor=colour, alpha=0.15, hatch=hatch,
                        edgecolor=colour, lw=0)
    if uppers:
        # An upper edge spans decades over the damping range: a log axis shows the design.
        low = min([float(np.nanmin(k)) for k, _, _ in uppers]
                  + ([panel.design.stiffness] if panel.design is not None else []))
        ax.set_yscale("log")
        ax.set_ylim(low / 10.0, top * 1.3)
    if hi / lo > 20:
        ax.set_xscale("log")
    ax.set_xlabel(f"impedance damping B [{u.damping}]")
    ax.set_ylabel(f"impedance stiffness K [{u.stiffness}]")
    ax.set_title(f"{panel.title}: unstable in the shaded regions", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)


def _draw_family(ax: Any, panel: Any, plt: Any) -> None:
    u = _units(panel)
    grid = np.asarray(panel.grid)
    cmap = plt.get_cmap("viridis")
    for i, (value, kmin) in enumerate(panel.family):
        ax.plot(grid, np.asarray(kmin), color=cmap(i / max(len(panel.family) - 1, 1)), lw=1.5,
                label=f"{value:.4g}")
    if panel.design is not None:
        ax.plot([panel.design.damping], [panel.design.stiffness], marker="*", ms=12,
                color="k", ls="none", label="design")
    if float(grid[-1]) / float(grid[0]) > 20:
        ax.set_xscale("log")
    ax.set_ylim(bottom=0)
    ax.set_xlabel(f"impedance damping B [{u.damping}]")
    ax.set_ylabel(f"K_min [{u.stiffness}]")
    ax.set_title(f"{panel.title}: boundary per value", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, title=panel.family_parameter, title_fontsize=7)


def _draw_sweep(ax: Any, panel: Any, sweep: Any) -> None:
    u = _units(panel)
    values = np.asarray(sweep.values)
    for j, b in enumerate(sweep.damping):
        k = np.array([np.nan if r[j] is None else r[j] for r in sweep.stiffness_min])
        ax.plot(values, k, marker="o", ms=3, label=f"K_min at B = {b:.4g} {u.damping}")
    if sweep.design_stiffness is not None:
        ax.axhline(sweep.design_stiffness, color="k", ls="--", lw=1,
                   label="design K (unstable where K_min is above)")
    if sweep.nominal is not None:
        ax.axvline(sweep.nominal, color="k", ls=":", lw=1, label="the spec's value")
    ax.set_xlabel(sweep.description)
    ax.set_ylabel(f"minimum stable stiffness K_min [{u.stiffness}]")
    ax.set_title(f"{panel.title}: trade-off sweep", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
