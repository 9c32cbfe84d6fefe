"""`impedtool simulate`: planar peg insertion under the spec's impedance; sweeps.

Request (options checked before any work, sweep parameter included), run (spec -> case ->
:func:`impedtool.insertion.simulate`), and the rendering: the outcome table, the figure of the
recorded histories, and the trial CSV that `rank` reads.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from impedtool import _insertion_kernel, montecarlo
from impedtool.commands import options as opt
from impedtool.commands.result import CommandResult, Finding
from impedtool.errors import SpecError, UsageError
from impedtool.insertion import (
    InsertionOutcome,
    PegTask,
    Trajectory,
    completion_tolerance,
    simulate,
)
from impedtool.jamming import JammingMap, jamming_map, sliding_line, two_point_pose
from impedtool.jsonfields import figure_data, flattened, omitted_when_none, renamed
from impedtool.montecarlo import MonteCarloSummary
from impedtool.parallel import Progress, parallel_map
from impedtool.records import (
    ArmDynamics,
    Axis,
    Impedance,
    InsertionAxes,
    InsertionGeometry,
    Span,
)
from impedtool.requirements import (
    chamfer_max_friction,
    insertion_analysis,
    range_notes,
    worst_jamming,
)
from impedtool.spec import LoadedSpec, load_spec, resolve
from impedtool.spec.models import Simulation

if TYPE_CHECKING:
    from rich.console import Console

STIFF_ROTATION = Impedance(1000.0, 50.0, 0.0)
"""Rotation held 'very stiff' where the spec gives none, as in the report's experiments."""
STEP = 1e-3
"""The simulation's step (s), as insertion.simulate takes it."""
MAX_STEPS = 1e7
"""At most this many steps a trial (10^4 s at 1 ms): a limit checked before any work."""
MAX_SWEEP = 2000
SWEEP_KINDS = dict.fromkeys(("stiffness_ratio", "friction", "lateral_misalignment",
                             "insertion_speed", "angular_misalignment"), "dimensionless")
"""The parameters `simulate --sweep` takes (values in SI)."""


@dataclass(frozen=True)
class Case:
    """Everything one simulation needs, as plain data (picklable for worker processes)."""

    task: PegTask
    lateral: Impedance
    insertion: Impedance
    rotation: Impedance
    loop: ArmDynamics | None
    axes: InsertionAxes
    applied: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """simulation.applied: (lateral, insertion) force (N) and moment (N*m) at the tip."""
    initial_pose: tuple[float, float, float] | None = None
    """simulation.initial_pose: (lateral, depth) of the tip (m) and tilt (rad)."""

    def with_parameter(self, name: str, value: float) -> Case:
        if name == "stiffness_ratio":
            return replace(self, insertion=replace(self.insertion,
                                                   stiffness=value * self.lateral.k))
        if name in ("friction", "lateral_misalignment"):
            changed: dict[str, float] = {name: value}
            return replace(self, task=replace(self.task,
                                              geometry=replace(self.task.geometry, **changed)))
        if name == "insertion_speed":
            return replace(self, task=replace(self.task, insertion_speed=value))
        if name == "angular_misalignment":
            return replace(self, task=replace(self.task, angular_misalignment=value))
        raise ValueError(f"unknown sweep parameter {name!r}")

    @property
    def names(self) -> dict[str, str]:
        """Simulation role -> the spec's axis name."""
        return {"lateral": self.axes.lateral.value, "insertion": self.axes.insertion.value,
                "rotation": self.axes.rotation.value}


@dataclass(frozen=True)
class AnalyticCheck:
    """The quasi-static analysis of `derive` for the same design."""

    chamfer_ok: bool | None
    slot_ok: bool | None
    required_stiffness_ratio: float | None
    stiffness_ratio: float | None


