"""`impedtool simulate`: planar peg insertion under the spec's impedance; sweeps.

Request (options checked before any work, sweep parameter included), run (spec -> case ->
:func:`impedtool.analysis.insertion.simulate`), and the rendering: the outcome table, the figure of the
recorded histories, and the trial CSV that `rank` reads.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from impedtool.analysis import insertion_kernel as _insertion_kernel
from impedtool.analysis.insertion import (
    Trajectory,
    completion_tolerance,
)
from impedtool.analysis.jamming import JammingMap
from impedtool.analysis.requirements import (
    insertion_analysis,
    range_notes,
)
from impedtool.commands import options as opt
from impedtool.core.errors import SpecError, UsageError
from impedtool.core.parallel import Progress
from impedtool.core.result import CommandResult, Finding
from impedtool.spec import LoadedSpec, load_spec, resolve

if TYPE_CHECKING:
    from rich.console import Console
from impedtool.evaluation.arm import ArmInputs, ArmSimulation, arm_verdict, spec_arm_simulation
from impedtool.evaluation.simulate import (
    MAX_STEPS,
    STEP,
    AnalyticCheck,
    Case,
    SimulateResult,
    SimulationReport,
    _jamming_diagram,
    _monte_carlo,
    _run,
    _sweep,
    _wedging_note,
    build_case,
    limit_checks,
)
from impedtool.evaluation.stability import judge_design_stability
from impedtool.report.figures.simulate import draw, draw_arm

MAX_SWEEP = 2000
SWEEP_KINDS = dict.fromkeys(("stiffness_ratio", "friction", "lateral_misalignment",
                             "insertion_speed", "angular_misalignment"), "dimensionless")
"""The parameters `simulate --sweep` takes (values in SI)."""


MAX_JAMMING_DEPTHS = 8
"""Depths one --jamming-diagram takes (a map is about 500 short runs, a fraction of a second)."""


MAX_MONTE_CARLO = 100_000
"""The most trials one --monte-carlo run takes (each one bounded by DECIDE_LIMIT)."""


@dataclass(frozen=True)
class SimulateRequest:
    spec: Path
    duration: float | None = None
    sweep: tuple[str, list[float]] | None = None
    jobs: int | None = None
    csv: Path | None = None
    plot: Path | None = None
    monte_carlo: int | None = None
    seed: int | None = None
    scheduler: str | None = None
    applied: tuple[float, float, float] | None = None
    """--applied: replaces simulation.applied."""
    jamming_depths: tuple[float, ...] | None = None
    """--jamming-diagram: two-point contact depths below the slot's entrance (m)."""
    initial_pose: tuple[float, float, float] | None = None
    """--initial-pose: replaces simulation.initial_pose."""

    @classmethod
    def from_options(cls, spec: Path, duration: float | None = None, sweep: str | None = None,
                     jobs: int | None = None, csv: str | None = None,
                     plot: str | None = None, monte_carlo: int | None = None,
                     seed: int | None = None, scheduler: str | None = None,
                     applied: str | None = None, initial_pose: str | None = None,
                     jamming_diagram: str | None = None) -> SimulateRequest:
        if monte_carlo is not None:
            if not 1 <= monte_carlo <= MAX_MONTE_CARLO:
                raise UsageError("--monte-carlo", f"expected 1 to {MAX_MONTE_CARLO} trials, "
                                                  f"got {monte_carlo}")
            if sweep is not None:
                raise UsageError("--monte-carlo", "expected either --sweep or --monte-carlo, "
                                                  "not both")
        elif seed is not None or scheduler is not None:
            raise UsageError("--seed" if seed is not None else "--scheduler",
                             "applies to --monte-carlo only")
        if seed is not None and seed < 0:
            raise UsageError("--seed", f"expected a seed >= 0, got {seed}")
        if scheduler is not None:
            import importlib.util

            if importlib.util.find_spec("distributed") is None:
                raise UsageError("--scheduler", "needs dask.distributed, which is not "
                                                "installed: pip install 'impedtool[dask]'")
        if duration is not None and not duration > 0:
            raise UsageError("--duration", f"expected a positive time, got {duration}")
        if duration is not None and duration / STEP > MAX_STEPS:
            raise UsageError("--duration", f"{duration:g} s is {duration / STEP:.3g} steps of "
                             f"{STEP * 1000:g} ms; at most {MAX_STEPS:g} are simulated")
        request = None
        if sweep is not None:
            name, lo, hi, n = opt.sweep(sweep, SWEEP_KINDS)
            positive = name in ("stiffness_ratio", "insertion_speed")
            if (positive and lo <= 0) or (name in ("friction", "lateral_misalignment") and lo < 0):
                raise UsageError("--sweep", f"expected {name} values {'> 0' if positive else '>= 0'}"
                                            f", got {lo:g}")
            if n > MAX_SWEEP:
                raise UsageError("--sweep", f"expected at most {MAX_SWEEP} trials, got {n}")
            request = (name, [float(v) for v in np.linspace(lo, hi, n)])
        depths = None
        if jamming_diagram is not None:
            depths = tuple(opt.quantities(jamming_diagram, "length", "--jamming-diagram"))
            if not all(d > 0 for d in depths) or len(depths) > MAX_JAMMING_DEPTHS:
                raise UsageError("--jamming-diagram", f"expected 1 to {MAX_JAMMING_DEPTHS} depths "
                                 "> 0 below the slot's entrance, as '2 cm,3 cm'")
        loads = (None if applied is None else
                 opt.triple(applied, ("force", "force", "torque"), "--applied"))
        pose = (None if initial_pose is None else
                opt.triple(initial_pose, ("length", "length", "angle"), "--initial-pose"))
        return cls(spec, duration, request, opt.jobs(jobs),
                   opt.output_path(csv, "--csv", inputs=[spec]),
                   opt.output_path(plot, "--plot", opt.PLOT_SUFFIXES, inputs=[spec]),
                   monte_carlo, seed, scheduler,
                   applied=loads, initial_pose=pose, jamming_depths=depths)


