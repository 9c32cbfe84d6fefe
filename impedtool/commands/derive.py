"""`impedtool derive`: force-limit bounds, jamming conditions and a recommended design."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from impedtool.commands.result import CommandResult
from impedtool.requirements import (
    AxisImpedance,
    AxisTask,
    InsertionGeometry,
    axis_bounds,
    insertion_analysis,
    recommend,
)
from impedtool.spec.loader import LoadedSpec
from impedtool.spec.models import AXES, is_rotational


@dataclass(frozen=True)
class DeriveInputs:
    """The SI numbers `derive` works on, with where each inferred value came from."""

    tasks: dict[str, AxisTask]
    designs: dict[str, AxisImpedance]
    geometry: InsertionGeometry | None
    insertion_axes: tuple[str, str] | None
    inferred: dict[str, str]
    """``axis.field`` -> the spec key it was taken from, for values the user did not set."""


def derive_inputs(loaded: LoadedSpec) -> DeriveInputs:
    """Collect per-axis tasks and designs from a spec, applying defaults.

    The task's ``force_limit`` (``torque_limit`` on rotational axes) is the default
    F_M of every axis. With an insertion, the lateral axis's position error
    defaults to the lateral misalignment, and the insertion axis's to
    Z_R(t_f) - Z_D: the reference-position error at which the peg jams at D, the
    largest the task produces.
    """
    spec = loaded.spec
    task = spec.task
    task_axes: dict[str, dict[str, float | None]] = (
        task.axes.resolved() if task and task.axes else {})
    designs_raw: dict[str, dict[str, float | None]] = (
        spec.impedance.resolved() if spec.impedance else {})
    ins = task.insertion if task else None
    inferred: dict[str, str] = {}

    geometry = None
    insertion_axes = None
    if ins is not None:
        geometry = InsertionGeometry(
            chamfer_angle=ins.chamfer_angle,
            friction=ins.friction,
            lateral_misalignment=ins.lateral_misalignment,
            chamfer_end_depth=ins.chamfer_end_depth,
            slot_end_depth=ins.slot_end_depth,
            reference_final_depth=ins.reference_final_depth,
        )
        insertion_axes = (ins.insertion_axis, ins.lateral_axis)

    names = set(task_axes) | set(designs_raw) | set(insertion_axes or ())
    tasks: dict[str, AxisTask] = {}
    for axis in sorted(names, key=AXES.index):
        values = dict(task_axes.get(axis, {}))
        if values.get("force_limit") is None and task is not None:
            default = task.torque_limit if is_rotational(axis) else task.force_limit
            if default is not None:
                values["force_limit"] = default
                inferred[f"{axis}.force_limit"] = (
                    "task.torque_limit" if is_rotational(axis) else "task.force_limit")
        if ins is not None and values.get("max_position_error") is None:
            if axis == ins.lateral_axis:
                values["max_position_error"] = ins.lateral_misalignment
                inferred[f"{axis}.max_position_error"] = "task.insertion.lateral_misalignment"
            elif axis == ins.insertion_axis:
                values["max_position_error"] = ins.reference_final_depth - ins.chamfer_end_depth
                inferred[f"{axis}.max_position_error"] = (
                    "task.insertion.reference_final_depth - task.insertion.chamfer_end_depth")
        tasks[axis] = AxisTask(
            force_limit=values.get("force_limit"),
            max_position_error=values.get("max_position_error"),
            max_velocity_error=values.get("max_velocity_error"),
            max_acceleration_error=values.get("max_acceleration_error"),
        )
    designs = {axis: AxisImpedance(v.get("stiffness"), v.get("damping"), v.get("inertia"))
               for axis, v in designs_raw.items()}
    return DeriveInputs(tasks, designs, geometry, insertion_axes, inferred)


def run_derive(loaded: LoadedSpec) -> CommandResult:
    """Run every derive analysis on one spec."""
    inputs = derive_inputs(loaded)
    notes: list[str] = []
    axes_results: dict[str, Any] = {}
    checks: list[bool] = []
    unjudged = []
    for axis, task in inputs.tasks.items():
        design = inputs.designs.get(axis)
        bounds = axis_bounds(task, design)
        axes_results[axis] = asdict(bounds)
        if bounds.within_force_limit is not None:
            checks.append(bounds.within_force_limit)
            if not bounds.within_force_limit:
                notes.append(f"{axis}: peak force {bounds.peak_force:.4g} exceeds the limit "
                             f"{task.force_limit:.4g} (J da + B dv + K dx <= F, eq. 4-6)")
        elif design is not None:
            unjudged.append(axis)
    if unjudged:
        notes.append(f"{' '.join(unjudged)}: no force limit and error bound, so the design's "
                     "peak force is not judged there")

    insertion: dict[str, Any] | None = None
    required_ratio = None
    if inputs.geometry is not None and inputs.insertion_axes is not None:
        ins_axis, lat_axis = inputs.insertion_axes
        k_ins = inputs.designs.get(ins_axis, AxisImpedance()).stiffness
        k_lat = inputs.designs.get(lat_axis, AxisImpedance()).stiffness
        analysis = insertion_analysis(inputs.geometry, k_ins, k_lat)
        insertion = {"insertion_axis": ins_axis, "lateral_axis": lat_axis, **asdict(analysis)}
        required_ratio = analysis.required_stiffness_ratio
        if analysis.min_stiffness_ratio is None:
            notes.append(
                f"friction {inputs.geometry.friction:g} >= cot(chamfer angle) = "
                f"{analysis.friction_limit:.4g}: every design jams on the chamfer")
            checks.append(False)
        if analysis.chamfer_ok is not None and analysis.slot_ok is not None:
            checks.extend([analysis.chamfer_ok, analysis.slot_ok])
            mu = inputs.geometry.friction
            if not analysis.chamfer_ok:
                notes.append(
                    f"jams on the chamfer: friction {mu:g} above the design's maximum "
                    f"{analysis.max_friction:.4g}; K_{ins_axis}/K_{lat_axis} = "
                    f"{analysis.stiffness_ratio:.4g} needs to be at least "
                    f"{analysis.min_stiffness_ratio or math.inf:.4g} (eq. 4-16)")
            if not analysis.slot_ok:
                notes.append(
                    f"jams in the slot: friction {mu:g} above the design's maximum "
                    f"{analysis.slot_max_friction:.4g}; K_{ins_axis}/K_{lat_axis} needs to be "
                    f"at least {analysis.min_slot_stiffness_ratio:.4g}")
        elif inputs.designs:
            notes.append(f"the design needs stiffness on both {ins_axis} and {lat_axis} "
                         "for the jamming checks")

    recommended = recommend(inputs.tasks, inputs.designs, inputs.insertion_axes, required_ratio)
    recommended_json = None if recommended is None else {a: asdict(r) for a, r in recommended.items()}
    if not inputs.designs:
        if recommended is None:
            checks.append(False)
        elif not recommended:
            notes.append("no axis has both a force limit and a position error: nothing to derive")

    results = {"axes": axes_results, "insertion": insertion, "recommended": recommended_json}
    return CommandResult(
        command="derive",
        spec=loaded.file,
        inputs=_inputs_json(inputs),
        results=results,
        passed=all(checks),
        notes=notes,
    )


def _inputs_json(inputs: DeriveInputs) -> dict[str, Any]:
    geometry = None
    if inputs.geometry is not None:
        geometry = asdict(inputs.geometry)
        geometry["chamfer_angle_deg"] = math.degrees(inputs.geometry.chamfer_angle)
    return {
        "task": {axis: asdict(t) for axis, t in inputs.tasks.items()},
        "impedance": {axis: asdict(d) for axis, d in inputs.designs.items()},
        "insertion": geometry,
        "inferred": inputs.inferred,
    }