@dataclass(frozen=True)
class RatioBoundary:
    empirical_min_stiffness_ratio: float | None
    """The smallest swept ratio from which every larger one inserted."""
    analytic_min_stiffness_ratio: float | None
    empirical_min_stiffness_ratio_bracket: tuple[float | None, float | None] = (None, None)
    """(the largest ratio that failed below it, that ratio): the boundary lies in between."""


@dataclass(frozen=True)
class FrictionBoundary:
    empirical_max_friction: float | None
    analytic_max_friction: float


@dataclass(frozen=True)
class SimulationSweep:
    parameter: str
    values: tuple[float, ...]
    success: tuple[bool, ...]
    outcomes: tuple[InsertionOutcome, ...]
    ratio_boundary: RatioBoundary | None = flattened(None)
    friction_boundary: FrictionBoundary | None = flattened(None)


@dataclass(frozen=True)
class LimitCheck:
    """A peak interface force (or torque, on a rotational axis) against the task's limit."""

    axis: Axis
    peak: float
    limit: float
    passed: bool = renamed("pass")


@dataclass(frozen=True)
class SimulationReport:
    outcome: InsertionOutcome = flattened()
    analytic: AnalyticCheck | None = None
    limits: tuple[LimitCheck, ...] = ()
    """The task's force and torque limits against the simulated peaks (each judged)."""
    sweep: SimulationSweep | None = omitted_when_none()
    monte_carlo: MonteCarloSummary | None = omitted_when_none()
    jamming_diagrams: tuple[JammingMap, ...] | None = omitted_when_none()
    """--jamming-diagram: per depth, the simulated map against Whitney's exact sliding line."""
    trajectory: Trajectory | None = figure_data()


SimulateResult = CommandResult[Case, SimulationReport]


MAX_JAMMING_DEPTHS = 8
"""Depths one --jamming-diagram takes (a map is about 500 short runs, a fraction of a second)."""
JAMMING_GRID = (15, 33)
"""Force ratios x moment ratios of each map."""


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


def build_case(loaded: LoadedSpec) -> Case:
    spec = loaded.spec
    found = resolve.insertion_ranges(loaded)
    if found is None:
        raise SpecError([loaded.problem(("task",), "expected task.insertion for `simulate`")])
    base, spans, which = found
    # Ranges: the corner that needs the largest stiffness ratio, as derive judges it.
    geometry = worst_jamming(base, spans)[0] if spans else base
    sim = spec.simulation or Simulation()
    designs = resolve.designs(loaded)

    def axis(role: str) -> Impedance:
        name = getattr(which, role)
        v = designs.get(name, Impedance())
        if v.stiffness is None:
            raise SpecError([loaded.problem(("task", "insertion", f"{role}_axis"),
                             f"expected impedance.{name}.stiffness for the simulation")])
        return v.filled()

    r = designs.get(which.rotation, Impedance())
    rotation = r.filled() if r.stiffness else STIFF_ROTATION
    task = PegTask(
        geometry=geometry, peg_width=sim.peg.width, peg_length=sim.peg.length,
        peg_mass=sim.peg.mass, peg_rotational_inertia=sim.peg.rotational_inertia,
        clearance=sim.clearance, chamfer_width=sim.chamfer_width,
        insertion_speed=sim.insertion_speed, start_height=sim.start_height,
        angular_misalignment=sim.angular_misalignment, hold_time=sim.hold_time,
        contact_stiffness=sim.contact.stiffness, contact_damping=sim.contact.damping,
        compliance_offset=sim.compliance_point_height)
    loop = None
    if sim.manipulator_loop:
        arm = resolve.manipulator_axes(loaded).get(which.insertion)
        if spec.manipulator is None or arm is None or not arm.inertia:
            raise SpecError([loaded.problem(("simulation", "manipulator_loop"),
                             f"expected manipulator.axes.{which.insertion} with a positive "
                             "inertia for the manipulator loop")])
        loop = ArmDynamics(arm.j, arm.b, arm.k, spec.manipulator.delay)
    applied = ((sim.applied.lateral, sim.applied.insertion, sim.applied.moment)
               if sim.applied is not None else (0.0, 0.0, 0.0))
    pose = ((sim.initial_pose.lateral, sim.initial_pose.depth, sim.initial_pose.tilt)
            if sim.initial_pose is not None else None)
    return Case(task, axis("lateral"), axis("insertion"), rotation, loop, which, applied, pose)