def run(request: SimulateRequest, progress: Progress | None = None) -> SimulateResult:
    loaded = load_spec(request.spec)
    if loaded.spec.robot is not None and (loaded.spec.task is None
                                          or loaded.spec.task.insertion is None):
        return _run_arm(loaded, request, progress)
    case = build_case(loaded)
    if request.applied is not None:
        case = replace(case, applied=request.applied)
    if request.initial_pose is not None:
        case = replace(case, initial_pose=request.initial_pose)
    if request.duration is None and case.task.duration / STEP > MAX_STEPS:
        raise SpecError([loaded.problem(("simulation",), (
            f"the reference and hold last {case.task.duration:.4g} s, {case.task.duration / STEP:.3g}"
            f" steps of {STEP * 1000:g} ms; at most {MAX_STEPS:g} are simulated (check "
            "insertion_speed and hold_time, or give --duration)"))])
    outcome, trajectory = _run(case, request.duration)
    geometry = case.task.geometry
    a = insertion_analysis(geometry, case.insertion.k, case.lateral.k)
    analytic = AnalyticCheck(a.chamfer_ok, a.slot_ok, a.required_stiffness_ratio,
                             a.stiffness_ratio)
    ranged = resolve.insertion_ranges(loaded)
    notes = [n.replace("jamming is judged", "the nominal simulation runs") for n in
             (range_notes(ranged[0], ranged[1]) if ranged else [])]
    notes.extend(case.stated)
    if not _insertion_kernel.COMPILED:
        notes.append(_insertion_kernel.NOT_COMPILED)
    if (a.chamfer_ok is not None and not outcome.unstable
            and bool(a.chamfer_ok and a.slot_ok) != outcome.success):
        notes.append("the simulation and the quasi-static analysis of `derive` disagree: "
                     "dynamics (damping forces, speed, tilt) decide this case")
    sweep = None
    if request.sweep is not None:
        sweep = _sweep(case, *request.sweep, request.duration, request.jobs, progress, geometry)
    findings: list[Finding] = []
    stability, stable = judge_design_stability(loaded, notes, findings)
    monte_carlo = None
    if request.monte_carlo is not None:
        assert ranged is not None
        monte_carlo = _monte_carlo(loaded, case, ranged[0], ranged[1], request, progress)
        if monte_carlo.within_limits < monte_carlo.trials:
            lo, hi = monte_carlo.interval
            notes.append(f"monte carlo: {monte_carlo.trials - monte_carlo.within_limits} of "
                         f"{monte_carlo.trials} trials did not insert within the force limits "
                         f"(probability of insertion {monte_carlo.probability:.3g}, 95 % "
                         f"interval {lo:.3g} to {hi:.3g}; {monte_carlo.undecided} undecided)")
            findings.append(Finding("results.monte_carlo", notes[-1]))
    if outcome.unstable:
        notes.append(outcome.decided_by)
        findings.append(Finding("results", notes[-1]))
    elif outcome.undecided:
        notes.append(f"undecided: {outcome.decided_by}")
        findings.append(Finding("results", notes[-1]))
    elif not outcome.success:
        notes.append(f"the peg jams ({outcome.jam_location}) at depth {outcome.final_depth:.4g} m "
                     f"(slot end {geometry.slot_end_depth:.4g} m): {outcome.decided_by}")
        findings.append(Finding("results", notes[-1]))
    limits = limit_checks(loaded, outcome)
    for i, check in enumerate(limits):
        if not check.passed:
            u = check.axis.units
            notes.append(f"{check.axis}: peak interface {u.force_name} {check.peak:.4g} {u.force} "
                         f"exceeds the task's limit {check.limit:.4g} {u.force}")
            findings.append(Finding(f"results.limits[{i}]", notes[-1]))
    unlimited = [a for a in (*outcome.peak_force, *outcome.peak_torque)
                 if a not in {str(c.axis) for c in limits}]
    if unlimited:
        notes.append(f"{' '.join(unlimited)}: no force or torque limit in the task, so the "
                     "simulated peak is not judged there")
    arm = None
    if loaded.spec.robot is not None and stability is not None and stability.robot is not None:
        arm = spec_arm_simulation(loaded, stability.robot, request.jobs, progress)
        arm_passed, arm_notes = arm_verdict(arm)
        notes += arm_notes
        if arm_passed is not True:
            findings.append(Finding("results.arm", "; ".join(arm_notes) or "not decided"))
            stable = False if arm_passed is False else stable
    passed = outcome.success and all(c.passed for c in limits) and stable is not False and (
        monte_carlo is None or monte_carlo.within_limits == monte_carlo.trials) and (
        arm is None or arm_verdict(arm)[0] is True)
    diagrams = None
    if request.jamming_depths:
        diagrams = tuple(_jamming_diagram(case.task, d) for d in request.jamming_depths)
        for d in diagrams:
            where = f"jamming diagram {d.pose.depth * 1e3:.4g} mm into the slot"
            if d.agrees:
                notes.append(f"{where}: Whitney's exact sliding line lies within one grid step "
                             f"({d.moment_step:.3g} in M/(r F_a)) of every simulated "
                             f"slide-to-jam bracket of the {len(d.edges)} force ratios (at "
                             f"most {d.largest_deviation:.3g} outside one)")
            else:
                shown = "no edge found" if d.largest_deviation is None else (
                    f"up to {d.largest_deviation:.3g} outside the simulated brackets")
                why = (f"the peg wedges in {d.stops_below_line} cells on the line's sliding "
                       "side: at a wedging pose, moving in can squeeze the contacts into "
                       "holding it where the quasi-static line says it slides"
                       if d.held_when_released and d.stops_below_line else
                       "the contact model (stiffness, step) does not resolve this two-point "
                       "contact")
                notes.append(f"{where}: the simulation does not agree with Whitney's exact "
                             f"line ({shown}; step {d.moment_step:.3g}): {why}")
            notes.append(_wedging_note(where, d))
    return CommandResult("simulate", loaded.file, case,
                         SimulationReport(outcome, analytic, limits, sweep, monte_carlo,
                                          diagrams, trajectory, stability, arm),
                         passed, tuple(notes), tuple(findings))


