"""`simulate` with a robot: the spec's design on the multi-body arm in MuJoCo, at the nominal
and the worst pose, and a bracket of the stability edge by simulation on both sides of the
analysis's (:mod:`impedtool.analysis.arm_simulation`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from impedtool.analysis.arm_simulation import PressOutcome, PressSetup, press, run_duration
from impedtool.analysis.robot import Arm, ModelReading, PoseDynamics
from impedtool.analysis.workspace import (
    WorkspaceStability,
    coupled_check,
    coupled_edge,
    pose_loops,
)
from impedtool.core.errors import SpecError
from impedtool.core.jsonfields import flattened
from impedtool.core.parallel import Progress, parallel_map
from impedtool.core.records import Axis, ContactLoop, Impedance, RobotSetup
from impedtool.evaluation import robot as spec_robot
from impedtool.spec import LoadedSpec, resolve

BRACKET = (0.8, 1.25)
"""The press axis's stiffness, as fractions of the analysis's edge, simulated each side of it."""


@dataclass(frozen=True)
class ArmRun:
    """One simulated run and what the analysis predicts for it."""

    label: str
    pose: int
    stiffness: dict[Axis, float]
    predicted_stable: bool | None
    """The coupled loop's verdict at this pose and stiffness (the full Cartesian inertia)."""
    duration: float
    outcome: PressOutcome = flattened()
    """The simulation's: ``stable`` from the envelope of the contact force (None: undecided)."""

    @property
    def agrees(self) -> bool | None:
        if self.outcome.stable is None or self.predicted_stable is None:
            return None
        return self.outcome.stable == self.predicted_stable

    json_properties: ClassVar[tuple[str, ...]] = ("agrees",)


@dataclass(frozen=True)
class ArmInputs:
    """What the arm's simulation runs on: the model, its end-effector, the workspace's size."""

    model: str
    end_effector: str
    poses: int
    nominal: int


@dataclass(frozen=True)
class ForceCheck:
    axis: Axis
    peak: float
    limit: float
    passed: bool


@dataclass(frozen=True)
class ArmSimulation:
    """The design on the whole arm: its runs at the nominal and worst pose, and the bracket."""

    engine: str
    step: float
    """The physics step (s)."""
    period: float
    delay: float
    press_axis: Axis
    press_depth: float
    runs: tuple[ArmRun, ...]
    limits: tuple[ForceCheck, ...]
    edge: float | None
    """The coupled loop's stiffness edge on the press axis at the worst pose (N/m, N*m/rad)."""
    bracket_agrees: bool | None
    reading: ModelReading
    """What was done to the model file: its own actuators are not run (the spec's law drives
    the joints), off-chain joints locked, missing meshes dropped."""


def _run(task: tuple[RobotSetup, PressSetup]) -> PressOutcome:
    setup, run = task
    return press(Arm(setup), run)


