"""Stability over a workspace: the spec's design judged at every pose of the arm's own model.

At each pose (:mod:`impedtool.analysis.robot`) every task axis becomes the single-axis loop
the rest of impedtool analyses, its arm the pose's values along that axis with the other
directions free (the effective inertia; the joint friction for the torque-based law, the joint
servos' stiffness and damping for the position-based one); the design is judged on it exactly
as :func:`impedtool.analysis.stability.analysis.analyse_contact` judges it (the same
:func:`design_margins`, the same sampled or continuous root counts and delay margin), so a
pose's verdict is the single-axis analysis fed that pose's values.

That reduction is checked against the whole arm at the worst poses: the loop in joint space,
linearised at the pose, every joint mode kept (:func:`coupled_check`): sampled, by the
eigenvalues of its one-period transition matrix (exact: the delay's whole samples are states,
its fraction is exact in the hold integrals); continuous, by the eigenvalues of the Chebyshev
discretisation of its infinitesimal generator (a spectral count, at two sizes that must
agree).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from impedtool.analysis.coupled_loop import (
    CoupledMargins,
    coupled_applies,
    coupled_margins,
    coupled_matrices,
    coupled_problems,
    coupled_radius,
    design_gain,
    neutral_modes,
    position_generator,
    without_cyclic,
)
from impedtool.analysis.robot import ModelReading, PoseDynamics
from impedtool.analysis.stability.analysis import (
    MAX_DELAY_PHASE,
    DesignMargins,
    PlanePoint,
    StabilityOptions,
    design_margins,
    require_bounded,
)
from impedtool.analysis.stability.loops import (
    contact_delay_margin,
    contact_root_count,
    contact_slices,
)
from impedtool.analysis.stability.models import contact_model
from impedtool.core.arrays import FloatArray
from impedtool.core.jsonfields import figure_data, omitted_when_none
from impedtool.core.parallel import Progress, parallel_map
from impedtool.core.records import ArmDynamics, Axis, AxisTask, ContactLoop, Impedance


def pose_margins(axis: Axis, loop: ContactLoop, design: Impedance,
                 options: StabilityOptions) -> DesignMargins:
    """The design's margins on one axis's loop at its own delay: what `analyse_contact` gives
    for the design, without the boundary table around it."""
    model = contact_model(loop)
    delay = loop.arm.delay
    require_bounded(axis, model, (delay,), loop.controller.sample_period)
    point = PlanePoint(float(design.damping or 0.0), float(design.stiffness or 0.0))
    at_design = contact_slices(loop, delay, [point.damping])[0]
    dm = count = None
    if loop.controller.sampled:
        dm = contact_delay_margin(loop, point.damping, point.stiffness,
                                  MAX_DELAY_PHASE / model.frequency_scale)
        count = contact_root_count(loop, delay, point.damping, point.stiffness)
    return design_margins(model.with_delays((delay,)), point, at_design, options, delay, dm,
                          count=count)


@dataclass(frozen=True)
class PoseVerdict:
    """One pose of the workspace: the arm's values along each axis and the design judged on
    each axis's loop (SI; per-axis fields keyed by axis)."""

    index: int
    configuration: tuple[float, ...]
    position: tuple[float, float, float]
    effective_inertia: dict[Axis, float]
    """1 / (e^T Lambda^-1 e): along the axis with the other directions free, what the per-axis
    loop takes (each axis's loop is judged alone, the others not holding it)."""
    held_inertia: dict[Axis, float]
    """e^T Lambda e over the task's axes: along the axis with the other task axes held (as the
    design's stiffness holds them); the whole arm's loop has both, and every coupling."""
    effective_damping: dict[Axis, float]
    """The torque-based arm's joint friction along each axis; the position-based arm's servo
    damping Bm (friction included)."""
    effective_stiffness: dict[Axis, float]
    """The position-based arm's servo stiffness Km along each axis (0 for torque-based)."""
    condition: float
    """Lambda's condition number over the task's axes."""
    singular_value: float
    """The smallest singular value of the task Jacobian's rows."""
    force_capacity: dict[Axis, float]
    force_needed: dict[Axis, float]
    """K dx + B dv + J da at the task's errors (eq. 4-6), where the task gives an error."""
    stable: dict[Axis, bool]
    stiffness_margin: dict[Axis, float | None]
    stiffness_edge: dict[Axis, float | None]
    """The nearer edge of the stable stiffness interval that holds the design (None where
    unstable or unbounded)."""
    delay_margin: dict[Axis, float]
    """The smallest delay (s) at which the design is unstable (nan: none found up to
    ``delay_margin_searched_to``)."""
    delay_margin_excess: dict[Axis, float]
    delay_margin_searched_to: dict[Axis, float | None]
    passed: bool
    """The pose's verdict: the whole arm's loop (``coupled``) where it is computed, else the
    per-axis loops; and every axis's force capacity."""
    problems: tuple[str, ...] = figure_data(())
    coupled: CoupledMargins | None = omitted_when_none()
    """The whole arm's loop at this pose (sampled loops): the verdict; the per-axis fields
    above are its explanation."""
    coupled_not_computed: str | None = omitted_when_none()
    """Why ``coupled`` is absent."""


