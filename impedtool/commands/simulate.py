"""`impedtool simulate`: planar peg insertion under the spec's impedance; sweeps."""

from __future__ import annotations

import math
import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from impedtool.commands.common import SweepRequest
from impedtool.commands.result import CommandResult
from impedtool.errors import SpecError, UsageError
from impedtool.insertion import (
    AxisImpedance,
    InsertionOutcome,
    PegTask,
    PositionLoop,
    Trajectory,
    simulate,
)
from impedtool.requirements import InsertionGeometry, insertion_analysis
from impedtool.spec.loader import LoadedSpec

ROTATION_OF_PLANE = {frozenset("yz"): "rx", frozenset("xz"): "ry", frozenset("xy"): "rz"}
STIFF_ROTATION = AxisImpedance(1000.0, 50.0)
"""Rotation held 'very stiff' where the spec gives none, as in the report's experiments."""
SWEEP_PARAMETERS = ("stiffness_ratio", "friction", "lateral_misalignment", "insertion_speed",
                    "angular_misalignment")


@dataclass(frozen=True)
class Case:
    """Everything one simulation needs, as plain data (picklable for worker processes)."""

    task: PegTask
    lateral: AxisImpedance
    insertion: AxisImpedance
    rotation: AxisImpedance
    loop: PositionLoop | None
    axes: tuple[str, str, str]
    """Spec names of the lateral, insertion and rotational axes."""

    def with_parameter(self, name: str, value: float) -> Case:
        if name == "stiffness_ratio":
            return replace(self, insertion=replace(self.insertion,
                                                   stiffness=value * self.lateral.stiffness))
        return replace(self, task=replace(self.task, **{name: value}))


def build_case(loaded: LoadedSpec) -> Case:
    spec = loaded.spec
    ins = spec.task.insertion if spec.task else None
    if ins is None:
        raise SpecError([loaded.problem(("task",), "expected task.insertion for `simulate`")])
    sim = spec.simulation or _default_simulation()
    designs: dict[str, dict[str, float | None]] = (
        spec.impedance.resolved() if spec.impedance else {})

    def axis(name: str, path: tuple[str, ...]) -> AxisImpedance:
        v = designs.get(name, {})
        if v.get("stiffness") is None:
            raise SpecError([loaded.problem(path, f"expected impedance.{name}.stiffness for the "
                                                  "simulation")])
        return AxisImpedance(v["stiffness"] or 0.0, v.get("damping") or 0.0, v.get("inertia") or 0.0)

    lateral = axis(ins.lateral_axis, ("task", "insertion", "lateral_axis"))
    insertion = axis(ins.insertion_axis, ("task", "insertion", "insertion_axis"))
    rot_name = ROTATION_OF_PLANE[frozenset(ins.insertion_axis + ins.lateral_axis)]
    r = designs.get(rot_name, {})
    rotation = (AxisImpedance(r.get("stiffness") or 0.0, r.get("damping") or 0.0,
                              r.get("inertia") or 0.0) if r.get("stiffness") else STIFF_ROTATION)
    task = PegTask(
        chamfer_angle=ins.chamfer_angle, friction=ins.friction,
        lateral_misalignment=ins.lateral_misalignment, chamfer_end_depth=ins.chamfer_end_depth,
        slot_end_depth=ins.slot_end_depth, reference_final_depth=ins.reference_final_depth,
        peg_width=sim.peg.width, peg_length=sim.peg.length, peg_mass=sim.peg.mass,
        peg_rotational_inertia=sim.peg.rotational_inertia, clearance=sim.clearance,
        chamfer_width=sim.chamfer_width, insertion_speed=sim.insertion_speed,
        start_height=sim.start_height, angular_misalignment=sim.angular_misalignment,
        hold_time=sim.hold_time, contact_stiffness=sim.contact.stiffness,
        contact_damping=sim.contact.damping, compliance_offset=sim.compliance_point_height)
    loop = None
    if sim.manipulator_loop:
        manip = spec.manipulator
        arms: dict[str, dict[str, float | None]] = (
            manip.axes.resolved() if manip is not None and manip.axes else {})
        arm = arms.get(ins.insertion_axis)
        if manip is None or not arm or not arm.get("inertia"):
            raise SpecError([loaded.problem(("simulation", "manipulator_loop"),
                             f"expected manipulator.axes.{ins.insertion_axis} with a positive "
                             "inertia for the manipulator loop")])
        loop = PositionLoop(arm["inertia"] or 0.0, arm.get("damping") or 0.0,
                            arm.get("stiffness") or 0.0, manip.delay)
    return Case(task, lateral, insertion, rotation, loop,
                (ins.lateral_axis, ins.insertion_axis, rot_name))


def _default_simulation() -> Any:
    from impedtool.spec.models import Simulation

    return Simulation()


def _run(case: Case, duration: float | None = None) -> tuple[InsertionOutcome, Trajectory]:
    return simulate(case.task, case.lateral, case.insertion, case.rotation, case.loop, duration)


def _outcome_only(args: tuple[Case, float | None]) -> InsertionOutcome:
    return _run(*args)[0]


def _outcome_json(case: Case, o: InsertionOutcome) -> dict[str, Any]:
    lat, ins, rot = case.axes
    rename = {"lateral": lat, "insertion": ins, "rotation": rot}
    return {
        "success": o.success, "jammed": o.jammed, "jam_location": o.jam_location,
        "wedged": o.wedged, "final_depth": o.final_depth, "time_to_insert": o.time_to_insert,
        "peak_contact_force": o.peak_contact_force, "rms_contact_force": o.rms_contact_force,
        "peak_force": {rename[k]: v for k, v in o.peak_force.items()},
        "rms_force": {rename[k]: v for k, v in o.rms_force.items()},
        "limit_cycle_amplitude": o.limit_cycle_amplitude,
        "two_point_contact_depth": o.two_point_depth,
    }