def _run_arm(loaded: LoadedSpec, request: SimulateRequest, progress: Progress | None
             ) -> SimulateResult:
    """A robot with no insertion: the design on the multi-body arm alone, at the nominal and
    worst pose of the workspace, and the bracket of the coupled loop's edge."""
    for name, given in (("--sweep", request.sweep), ("--monte-carlo", request.monte_carlo),
                        ("--jamming-diagram", request.jamming_depths),
                        ("--applied", request.applied), ("--initial-pose", request.initial_pose),
                        ("--csv", request.csv), ("--duration", request.duration)):
        if given is not None:
            raise UsageError(name, "applies to the peg-insertion simulation (task.insertion); "
                                   "this spec's robot has no insertion to simulate")
    notes: list[str] = []
    findings: list[Finding] = []
    stability, stable = judge_design_stability(loaded, notes, findings)
    if stability is None or stability.robot is None:
        raise SpecError([loaded.problem(("robot",), (
            "expected a design (impedance stiffness and damping) and an environment on the "
            "robot's task axes to simulate the arm pressing on it"))])
    arm = spec_arm_simulation(loaded, stability.robot, request.jobs, progress)
    arm_passed, arm_notes = arm_verdict(arm)
    notes += arm_notes
    if arm_passed is not True:
        findings.append(Finding("results", "; ".join(arm_notes) or "not decided"))
    notes.append(f"arm simulation: {arm.engine}, the physics stepped every {arm.step:g} s, the "
                 f"law every {arm.period:g} s with a {arm.delay:g} s delay, joint torques "
                 f"saturated at their limits; the plane along {arm.press_axis} pushes only")
    passed = arm_passed if stable is not False else False
    robot = stability.robot
    inputs = ArmInputs(robot.model, robot.end_effector, len(robot.poses), robot.nominal)
    return CommandResult("simulate", loaded.file, inputs, arm, passed, tuple(notes),
                         tuple(findings))


