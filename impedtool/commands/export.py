"""`impedtool export`: a spec's impedance design as a real controller's parameters.

Request (options checked before any work), run (spec -> :mod:`impedtool.export`), and the
rendering: the departure table, and the parameter file itself (to stdout or ``--output``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from impedtool.commands import options as opt
from impedtool.commands.result import CommandResult
from impedtool.errors import SpecError, UsageError
from impedtool.export import (
    RATE_MARGIN,
    TARGETS,
    AxisDesign,
    Departure,
    ExportRefusedError,
    UpdateCheck,
    franka,
    iiwa,
    ros2_admittance,
)
from impedtool.jsonfields import figure_data, omitted_when_none
from impedtool.records import Axis, Impedance
from impedtool.spec import LoadedSpec, load_spec, resolve

if TYPE_CHECKING:
    from rich.console import Console


@dataclass(frozen=True)
class ExportInputs:
    target: str
    designs: dict[Axis, AxisDesign] | None = omitted_when_none()


@dataclass(frozen=True)
class ExportResults:
    target: str
    parameters: dict[str, object]
    departures: tuple[Departure, ...]
    tolerance: float
    update: tuple[UpdateCheck, ...] = ()
    """ros2-admittance: the controller's integration step at the rate, per axis."""
    text: str = figure_data("")
    """The parameter file the target loads."""


@dataclass(frozen=True)
class ExportRefusal:
    refused: str


ExportResult = CommandResult[ExportInputs, ExportResults | ExportRefusal]


@dataclass(frozen=True)
class ExportRequest:
    spec: Path
    target: str
    tolerance: float = 0.01
    min_mass: float = 0.1
    output: Path | None = None
    rate: float | None = None
    """The controller's update rate (Hz); ros2-admittance needs it."""

    @classmethod
    def from_options(cls, spec: Path, target: str, tolerance: float, min_mass: float,
                     output: str | None, rate: float | None = None) -> ExportRequest:
        if target not in TARGETS:
            raise UsageError("--to", f"expected one of {', '.join(TARGETS)}, got '{target}'")
        if not (math.isfinite(tolerance) and tolerance >= 0):
            raise UsageError("--tolerance", f"expected a finite number >= 0, got {tolerance}")
        if not (math.isfinite(min_mass) and min_mass > 0):
            raise UsageError("--min-mass", f"expected a finite mass > 0, got {min_mass}")
        if rate is not None and not (math.isfinite(rate) and rate > 0):
            raise UsageError("--rate", f"expected an update rate > 0 Hz, got {rate}")
        if target == "ros2-admittance" and rate is None:
            raise UsageError("--rate", "ros2-admittance needs the controller's update rate "
                             "(e.g. --rate 500): the controller integrates the admittance with "
                             "one explicit step per update, which diverges when the step is too "
                             "long for the mass it is given")
        output_path = opt.output_path(output, "--output", inputs=[spec])
        return cls(spec, target, tolerance, min_mass, output_path, rate)


def designs_of(loaded: LoadedSpec) -> dict[Axis, AxisDesign]:
    if loaded.spec.impedance is None:
        raise SpecError([loaded.problem(("impedance",), "expected an 'impedance' section to "
                                                        "export")])
    arms = resolve.manipulator_axes(loaded)
    out = {axis: AxisDesign(v.filled(), arms.get(axis, Impedance()).inertia)
           for axis, v in resolve.designs(loaded).items()
           if v.stiffness is not None or v.damping is not None}
    if not out:
        raise SpecError([loaded.problem(("impedance",), "expected stiffness or damping on at "
                                                        "least one axis")])
    return out


def run(request: ExportRequest) -> ExportResult:
    """Export; passes when every axis's K and B are reproduced within the tolerance (relative)."""
    loaded = load_spec(request.spec)
    designs = designs_of(loaded)
    target = request.target
    update: tuple[UpdateCheck, ...] = ()
    try:
        if target == "ros2-admittance":
            assert request.rate is not None
            export, update = ros2_admittance(designs, loaded.file, request.rate,
                                             min_mass=request.min_mass)
        elif target == "iiwa":
            export = iiwa(designs, loaded.file)
        else:
            export = franka(designs, loaded.file)
    except ExportRefusedError as exc:
        return CommandResult("export", loaded.file, ExportInputs(target),
                             ExportRefusal(str(exc)), False, (f"refused: {exc}",))
    notes = list(export.warnings)
    failing = [d for d in export.departures if d.worst_relative > request.tolerance]
    for d in failing:
        notes.append(f"axis {d.axis}: exported K {d.stiffness_exported:.4g} (spec "
                     f"{d.stiffness_spec:.4g}), B {d.damping_exported:.4g} (spec "
                     f"{d.damping_spec:.4g}): departs by {d.worst_relative:.1%}")
    diverging = [u for u in update if not u.stable]
    for u in diverging:
        notes.append(f"axis {u.axis}: the controller's update diverges at {u.rate / RATE_MARGIN:g} Hz "
                     f"(spectral radius {u.spectral_radius_at_margin:.4g} with mass {u.mass:.4g})")
    return CommandResult("export", loaded.file, ExportInputs(target, designs),
                         ExportResults(target, export.parameters, export.departures,
                                       request.tolerance, update, export.text),
                         not failing and not diverging, tuple(notes))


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
                    f"Controller update at {fmt(u0.rate)} Hz (stable with margin: also at "
                    f"{fmt(u0.rate / RATE_MARGIN)} Hz)",
                    ["axis", "mass", "spectral radius", f"at {fmt(u0.rate / RATE_MARGIN)} Hz",
                     "stable", "|Z| within 10 % up to [Hz]"],
                    ([u.axis, fmt(u.mass), fmt(u.spectral_radius, 6),
                      fmt(u.spectral_radius_at_margin, 6), fmt(u.stable),
                      fmt(u.matching_bandwidth) if u.matching_bandwidth else "all"]
                     for u in result.results.update), console))
        print_notes(result, console)


def parameter_text(result: ExportResult) -> str | None:
    """The parameter file the target loads (None when the export was refused)."""
    return result.results.text if isinstance(result.results, ExportResults) else None
