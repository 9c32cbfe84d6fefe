"""`impedtool export`: a spec's impedance design as a real controller's parameters.

Request (options checked before any work), run (spec -> :mod:`impedtool.analysis.export_targets`), and the
rendering: the departure table, and the parameter file itself (to stdout or ``--output``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from impedtool.analysis.export_targets import (
    RATE_MARGIN,
    TARGETS,
)
from impedtool.commands import options as opt
from impedtool.core.errors import UsageError
from impedtool.core.numbers import against
from impedtool.spec import load_spec

if TYPE_CHECKING:
    from rich.console import Console
from impedtool.evaluation.export import ExportOptions, ExportResult, ExportResults, export_spec


@dataclass(frozen=True)
class ExportRequest:
    spec: Path
    options: ExportOptions
    output: Path | None = None

    @classmethod
    def from_options(cls, spec: Path, target: str | None, tolerance: float, min_mass: float,
                     output: str | None, rate: float | None = None, base: Path | None = None,
                     controller_name: str | None = None) -> ExportRequest:
        if target is not None and target not in TARGETS:
            raise UsageError("--to", f"expected one of {', '.join(TARGETS)}, got '{target}'")
        if controller_name is not None and not _ROS_NAME.fullmatch(controller_name):
            raise UsageError("--controller-name", "expected a ROS node name (letters, digits "
                             "and _ , not starting with a digit; namespaced or /**/ allowed), "
                             f"got '{controller_name}'")
        if (base is not None or controller_name is not None) and target not in (
                None, "ros2-admittance"):
            raise UsageError("--base", "--base and --controller-name apply to ros2-admittance")
        if not (math.isfinite(tolerance) and tolerance >= 0):
            raise UsageError("--tolerance", f"expected a finite number >= 0, got {tolerance}")
        if not (math.isfinite(min_mass) and min_mass > 0):
            raise UsageError("--min-mass", f"expected a finite mass > 0, got {min_mass}")
        if rate is not None and not (math.isfinite(rate) and rate > 0):
            raise UsageError("--rate", f"expected an update rate > 0 Hz, got {rate}")
        output_path = opt.output_path(output, "--output", inputs=[spec, base])
        return cls(spec, ExportOptions(target, tolerance, min_mass, rate, base, controller_name),
                   output_path)


_ROS_NAME = re.compile(r"(/\*\*/|/?([A-Za-z_~][A-Za-z0-9_]*/)*)?[A-Za-z_][A-Za-z0-9_]*")
"""A node name, plain or namespaced (``/arm/admittance_controller``), or with the wildcard
namespace of a parameter file (``/**/admittance_controller``)."""


def run(request: ExportRequest) -> ExportResult:
    """Export; passes when every axis's K and B are reproduced within the tolerance (relative),
    the target's update is stable at its rate, and the spec's design passes derive and stability
    (and, for franka and iiwa, the torque-based loop). The file is written either way."""
    return export_spec(load_spec(request.spec), request.options)


def render(results: Sequence[ExportResult], console: Console) -> None:
    from impedtool.report.console import fmt, print_notes, table

    for result in results:
        console.print(f"[bold]impedtool export[/bold] {result.spec} -> {result.inputs.target}")
        if isinstance(result.results, ExportResults):
            rows = [[d.axis, fmt(d.stiffness_spec), fmt(d.stiffness_exported),
                     fmt(d.damping_spec), fmt(d.damping_exported),
                     fmt(d.inertia_spec), fmt(d.inertia_exported),
                     f"{d.worst_relative:.2%}" if math.isfinite(d.worst_relative) else "inf"]
                    for d in result.results.departures]
            if rows:
                console.print(table("Exported behaviour against the spec (SI)",
                                    ["axis", "K spec", "K exported", "B spec", "B exported",
                                     "J spec", "J exported", "departure"], rows, console))
            if result.results.update:
                u0 = result.results.update[0]
                console.print(table(
                    f"Controller update in free space at {fmt(u0.rate)} Hz (stable with "
                    f"margin: also at {fmt(u0.rate / RATE_MARGIN)} Hz)",
                    ["axis", "mass", "spectral radius", f"at {fmt(u0.rate / RATE_MARGIN)} Hz",
                     "stable", "|Z| within 10 % up to [Hz]"],
                    ([u.axis, fmt(u.mass), against(u.spectral_radius, 1.0),
                      against(u.spectral_radius_at_margin, 1.0), fmt(u.stable),
                      fmt(u.matching_bandwidth) if u.matching_bandwidth else "all"]
                     for u in result.results.update), console))
            if result.results.contact:
                a0 = result.results.contact[0]
                console.print(table(
                    f"The written law at {fmt(a0.rate)} Hz with its wrench filter "
                    f"(filter_coefficient {fmt(a0.filter_coefficient)}), {a0.servo}",
                    ["axis", "radius in free space", "radius in contact", "environment K",
                     "ok"],
                    ([c.axis, against(c.free_space_radius, 1.0),
                      against(c.contact_radius, 1.0) if c.contact_radius is not None else '-',
                      f"{fmt(c.environment['stiffness'])} {c.axis.units.stiffness}"
                      if c.environment else "none", fmt(c.stable)]
                     for c in result.results.contact), console))
            if result.results.torque_loop:
                c0 = result.results.torque_loop[0]
                console.print(table(
                    f"Exported gains on the torque-based loop at {fmt(c0.rate)} Hz",
                    ["axis", "K", "D", "delay [s]", "stable K interval", "stiffness margin",
                     "ok"],
                    ([c.axis, f"{fmt(c.stiffness)} {c.axis.units.stiffness}",
                      f"{fmt(c.damping)} {c.axis.units.damping}", fmt(c.delay),
                      "none" if c.stable_interval is None else
                      f"[{fmt(c.stable_interval[0])}, {fmt(c.stable_interval[1])})",
                      fmt(c.stiffness_margin), fmt(c.passed)]
                     for c in result.results.torque_loop), console))
            console.print(table("The spec's design under impedtool's analyses",
                                ["analysis", "verdict", "why"],
                                ([v.analysis, {True: "pass", False: "FAIL",
                                               None: "not judged"}[v.passed], v.reason]
                                 for v in result.results.design), console))
        print_notes(result, console)


def parameter_text(result: ExportResult) -> str | None:
    """The parameter file the target loads (None when the export was refused)."""
    return result.results.text if isinstance(result.results, ExportResults) else None