def render_arm(result: SimulateResult, console: Console) -> None:
    from impedtool.report.console import fmt, print_header, print_notes, table

    print_header(result, console)
    arm = result.results
    assert isinstance(arm, ArmSimulation)
    u = arm.press_axis.units
    console.print(table(
        f"  the arm pressing along {arm.press_axis} ({fmt(arm.press_depth)} {u.position} into "
        f"the plane); the coupled loop's edge K_{arm.press_axis} = {fmt(arm.edge)} "
        f"{u.stiffness}",
        ["run", f"K_{arm.press_axis} [{u.stiffness}]", "analysis", "simulation",
         "envelope growth", f"peak {arm.press_axis} [{u.force}]", "agrees"],
        ([r.label, fmt(r.stiffness[arm.press_axis]), _state(r.predicted_stable),
          _state(r.outcome.stable) + (" (saturated)" if r.outcome.saturated else "")
          + (" (lifted off)" if r.outcome.lifted_off else ""), fmt(r.outcome.growth),
          fmt(r.outcome.peak_force.get(arm.press_axis)), fmt(r.agrees)] for r in arm.runs),
        console))
    if arm.limits:
        console.print(table("  peak contact force at the nominal and worst pose",
                            ["axis", "peak", "limit", "ok"],
                            ([str(c.axis), f"{fmt(c.peak)} {c.axis.units.force}",
                              f"{fmt(c.limit)} {c.axis.units.force}", fmt(c.passed)]
                             for c in arm.limits), console))
    print_notes(result, console)


def _state(stable: bool | None) -> str:
    return "undecided" if stable is None else "stable" if stable else "unstable"


