"""`impedtool rank`: order recorded insertion trials by the report's three criteria."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

from impedtool.commands.common import load_each
from impedtool.commands.result import CommandResult
from impedtool.errors import UsageError
from impedtool.measurements import Trial, load_trial
from impedtool.ranking import rank, reasons, trial_metrics
from impedtool.spec.loader import LoadedSpec


def load_trials(paths: list[Path]) -> list[Trial]:
    return load_each(paths, load_trial)


def run_rank(trials: list[Trial], loaded: LoadedSpec | None, insertion_axis: str | None,
             target: float | None, tolerance: float) -> CommandResult:
    ins = loaded.spec.task.insertion if loaded and loaded.spec.task else None
    metrics = []
    inputs: dict[str, Any] = {"trials": []}
    for trial in trials:
        axis = insertion_axis or (next(iter(trial.target)) if trial.target else None) or (
            ins.insertion_axis if ins else None)
        if axis is None or axis not in trial.columns:
            raise UsageError("--insertion-axis", f"{trial.file}: which column is the insertion "
                             "axis? give --insertion-axis, a '# target:' header, or --spec")
        depth_target = target if target is not None else trial.target.get(axis) or (
            ins.slot_end_depth if ins else None)
        if depth_target is None:
            raise UsageError("--target", f"{trial.file}: no target depth; give --target, a "
                             "'# target:' header, or --spec with task.insertion")
        forces = [v for k, v in trial.columns.items() if k.startswith("f")]
        m = trial_metrics(trial.file, trial.columns["t"], trial.columns[axis],
                          trial.columns.get(f"{axis}_ref"), forces, depth_target, tolerance)
        metrics.append(m)
        inputs["trials"].append({"file": trial.file, "insertion_axis": axis,
                                 "target": depth_target, "impedance": trial.impedance})
    ordered = rank(metrics)
    by_file = {t.file: t for t in trials}
    results = {
        "ranking": [{**asdict(m), "impedance": by_file[m.name].impedance} for m in ordered],
        "recommended": {"file": ordered[0].name,
                        "impedance": by_file[ordered[0].name].impedance,
                        "reasons": reasons(ordered)} if ordered else None,
    }
    passed = bool(ordered) and ordered[0].completed
    notes = [] if passed else ["no trial completed the insertion"]
    return CommandResult("rank", loaded.file if loaded else None, inputs, results, passed, notes)
