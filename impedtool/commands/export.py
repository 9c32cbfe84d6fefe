"""`impedtool export`: a spec's impedance design as a real controller's parameters."""

from __future__ import annotations

from dataclasses import asdict

from impedtool.commands.result import CommandResult
from impedtool.errors import SpecError
from impedtool.export import AxisDesign, ExportRefusedError, franka, iiwa, ros2_admittance
from impedtool.spec.loader import LoadedSpec


def designs_of(loaded: LoadedSpec) -> dict[str, AxisDesign]:
    spec = loaded.spec
    if spec.impedance is None:
        raise SpecError([loaded.problem(("impedance",), "expected an 'impedance' section to "
                                                        "export")])
    arms = spec.manipulator.axes.resolved() if spec.manipulator and spec.manipulator.axes else {}
    out = {}
    for axis, v in spec.impedance.resolved().items():
        if v.get("stiffness") is None and v.get("damping") is None:
            continue
        out[axis] = AxisDesign(v.get("stiffness") or 0.0, v.get("damping") or 0.0,
                               v.get("inertia") or 0.0, arms.get(axis, {}).get("inertia"))
    if not out:
        raise SpecError([loaded.problem(("impedance",), "expected stiffness or damping on at "
                                                        "least one axis")])
    return out


def run_export(loaded: LoadedSpec, target: str, tolerance: float = 0.01,
               min_mass: float = 0.1) -> CommandResult:
    """Export; passes when every axis's K and B are reproduced within ``tolerance`` (relative)."""
    designs = designs_of(loaded)
    try:
        if target == "ros2-admittance":
            export = ros2_admittance(designs, loaded.file, min_mass=min_mass)
        elif target == "iiwa":
            export = iiwa(designs, loaded.file)
        else:
            export = franka(designs, loaded.file)
    except ExportRefusedError as exc:
        return CommandResult("export", loaded.file, {"target": target}, {"refused": str(exc)},
                             False, [f"refused: {exc}"])
    notes = list(export.warnings)
    failing = [d for d in export.departures if d.worst_relative > tolerance]
    for d in failing:
        notes.append(f"axis {d.axis}: exported K {d.stiffness_exported:.4g} (spec "
                     f"{d.stiffness_spec:.4g}), B {d.damping_exported:.4g} (spec "
                     f"{d.damping_spec:.4g}): departs by {d.worst_relative:.1%}")
    results = {
        "target": target,
        "parameters": export.parameters,
        "departures": [{**asdict(d), "worst_relative": d.worst_relative}
                       for d in export.departures],
        "tolerance": tolerance,
    }
    return CommandResult("export", loaded.file, {"target": target,
                                                 "designs": {a: asdict(d) for a, d in designs.items()}},
                         results, not failing, notes, extra={"text": export.text})
