"""`impedtool rank`: order recorded insertion trials by the report's three criteria.

Request, run (trials -> :mod:`impedtool.analysis.ranking`), and the rendering of the ranking table.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from impedtool.analysis.ranking import rank, reasons, trial_metrics
from impedtool.core.errors import UsageError
from impedtool.core.result import CommandResult, Finding
from impedtool.spec import load_spec, resolve

if TYPE_CHECKING:
    from rich.console import Console
from impedtool.evaluation.rank import (
    DEFAULT_TOLERANCE,
    RankedTrial,
    RankInputs,
    RankReport,
    RankResult,
    Recommendation,
    TrialInputs,
    _slot_end,
    load_trials,
)


@dataclass(frozen=True)
class RankRequest:
    trials: tuple[Path, ...]
    spec: Path | None = None
    insertion_axis: str | None = None
    target: float | None = None
    tolerance: float | None = None
    """None: the trial's own (simulate writes it), else 1 mm."""


def run(request: RankRequest) -> RankResult:
    import math

    if request.tolerance is not None and not (math.isfinite(request.tolerance)
                                               and request.tolerance >= 0):
        raise UsageError("--tolerance", f"expected a depth >= 0 m, got {request.tolerance}")
    if request.target is not None and not math.isfinite(request.target):
        raise UsageError("--target", f"expected a finite depth in m, got {request.target}")
    loaded = load_spec(request.spec) if request.spec is not None else None
    found = resolve.insertion_ranges(loaded) if loaded is not None else None
    trials = load_trials(request.trials)
    metrics = []
    inputs = []
    for trial in trials:
        axis = request.insertion_axis or (next(iter(trial.target)) if trial.target else None) or (
            found[2].insertion.value if found else None)
        if axis is None or axis not in trial.columns:
            raise UsageError("--insertion-axis", f"{trial.file}: which column is the insertion "
                             "axis? give --insertion-axis, a '# target:' header, or --spec")
        depth_target = request.target if request.target is not None else (
            trial.target.get(axis) or (_slot_end(*found[:2]) if found else None))
        if depth_target is None:
            raise UsageError("--target", f"{trial.file}: no target depth; give --target, a "
                             "'# target:' header, or --spec with task.insertion")
        forces = [v for k, v in trial.columns.items() if k.startswith("f")]
        tolerance = (request.tolerance if request.tolerance is not None
                     else trial.completion_tolerance if trial.completion_tolerance is not None
                     else DEFAULT_TOLERANCE)
        metrics.append(trial_metrics(trial.file, trial.columns["t"], trial.columns[axis],
                                     trial.columns.get(f"{axis}_ref"), forces, depth_target,
                                     tolerance))
        inputs.append(TrialInputs(trial.file, axis, depth_target, trial.impedance))
    ordered = rank(metrics)
    by_file = {t.file: t for t in trials}
    recommended = (Recommendation(ordered[0].name, by_file[ordered[0].name].impedance,
                                  tuple(reasons(ordered))) if ordered else None)
    report = RankReport(tuple(RankedTrial(m, by_file[m.name].impedance) for m in ordered),
                        recommended)
    passed = bool(ordered) and ordered[0].completed
    notes = () if passed else ("no trial completed the insertion",)
    findings = () if passed else (Finding("results.ranking", "no trial completed the insertion"),)
    return CommandResult("rank", loaded.file if loaded else None, RankInputs(tuple(inputs)),
                         report, passed, notes, findings)


def render(results: Sequence[RankResult], console: Console) -> None:
    from impedtool.report.console import fmt, print_notes, table

    for result in results:
        rows = []
        for i, ranked in enumerate(result.results.ranking, start=1):
            m = ranked.metrics
            rows.append([str(i), m.name, fmt(m.completed), fmt(m.peak_force), fmt(m.rms_force),
                         fmt(m.stall_time), fmt(m.force_oscillation), fmt(m.rms_jerk),
                         impedance_text(ranked.impedance)])
        console.print(table("Trials ranked: completion, then peak force, then smoothness "
                            "(|F| the norm of the interface force over the axes, "
                            "sqrt(f_1^2 + f_2^2 + ...))",
                            ["#", "trial", "completed", "peak |F| [N]", "RMS |F| [N]",
                             "stall [s]",
                             "oscillation [N]", "RMS jerk [m/s^3]", "impedance"], rows, console))
        rec = result.results.recommended
        if rec:
            shown = impedance_text(rec.impedance) if rec.impedance else "impedance not given"
            console.print(f"recommended: {rec.file} ({shown})", markup=False)
            for reason in rec.reasons:
                console.print(f"  - {reason}", markup=False)
        print_notes(result, console)


def impedance_text(impedance: dict[str, Any] | None) -> str:
    """'y: K 62 N/m, B 150 N*s/m; z: ...' from a trial's impedance header, for people."""
    from impedtool.core.records import Axis
    from impedtool.report.console import fmt

    if not impedance:
        return "-"
    parts = []
    for axis, values in impedance.items():
        known = Axis.parse(str(axis))
        units = known.units if known is not None else None
        if not isinstance(values, dict):
            parts.append(f"{axis}: {values}")
            continue
        terms = []
        for name, symbol in (("stiffness", "K"), ("damping", "B"), ("inertia", "J")):
            if name in values:
                unit = getattr(units, name) if units is not None else ""
                terms.append(f"{symbol} {fmt(values[name])} {unit}".rstrip())
        parts.append(f"{axis}: {', '.join(terms)}")
    return "; ".join(parts)


