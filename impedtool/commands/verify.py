"""`impedtool verify`: identify the achieved impedance from measurements, compare with the spec.

Request (options checked before any work), run (records -> :func:`impedtool.verification.verify`),
and the rendering: the table and the Bode figure, drawn from the result's own responses.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from impedtool.commands import options as opt
from impedtool.commands.result import CommandResult, Finding
from impedtool.data import load_each
from impedtool.data.measurements import FORCE_OF, POSITION_COLUMNS, Measurement, load_measurement
from impedtool.errors import SpecError, UsageError
from impedtool.spec import LoadedSpec, load_spec, resolve
from impedtool.verification import VerifyInputs, VerifyOptions, VerifyReport, summarise, verify

if TYPE_CHECKING:
    from rich.console import Console

VerifyResult = CommandResult[VerifyInputs, VerifyReport]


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

    @classmethod
    def from_options(cls, measurements: Sequence[Path] | None, spec: Path | None,
                     axis: str | None = None, excitation: str | None = None,
                     band: str | None = None, column: Sequence[str] | None = None,
                     fit_inertia: bool | None = None, plot: str | None = None,
                     allow_path: Sequence[Path] = (), reference: str | None = None
                     ) -> VerifyRequest:
        if excitation is not None and excitation not in ("force", "position"):
            raise UsageError("--excitation", f"expected 'force' or 'position', got '{excitation}'")
        if not measurements and spec is None:
            raise UsageError("MEASUREMENT", "give measurement files, or --spec with "
                                            "verification.measurements")
        if reference is not None and not reference.strip():
            raise UsageError("--reference", "expected a column name")
        options = VerifyOptions(axis=opt.axis(axis), excitation=excitation or "force",
                                band=parse_band(band) if band else None, fit_inertia=fit_inertia,
                                reference=reference)
        return cls(tuple(measurements or ()), spec, options, excitation is not None,
                   parse_mapping(column or []), opt.output_path(plot, "--plot", opt.PLOT_SUFFIXES,
                                   inputs=[*(measurements or ()), spec]), tuple(allow_path))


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


def load_measurements(paths: Sequence[str | Path], mapping: dict[str, str],
                      reference: str | None = None) -> list[Measurement]:
    """Load every measurement, collecting every file's problem before failing."""
    return load_each(paths, lambda p: load_measurement(p, mapping, reference))


def require_spec_measurements(loaded: LoadedSpec, allowed: Sequence[Path] = ()) -> list[Path]:
    paths = resolve.measurement_paths(loaded, allowed)
    if not paths:
        raise SpecError([loaded.problem(("verification",), "expected measurement files: give "
                                        "them on the command line or in "
                                        "verification.measurements")])
    return paths


def run(request: VerifyRequest) -> VerifyResult:
    loaded = load_spec(request.spec) if request.spec is not None else None
    paths: list[Path] = list(request.measurements)
    if not paths and loaded is not None:
        paths = require_spec_measurements(loaded, request.allowed_paths)
    records = load_measurements(paths, request.column_mapping, request.options.reference)
    return verify_records(records, loaded, request.options, request.excitation_given)


def verify_records(records: Sequence[Measurement], loaded: LoadedSpec | None,
                   options: VerifyOptions, excitation_given: bool = False) -> VerifyResult:
    """Verify loaded records against a loaded spec (the `measured-evidence` check uses this)."""
    from dataclasses import replace

    verification = loaded.spec.verification if loaded is not None else None
    if not excitation_given and verification is not None:
        options = replace(options, excitation=verification.excitation)
    designs = resolve.designs(loaded) if loaded is not None else {}
    report, notes = verify(records, designs, resolve.tolerances(loaded), options,
                           compare=loaded is not None)
    if report.passed is None:
        notes.append("nothing judged: identified only" + (
            "; give --spec with an impedance to compare with" if loaded is None else
            "; the spec has no impedance stiffness on the measured axes"))
    findings = tuple(Finding(f"results.axes.{axis}", "; ".join(entry.comparison.failures)
                             if entry.comparison is not None and entry.comparison.failures
                             else "nothing identified: no band with enough coherence")
                     for axis, entry in report.axes.items() if entry.passed is False)
    return CommandResult("verify", loaded.file if loaded else None,
                         summarise(records, options.excitation, options.band), report,
                         report.passed, tuple(notes), findings)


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