@dataclass(frozen=True)
class WorstCase:
    """The pose where one constraint on one axis is tightest, against the nominal pose."""

    constraint: str
    axis: Axis | None
    pose: int
    value: float
    nominal: float
    """The same constraint at the nominal pose."""


@dataclass(frozen=True)
class CoupledCheck:
    """The coupled loop at one pose: stable or not, and whether the per-axis verdicts agree."""

    pose: int
    method: str
    stable: bool | None
    """None where the two discretisation sizes disagree (continuous only)."""
    largest_root: float
    """Sampled: the largest |z| of the closed loop; continuous: the largest Re s (rad/s)."""
    per_axis_stable: bool
    agrees: bool
    note: str | None = omitted_when_none()


@dataclass(frozen=True)
class WorkspaceStability:
    """The design over the workspace: every pose, the worst of each constraint, the coupled
    check at the worst poses, the range of each axis's effective inertia."""

    engine: str
    model: str
    end_effector: str
    axes: tuple[Axis, ...]
    nominal: int
    poses: tuple[PoseVerdict, ...]
    worst: tuple[WorstCase, ...]
    coupled: tuple[CoupledCheck, ...]
    inertia_range: dict[Axis, tuple[float, float]]
    torque_limits_from_model: tuple[str, ...]
    reading: ModelReading
    """What was done to the model file to use it: its actuators removed, joints locked,
    missing meshes dropped."""

    @property
    def passed(self) -> bool:
        """Every pose passes (the whole arm's loop, or the per-axis loops where it is not
        computed) and every coupled check is stable (an undecided one does not pass)."""
        return all(p.passed for p in self.poses) and all(c.stable is True for c in self.coupled)

    @property
    def whole_arm_governs(self) -> bool:
        """The whole arm's loop is the verdict at every pose: the per-axis loops (the nominal
        pose's among them) are its explanation, not a verdict of their own."""
        return all(p.coupled is not None for p in self.poses)

    json_properties: ClassVar[tuple[str, ...]] = ("passed", "whole_arm_governs")


@dataclass(frozen=True)
class PoseTask:
    """What one pose's analysis takes (picklable, for the worker processes)."""

    index: int
    pose: PoseDynamics
    loops: dict[Axis, ContactLoop]
    designs: dict[Axis, Impedance]
    tasks: dict[Axis, AxisTask]
    options: StabilityOptions


