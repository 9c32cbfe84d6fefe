"""`impedtool verify`: identify the achieved impedance from measurements, compare with the spec."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from impedtool.commands.common import load_each
from impedtool.commands.result import CommandResult
from impedtool.errors import SpecError, UsageError
from impedtool.identification import (
    coherent_band,
    compare_with_spec,
    cross_coupling,
    fit_impedance,
    impedance_matrix,
    impedance_response,
    mean_magnitude_db,
)
from impedtool.measurements import FORCE_OF, POSITION_COLUMNS, Measurement, load_measurement
from impedtool.spec.loader import LoadedSpec

DECOUPLING_THRESHOLD = 0.1
"""Cross terms below a tenth of the diagonal (-20 dB) count as decoupled."""


@dataclass
class VerifyOptions:
    axis: str | None = None
    excitation: str | None = None
    band: tuple[float, float] | None = None
    column_mapping: dict[str, str] = field(default_factory=dict)
    fit_inertia: bool | None = None
    """None: fit J only where the spec's design has a non-zero inertia (see run_verify)."""


def load_all(paths: Sequence[str | Path], mapping: dict[str, str]) -> list[Measurement]:
    """Load every measurement, collecting every file's problem before failing."""
    return load_each(paths, lambda p: load_measurement(p, mapping))


def measurement_paths(loaded: LoadedSpec) -> list[Path]:
    """The spec's `verification.measurements`, relative to the spec file."""
    v = loaded.spec.verification
    if v is None or not v.measurements:
        return []
    base = Path(loaded.file).parent
    return [base / m for m in v.measurements]


def run_verify(measurements: list[Measurement], loaded: LoadedSpec | None,
               options: VerifyOptions) -> CommandResult:
    """Identify each measured axis, the cross-impedance matrix, and compare with the spec."""
    rates = {round(m.sample_rate, 6) for m in measurements}
    if len(rates) > 1:
        raise UsageError("MEASUREMENT", "the records have different sample rates "
                         f"({', '.join(f'{r:g} Hz' for r in sorted(rates))}); resample them alike")
    fs = measurements[0].sample_rate
    verification = loaded.spec.verification if loaded else None
    excitation = options.excitation or (verification.excitation if verification else "force")
    threshold = verification.coherence_threshold if verification else 0.9
    designs: dict[str, dict[str, float | None]] = (loaded.spec.impedance.resolved()
               if loaded is not None and loaded.spec.impedance is not None else {})
    measured_axes = [a for a in POSITION_COLUMNS if any(a in m.axes() for m in measurements)]
    if options.axis is not None:
        if options.axis not in measured_axes:
            raise UsageError("--axis", f"axis '{options.axis}' has no position and force columns "
                             f"in the records; measured: {', '.join(measured_axes) or 'none'}")
        measured_axes = [options.axis]
    notes = [n for m in measurements for n in m.notes]
    axes: dict[str, Any] = {}
    passed = True
    plots: dict[str, Any] = {}
    for axis in measured_axes:
        runs = [m for m in measurements if axis in m.axes()]
        response = impedance_response([m.columns[axis] for m in runs],
                                      [m.columns[FORCE_OF[axis]] for m in runs], fs, excitation)
        band = options.band or coherent_band(response, threshold)
        entry: dict[str, Any] = {"runs": [m.file for m in runs], "coherent_band": band,
                                 "coherence_threshold": threshold}
        if band is None:
            notes.append(f"{axis}: no band with coherence >= {threshold:g}; nothing identified")
            entry["pass"] = False
            passed = False
            axes[axis] = entry
            continue
        design = designs.get(axis)
        # J and the delay are nearly interchangeable over a low band (exp(j w T) ~ 1 + j w T
        # - w^2 T^2/2 trades against B and J), so J is fitted only when the design has one or
        # the user asks: the report sets J = 0 in most experiments.
        fit_j = (options.fit_inertia if options.fit_inertia is not None
                 else bool(design and design.get("inertia")))
        fit = fit_impedance(response, band, fit_inertia=fit_j)
        entry["fit"] = {"stiffness": fit.stiffness, "damping": fit.damping,
                        "inertia": fit.inertia, "delay": fit.delay}
        entry["fit_ci"] = {k: list(fit.ci[k]) if k in fit.ci else None
                           for k in ("stiffness", "damping", "inertia", "delay")}
        entry["inertia_fitted"] = fit_j
        entry["fit_quality"] = {"points": fit.points, "weighted_residual_rms": fit.residual_rms}
        mean_db = mean_magnitude_db(response, band)
        entry["mean_magnitude_db"] = mean_db
        entry["mean_magnitude"] = 10 ** (mean_db / 20)
        entry["pass"] = True
        if design is not None and design.get("stiffness") is not None:
            v = verification
            comparison = compare_with_spec(
                response, band, fit, design.get("stiffness") or 0.0,
                design.get("damping") or 0.0, design.get("inertia") or 0.0,
                v.magnitude_tolerance_db if v else 3.0,
                math.degrees(v.phase_tolerance) if v and v.phase_tolerance is not None else None,
                v.parameter_tolerance_percent if v else None)
            entry["spec"] = {"stiffness": design.get("stiffness"),
                             "damping": design.get("damping") or 0.0,
                             "inertia": design.get("inertia") or 0.0}
            entry["comparison"] = asdict(comparison)
            entry["pass"] = comparison.passed
            passed &= comparison.passed
            notes.extend(f"{axis}: {f}" for f in comparison.failures)
        elif loaded is not None:
            notes.append(f"{axis}: the spec has no impedance stiffness for this axis; identified "
                         "only")
        axes[axis] = entry
        plots[axis] = {"response": response, "band": band, "fit": fit,
                       "spec": entry.get("spec"), "verification": verification}
    matrix, matrix_note, matrix_plot = _matrix(measurements, measured_axes, fs, excitation, axes)
    if matrix_note:
        notes.append(matrix_note)
    inputs = {"measurements": [{"file": m.file, "sample_rate": m.sample_rate,
                                "samples": int(m.columns["t"].size),
                                "columns": sorted(m.columns)} for m in measurements],
              "excitation": excitation, "band": options.band}
    extra = {"plot": plots, "matrix": matrix_plot}
    return CommandResult("verify", loaded.file if loaded else None, inputs,
                         {"axes": axes, "matrix": matrix}, passed, notes, extra)