DECIDE_LIMIT = 300.0
"""s: a run whose peg is still moving at the end of the reference and hold is run again, each
time twice as long, until its outcome is decided or it reaches this much simulated time
(then it is `undecided`). About 10 s of computing at the limit."""


def _run(case: Case, duration: float | None = None) -> tuple[InsertionOutcome, Trajectory]:
    """One trial; without a ``duration``, run until decided (up to DECIDE_LIMIT)."""
    length = duration
    while True:
        outcome, trajectory = simulate(case.task, case.lateral, case.insertion, case.rotation,
                                       case.loop, length, initial_pose=case.initial_pose,
                                       applied=case.applied)
        current = length if length is not None else case.task.duration
        if duration is not None or not outcome.undecided or current >= DECIDE_LIMIT:
            return outcome.named(case.names), trajectory
        length = min(2.0 * current, DECIDE_LIMIT)


def _outcome_only(args: tuple[Case, float | None]) -> InsertionOutcome:
    return _run(*args)[0]


def run(request: SimulateRequest, progress: Progress | None = None) -> SimulateResult:
    loaded = load_spec(request.spec)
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
    if _insertion_kernel.BACKEND == "python":
        notes.append("the step loop ran as Python, several hundred times slower than compiled: "
                     "the C step loop was not built at install (no C compiler) and numba is not "
                     "installed (`pip install numba`); the results are the same")
    if a.chamfer_ok is not None and bool(a.chamfer_ok and a.slot_ok) != outcome.success:
        notes.append("the simulation and the quasi-static analysis of `derive` disagree: "
                     "dynamics (damping forces, speed, tilt) decide this case")
    sweep = None
    if request.sweep is not None:
        sweep = _sweep(case, *request.sweep, request.duration, request.jobs, progress, geometry)
    findings = []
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
    if outcome.undecided:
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
    passed = outcome.success and all(c.passed for c in limits) and (
        monte_carlo is None or monte_carlo.within_limits == monte_carlo.trials)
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
                                          diagrams, trajectory),
                         passed, tuple(notes), tuple(findings))


def _wedging_note(where: str, d: JammingMap) -> str:
    """What the exact wedging condition says of the pose, and whether the simulation agrees."""
    bound = ("at no depth" if d.wedging_depth is None else
             f"down to {d.wedging_depth * 1e3:.4g} mm")
    exact = (f"Whitney's exact wedging condition holds {bound} (the small-angle form mu (w + c) "
             f"says {d.small_angle_wedging_depth * 1e3:.4g} mm)")
    simulated = ("pushed into a jam and released with no load, the simulated peg stays squeezed "
                 "in two-point contact, so its stops are marked W" if d.held_when_released else
                 "pushed into a jam and released with no load, the simulated peg springs free")
    if d.wedging == d.held_when_released:
        return (f"{where}: the pose {'wedges' if d.wedging else 'does not wedge'}: {exact}; "
                f"{simulated}")
    return (f"{where}: the simulation does not agree with the exact wedging condition "
            f"({exact}; here it {'holds' if d.wedging else 'does not hold'}, but {simulated}): "
            "the contact model (stiffness, step) does not resolve this pose")