def analyse_pose(task: PoseTask, known: dict[Axis, DesignMargins] | None = None
                 ) -> PoseVerdict:
    """One pose: its per-axis values, and the design's margins on each axis's loop
    (``known``: those already computed, by :mod:`impedtool.analysis.workspace_batch`)."""
    pose = task.pose
    axes = tuple(task.loops)
    stable: dict[Axis, bool] = {}
    margin: dict[Axis, float | None] = {}
    edge: dict[Axis, float | None] = {}
    searched: dict[Axis, float | None] = {}
    delay: dict[Axis, float] = {}
    excess: dict[Axis, float] = {}
    capacity, needed = {}, {}
    problems: list[str] = []
    axis_problems: list[str] = []
    passed = axis_passed = True
    singular = pose.singular_axes(axes)
    for axis, loop in task.loops.items():
        design = task.designs[axis]
        if axis in singular:
            # No loop to judge: the arm cannot move along this axis here (a singular pose).
            stable[axis], margin[axis], edge[axis] = False, None, None
            delay[axis], excess[axis], searched[axis] = 0.0, -loop.arm.delay, None
            capacity[axis] = pose.force_capacity(axis)
            passed = False
            problems.append(f"{axis}: the pose is singular along {axis}: the joints can hardly "
                            f"move the end-effector along it (effective "
                            f"{'inertia' if not axis.rotational else 'rotational inertia'} "
                            f"{loop.arm.inertia:.3g} {axis.units.inertia}); not analysed, "
                            "not met")
            continue
        m = (known or {}).get(axis) or pose_margins(axis, loop, design, task.options)
        stable[axis], margin[axis] = m.stable, m.stiffness_margin
        edge[axis] = _nearer_edge(m)
        delay[axis], excess[axis] = m.delay_margin, m.delay_margin_excess
        searched[axis] = m.delay_margin_searched_to
        axis_passed &= m.passed
        axis_problems += [f"{axis}: {p}" for p in m.problems]
        capacity[axis] = pose.force_capacity(axis)
        from impedtool.analysis.requirements import peak_force

        axis_task = task.tasks.get(axis)
        need = peak_force(axis_task, design) if axis_task is not None else None
        if need is not None:
            needed[axis] = need
            if need > capacity[axis]:
                passed = False
                unit = axis.units.force
                problems.append(f"{axis}: the design needs {need:.4g} {unit} at the task's "
                                f"errors; the joints' torque limits allow {capacity[axis]:.4g} "
                                f"{unit} here")
    coupled, why = None, coupled_applies(task.loops)
    if why is None and singular:
        why = f"the pose is singular along {' '.join(singular)}"
    if why is None:
        # How far the per-axis loops saw the delay: their margin, or where their scan stopped
        # having found none (the whole arm's scan must reach as far).
        guides = [d if math.isfinite(d) else (searched[a] or math.nan) for a, d in delay.items()]
        guides = [g for g in guides if math.isfinite(g)]
        coupled = coupled_margins(pose, task.loops, task.designs, min(guides) if guides else None)
        whole = coupled_problems(coupled, task.options.required_stiffness_margin,
                                 task.options.required_delay_margin)
        passed &= not whole
        problems = whole + problems
    else:
        passed &= axis_passed
        problems = axis_problems + problems
    held = (dict.fromkeys(axes, math.inf) if singular else
            dict(zip(axes, (float(v) for v in np.diag(pose.cartesian_inertia(axes))),
                     strict=True)))
    return PoseVerdict(
        task.index, pose.configuration, pose.position,
        {a: loop.arm.inertia for a, loop in task.loops.items()}, held,
        {a: loop.arm.damping for a, loop in task.loops.items()},
        {a: loop.arm.stiffness for a, loop in task.loops.items()},
        pose.condition(axes), pose.singular_value(axes), capacity, needed, stable, margin,
        edge, delay, excess, searched, passed, tuple(problems), coupled, why)


def _nearer_edge(m: DesignMargins) -> float | None:
    """The stiffness at the nearer edge of the design's stable interval."""
    if m.stable_interval is None or m.stiffness_margin is None:
        return None
    lo, hi = m.stable_interval
    above, below = m.stiffness_margin_above, m.stiffness_margin_below
    if above is not None and (below is None or above <= below) and math.isfinite(hi):
        return hi
    return lo if lo > 0 else None