def _matrix(measurements: list[Measurement], axes: list[str], fs: float, excitation: str,
            per_axis: dict[str, Any]) -> tuple[dict[str, Any] | None, str | None, Any]:
    common = [a for a in axes if all(a in m.axes() for m in measurements)]
    if len(common) < 2:
        return None, None, None
    positions = [np.vstack([m.columns[a] for a in common]) for m in measurements]
    forces = [np.vstack([m.columns[FORCE_OF[a]] for a in common]) for m in measurements]
    bands = [per_axis[a]["coherent_band"] for a in common if per_axis[a].get("coherent_band")]
    if not bands:
        return None, "cross-impedances: no coherent band on any axis", None
    band = (max(b[0] for b in bands), min(b[1] for b in bands))
    if band[0] >= band[1]:
        band = (min(b[0] for b in bands), max(b[1] for b in bands))
    try:
        freq, z = impedance_matrix(positions, forces, fs, excitation)
    except np.linalg.LinAlgError:
        return None, ("cross-impedances: the runs do not excite every axis independently "
                      "(singular excitation spectrum); record one run per direction"), None
    condition = float(np.nanmedian(np.linalg.cond(z)))
    if not math.isfinite(condition):
        return None, "cross-impedances: ill-conditioned estimate", None
    ratios, bandwidth = cross_coupling(freq, z, band, DECOUPLING_THRESHOLD)
    named = {}
    for key, value in ratios.items():
        i, j = (int(v) for v in key.split(","))
        named[f"{common[i]},{common[j]}"] = value
    return ({"axes": common, "band": list(band), "max_cross_ratio": named,
             "decoupling_threshold": DECOUPLING_THRESHOLD,
             "decoupled_bandwidth": bandwidth},
            None, {"axes": common, "frequency": freq, "z": z, "band": band})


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


def require_spec_measurements(loaded: LoadedSpec) -> list[Path]:
    paths = measurement_paths(loaded)
    if not paths:
        raise SpecError([loaded.problem(("verification",), "expected measurement files: give "
                                        "them on the command line or in "
                                        "verification.measurements")])
    return paths