def trajectory_csv(case: Case, trajectory: Trajectory) -> str:
    """Time histories in the trial format `rank` reads: impedance in the header comments, columns
    in the spec's axis names (positions and references in m, forces in N)."""
    lat, ins, rot = case.axes.lateral.value, case.axes.insertion.value, case.axes.rotation.value
    header = [
        "# impedtool simulate trial",
        f"# impedance: {{{lat}: {{stiffness: {case.lateral.stiffness!r}, damping: "
        f"{case.lateral.damping!r}}}, {ins}: {{stiffness: {case.insertion.stiffness!r}, "
        f"damping: {case.insertion.damping!r}}}}}",
        f"# target: {{{ins}: {case.task.geometry.slot_end_depth!r}}}",
        f"# completion_tolerance: {completion_tolerance(case.task)!r}",
    ]
    names = ["t", lat, f"{lat}_ref", ins, f"{ins}_ref", rot, f"f{lat}", f"f{ins}"]
    columns = [trajectory.t, trajectory.lateral, trajectory.ref_lateral, trajectory.depth,
               trajectory.ref_depth, trajectory.tilt, -trajectory.interface_lateral,
               -trajectory.interface_depth]
    rows = np.column_stack(columns)
    body = "\n".join(",".join(f"{v:.9g}" for v in row) for row in rows)
    return "\n".join(header) + "\n" + ",".join(names) + "\n" + body + "\n"


def render(results: Sequence[SimulateResult], console: Console) -> None:
    from impedtool.report.console import fmt, pairs_table, print_header, print_notes, table

    for result in results:
        if isinstance(result.results, ArmSimulation):
            render_arm(result, console)
            continue
        print_header(result, console)
        r = result.results
        o = r.outcome
        analytic = r.analytic
        pairs = [("success", o.success),
                 ("outcome", o.outcome),
                 ("decided by", o.decided_by),
                 ("jam location", o.jam_location or "-"),
                 ("wedged", o.wedged), ("final depth [m]", o.final_depth),
                 ("time to insert [s]", o.time_to_insert),
                 ("peak / RMS contact force [N]", f"{fmt(o.peak_contact_force)} / "
                                                 f"{fmt(o.rms_contact_force)}"),
                 *((f"peak / RMS interface force {a} [N]", f"{fmt(v)} / {fmt(o.rms_force[a])}")
                   for a, v in o.peak_force.items()),
                 *((f"peak / RMS interface torque {a} [N*m]",
                    f"{fmt(v)} / {fmt(o.rms_torque[a])}") for a, v in o.peak_torque.items()),
                 *((f"peak {c.axis.units.force_name} {c.axis} within the task's "
                    f"{fmt(c.limit)} {c.axis.units.force}", c.passed) for c in r.limits),
                 ("limit-cycle amplitude [N]", o.limit_cycle_amplitude),
                 ("quasi-static analysis (derive): passes",
                  analytic.chamfer_ok and analytic.slot_ok if analytic else None)]
        console.print(pairs_table("Insertion outcome", pairs, console))
        sweep = r.sweep
        if sweep:
            rows = [[fmt(v), fmt(s.success), s.outcome, fmt(s.final_depth),
                     fmt(max(s.peak_force.values()))]
                    for v, s in zip(sweep.values, sweep.outcomes, strict=True)]
            console.print(table(f"sweep over {sweep.parameter}",
                                [sweep.parameter, "success", "outcome", "final depth [m]",
                                 "peak force [N]"], rows, console))
            rb, fb = sweep.ratio_boundary, sweep.friction_boundary
            if rb is not None:
                lo, hi = rb.empirical_min_stiffness_ratio_bracket
                where = ("every swept ratio failed" if hi is None else
                         f"({fmt(lo)}, {fmt(hi)}]" if lo is not None else
                         f"at or below {fmt(hi)} (every swept ratio inserted)")
                console.print(f"  empirical min stiffness ratio: {where}", markup=False)
                console.print(f"  analytic min stiffness ratio (derive): "
                              f"{fmt(rb.analytic_min_stiffness_ratio)}")
            if fb is not None:
                console.print(f"  empirical max friction: {fmt(fb.empirical_max_friction)}")
                console.print(f"  analytic max friction (derive): {fmt(fb.analytic_max_friction)}")
        mc = r.monte_carlo
        if mc is not None:
            lo, hi = mc.interval
            ranges = ", ".join(f"{n} {v.low:.4g}..{v.high:.4g}" for n, v in mc.ranges.items())
            console.print(pairs_table(f"Monte-Carlo over the spec's ranges ({ranges}; SI)", [
                ("trials (seed)", f"{mc.trials} (seed {mc.seed})"),
                ("inserted within the force limits", mc.within_limits),
                ("inserted", mc.inserted), ("undecided", mc.undecided),
                ("probability of insertion", mc.probability),
                ("95 % interval (Wilson)", f"{fmt(lo)} to {fmt(hi)}"),
            ], console))
            names = list(mc.ranges)
            console.print(table(
                "worst trials", [*names, "outcome", "final depth [m]", "peak / limit"],
                ([*(fmt(t.parameters[n]) for n in names), t.outcome, fmt(t.final_depth),
                  fmt(t.peak_force_ratio)] for t in mc.worst), console))
        for d in r.jamming_diagrams or ():
            _render_jamming(d, console)
        print_notes(result, console)


