"""A spec's insertion as a simulation case (:mod:`impedtool.analysis.insertion`): the outcome,
its limits, sweeps, Monte-Carlo trials and jamming diagrams."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from impedtool.analysis import montecarlo
from impedtool.analysis.insertion import (
    InsertionOutcome,
    PegTask,
    Trajectory,
    loop_step,
    simulate,
)
from impedtool.analysis.jamming import JammingMap, jamming_map, sliding_line, two_point_pose
from impedtool.analysis.montecarlo import MonteCarloSummary
from impedtool.analysis.requirements import (
    chamfer_max_friction,
    insertion_analysis,
    worst_jamming,
)
from impedtool.analysis.stability.analysis import StabilityReport
from impedtool.core.errors import SpecError, UsageError
from impedtool.core.jsonfields import figure_data, flattened, omitted_when_none
from impedtool.core.parallel import Progress, parallel_map
from impedtool.core.records import (
    ArmDynamics,
    Axis,
    Controller,
    Impedance,
    InsertionAxes,
    InsertionGeometry,
    Span,
)
from impedtool.core.result import CommandResult
from impedtool.evaluation import robot as spec_robot
from impedtool.evaluation.arm import ArmInputs, ArmSimulation
from impedtool.spec import LoadedSpec, resolve
from impedtool.spec.models import Simulation

STIFF_ROTATION = Impedance(1000.0, 50.0, 0.0)
"""Rotation held 'very stiff' where the spec gives none, as in the report's experiments."""


STEP = 1e-3
"""The simulation's step (s), as insertion.simulate takes it."""


MAX_STEPS = 1e7
"""At most this many steps a trial (10^4 s at 1 ms): a limit checked before any work."""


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
    controller: Controller | None = None
    """How the loop runs the impedance (architecture, sample period, filter), with ``loop``."""
    lateral_loop: ArmDynamics | None = None
    """The lateral axis's arm, where ``loop`` is the insertion axis's."""
    stated: tuple[str, ...] = ()
    """What the simulation takes from the spec's models, or adds to them, in words."""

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
    passed: bool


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
    stability: StabilityReport | None = omitted_when_none()
    """The spec's own design on its loops, as `stability` judges it, where it has one."""
    arm: ArmSimulation | None = omitted_when_none()
    """With a robot: the design on the multi-body arm (:mod:`impedtool.evaluation.arm`)."""


SimulateResult = CommandResult[Case | ArmInputs, SimulationReport | ArmSimulation]
"""The peg's simulation (a Case and its report), or with a robot and no insertion the arm's
(:mod:`impedtool.evaluation.arm`)."""


def build_case(loaded: LoadedSpec) -> Case:
    from impedtool.evaluation.stability import require_analysable_delay

    require_analysable_delay(loaded)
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
    contact, stated = _contact(loaded, which, sim)
    task = PegTask(
        geometry=geometry, peg_width=sim.peg.width, peg_length=sim.peg.length,
        peg_mass=sim.peg.mass, peg_rotational_inertia=sim.peg.rotational_inertia,
        clearance=sim.clearance, chamfer_width=sim.chamfer_width,
        insertion_speed=sim.insertion_speed, start_height=sim.start_height,
        angular_misalignment=sim.angular_misalignment, hold_time=sim.hold_time,
        contact_stiffness=contact[0], contact_damping=contact[1],
        compliance_offset=sim.compliance_point_height)
    loop, lateral_loop, control, loop_stated = _loop(loaded, which, sim)
    applied = ((sim.applied.lateral, sim.applied.insertion, sim.applied.moment)
               if sim.applied is not None else (0.0, 0.0, 0.0))
    pose = ((sim.initial_pose.lateral, sim.initial_pose.depth, sim.initial_pose.tilt)
            if sim.initial_pose is not None else None)
    return Case(task, axis("lateral"), axis("insertion"), rotation, loop, which, applied, pose,
                control, lateral_loop, (*stated, *loop_stated))


def _contact(loaded: LoadedSpec, which: InsertionAxes, sim: Simulation
             ) -> tuple[tuple[float, float], list[str]]:
    """The contact's (stiffness, damping): the spec's environment on the insertion axis, unless
    simulation.contact is set; with what was taken from where."""
    given = "contact" in sim.model_fields_set
    envs = resolve.environment_ranges(loaded)
    env = envs.get(which.insertion)
    if given:
        kc, cc = sim.contact.stiffness, sim.contact.damping
        if env is not None and (env[0].stiffness, env[0].damping) != (kc, cc):
            return (kc, cc), [
                f"contact: simulation.contact ({kc:.4g} N/m, {cc:.4g} N*s/m) is simulated, not "
                f"the environment on {which.insertion} ({env[0].stiffness:.4g} N/m, "
                f"{env[0].damping:.4g} N*s/m) that `stability` and `derive` judge the loop on"]
        return (kc, cc), []
    if env is None:
        default = Simulation().contact
        return (default.stiffness, default.damping), [
            f"contact: {default.stiffness:.4g} N/m, {default.damping:.4g} N*s/m, "
            "simulation.contact's default (the spec gives no environment on "
            f"{which.insertion})"]
    environment, spans = env
    # The seated peg rests on its two tip corners, each a contact spring: each is half the
    # environment, so that the seat is the environment `stability` judges the loop on.
    out = [f"contact: the environment on {which.insertion}, {environment.stiffness:.4g} N/m "
           f"and {environment.damping:.4g} N*s/m, as the seat of the peg's two tip corners "
           "(each a contact of half of it)"]
    if spans:
        out[0] += f" (the low end of its range{'s' if len(spans) > 1 else ''})"
    if environment.inertia:
        out.append(f"contact: the environment's inertia {environment.inertia:.4g} kg is not "
                   "simulated (the slot is fixed)")
    lateral = envs.get(which.lateral)
    if lateral is not None and lateral[0].stiffness != environment.stiffness:
        out.append(f"contact: one stiffness on every face; the environment on {which.lateral} "
                   f"({lateral[0].stiffness:.4g} N/m) is not simulated")
    return (environment.stiffness / 2, environment.damping / 2), out


