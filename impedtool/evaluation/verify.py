"""Measurements identified and compared with a spec (:mod:`impedtool.analysis.verification`)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from impedtool.analysis.verification import (
    AxisVerification,
    VerifyInputs,
    VerifyOptions,
    VerifyReport,
    summarise,
    verify,
)
from impedtool.core.errors import SpecError
from impedtool.core.records import Axis
from impedtool.core.result import CommandResult, Finding
from impedtool.data import load_each
from impedtool.data.bags import BagTopics
from impedtool.data.measurements import Measurement, load_measurement
from impedtool.spec import LoadedSpec, resolve

VerifyResult = CommandResult[VerifyInputs, VerifyReport]


def load_measurements(paths: Sequence[str | Path], mapping: dict[str, str],
                      reference: str | None = None, topics: BagTopics | None = None
                      ) -> list[Measurement]:
    """Load every measurement (CSV, NPZ or ROS 2 bag), collecting every file's problem before
    failing."""
    return load_each(paths, lambda p: load_measurement(p, mapping, reference, topics))


def require_spec_measurements(loaded: LoadedSpec, allowed: Sequence[Path] = ()) -> list[Path]:
    paths = resolve.measurement_paths(loaded, allowed)
    if not paths:
        raise SpecError([loaded.problem(("verification",), "expected measurement files: give "
                                        "them on the command line or in "
                                        "verification.measurements")])
    return paths


def verify_records(records: Sequence[Measurement], loaded: LoadedSpec | None,
                   options: VerifyOptions, excitation_given: bool = False) -> VerifyResult:
    """Verify loaded records against a loaded spec (the `measured-evidence` check uses this)."""
    from dataclasses import replace

    verification = loaded.spec.verification if loaded is not None else None
    if not excitation_given and verification is not None:
        options = replace(options, excitation=verification.excitation)
    if options.model is None and verification is not None and verification.model is not None:
        from impedtool.analysis.verification import MODEL_NAMES

        options = replace(options, model=MODEL_NAMES[verification.model])
    designs = resolve.designs(loaded) if loaded is not None else {}
    report, notes = verify(records, designs, resolve.tolerances(loaded), options,
                           compare=loaded is not None)
    if report.passed is None:
        notes.append("nothing judged: identified only" + (
            "; give --spec with an impedance to compare with" if loaded is None else
            "; the spec has no impedance stiffness on the measured axes"))
    findings = tuple(Finding(f"results.axes.{axis}", _why(axis, entry))
                     for axis, entry in report.axes.items() if entry.passed is False)
    return CommandResult("verify", loaded.file if loaded else None,
                         summarise(records, options.excitation, options.band), report,
                         report.passed, tuple(notes), findings,
                         inconclusive=report.inconclusive)


def _why(axis: Axis, entry: AxisVerification) -> str:
    """What a failed or inconclusive axis's finding says."""
    if entry.comparison is not None and entry.comparison.failures:
        return f"{entry.verdict}: " + "; ".join(entry.comparison.failures)
    if not entry.runs:
        return f"fail: not verified: no {axis} column in the records"
    if entry.fit_findings:
        return "inconclusive: " + "; ".join(entry.fit_findings)
    return "inconclusive: nothing identified: no band with enough coherence"