def _monte_carlo(loaded: LoadedSpec, case: Case, base: InsertionGeometry,
                 spans: dict[str, Span], request: SimulateRequest,
                 progress: Progress | None) -> MonteCarloSummary:
    """Every trial of the Monte-Carlo run, on this machine's cores or on a Dask cluster."""
    assert request.monte_carlo is not None
    if not spans:
        raise SpecError([loaded.problem(("task", "insertion"), (
            "expected ranges to sample for --monte-carlo (a field as LO..HI, e.g. friction: "
            "0.2..0.5); this insertion has none"))])
    # Without --seed, a fresh one, reported so that the run can be repeated.
    seed = request.seed if request.seed is not None else int(
        np.random.SeedSequence().generate_state(1)[0])
    drawn = montecarlo.samples(base, spans, request.monte_carlo, seed)
    tasks = [(replace(case, task=replace(case.task, geometry=g)), request.duration)
             for g, _ in drawn]
    if request.scheduler is not None:
        outcomes = _on_cluster(request.scheduler, tasks, progress)
    else:
        outcomes = parallel_map(_outcome_only, tasks, request.jobs, progress, threshold=2)
    trials = []
    for (_, values), o in zip(drawn, outcomes, strict=True):
        checks = limit_checks(loaded, o)
        ratios = [c.peak / c.limit for c in checks]
        text = ("inserted" if o.success else "undecided" if o.undecided else
                "wedged" if o.wedged else f"jammed ({o.jam_location})")
        trials.append(montecarlo.MonteCarloTrial(
            values, text, o.final_depth, max(ratios) if ratios else None,
            o.success and all(c.passed for c in checks)))
    return montecarlo.summarise(trials, seed, spans)


def _refused(address: str) -> None:
    """A TCP scheduler address where nothing listens is refused at once, instead of after the
    Dask client's 10 s of retries (other schemes are left to the client)."""
    import socket

    scheme, _, rest = address.rpartition("://")
    host, _, port = rest.rpartition(":")
    if scheme not in ("", "tcp") or not host or not port.isdigit():
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=5.0).close()
    except OSError as exc:
        raise UsageError("--scheduler", f"could not reach a Dask scheduler at {address!r}: "
                                        f"{exc.strerror or exc}") from None


def _on_cluster(address: str, tasks: list[tuple[Case, float | None]],
                progress: Progress | None) -> list[InsertionOutcome]:
    """The trials on the Dask cluster at ``address`` (dask.distributed, an optional extra)."""
    import importlib
    from typing import Any

    try:
        # dask.distributed has no type hints; its calls are Any here.
        distributed: Any = importlib.import_module("distributed")
    except ImportError:
        raise UsageError("--scheduler", "needs dask.distributed, which is not installed: "
                                        "pip install 'impedtool[dask]'") from None
    _refused(address)
    try:
        client = distributed.Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise UsageError("--scheduler", f"could not reach a Dask scheduler at {address!r}: "
                                        f"{exc}") from None
    try:
        futures = client.map(_outcome_only, tasks, pure=False)
        for done, _ in enumerate(distributed.as_completed(futures), start=1):
            if progress is not None:
                progress(done, len(tasks))
        return list(client.gather(futures))
    finally:
        client.close()


def _jamming_diagram(task: PegTask, depth: float) -> JammingMap:
    """The map around the exact line: force ratios from just above the one-point limit -1/mu
    (or twice the jamming ratio) to +0.5, moment ratios 2 beyond the line's range."""
    pose = two_point_pose(replace(task, hold_time=0.0), depth)
    line = sliding_line(task, pose)
    low = max(0.9 * line.one_point_ratio, -2.0 * line.jamming_ratio)
    high = min(0.5, 0.9 * line.tip_leaves_ratio) if line.tip_leaves_ratio > 0 else 0.5
    force_ratios = np.linspace(low, high, JAMMING_GRID[0])
    ends = sorted((line.moment_ratio(low), line.moment_ratio(high)))
    moment_ratios = np.linspace(ends[0] - 2.0, ends[1] + 2.0, JAMMING_GRID[1])
    return jamming_map(task, depth, force_ratios, moment_ratios)