def _analyse_chunk(tasks: list[PoseTask]) -> list[PoseVerdict]:
    """A piece of poses: every non-singular torque-based sampled loop of the piece judged at
    once (:func:`impedtool.analysis.workspace_batch.batch_margins`), the rest one by one."""
    from impedtool.analysis.workspace_batch import batch_margins, batchable

    which: list[tuple[int, Axis]] = []
    for n, task in enumerate(tasks):
        singular = task.pose.singular_axes(tuple(task.loops))
        which += [(n, a) for a in task.loops if a not in singular]
    loops = [tasks[n].loops[a] for n, a in which]
    known: list[dict[Axis, DesignMargins]] = [{} for _ in tasks]
    if loops and batchable(loops):
        # Each loop's own required margins are the task's (one set for the whole workspace).
        margins = batch_margins(loops, [tasks[n].designs[a] for n, a in which],
                                tasks[0].options)
        for (n, a), m in zip(which, margins, strict=True):
            known[n][a] = m
    return [analyse_pose(t, k) for t, k in zip(tasks, known, strict=True)]


POSE_CHUNK = 50
"""Poses per piece of work handed to a worker process (and per step of the progress bar)."""


def analyse_poses(tasks: Sequence[PoseTask], jobs: int | None = None,
                  progress: Progress | None = None) -> list[PoseVerdict]:
    """Every pose, in order, in pieces of POSE_CHUNK over ``jobs`` processes."""
    pieces = [list(tasks[i:i + POSE_CHUNK]) for i in range(0, len(tasks), POSE_CHUNK)]
    done = parallel_map(_analyse_chunk, pieces, jobs, progress, threshold=2, chunksize=1)
    return [v for piece in done for v in piece]


def worst_cases(poses: Sequence[PoseVerdict], nominal: int) -> list[WorstCase]:
    """The whole arm's: the pose of the smallest coupled stiffness margin and of the smallest
    coupled delay margin beyond the nominal delay (where computed; an unstable pose counts as
    0). For each axis, the per-axis loops' (their explanation): the smallest stiffness margin,
    the smallest delay margin beyond the nominal, the smallest force capacity over need (or
    capacity where no need is known); and the pose of the largest condition."""
    out = []
    home = poses[nominal]
    axes = tuple(home.stable)

    def stiffness(v: PoseVerdict, a: Axis) -> float:
        m = v.stiffness_margin[a]
        return 0.0 if (m is None or not v.stable[a]) else m

    def capacity(v: PoseVerdict, a: Axis) -> float:
        need = v.force_needed.get(a)
        return v.force_capacity[a] / need if need else v.force_capacity[a]

    def delay(v: PoseVerdict, a: Axis) -> float:
        """The delay beyond the nominal at which the design fails (or up to which it is known
        stable)."""
        return v.delay_margin_excess[a]

    if any(v.coupled is not None for v in poses):
        def whole_k(v: PoseVerdict) -> float:
            c = v.coupled
            if c is None:
                return math.nan
            return 0.0 if not c.stable or c.stiffness_margin is None else c.stiffness_margin

        def whole_t(v: PoseVerdict) -> float:
            c = v.coupled
            return math.nan if c is None else (0.0 if not c.stable else c.delay_margin_excess)

        for name, whole in (("coupled_stiffness_margin", whole_k),
                            ("coupled_delay_margin", whole_t)):
            least = _first_of_least(poses, whole)
            out.append(WorstCase(name, None, least.index, float(whole(least)),
                                 float(whole(home))))
    measures = {"stiffness_margin": stiffness, "delay_margin": delay, "force_capacity": capacity}
    for axis in axes:
        for name, measure in measures.items():
            worst = _first_of_least(poses, lambda v, a=axis, f=measure: f(v, a))  # type: ignore[misc]
            label = "force_capacity_over_need" if (
                name == "force_capacity" and worst.force_needed.get(axis)) else name
            out.append(WorstCase(label, axis, worst.index, float(measure(worst, axis)),
                                 float(measure(home, axis))))
    worst = _first_of_least(poses, lambda v: -v.condition)
    out.append(WorstCase("condition", None, worst.index, worst.condition, home.condition))
    return out


