"""`impedtool design`: the feasible impedance region of a task and the recommended design.

Request (options checked before any work), the spec read into a
:class:`~impedtool.analysis.design.DesignProblem` (every end of its ranges), run
(:func:`impedtool.analysis.design.solve`, the remedies when nothing is feasible, and `--simulate`), and
the rendering: the margins table, the feasible region per damping, the (B, K) figure.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from impedtool.commands import options as opt
from impedtool.core.errors import UsageError
from impedtool.core.records import (
    Axis,
)
from impedtool.spec import load_spec

if TYPE_CHECKING:
    from rich.console import Console

from impedtool.evaluation.design import DesignResult, build_problem, design_spec


@dataclass(frozen=True)
class DesignRequest:
    spec: Path
    axis: Axis | None = None
    plot: Path | None = None
    simulate: bool = False
    jobs: int | None = None

    @classmethod
    def from_options(cls, spec: Path, axis: str | None = None, plot: str | None = None,
                     simulate: bool = False, jobs: int | None = None) -> DesignRequest:
        chosen = None
        if axis is not None:
            chosen = Axis.parse(axis)
            if chosen is None:
                raise UsageError("--axis", f"expected one of x y z rx ry rz, got {axis!r}")
        return cls(spec, chosen, opt.output_path(plot, "--plot", opt.PLOT_SUFFIXES,
                                                 inputs=[spec]), simulate, opt.jobs(jobs))


def run(request: DesignRequest) -> DesignResult:
    loaded = load_spec(request.spec)
    problem, inputs, notes = build_problem(loaded, request.axis)
    return design_spec(loaded, problem, inputs, notes, request.simulate, request.jobs)


# ----------------------------------------------------------------------------------------
# Rendering


def render(results: Sequence[DesignResult], console: Console) -> None:
    from impedtool.analysis.design import CONSTRAINTS
    from impedtool.report.console import fmt, pairs_table, print_header, print_notes, table

    static = ("force", "tracking", "jamming", "stability", "delay", "export")
    for result in results:
        print_header(result, console)
        sol = result.results.solution
        current_axes = result.results.current.axes if result.results.current else {}
        # The transient margins get a column only where some axis has them.
        transient = [n for n in CONSTRAINTS if n not in static and any(
            getattr(m, n) is not None for m in [d.margins for d in sol.axes.values()]
            + [c.margins for c in current_axes.values()] if m is not None)]
        names = (*static, *transient)
        rows = []
        for axis, d in sol.axes.items():
            u = axis.units
            rec = d.recommended
            m = d.margins

            def margin(name: str, m: object = m) -> str:
                v = getattr(m, name) if m is not None else None
                return "-" if v is None else fmt(v)

            rows.append([
                axis,
                f"{fmt(rec.stiffness)} {u.stiffness}" if rec else "-",
                f"{fmt(rec.damping)} {u.damping}" + (" (held)" if d.damping_held else "")
                if rec else "-",
                f"{fmt(rec.inertia)} {u.inertia}" if rec else "-",
                *(margin(n) for n in names),
                ", ".join(d.binding) or "-", fmt(d.passed)])
        console.print(table(
            "Recommended design: the largest smallest margin (normalised margins, >= 0 met)",
            ["axis", "K", "B", "J", *names, "binding", "ok"], rows, console))
        current = result.results.current
        if current is not None and current.axes:
            console.print(table(
                "The spec's design, judged on the same constraints (what the verdict is about)",
                ["axis", "K", "B", "J", *names, "binding", "ok"],
                ([axis, f"{fmt(c.design.k)} {axis.units.stiffness}",
                  f"{fmt(c.design.b)} {axis.units.damping}",
                  f"{fmt(c.design.j)} {axis.units.inertia}",
                  *("-" if (v := getattr(c.margins, n)) is None else fmt(v) for n in names),
                  ", ".join(c.binding) or "-", fmt(c.passed)]
                 for axis, c in current.axes.items()), console))
        for axis, d in sol.axes.items():
            u = axis.units
            shown = [s for s in d.feasible if s.stiffness is not None]
            if not d.feasible:
                continue
            console.print(table(
                f"{axis}: feasible stiffness at each damping (every constraint but the delay"
                + (" and the transient margins, which are" if transient else ", which is")
                + " judged at the recommended design)",
                [f"B [{u.damping}]", f"K low [{u.stiffness}]", f"K high [{u.stiffness}]"],
                ([fmt(s.damping), fmt(s.stiffness[0]) if s.stiffness else "none",
                  fmt(s.stiffness[1]) if s.stiffness else "none"]
                 for s in (d.feasible if len(d.feasible) <= 16 or not shown else shown)),
                console))
        if sol.jamming is not None:
            j = sol.jamming
            console.print(pairs_table("Jamming at the worst corner of the ranges", [
                ("required K_ins/K_lat", j.required_stiffness_ratio),
                ("recommended K_ins/K_lat", j.stiffness_ratio),
                ("worst ends", ", ".join(f"{k} {v}" for k, v in j.worst_case.items()) or "-"),
            ], console))
        for r in result.results.remedies:
            console.print(f"remedy: {r.change} (smallest margin then {r.smallest_margin:.3g})",
                          markup=False)
        for s in result.results.simulations:
            peaks = ", ".join(f"{a} {v:.4g} {Axis(a).units.force}" for a, v in s.peaks.items())
            console.print(f"simulated at friction {s.friction:g}: {s.outcome}, depth "
                          f"{s.final_depth:.4g} m, peaks {peaks}: "
                          f"{'PASS' if s.passed else 'FAIL'}", markup=False)
        if current is not None:
            console.print(f"the spec's design: smallest margin {fmt(current.smallest_margin)} "
                          f"({', '.join(current.binding) or 'none binding'}); meets every "
                          f"constraint: {fmt(current.passed)}", markup=False)
        console.print(f"the recommendation: smallest margin {fmt(sol.smallest_margin)} ("
                      f"{', '.join(sol.binding) or 'none binding'}); feasible: "
                      f"{fmt(sol.feasible)}", markup=False)
        print_notes(result, console)


