"""A spec's design problem (force limits, tracking, jamming, loops, export caps at the worst end
of every range) solved by :mod:`impedtool.analysis.design`, with remedies and simulations."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from impedtool.analysis.design import (
    AxisProblem,
    DesignProblem,
    JammingProblem,
    JudgedDesign,
    Solution,
    judge,
    solve,
)
from impedtool.analysis.remedies import MAX_SOLVES, REMEDY_WORK, Remedy, remedies
from impedtool.core.errors import ImpedtoolError, UsageError
from impedtool.core.jsonfields import flattened, omitted_when_none
from impedtool.core.parallel import parallel_map
from impedtool.core.records import (
    ROTATION_OF_PLANE,
    Axis,
    AxisTask,
    ContactLoop,
    Environment,
    Impedance,
    ResponseRequirement,
    Span,
    span_corners,
)
from impedtool.core.result import CommandResult, Finding
from impedtool.evaluation import robot as spec_robot
from impedtool.spec import LoadedSpec, resolve

if TYPE_CHECKING:

    from impedtool.analysis.insertion import InsertionOutcome
    from impedtool.evaluation.simulate import Case


REGION_DAMPINGS = 24
"""Log-spaced dampings of a free axis's table (with the spec's own)."""


@dataclass(frozen=True)
class DesignInputs:
    """What the design was judged with (SI)."""

    axes: dict[Axis, AxisTask]
    damping_tables: dict[Axis, tuple[float, ...]]
    environment_ranges: dict[Axis, dict[str, Span]]
    insertion_ranges: dict[str, Span]
    controller: str
    delay: float | None
    required_stiffness_margin: float | None
    required_delay_margin: float | None
    export_target: str | None
    arm_ranges: dict[Axis, dict[str, Span]] | None = omitted_when_none()
    """With a robot: the arm's effective inertia and friction over the workspace, per axis."""


@dataclass(frozen=True)
class DesignSimulation:
    """The recommended design simulated at one end of the friction range."""

    friction: float
    success: bool
    outcome: str
    final_depth: float
    peaks: dict[str, float]
    """Peak interface force (N) or torque (N*m) per simulated axis."""
    limits: dict[str, float]
    within_limits: bool
    passed: bool


@dataclass(frozen=True)
class DesignReport:
    solution: Solution = flattened()
    remedies: tuple[Remedy, ...] = ()
    simulations: tuple[DesignSimulation, ...] = ()
    current: JudgedDesign | None = omitted_when_none()
    """The spec's own design on the same constraints: what the verdict is about, where the
    spec has one."""


DesignResult = CommandResult[DesignInputs, DesignReport]