MAP_CELLS = {"slide": "s", "jam": "J", "wedge": "W", "one-point": "1", "undecided": "?"}


def _render_jamming(d: JammingMap, console: Console) -> None:
    """The map as characters (rows: M/(r F_a) from the top; columns: F_l/F_a), the exact line's
    cell marked '*', and its numbers."""
    from impedtool.report.console import fmt, pairs_table

    line = d.line
    console.print(pairs_table(
        f"Jamming diagram {fmt(d.pose.depth * 1e3)} mm into the slot (Whitney, exact)", [
            ("two-point pose: tilt [deg], contact up the side [mm]",
             f"{fmt(math.degrees(d.pose.tilt))}, {fmt(d.pose.contact_height * 1e3)}"),
            ("sliding line M/(r F_a) = a + b F_l/F_a: a, b", f"{fmt(line.intercept)}, "
                                                            f"{fmt(line.slope)}"),
            ("jamming ratio |F_l|/F_a at M = 0", line.jamming_ratio),
            ("one-point contact below F_l/F_a", line.one_point_ratio),
            ("simulated edges agree with the line", d.agrees),
            ("the pose wedges (exact condition)", d.wedging),
            ("held with no load after a jam (simulated)", d.held_when_released),
            ("wedging down to [mm] (exact; small-angle mu (w + c))",
             f"{'none' if d.wedging_depth is None else fmt(d.wedging_depth * 1e3)}; "
             f"{fmt(d.small_angle_wedging_depth * 1e3)}"),
            ("line outside the simulated brackets, at most", d.largest_deviation),
            ("grid step in M/(r F_a)", d.moment_step),
            ("stopped where the line says slide [cells]", d.stops_below_line),
        ], console))
    lines = ["  M/(r F_a) | s slides in, J jams, W wedges, 1 one-point contact, ? undecided; "
             "* the line"]
    for i in range(len(d.moment_ratios) - 1, -1, -1):
        m = d.moment_ratios[i]
        cells = []
        for j, lam in enumerate(d.force_ratios):
            exact = line.moment_ratio(lam)
            on_line = abs(exact - m) <= d.moment_step / 2
            cells.append("*" if on_line else MAP_CELLS[d.outcomes[i][j]])
        lines.append(f"  {m:9.3f} | {' '.join(cells)}")
    lines.append(f"  F_l/F_a from {fmt(d.force_ratios[0])} to {fmt(d.force_ratios[-1])} "
                 "(negative: toward the wall the tip touches)")
    console.print("\n".join(lines), markup=False, highlight=False)








def write_files(result: SimulateResult, request: SimulateRequest) -> None:
    from impedtool.core.files import write_atomic

    if isinstance(result.results, ArmSimulation):
        if request.plot is not None:
            draw_arm(result, request.plot)
        return  # the arm's runs have no trajectory file (refused in _run_arm)
    if not isinstance(result.inputs, Case):
        return
    if request.csv is not None and result.results.trajectory is not None:
        write_atomic(request.csv, trajectory_csv(result.inputs, result.results.trajectory),
                     option="--csv")
    if request.plot is not None:
        draw(result, request.plot)