def run_simulate(loaded: LoadedSpec, duration: float | None = None,
                 sweep: SweepRequest | None = None, jobs: int | None = None,
                 progress: Callable[[int, int], None] | None = None) -> CommandResult:
    case = build_case(loaded)
    outcome, trajectory = _run(case, duration)
    geometry = case.task.geometry
    analytic = insertion_analysis(geometry, case.insertion.stiffness, case.lateral.stiffness)
    results: dict[str, Any] = _outcome_json(case, outcome)
    results["analytic"] = {"chamfer_ok": analytic.chamfer_ok, "slot_ok": analytic.slot_ok,
                           "required_stiffness_ratio": analytic.required_stiffness_ratio,
                           "stiffness_ratio": analytic.stiffness_ratio}
    notes = []
    if analytic.chamfer_ok is not None and bool(analytic.chamfer_ok and analytic.slot_ok) \
            != outcome.success:
        notes.append("the simulation and the quasi-static analysis of `derive` disagree: "
                     "dynamics (damping forces, speed, tilt) decide this case")
    if sweep is not None:
        results["sweep"] = _sweep(case, sweep, duration, jobs, progress, geometry)
    inputs = {"task": asdict(case.task), "lateral": asdict(case.lateral),
              "insertion": asdict(case.insertion), "rotation": asdict(case.rotation),
              "loop": asdict(case.loop) if case.loop else None,
              "axes": {"lateral": case.axes[0], "insertion": case.axes[1],
                       "rotation": case.axes[2]}}
    passed = outcome.success
    if not outcome.success:
        notes.append(f"the peg jams ({outcome.jam_location}) at depth {outcome.final_depth:.4g} m "
                     f"(slot end {case.task.slot_end_depth:.4g} m)")
    return CommandResult("simulate", loaded.file, inputs, results, passed, notes,
                         extra={"trajectory": trajectory, "case": case})


def _sweep(case: Case, request: SweepRequest, duration: float | None, jobs: int | None,
           progress: Callable[[int, int], None] | None,
           geometry: InsertionGeometry) -> dict[str, Any]:
    if request.parameter not in SWEEP_PARAMETERS:
        raise UsageError("--sweep", f"unknown parameter '{request.parameter}'; expected one of "
                                    f"{', '.join(SWEEP_PARAMETERS)}")
    values = request.values()
    tasks = [(case.with_parameter(request.parameter, v), duration) for v in values]
    workers = jobs if jobs is not None else (os.cpu_count() or 1)
    outcomes: list[InsertionOutcome] = []
    if workers > 1 and len(tasks) >= 4:
        context = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            for i, o in enumerate(pool.map(_outcome_only, tasks)):
                outcomes.append(o)
                if progress:
                    progress(i + 1, len(tasks))
    else:
        for i, t in enumerate(tasks):
            outcomes.append(_outcome_only(t))
            if progress:
                progress(i + 1, len(tasks))
    success = [o.success for o in outcomes]
    out: dict[str, Any] = {"parameter": request.parameter, "values": values,
                           "success": success,
                           "outcomes": [_outcome_json(case, o) for o in outcomes]}
    if request.parameter == "stiffness_ratio":
        # The empirical boundary: the smallest ratio from which every larger one succeeds.
        boundary = None
        for v, ok in zip(reversed(values), reversed(success), strict=True):
            if not ok:
                break
            boundary = v
        analytic = insertion_analysis(geometry, None, None).required_stiffness_ratio
        out["empirical_min_stiffness_ratio"] = boundary
        out["analytic_min_stiffness_ratio"] = analytic
    if request.parameter == "friction":
        limit = None
        for v, ok in zip(values, success, strict=True):
            if not ok:
                break
            limit = v
        ratio = case.insertion.stiffness / case.lateral.stiffness if case.lateral.stiffness else math.inf
        from impedtool.requirements import chamfer_max_friction

        out["empirical_max_friction"] = limit
        out["analytic_max_friction"] = chamfer_max_friction(geometry, ratio, 1.0)
    return out


def trajectory_csv(case: Case, trajectory: Trajectory) -> str:
    """Time histories in the trial format `rank` reads: impedance in the header comments, columns
    in the spec's axis names (positions and references in m, forces in N)."""
    lat, ins, rot = case.axes
    header = [
        "# impedtool simulate trial",
        f"# impedance: {{{lat}: {{stiffness: {case.lateral.stiffness!r}, damping: "
        f"{case.lateral.damping!r}}}, {ins}: {{stiffness: {case.insertion.stiffness!r}, "
        f"damping: {case.insertion.damping!r}}}}}",
        f"# target: {{{ins}: {case.task.slot_end_depth!r}}}",
    ]
    names = ["t", lat, f"{lat}_ref", ins, f"{ins}_ref", rot, f"f{lat}", f"f{ins}"]
    columns = [trajectory.t, trajectory.lateral, trajectory.ref_lateral, trajectory.depth,
               trajectory.ref_depth, trajectory.tilt, -trajectory.interface_lateral,
               -trajectory.interface_depth]
    rows = np.column_stack(columns)
    body = "\n".join(",".join(f"{v:.9g}" for v in row) for row in rows)
    return "\n".join(header) + "\n" + ",".join(names) + "\n" + body + "\n"