TIE_TOLERANCE = 1e-9
"""Poses whose values agree to this (relative) tie for the worst; the first is named. A pose
and the same pose turned about the base's vertical axis are equal along z but for rounding,
and which of them rounding made the smaller is no answer."""


def _first_of_least(poses: Sequence[PoseVerdict], value: Callable[[PoseVerdict], float]
                    ) -> PoseVerdict:
    """The first pose whose ``value`` is within TIE_TOLERANCE of the least."""
    values = [value(v) for v in poses]
    known = [x for x in values if not math.isnan(x)]
    if not known:
        return poses[0]
    least = min(known)
    band = TIE_TOLERANCE * abs(least) if math.isfinite(least) else 0.0
    return next(v for v, x in zip(poses, values, strict=True) if x <= least + band)


def inertia_ranges(poses: Sequence[PoseVerdict]) -> dict[Axis, tuple[float, float]]:
    axes = tuple(poses[0].effective_inertia)
    return {a: (min(v.effective_inertia[a] for v in poses),
                max(v.effective_inertia[a] for v in poses)) for a in axes}


COUPLED_NODES = (24, 48)
"""Chebyshev nodes of the continuous coupled check, at two sizes that must agree."""


def coupled_check(index: int, pose: PoseDynamics, loops: dict[Axis, ContactLoop],
                  designs: dict[Axis, Impedance], per_axis_stable: bool) -> CoupledCheck:
    """The coupled loop at one pose (see the module's note)."""
    first = next(iter(loops.values()))
    control = first.controller
    delay = first.arm.delay
    singular = pose.singular_axes(tuple(loops))
    if singular:
        return CoupledCheck(index, "not computed", None, math.nan, per_axis_stable, False,
                            f"the pose is singular along {' '.join(singular)}: Lambda is not "
                            "invertible there")
    if any(loop.end_effector.series_stiffness is not None for loop in loops.values()):
        return CoupledCheck(index, "not computed", None, math.nan, per_axis_stable, False,
                            "a series compliance is not modelled in the coupled loop")
    if not control.torque_based:
        return _coupled_position_check(index, pose, loops, designs, per_axis_stable)
    cyclic = neutral_modes(pose, loops)
    if control.sampled:
        assert control.sample_period is not None
        radius, size = coupled_radius(pose, loops, designs)
        stable = radius < 1.0
        method = (f"sampled: eigenvalues of the {size}-state one-period transition matrix "
                  f"at {control.sample_period:g} s (joint space"
                  + (f"; up to {cyclic} neutral null-space modes left out)" if cyclic
                     else ")"))
        return CoupledCheck(index, method, stable, radius, per_axis_stable,
                            stable == per_axis_stable)

    A, B, C = coupled_matrices(pose, loops)
    delayed = -B @ design_gain(loops, designs) @ C
    if delay == 0:
        values = without_cyclic(np.linalg.eigvals(A + delayed), cyclic, 0.0)
        rightmost = float(np.max(values.real))
        return CoupledCheck(index, "continuous, no delay: eigenvalues", rightmost < 0,
                            rightmost, per_axis_stable, (rightmost < 0) == per_axis_stable)
    return _generator_check(index, {0.0: A, delay: delayed}, delay, cyclic, per_axis_stable)


def _generator_check(index: int, blocks: dict[float, FloatArray], delay: float, cyclic: int,
                     per_axis_stable: bool) -> CoupledCheck:
    """The continuous coupled loop with delay by a spectral count: the eigenvalues of the
    Chebyshev discretisation of its generator at both COUPLED_NODES sizes, which must agree
    (the null space's neutral modes left out)."""
    from impedtool.analysis.stability.spectral import generator_eigenvalues

    counts, rightmost = [], math.nan
    for nodes in COUPLED_NODES:
        values = without_cyclic(generator_eigenvalues(blocks, delay, nodes), cyclic, 0.0)
        counts.append(int(np.sum(values.real > 0)))
        rightmost = float(np.max(values.real))
    decided: bool | None = None if counts[0] != counts[1] else counts[0] == 0
    method = (f"continuous with delay: eigenvalues of the Chebyshev discretisation of the "
              f"generator, {COUPLED_NODES[0]} and {COUPLED_NODES[1]} nodes (joint space)")
    note = (None if decided is not None else
            f"the two discretisations disagree ({counts[0]} and {counts[1]} roots with "
            "Re s > 0): not judged")
    return CoupledCheck(index, method, decided, rightmost, per_axis_stable,
                        decided is not None and decided == per_axis_stable, note)