def _loop(loaded: LoadedSpec, which: InsertionAxes, sim: Simulation
          ) -> tuple[ArmDynamics | None, ArmDynamics | None, Controller | None, list[str]]:
    """The arm and controller that run the impedance: the spec's manipulator and controller
    where it has them (unless simulation.manipulator_loop is false); None for the ideal
    impedance."""
    spec = loaded.spec
    arms = spec_robot.manipulator_axes(loaded)
    arm = arms.get(which.insertion)
    usable = spec.manipulator is not None and arm is not None and arm.j > 0
    if sim.manipulator_loop is False:
        return None, None, None, ([
            "the ideal impedance is simulated (simulation.manipulator_loop: false), not the "
            "spec's manipulator loop; its stability is judged on the loop model"]
            if usable else [])
    if not usable:
        if sim.manipulator_loop:
            raise SpecError([loaded.problem(("simulation", "manipulator_loop"),
                             f"expected manipulator.axes.{which.insertion} with a positive "
                             "inertia for the manipulator loop")])
        return None, None, None, []
    assert spec.manipulator is not None and arm is not None
    control = resolve.controller(loaded)
    if control.admittance:
        if sim.manipulator_loop:
            raise SpecError([loaded.problem(("simulation", "manipulator_loop"), (
                "the peg simulation runs the position-based and torque-based loops; the "
                "admittance controller's law is not simulated (give manipulator_loop: false "
                "for the ideal impedance)"))])
        return None, None, None, [
            "the admittance controller's law is not simulated in the insertion: the ideal "
            "impedance is; its stability on the spec's loop is judged by the admittance "
            "analysis (`impedtool stability`)"]
    delay = spec.manipulator.delay
    lateral = arms.get(which.lateral)
    loop = ArmDynamics(arm.j, arm.b, arm.k, delay)
    lateral_loop = (ArmDynamics(lateral.j, lateral.b, lateral.k, delay)
                    if lateral is not None and lateral.j > 0 else loop)
    if control.torque_based:
        for name, values in ((which.insertion, arm), (which.lateral, lateral)):
            if values is not None and values.k:
                raise SpecError([loaded.problem(("manipulator", "axes"), (
                    f"expected no manipulator stiffness Km with a torque-based controller (got "
                    f"Km = {values.k:g} on axis {name})"))])
    dt, per_sample = loop_step(STEP, control)
    if delay / dt > MAX_STEPS:
        # The sensors' readings are held for the delay: refused before any memory is taken.
        raise SpecError([loaded.problem(("manipulator", "delay"), (
            f"a delay of {delay:g} s is {delay / dt:.3g} simulation steps of {dt * 1e3:.4g} ms; "
            f"at most {MAX_STEPS:g} are simulated"))])
    rate = ("in continuous time (every simulation step)" if control.sample_period is None else
            f"sampled every {control.sample_period:.4g} s ({per_sample} step"
            f"{'s' if per_sample > 1 else ''} of {dt * 1e3:.4g} ms)")
    stated = [f"the spec's {control.architecture} loop is simulated: the arm on "
              f"{which.insertion} (J {arm.j:.4g} kg, B {arm.b:.4g} N*s/m, K {arm.k:.4g} N/m) "
              f"runs the impedance {rate}, its sensors read {delay:.4g} s late"]
    simulated = round(delay / dt) * dt
    if abs(simulated - delay) > 1e-9:
        stated.append(f"the delay {delay:.4g} s is simulated as {simulated:.4g} s, a whole "
                      f"number of {dt * 1e3:.4g} ms steps")
    if lateral_loop is loop and which.lateral not in arms:
        stated.append(f"the arm on {which.lateral} has no model; the {which.insertion} arm's is "
                      "used there")
    return loop, lateral_loop, control, stated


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
                                       applied=case.applied, controller=case.controller,
                                       lateral_loop=case.lateral_loop)
        current = length if length is not None else case.task.duration
        if duration is not None or not outcome.undecided or current >= DECIDE_LIMIT:
            return outcome.named(case.names), trajectory
        length = min(2.0 * current, DECIDE_LIMIT)


def _outcome_only(args: tuple[Case, float | None]) -> InsertionOutcome:
    return _run(*args)[0]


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


class MonteCarloRequest(Protocol):
    """What a Monte-Carlo run takes from the command line."""

    @property
    def monte_carlo(self) -> int | None: ...
    @property
    def seed(self) -> int | None: ...
    @property
    def duration(self) -> float | None: ...
    @property
    def scheduler(self) -> str | None: ...
    @property
    def jobs(self) -> int | None: ...


JAMMING_GRID = (15, 33)
"""The jamming diagram's grid: force ratios by moment ratios."""


def _monte_carlo(loaded: LoadedSpec, case: Case, base: InsertionGeometry,
                 spans: dict[str, Span], request: MonteCarloRequest,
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
        text = o.outcome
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


