"""`impedtool verify`: identify the achieved impedance from measurements, compare with the spec.

Request (options checked before any work), run (records -> :func:`impedtool.analysis.verification.verify`),
and the rendering: the table and the Bode figure, drawn from the result's own responses.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from impedtool.analysis.verification import MODEL_NAMES, VerifyOptions, parse_model
from impedtool.commands import options as opt
from impedtool.core.errors import UsageError
from impedtool.data.bags import BagTopics
from impedtool.data.measurements import FORCE_OF, POSITION_COLUMNS
from impedtool.spec import load_spec

if TYPE_CHECKING:
    from rich.console import Console
from impedtool.evaluation.verify import (
    VerifyResult,
    load_measurements,
    require_spec_measurements,
    verify_records,
)


@dataclass(frozen=True)
class VerifyRequest:
    measurements: tuple[Path, ...]
    """Empty: the spec's verification.measurements."""
    spec: Path | None
    options: VerifyOptions
    excitation_given: bool
    column_mapping: dict[str, str]
    plot: Path | None = None
    allowed_paths: tuple[Path, ...] = ()
    topics: BagTopics | None = None
    """A ROS 2 bag's force and pose topics (`--force-topic`, `--pose-topic`)."""

    @classmethod
    def from_options(cls, measurements: Sequence[Path] | None, spec: Path | None,
                     axis: str | None = None, excitation: str | None = None,
                     band: str | None = None, column: Sequence[str] | None = None,
                     fit_inertia: bool | None = None, plot: str | None = None,
                     allow_path: Sequence[Path] = (), reference: str | None = None,
                     model: str | None = None, force_topic: str | None = None,
                     pose_topic: str | None = None) -> VerifyRequest:
        if excitation is not None and excitation not in ("force", "position"):
            raise UsageError("--excitation", f"expected 'force' or 'position', got '{excitation}'")
        if not measurements and spec is None:
            raise UsageError("MEASUREMENT", "give measurement files, or --spec with "
                                            "verification.measurements")
        if reference is not None and not reference.strip():
            raise UsageError("--reference", "expected a column name")
        shape = None
        if model is not None:
            shape = parse_model(model)
            if shape is None:
                raise UsageError("--model", f"expected one of {', '.join(MODEL_NAMES)}, got "
                                            f"'{model}'")
            if fit_inertia is not None and shape[0] != fit_inertia:
                raise UsageError("--model", f"'{model}' and --{'' if fit_inertia else 'no-'}"
                                            "fit-inertia disagree about J")
        options = VerifyOptions(axis=opt.axis(axis), excitation=excitation or "force",
                                band=parse_band(band) if band else None, fit_inertia=fit_inertia,
                                reference=reference, model=shape)
        for name, topic in (("--force-topic", force_topic), ("--pose-topic", pose_topic)):
            if topic is not None and not topic.startswith("/"):
                raise UsageError(name, f"expected a ROS 2 topic name starting with '/', got "
                                       f"'{topic}'")
        return cls(tuple(measurements or ()), spec, options, excitation is not None,
                   parse_mapping(column or []), opt.output_path(plot, "--plot", opt.PLOT_SUFFIXES,
                                   inputs=[*(measurements or ()), spec]), tuple(allow_path),
                   BagTopics(force_topic, pose_topic))


def parse_band(text: str) -> tuple[float, float]:
    parts = text.split(":")
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise UsageError("--band", f"expected LO:HI in Hz, got '{text}'") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
        raise UsageError("--band", f"expected 0 <= LO < HI, got '{text}'")
    return lo, hi


def parse_mapping(items: Sequence[str]) -> dict[str, str]:
    out = {}
    for item in items:
        name, sep, column = item.partition("=")
        if not sep or not column or name not in (*POSITION_COLUMNS, *FORCE_OF.values(), "t"):
            raise UsageError("--column", f"expected NAME=HEADER with NAME one of t, "
                             f"{', '.join(POSITION_COLUMNS)}, {', '.join(FORCE_OF.values())}; "
                             f"got '{item}'")
        out[name] = column
    return out