def limit_checks(loaded: LoadedSpec, outcome: InsertionOutcome) -> tuple[LimitCheck, ...]:
    """Each simulated axis with a task limit: its peak interface force or torque against it."""
    tasks = resolve.task_design(loaded).task
    out = []
    for peaks in (outcome.peak_force, outcome.peak_torque):
        for name, peak in peaks.items():
            axis = Axis(name)
            limit = tasks[axis].force_limit if axis in tasks else None
            if limit is not None:
                out.append(LimitCheck(axis, peak, limit, peak <= limit))
    return tuple(out)


def _sweep(case: Case, parameter: str, values: list[float], duration: float | None,
           jobs: int | None, progress: Progress | None,
           geometry: InsertionGeometry) -> SimulationSweep:
    tasks = [(case.with_parameter(parameter, v), duration) for v in values]
    outcomes = parallel_map(_outcome_only, tasks, jobs, progress, threshold=4)
    success = [o.success for o in outcomes]
    ratio_boundary = friction_boundary = None
    if parameter == "stiffness_ratio":
        # The empirical boundary: the smallest ratio from which every larger one succeeds; the
        # bracket's lower end the largest ratio below it that was decided a jam (an undecided
        # run between them widens the bracket rather than counting as a jam).
        boundary = below = None
        pairs = list(zip(values, outcomes, strict=True))
        for v, o in reversed(pairs):
            if not o.success:
                break
            boundary = v
        for v, o in reversed(pairs):
            if (boundary is None or v < boundary) and o.jammed:
                below = v
                break
        analytic = insertion_analysis(geometry, None, None).required_stiffness_ratio
        ratio_boundary = RatioBoundary(boundary, analytic, (below, boundary))
    if parameter == "friction":
        limit = None
        for v, ok in zip(values, success, strict=True):
            if not ok:
                break
            limit = v
        ratio = case.insertion.k / case.lateral.k if case.lateral.k else math.inf
        friction_boundary = FrictionBoundary(limit, chamfer_max_friction(geometry, ratio, 1.0))
    return SimulationSweep(parameter, tuple(values), tuple(success), tuple(outcomes),
                           ratio_boundary, friction_boundary)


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
        print_header(result, console)
        r = result.results
        o = r.outcome
        analytic = r.analytic
        pairs = [("success", o.success),
                 ("outcome", "undecided" if o.undecided else "inserted" if o.success
                  else "jammed"),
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
            rows = [[fmt(v), fmt(s.success), "undecided" if s.undecided else
                     s.jam_location or "-", fmt(s.final_depth),
                     fmt(max(s.peak_force.values()))]
                    for v, s in zip(sweep.values, sweep.outcomes, strict=True)]
            console.print(table(f"sweep over {sweep.parameter}",
                                [sweep.parameter, "success", "jam", "final depth [m]",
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


def draw(result: SimulateResult, path: Path) -> None:
    """Position, force, tilt and moment time histories, reference dashed (report figures 4-4 to
    4-7); forces and moment are those the peg exerts on the manipulator's impedance."""
    from impedtool.report.figures import pyplot, save

    plt = pyplot()
    traj = result.results.trajectory
    assert traj is not None
    names = result.inputs.names
    fig, ax = plt.subplots(3, 2, figsize=(11, 8.5), sharex=True, layout="constrained")
    ax[0][0].plot(traj.t, traj.depth * 100, label="peg")
    ax[0][0].plot(traj.t, traj.ref_depth * 100, "k--", lw=1, label="reference")
    ax[0][0].set_ylabel(f"{names['insertion']} (insertion) [cm]")
    ax[0][1].plot(traj.t, traj.lateral * 100)
    ax[0][1].plot(traj.t, traj.ref_lateral * 100, "k--", lw=1)
    ax[0][1].set_ylabel(f"{names['lateral']} (lateral) [cm]")
    # The sign convention, stated on the axes: the force the peg exerts on the manipulator's
    # impedance, the negative of the impedance force on the peg (what the trial CSV writes).
    ax[1][0].plot(traj.t, -traj.interface_depth)
    ax[1][0].set_ylabel(f"F{names['insertion']}, peg on impedance [N]")
    ax[1][1].plot(traj.t, -traj.interface_lateral)
    ax[1][1].set_ylabel(f"F{names['lateral']}, peg on impedance [N]")
    # Tilt and interface moment: what a wedged peg shows.
    ax[2][0].plot(traj.t, np.degrees(traj.tilt))
    ax[2][0].set_ylabel(f"tilt {names['rotation']} [deg]")
    ax[2][1].plot(traj.t, -traj.interface_moment)
    ax[2][1].set_ylabel(f"M{names['rotation']}, peg on impedance [N*m]")
    for a in ax.ravel():
        a.grid(True, alpha=0.3)
    for a in ax[2]:
        a.set_xlabel("time [s]")
    ax[0][0].legend(fontsize=8)
    o = result.results.outcome
    outcome = "inserts" if o.success else f"jams ({o.jam_location})"
    fig.suptitle(f"impedtool simulate: {result.spec}: {outcome}", fontsize=10)
    save(fig, path)
    plt.close(fig)
    diagrams = result.results.jamming_diagrams
    if diagrams:
        _draw_jamming(diagrams, path.with_name(f"{path.stem}-jamming{path.suffix}"))


JAMMING_STYLE = {"slide": ("o", "tab:green", "slides in"), "jam": ("s", "tab:red", "jams"),
                 "wedge": ("D", "tab:purple", "wedges (held with no load)"),
                 "one-point": ("^", "tab:blue", "one-point contact"),
                 "undecided": ("x", "0.5", "undecided")}


def _draw_jamming(diagrams: Sequence[JammingMap], path: Path) -> None:
    """Each map's simulated outcomes over (F_l/F_a, M/(r F_a)) with Whitney's exact sliding
    line and the one-point limit (the figure a jamming diagram is read from)."""
    from impedtool.report.figures import pyplot, save

    plt = pyplot()
    fig, axes = plt.subplots(1, len(diagrams), figsize=(5.5 * len(diagrams), 4.8),
                             layout="constrained", squeeze=False)
    for a, d in zip(axes[0], diagrams, strict=True):
        lam = np.array(d.force_ratios)
        for kind, (marker, colour, label) in JAMMING_STYLE.items():
            points = [(d.force_ratios[j], d.moment_ratios[i])
                      for i, row in enumerate(d.outcomes) for j, o in enumerate(row)
                      if o == kind]
            if points:
                x, y = zip(*points, strict=True)
                a.scatter(x, y, marker=marker, s=14, color=colour, label=label)
        a.plot(lam, [d.line.moment_ratio(v) for v in lam], "k-", lw=1.5,
               label="Whitney's exact sliding line")
        if d.line.one_point_ratio >= lam[0]:
            a.axvline(d.line.one_point_ratio, color="k", ls=":", lw=1,
                      label="one-point limit -1/mu")
        a.set_xlabel("F_l / F_a (negative: toward the wall the tip touches) [-]")
        a.set_ylabel("M / (r F_a) [-]")
        a.set_title(f"{d.pose.depth * 1e3:.4g} mm into the slot, tilt "
                    f"{math.degrees(d.pose.tilt):.3g} deg", fontsize=10)
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, loc="upper left")
    save(fig, path)
    plt.close(fig)


def write_files(result: SimulateResult, request: SimulateRequest) -> None:
    from impedtool.files import write_atomic

    if request.csv is not None and result.results.trajectory is not None:
        write_atomic(request.csv, trajectory_csv(result.inputs, result.results.trajectory),
                     option="--csv")
    if request.plot is not None:
        draw(result, request.plot)