def _coupled_position_check(index: int, pose: PoseDynamics, loops: dict[Axis, ContactLoop],
                            designs: dict[Axis, Impedance], per_axis_stable: bool
                            ) -> CoupledCheck:
    """:func:`coupled_check` for the position-based architecture (the joint servos)."""
    first = next(iter(loops.values()))
    control, delay = first.controller, first.arm.delay
    if any(loop.environment.inertia or loop.environment.damping
           or loop.end_effector.added_inertia for loop in loops.values()):
        return CoupledCheck(index, "not computed", None, math.nan, per_axis_stable, False,
                            "the position-based coupled loop is built for a spring "
                            "environment (no environment inertia, damping or added inertia)")
    if control.sampled:
        assert control.sample_period is not None
        radius, size = coupled_radius(pose, loops, designs)
        method = (f"sampled: eigenvalues of the {size}-state one-period transition matrix "
                  f"at {control.sample_period:g} s (joint space, {control.filter} filter)")
        return CoupledCheck(index, method, radius < 1.0, radius, per_axis_stable,
                            (radius < 1.0) == per_axis_stable)
    A0, A1 = position_generator(pose, loops, designs)
    if delay == 0:
        values = np.linalg.eigvals(A0 + A1)
        rightmost = float(np.max(values.real))
        return CoupledCheck(index, "continuous, no delay: eigenvalues", rightmost < 0,
                            rightmost, per_axis_stable, (rightmost < 0) == per_axis_stable)
    return _generator_check(index, {0.0: A0, delay: A1}, delay, 0, per_axis_stable)


def pose_loops(base: dict[Axis, ContactLoop], values: dict[Axis, Impedance]
               ) -> dict[Axis, ContactLoop]:
    """``base``'s loops with the arm of each axis replaced by a pose's values."""
    return {a: replace(loop, arm=ArmDynamics(values[a].j, values[a].b, values[a].k,
                                             loop.arm.delay))
            for a, loop in base.items()}


EDGE_STEPS = 60
"""Steps of x1.25 in the coupled edge's scan (then 50 bisections): a bound by count."""


def coupled_edge(pose: PoseDynamics, loops: dict[Axis, ContactLoop],
                 designs: dict[Axis, Impedance], axis: Axis) -> float | None:
    """The stiffness on ``axis`` (the others as designed) at which the sampled coupled loop
    first becomes unstable, from the design's: its largest |z| reaches 1 (None where the design
    is already unstable, or nothing is within 1.25^EDGE_STEPS of it). Upward for the
    torque-based loop (unstable above K_hi), downward for the position-based one (unstable
    below K_min)."""
    first = next(iter(loops.values()))
    control = first.controller
    period = control.sample_period
    if period is None:
        return None

    def radius(k: float) -> float:
        gains = {**designs, axis: replace(designs[axis], stiffness=k)}
        return coupled_radius(pose, loops, gains)[0]

    factor = 1.25 if control.torque_based else 0.8
    stable = float(designs[axis].stiffness or 0.0)
    if stable <= 0 or radius(stable) >= 1.0:
        return None
    unstable = stable
    for _ in range(EDGE_STEPS):
        unstable = stable * factor
        if radius(unstable) >= 1.0:
            break
        stable = unstable
    else:
        return None
    for _ in range(50):
        mid = 0.5 * (stable + unstable)
        stable, unstable = (stable, mid) if radius(mid) >= 1.0 else (mid, unstable)
    return unstable