def draw(result: VerifyResult, path: Path) -> None:
    """Bode magnitude and phase of measured and specified impedance with the tolerance band and
    the coherence (report figures 2-4, 6-6); a grid of |Z_ij| for the cross-impedances."""
    from impedtool.identification import model_impedance
    from impedtool.report.figures import pyplot, save

    plt = pyplot()
    panels = {a: e for a, e in result.results.axes.items()
              if e.response is not None and e.model is not None and e.coherent_band is not None}
    matrix = result.results.matrix
    n = max(len(panels), 1)
    extra_rows = 1 if matrix else 0
    fig = plt.figure(figsize=(6.2 * n, 7.5 + 3.0 * extra_rows), layout="constrained")
    grid = fig.add_gridspec(3 + extra_rows, n, height_ratios=[3, 2, 1.2] + [3] * extra_rows)
    for col, (axis, entry) in enumerate(panels.items()):
        r, band, fit = entry.response, entry.coherent_band, entry.model
        assert r is not None and band is not None and fit is not None
        f = r.frequency
        ax_mag = fig.add_subplot(grid[0, col])
        ax_ph = fig.add_subplot(grid[1, col], sharex=ax_mag)
        ax_coh = fig.add_subplot(grid[2, col], sharex=ax_mag)
        ax_mag.semilogx(f, 20 * np.log10(np.abs(r.impedance)), lw=1, label="measured")
        # Unwrapped, as the report's figures 6-x draw the phase (no jumps at +-180 degrees).
        ax_ph.semilogx(f, np.degrees(np.unwrap(np.angle(r.impedance))), lw=1)
        fitted = model_impedance(f, fit.stiffness, fit.damping, fit.inertia, fit.delay)
        ax_mag.semilogx(f, 20 * np.log10(np.abs(fitted)), lw=1, ls="-.", label="fit")
        ax_ph.semilogx(f, np.degrees(np.unwrap(np.angle(fitted))), lw=1, ls="-.")
        spec = entry.spec
        if spec is not None:
            z = model_impedance(f, spec.k, spec.b, spec.j)
            mag = 20 * np.log10(np.abs(z))
            ax_mag.semilogx(f, mag, "k--", lw=1, label="spec")
            tol = entry.magnitude_tolerance_db
            if tol is not None:
                ax_mag.fill_between(f, mag - tol, mag + tol, color="k", alpha=0.1,
                                    label=f"+-{tol:g} dB")
            ax_ph.semilogx(f, np.degrees(np.unwrap(np.angle(z))), "k--", lw=1)
        for a in (ax_mag, ax_ph, ax_coh):
            a.axvspan(band[0], band[1], color="g", alpha=0.15,
                      label="coherent band" if a is ax_coh else None)
            a.grid(True, which="both", alpha=0.3)
        ax_coh.semilogx(f, r.coherence, lw=1, color="g")
        ax_coh.axhline(entry.coherence_threshold, color="k", ls=":", lw=1,
                       label=f"threshold {entry.coherence_threshold:g}")
        ax_coh.set_ylim(0, 1.05)
        ax_coh.legend(fontsize=7, loc="lower left")
        # Out of the coherent band the unwrapped noise wanders by thousands of degrees: the
        # phase axis is scaled to what the band shows.
        inside = (f >= band[0]) & (f <= band[1])
        shown = [np.degrees(np.unwrap(np.angle(v)))[inside]
                 for v in (r.impedance, fitted) if np.any(inside)]
        if shown:
            lo_ph = min(float(np.min(v)) for v in shown)
            hi_ph = max(float(np.max(v)) for v in shown)
            ax_ph.set_ylim(lo_ph - 45.0, hi_ph + 45.0)
        ax_mag.set_title(f"axis {axis}: impedance F/X (coherent band shaded)", fontsize=10)
        ax_mag.set_ylabel(f"|Z| [dB re 1 {axis.units.stiffness}]")
        ax_ph.set_ylabel("phase, unwrapped [deg]")
        ax_coh.set_ylabel("coherence")
        ax_coh.set_xlabel("frequency [Hz]")
        ax_mag.legend(fontsize=8)
    if matrix and matrix.frequency is not None and matrix.impedance is not None:
        names = matrix.axes
        sub = grid[3, :].subgridspec(len(names), len(names))
        for i in range(len(names)):
            for j in range(len(names)):
                a = fig.add_subplot(sub[i, j])
                a.loglog(matrix.frequency, np.abs(matrix.impedance[:, i, j]), lw=0.8)
                # The entry's name inside the panel, so that it cannot collide with the labels
                # of the panel above.
                a.text(0.03, 0.9, f"Z[{names[i]},{names[j]}]", transform=a.transAxes,
                       fontsize=7, va="top")
                a.tick_params(labelsize=6)
                unit = names[i].units.force + "/" + names[j].units.position
                a.set_ylabel(f"|Z| [{unit}]", fontsize=6)
                a.set_xlabel("frequency [Hz]", fontsize=6)
    save(fig, path)
    plt.close(fig)