def spec_arm_simulation(loaded: LoadedSpec, robot: WorkspaceStability,
                        jobs: int | None = None, progress: Progress | None = None
                        ) -> ArmSimulation:
    """The runs for a spec whose workspace was analysed (`robot`): the design at the nominal
    pose and at the worst, then the press axis's stiffness at BRACKET times the edge there."""
    arm = spec_robot.robot_arm(loaded)
    control = resolve.controller(loaded)
    assert arm is not None
    if not control.sampled or control.sample_period is None:
        raise SpecError([loaded.problem(("controller",), (
            "expected controller.sample_period for the arm's simulation: the law runs once per "
            "control period, as the controller does"))])
    period = control.sample_period
    designs = {a: d for a in robot.axes
               if (d := resolve.stability_design(loaded, a)) is not None}
    base = {a: loop for a, loop in spec_robot.contact_loops(loaded, None, control).items()
            if a in designs}
    delay = next(iter(base.values())).arm.delay
    per_axis = min((w for w in robot.worst if w.constraint == "stiffness_margin"),
                   key=lambda w: (w.value, w.pose))
    whole = next((w for w in robot.worst if w.constraint == "coupled_stiffness_margin"), None)
    # The worst pose is the whole arm's; the press axis there the one whose own loop is the
    # tightest (the per-axis explanation of where the edge lies).
    worst = whole if whole is not None else per_axis
    there = robot.poses[worst.pose]
    axis = (min(there.stiffness_margin, key=lambda a: (there.stiffness_margin[a] or 0.0)
                if there.stable[a] else 0.0) if whole is not None else per_axis.axis)
    assert axis is not None
    tasks = resolve.task_design(loaded).task
    given = tasks.get(axis)
    depth = given.max_position_error if given is not None and given.max_position_error else 0.005
    sign = -1.0 if axis == Axis.Z else 1.0
    environment = {a: loop.environment for a, loop in base.items()}
    stiffness = {a: float(d.stiffness or 0.0) for a, d in designs.items()}
    damping = {a: float(d.damping or 0.0) for a, d in designs.items()}

    def at(pose: int) -> tuple[PoseDynamics, dict[Axis, ContactLoop]]:
        dynamics = arm.pose(arm.setup.configurations[pose])
        return dynamics, pose_loops(base, spec_robot.robot_axes(loaded, dynamics, pose))

    def predicted(pose: int, gains: dict[Axis, float]) -> tuple[bool | None, float]:
        design = {a: Impedance(gains[a], damping[a]) for a in gains}
        check = coupled_check(pose, *at(pose), design, True)
        return check.stable, check.largest_root

    # The edge of the coupled loop (the one the arm has), not of the per-axis loop: with the
    # other axes held by the design, the press axis's dynamics are the full Lambda's.
    edge = coupled_edge(*at(worst.pose), designs, axis)
    plans = [(f"the design at the nominal pose {robot.nominal}", robot.nominal, stiffness,
              depth),
             (f"the design at the worst pose {worst.pose}", worst.pose, stiffness, depth)]
    if edge is not None and math.isfinite(edge):
        for fraction in BRACKET:
            # The same static force as the design's run: saturation is then the oscillation's.
            k = fraction * edge
            plans.append((f"K_{axis} = {fraction:g} x the coupled edge {edge:.4g} at pose "
                          f"{worst.pose}", worst.pose, {**stiffness, axis: k},
                          depth * stiffness[axis] / k))
    runs, setups = [], []
    for label, pose, gains, press_depth in plans:
        verdict, root = predicted(pose, gains)
        duration = run_duration(root, period)
        setups.append((arm.setup, PressSetup(arm.setup.configurations[pose], gains, damping,
                                             environment, axis, sign, press_depth, period,
                                             delay, duration, not control.torque_based,
                                             control.filter)))
        runs.append((label, pose, gains, verdict, duration))
    outcomes = parallel_map(_run, setups, jobs, progress, threshold=2, chunksize=1)
    records = tuple(ArmRun(label, pose, gains, verdict, duration, o)
                    for (label, pose, gains, verdict, duration), o in zip(runs, outcomes,
                                                                          strict=True))
    checks = []
    for a in designs:
        limit = tasks[a].force_limit if a in tasks else None
        if limit is not None:
            peak = max(r.outcome.peak_force.get(a, 0.0) for r in records[:2])
            checks.append(ForceCheck(a, peak, limit, peak <= limit))
    bracket = records[2:]
    agrees = (None if len(bracket) < 2 or any(r.agrees is None for r in bracket)
              else all(bool(r.agrees) for r in bracket))
    from impedtool.analysis.robot import describe_engine

    engine = describe_engine()
    from impedtool.analysis.arm_simulation import physics_substeps

    step = period / physics_substeps(arm, setups[0][1])
    return ArmSimulation(f"{engine['engine']} {engine['version']}", step, period,
                         delay, axis, depth, records, tuple(checks), edge, agrees, arm.reading)


def arm_verdict(report: ArmSimulation) -> tuple[bool | None, list[str]]:
    """The simulation's verdict on the design (its runs at the nominal and worst pose stable and
    within the force limits), and the notes a reader needs."""
    notes = spec_robot.reading_notes(report.reading)
    design_runs = report.runs[:2]
    for r in design_runs:
        o = r.outcome
        if o.stable is not True:
            state = "undecided" if o.stable is None else "unstable"
            notes.append(f"arm simulation: {r.label} is {state} (envelope growth {o.growth:.3g}"
                         + (", a joint saturated" if o.saturated else "")
                         + (", the tool lifted off the plane" if o.lifted_off else "") + ")")
        if r.agrees is False:
            notes.append(f"arm simulation: {r.label} disagrees with the analysis (predicted "
                         f"{'stable' if r.predicted_stable else 'unstable'})")
    for c in report.limits:
        if not c.passed:
            u = c.axis.units
            notes.append(f"arm simulation: {c.axis}: peak contact {u.force_name} {c.peak:.4g} "
                         f"{u.force} exceeds the task's limit {c.limit:.4g} {u.force}")
    if report.bracket_agrees is False:
        notes.append("arm simulation: the bracket of the stability edge disagrees with the "
                     "analysis: " + "; ".join(
                         f"{r.label}: simulated {'stable' if r.outcome.stable else 'unstable'}, "
                         f"predicted {'stable' if r.predicted_stable else 'unstable'}"
                         for r in report.runs[2:]))
    elif report.bracket_agrees is None and len(report.runs) > 2:
        notes.append("arm simulation: the bracket of the stability edge is undecided (a run's "
                     "envelope neither grew nor decayed enough)")
    verdicts = [r.outcome.stable for r in design_runs] + [c.passed for c in report.limits]
    if any(v is False for v in verdicts):
        return False, notes
    if any(v is None for v in verdicts):
        return None, notes
    return True, notes


__all__ = ["ArmSimulation", "arm_verdict", "spec_arm_simulation"]
