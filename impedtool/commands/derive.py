"""`impedtool derive`: force-limit bounds, jamming conditions and a recommended design.

Request, run and rendering of the command; the analysis is :func:`impedtool.analysis.requirements.analyse`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from impedtool.spec import load_specs

if TYPE_CHECKING:
    from rich.console import Console
from impedtool.evaluation.derive import DeriveResult, derive_spec


@dataclass(frozen=True)
class DeriveRequest:
    specs: tuple[Path, ...]
    plot: Path | None = None
    """The step-response figure (one spec only)."""

    @classmethod
    def from_options(cls, specs: Sequence[Path], plot: str | None = None) -> DeriveRequest:
        from impedtool.commands import options as opt
        from impedtool.core.errors import UsageError

        if plot is not None and len(specs) != 1:
            raise UsageError("--plot", f"expected one spec with --plot, got {len(specs)}")
        return cls(tuple(specs), opt.output_path(plot, "--plot", opt.PLOT_SUFFIXES,
                                                 inputs=list(specs)))


def run(request: DeriveRequest) -> list[DeriveResult]:
    return [derive_spec(loaded) for loaded in load_specs(request.specs)]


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
    from impedtool.core.records import Impedance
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
    _render_responses(report.axes, console)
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
    elif rec is None and report.insertion is not None:
        console.print("Recommended design: none (no stiffness ratio avoids jamming)")
    print_notes(result, console)


def _render_responses(axes: dict[Any, Any], console: Console) -> None:
    """The design's step responses, each value with its unit and the bound it is held to."""
    from impedtool.report.console import fmt, table

    rows = []
    for axis, bounds in axes.items():
        for case, r in (bounds.response or {}).items():
            u = axis.units
            unit = u.force if r.output == "force" else u.position
            step_unit = u.force if case == "disturbance" else u.position
            req = r.requirement

            def held(value: Any, bound: Any, suffix: str) -> str:
                text = f"{fmt(value)} {suffix}".rstrip() if value is not None else "-"
                return text if bound is None else f"{text} (<= {fmt(bound)})"

            rows.append([
                str(axis), case, f"{fmt(r.step)} {step_unit}",
                held(r.rise_time, req.rise_time, "s"),
                held(r.settling_time, req.settling_time, f"s, {fmt(req.band)} %"),
                held(r.overshoot, req.overshoot, "%"),
                held(r.peak, r.force_limit, unit) + (f" at {fmt(r.peak_time)} s"
                                                     if r.peak_time is not None else ""),
                f"{fmt(r.final_value)} {unit}" if r.final_value is not None else "-",
                held(r.oscillations, req.oscillations, ""),
                "undecided" if r.passed is None else fmt(r.passed)])
    if rows:
        console.print(table(
            "Step responses of the spec's design on its loop (report section 2.2.1)",
            ["axis", "case", "step", "rise 10-90 %", "settling", "overshoot", "peak",
             "final", "oscillations", "ok"], rows, console))
        models = sorted({r.model for b in axes.values() for r in (b.response or {}).values()})
        for model in models:
            console.print(f"responses computed on: {model}")