def run(request: VerifyRequest) -> VerifyResult:
    loaded = load_spec(request.spec) if request.spec is not None else None
    paths: list[Path] = list(request.measurements)
    if not paths and loaded is not None:
        paths = require_spec_measurements(loaded, request.allowed_paths)
    records = load_measurements(paths, request.column_mapping, request.options.reference,
                                request.topics)
    return verify_records(records, loaded, request.options, request.excitation_given)


def render(results: Sequence[VerifyResult], console: Console) -> None:
    from impedtool.report.console import fmt, print_notes, table

    def interval(values: tuple[float, float] | None) -> str:
        return "(not fitted)" if values is None else f"[{fmt(values[0])}, {fmt(values[1])}]"

    for result in results:
        files = ", ".join(m.file for m in result.inputs.measurements)
        console.print(f"[bold]impedtool verify[/bold]: {files}"
                      + (f" against {result.spec}" if result.spec else "")
                      + f" ({result.inputs.excitation} excitation)")
        rows = []
        for axis, e in result.results.axes.items():
            band = e.coherent_band
            if e.fit is None or e.fit_ci is None or band is None:
                rows.append([axis, "-", "-", "-", "-", "none", "-", fmt(e.passed)])
                continue
            comp = e.comparison
            deviation = (f"{comp.worst_magnitude_db:+.2f} dB @ "
                         f"{fmt(comp.worst_magnitude_frequency)} Hz, "
                         f"{comp.worst_phase_deg:+.1f} deg @ "
                         f"{fmt(comp.worst_phase_frequency)} Hz") if comp else "-"
            rows.append([
                axis,
                f"{fmt(e.fit.stiffness)} {interval(e.fit_ci.stiffness)}",
                f"{fmt(e.fit.damping)} {interval(e.fit_ci.damping)}",
                f"{fmt(e.fit.inertia)} {interval(e.fit_ci.inertia)}",
                f"{fmt(e.fit.delay)} {interval(e.fit_ci.delay)}",
                f"{fmt(band[0])}-{fmt(band[1])}",
                deviation,
                fmt(e.passed),
            ])
        console.print(table(
            "Identified impedance Z = K + B s + J s^2, times exp(s T) (95 % intervals)",
            ["axis", "K [N/m]", "B [N*s/m]", "J [kg]", "delay T [s]", "coherent band [Hz]",
             "worst deviation from spec", "ok"], rows, console))
        for axis, e in result.results.axes.items():
            if e.mean_magnitude_db is not None:
                unit = axis.units.stiffness
                console.print(f"  {axis}: mean |Z| over the band {e.mean_magnitude_db:.2f} dB "
                              f"re 1 {unit} = {fmt(e.mean_magnitude)} {unit} (the analyser reading "
                              "of report section 6.3)")
        matrix = result.results.matrix
        if matrix:
            rows = []
            for key, entry in matrix.entries.items():
                fit = entry.fit
                rows.append([
                    f"Z[{key}]",
                    "as the axis's fit above" if fit is None else
                    f"{fmt(fit.stiffness)} {interval(fit.stiffness_ci)} {entry.stiffness_unit}",
                    "" if fit is None else
                    f"{fmt(fit.damping)} {interval(fit.damping_ci)} {entry.damping_unit}",
                    "-" if entry.ratio is None else fmt(entry.ratio),
                    "-" if entry.noise_floor is None else fmt(entry.noise_floor),
                    entry.verdict or "-",
                ])
            console.print(table(
                f"Impedance matrix over {fmt(matrix.band[0])}-{fmt(matrix.band[1])} Hz "
                "(95 % intervals)",
                ["entry", "K_ab", "B_ab", "max |Z_ab|/|Z_bb|", "noise floor", "verdict"], rows,
                console))
            bw = matrix.decoupled_bandwidth
            console.print(f"  cross terms {matrix.decoupling} against "
                          f"{matrix.decoupling_threshold:g} of the diagonal; the estimates stay "
                          f"below it up to "
                          f"{fmt(bw) + ' Hz' if bw is not None else 'no frequency'}")
        print_notes(result, console)