def _dampings(loaded: LoadedSpec, design: Impedance | None, task: AxisTask,
              free: bool) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(the dampings the recommendation chooses from, the region's table)."""
    b0 = design.damping if design is not None and design.damping else None
    if not free:
        if b0 is None:
            return (0.0,), (0.0,)
        return (b0,), tuple(sorted({b0, *np.geomspace(b0 / 10, b0 * 10, 13).tolist()}))
    # Not the design's own damping: a recommendation written back into the spec must be
    # recommended again (the spec's design is judged on its own, `results.current`).
    listed = list(loaded.spec.stability.damping or []) if loaded.spec.stability else []
    base = sorted(set(listed))
    if base and base[0] < base[-1]:
        lo, hi = base[0], base[-1]
    elif base:
        lo, hi = base[0] / 10, base[0] * 10
    elif task.force_limit is not None and task.max_velocity_error:
        hi = task.force_limit / task.max_velocity_error
        lo = hi / 100  # two decades below the damping that alone would use the force limit
    else:
        lo, hi = 20.0, 5000.0
    table = tuple(sorted({*base, *np.geomspace(lo, hi, REGION_DAMPINGS).tolist()}))
    return table, table


def _export_cap(loaded: LoadedSpec, axis: Axis) -> tuple[float | None, str | None]:
    from impedtool.analysis.export_targets import (
        CRISP_STIFFNESS_BOUNDS,
        FRANKA_LIMITS,
        IIWA_LIMITS,
    )

    target = loaded.spec.export.target if loaded.spec.export else None
    group = "rotational" if axis.rotational else "translational"
    if target == "iiwa":
        return IIWA_LIMITS[group][1], "iiwa"
    if target == "franka":
        return FRANKA_LIMITS[group], "franka"
    if target == "crisp":
        return CRISP_STIFFNESS_BOUNDS[1], "crisp"
    return None, None


def _responses(loaded: LoadedSpec, axis: Axis, task: AxisTask,
               envs: dict[Axis, tuple[Environment, dict[str, Span]]]
               ) -> tuple[tuple[ResponseRequirement, ...],
                          tuple[tuple[Environment, dict[str, str]], ...]]:
    """The axis's transient bounds with their steps resolved, and the contact case's
    environments (every end of the ranges); none on a dual arm (not judged there)."""
    from impedtool.evaluation.response import case_step, contact_environments

    if not task.response or loaded.spec.dual_arm is not None:
        return (), ()
    out = tuple(replace(r, step=case_step(loaded, axis, task, r)[0]) for r in task.response)
    contact: tuple[tuple[Environment, dict[str, str]], ...] = ()
    if any(r.case == "contact" for r in out):
        contact = contact_environments(loaded, axis, envs)
    return out, contact


def build_problem(loaded: LoadedSpec, only: Axis | None = None
                  ) -> tuple[DesignProblem, DesignInputs, list[str]]:
    """The spec's design problem: every axis with a constraint, every end of its ranges."""
    from impedtool.analysis.stability.analysis import MAX_DELAY_PHASE
    from impedtool.analysis.stability.models import contact_model
    from impedtool.evaluation.stability import require_analysable_delay

    require_analysable_delay(loaded)
    spec = loaded.spec
    notes: list[str] = []
    inputs = resolve.task_design(loaded)
    envs = resolve.environment_ranges(loaded)
    arms = spec_robot.manipulator_axes(loaded) if spec.manipulator is not None else {}
    loop_axes = [a for a in arms if a in envs]
    base_loops: dict[Axis, ContactLoop] = {}
    if loop_axes:
        base_loops = spec_robot.contact_loops(
            loaded, None, environments={a: envs[a][0] for a in loop_axes})
    elif spec.manipulator is not None:
        notes.append("the manipulator has no axis with an environment model: stability is not "
                     "judged")
    arm_spans = spec_robot.workspace_spans(loaded) if spec.robot is not None else {}
    if arm_spans:
        notes.append("robot: the arm's effective inertia and friction over the workspace's "
                     "poses are its uncertainty ranges here; the recommendation meets every "
                     "end of them (`stability` judges each pose itself)")
    ranged_insertion = resolve.insertion_ranges(loaded)
    jamming = None
    if ranged_insertion is not None:
        geometry, spans, which = ranged_insertion
        jamming = JammingProblem(which, geometry, spans)
    names = set(inputs.task) | set(base_loops)
    if jamming is not None:
        names |= {jamming.axes.insertion, jamming.axes.lateral}
    if only is not None:
        if only not in names:
            raise UsageError("--axis", f"axis {only} has no task, loop or insertion in the spec; "
                             f"expected one of {' '.join(sorted(names)) or 'none'}")
        names = {only}
        if jamming is not None and only not in (jamming.axes.insertion, jamming.axes.lateral):
            jamming = None
        elif jamming is not None:
            names |= {jamming.axes.insertion, jamming.axes.lateral}
    stab = spec.stability
    required_k = stab.required_stiffness_margin if stab else None
    required_t = stab.required_delay_margin if stab else None
    axes: dict[Axis, AxisProblem] = {}
    tables: dict[Axis, tuple[float, ...]] = {}
    held = []
    pair = (jamming.axes.insertion, jamming.axes.lateral) if jamming is not None else ()
    skipped = []
    for axis in sorted(names, key=lambda a: list(Axis).index(a)):
        task = inputs.task.get(axis, AxisTask(None))
        limited = task.force_limit is not None and any(
            e is not None for e in (task.max_position_error, task.max_velocity_error,
                                    task.max_acceleration_error))
        if not (limited or axis in base_loops or axis in pair):
            skipped.append(axis)
            continue
        design = inputs.impedance.get(axis)
        loop = base_loops.get(axis)
        loops: tuple[ContactLoop, ...] = ()
        corners: tuple[dict[str, str], ...] = ()
        if loop is not None:
            # A dual arm gives every arm axis the coupling as its environment where the spec
            # names none there.
            env, spans = envs.get(axis, (loop.environment, {}))
            found = span_corners(env, spans)
            # A robot's workspace is the arm's uncertainty: every end of its effective inertia
            # and friction over the poses, at every end of the environment's ranges.
            arm_found = span_corners(loop.arm, arm_spans.get(axis, {}))
            loops = tuple(replace(loop, environment=e, arm=a)
                          for e, _ in found for a, _ in arm_found)
            corners = tuple({**{f"environment.{n}": end for n, end in c.items()},
                             **{f"robot.{n}": end for n, end in ac.items()}}
                            for _, c in found for _, ac in arm_found)
        elif design is not None and design.damping and not task.response:
            held.append(axis)
        responses, response_envs = _responses(loaded, axis, task, envs)
        choose, region = _dampings(loaded, design, task, loop is not None or bool(responses))
        cap, source = _export_cap(loaded, axis)
        top = (MAX_DELAY_PHASE / contact_model(loop).frequency_scale) if loop else 2.0
        axes[axis] = AxisProblem(
            axis, task, design.j if design is not None else 0.0, choose, region, loops,
            corners, required_k or 1.0, required_t or 0.0, top, cap, source, responses,
            response_envs)
        tables[axis] = region
    if skipped:
        notes.append(f"{' '.join(skipped)}: no force limit with an error bound, no stability "
                     "loop and no insertion: nothing to design there")
    if held:
        notes.append(f"{' '.join(held)}: damping held at the design's (no stability loop on "
                     "these axes to trade it against; force and tracking both favour less)")
    if spec.dual_arm is not None and base_loops:
        notes.append("dual arm: stability is judged for arm 1 against the coupling as its "
                     "environment (the single-arm loop); the coupled two-arm loop of figure 5-7 "
                     "is `impedtool stability`'s and is not judged here")
    control = resolve.controller(loaded)
    design_inputs = DesignInputs(
        axes={a: p.task for a, p in axes.items()}, damping_tables=tables,
        environment_ranges={a: envs[a][1] for a in axes if a in envs and envs[a][1]},
        insertion_ranges=jamming.spans if jamming is not None else {},
        controller=(f"{control.architecture}, "
                    + (f"sampled every {control.sample_period:g} s" if control.sampled
                       else "continuous")) if base_loops else "none",
        delay=spec.manipulator.delay if spec.manipulator is not None else None,
        required_stiffness_margin=required_k, required_delay_margin=required_t,
        export_target=spec.export.target if spec.export else None,
        arm_ranges={a: v for a, v in arm_spans.items() if v} or None)
    return DesignProblem(axes, jamming), design_inputs, notes


def design_spec(loaded: LoadedSpec, problem: DesignProblem, inputs: DesignInputs,
                notes: list[str], simulate: bool = False, jobs: int | None = None
                ) -> DesignResult:
    if not problem.axes:
        return CommandResult("design", loaded.file, inputs, DesignReport(solve(problem)), None,
                             ("nothing to design: the spec has no task, stability loop or "
                              "insertion",))
    solution = solve(problem)
    findings: list[Finding] = []
    """The recommendation's failures: the verdict's only where the spec gives no design."""
    for axis, d in solution.axes.items():
        if d.unbounded:
            notes.append(f"{axis}: no recommendation: {d.unbounded}")
        if d.delay_margin_searched and d.margins is not None and d.margins.delay is not None:
            notes.append(f"{axis}: the sampled loop's delay margin is at least "
                         f"{d.delay_margin:.4g} s (a bounded scan found no instability up to "
                         "there): its delay margin is that lower bound")
        if d.passed is False:
            assert d.margins is not None
            failed = ", ".join(f"{n} {v:.3g}" for n, v in d.margins.present().items() if v < 0)
            notes.append(f"{axis}: infeasible: the best design leaves {failed} (normalised "
                         "margins below 0)")
            findings.append(Finding(f"results.axes.{axis}.margins", notes[-1]))
    jam = solution.jamming
    uncaptured = jam is not None and jam.capture is not None and not jam.capture.passed
    if uncaptured:
        assert jam is not None and jam.capture is not None
        notes.append(f"no design inserts: {jam.capture.shortfall()}, so the peg lands on the "
                     "flat face beside it (figure 4-2)")
        findings.append(Finding("results.jamming.capture", notes[-1]))
    if jam is not None and jam.required_stiffness_ratio is None:
        notes.append(f"every design jams on the chamfer at the worst end of the ranges "
                     f"(friction >= cot(chamfer angle) = {jam.friction_limit:.4g})")
        findings.append(Finding("results.jamming", notes[-1]))
    found: tuple[Remedy, ...] = ()
    if uncaptured:
        notes.append("no remedy searched: a wider chamfer or a smaller misalignment, not the "
                     "impedance, decides whether the peg is captured")
    elif solution.feasible is False:
        found, unfinished = remedies(problem, solution, jobs)
        for option, which in unfinished:
            bound = (f"its bound of {MAX_SOLVES} solves" if which == "bound" else
                     f"its bound of spectral work ({REMEDY_WORK:.3g}, the sum of N^3 over its "
                     "eigenvalue problems of N states: the heavier changes make each solve "
                     "cost more)")
            notes.append(f"remedy {option}: not searched to the end: its search reached "
                         f"{bound}; whether a larger change would help is not known")
        if not found:
            notes.append("no single change of delay, force limit, series compliance, added "
                         "inertia or friction that this tool searches makes the task feasible")
    sims: tuple[DesignSimulation, ...] = ()
    if simulate:
        sims, sim_notes = _simulate(loaded, problem, solution, jobs)
        notes.extend(sim_notes)
        for i, s in enumerate(sims):
            if not s.passed:
                findings.append(Finding(f"results.simulations[{i}]",
                                        f"simulated at friction {s.friction:g}: {s.outcome}"
                                        + ("" if s.within_limits else ", peak above the limit")))
    usable = solution.feasible
    if usable and simulate and any(not s.passed for s in sims):
        usable = False
        failed = "; ".join(f"at friction {s.friction:g} {s.outcome}"
                           + ("" if s.within_limits else ", peak above the limit")
                           for s in sims if not s.passed)
        notes.append(f"the recommendation is not usable: its own simulation fails ({failed}); "
                     "the margins above judge the quasi-static constraints and the loop's "
                     "linear stability, which this simulation does not bear out")
    if usable:
        whole = _whole_arm(loaded, solution, notes, findings)
        usable = usable if whole is None else whole
    if usable and loaded.spec.dual_arm is not None and any(p.loops for p in problem.axes.values()):
        usable = None
    if solution.feasible is None:
        notes.append("nothing judged: no axis has a bounded design")
    solution = replace(solution, feasible=usable, passed=usable)
    judged: list[Finding] = []
    current = _current(loaded, problem, notes, judged)
    passed = usable if current is None else current.passed
    if current is not None:
        findings = judged
    if current is not None and current.passed is not None and loaded.spec.dual_arm is not None \
            and any(p.loops for p in problem.axes.values()):
        passed = None if current.passed else False
    return CommandResult("design", loaded.file, inputs,
                         DesignReport(solution, found, sims, current),
                         passed, tuple(notes), tuple(findings))


def _whole_arm(loaded: LoadedSpec, solution: Solution, notes: list[str],
               findings: list[Finding]) -> bool | None:
    """The recommendation on the whole arm's loop at every pose of a robot's workspace (the
    region above meets every end of the per-axis inertia and friction; the whole arm's
    coupling is judged here, as `stability` judges the spec's design). None without a robot
    or a recommendation with a loop."""
    if loaded.spec.robot is None:
        return None
    from impedtool.analysis.stability.analysis import StabilityOptions
    from impedtool.evaluation.workspace import spec_workspace

    designs = {a: d.recommended for a, d in solution.axes.items() if d.recommended is not None}
    loops = {a: loop for a, loop in spec_robot.contact_loops(loaded, None).items()
             if a in designs}
    if not loops:
        return None
    st = loaded.spec.stability
    options = StabilityOptions(
        required_stiffness_margin=st.required_stiffness_margin if st else None,
        required_delay_margin=st.required_delay_margin if st else None)
    robot = spec_workspace(loaded, loops, dict(designs), options)
    if robot is None:
        return None
    failed = [p for p in robot.poses if not p.passed]
    if failed:
        notes.append(f"the recommendation fails on the whole arm at {len(failed)} of "
                     f"{len(robot.poses)} poses: pose {failed[0].index}: "
                     + ("; ".join(failed[0].problems[:2]) or "fails"))
        findings.append(Finding("results.axes", notes[-1]))
        return False
    judged = sum(p.coupled is not None for p in robot.poses)
    notes.append(f"the recommendation passes on the whole arm's loop at all {judged} poses "
                 "where it is computed" + (f" (the per-axis loops at the other "
                                           f"{len(robot.poses) - judged})"
                                           if judged < len(robot.poses) else ""))
    return True


def _current(loaded: LoadedSpec, problem: DesignProblem, notes: list[str],
             findings: list[Finding]) -> JudgedDesign | None:
    """The spec's own design judged on the problem (None where the spec gives none), with a
    note and a finding per axis that fails, and a note on what the verdict is about."""
    designs = resolve.designs(loaded)
    if not any(d.stiffness is not None for d in designs.values()):
        notes.append("the spec gives no design (impedance with a stiffness): the verdict is "
                     "the recommendation's")
        return None
    current = judge(problem, designs)
    for axis, d in current.axes.items():
        if d.passed is False:
            failed = ", ".join(f"{n} {v:.3g}" for n, v in d.margins.present().items() if v < 0)
            notes.append(f"{axis}: the spec's design (B = {d.design.b:.4g}, K = "
                         f"{d.design.k:.4g}) fails: {failed} (normalised margins below 0)")
            findings.append(Finding(f"results.current.axes.{axis}", notes[-1]))
    if current.unset:
        notes.append(f"{' '.join(current.unset)}: the spec's design gives no stiffness there, "
                     "so it is not judged there")
    if current.passed is not None:
        notes.append("the verdict is the spec's design's (results.current); the recommendation "
                     "is beside it")
    return current


def _simulate(loaded: LoadedSpec, problem: DesignProblem, solution: Solution,
              jobs: int | None) -> tuple[tuple[DesignSimulation, ...], list[str]]:
    """The recommended design through `simulate` at both ends of the friction range."""
    from impedtool.evaluation.simulate import build_case, limit_checks

    jam = problem.jamming
    if jam is None:
        return (), ["--simulate: the spec has no insertion to simulate"]
    ins, lat = jam.axes.insertion, jam.axes.lateral
    rec_ins, rec_lat = solution.axes[ins].recommended, solution.axes[lat].recommended
    if rec_ins is None or rec_lat is None:
        return (), ["--simulate: no recommended design on the insertion axes"]
    try:
        case = build_case(_with_design(loaded, {ins: rec_ins, lat: rec_lat}))
    except ImpedtoolError as exc:  # a spec the simulation cannot take: say why, judge nothing
        return (), [f"--simulate: {exc.message()}"]
    rotation = solution.axes.get(ROTATION_OF_PLANE[frozenset((ins, lat))])
    if rotation is not None and rotation.recommended is not None:
        case = replace(case, rotation=rotation.recommended.filled())
    friction = jam.spans.get("friction")
    ends = friction.ends() if friction is not None else (jam.geometry.friction,)
    cases = [case.with_parameter("friction", mu) for mu in dict.fromkeys(ends)]
    outcomes = parallel_map(_simulated, cases, jobs, threshold=2)
    out = []
    for mu, outcome in zip(dict.fromkeys(ends), outcomes, strict=True):
        checks = limit_checks(loaded, outcome)
        within = all(c.passed for c in checks)
        text = outcome.outcome
        peaks = {**outcome.peak_force, **outcome.peak_torque}
        out.append(DesignSimulation(mu, outcome.success, text, outcome.final_depth, peaks,
                                    {str(c.axis): c.limit for c in checks}, within,
                                    outcome.success and within))
    notes = [f"--simulate: {n}" for n in case.stated]
    if friction is None:
        notes.append("--simulate: friction is one value, so one simulation (a range LO..HI "
                     "gives both ends)")
    return tuple(out), notes


def _simulated(case: Case) -> InsertionOutcome:
    from impedtool.evaluation.simulate import _run

    return _run(case)[0]


def _with_design(loaded: LoadedSpec, designs: dict[Axis, Impedance]) -> LoadedSpec:
    """The spec with its impedance replaced on the given axes (for the simulation)."""
    from impedtool.spec.models import ImpedanceAxes, SecondOrderTranslational

    spec = loaded.spec
    current = spec.impedance or ImpedanceAxes()
    changes = {a.value: SecondOrderTranslational(stiffness=d.stiffness, damping=d.damping,
                                                 inertia=d.inertia)
               for a, d in designs.items()}
    impedance = current.model_copy(update=changes)
    return replace(loaded, spec=spec.model_copy(update={"impedance": impedance}))


