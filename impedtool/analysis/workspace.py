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
from impedtool.core.records import AXES, ArmDynamics, Axis, AxisTask, ContactLoop, Impedance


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
    problems: tuple[str, ...] = figure_data(())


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
        """Every pose passes on every axis and every coupled check is stable (an undecided
        coupled check does not pass)."""
        return all(p.passed for p in self.poses) and all(c.stable is True for c in self.coupled)

    json_properties: ClassVar[tuple[str, ...]] = ("passed",)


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
    passed = True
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
        passed &= m.passed
        problems += [f"{axis}: {p}" for p in m.problems]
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
    return PoseVerdict(
        task.index, pose.configuration, pose.position,
        {a: loop.arm.inertia for a, loop in task.loops.items()},
        {a: loop.arm.damping for a, loop in task.loops.items()},
        {a: loop.arm.stiffness for a, loop in task.loops.items()},
        pose.condition(axes), pose.singular_value(axes), capacity, needed, stable, margin,
        edge, delay, excess, searched, passed, tuple(problems))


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
    """For each axis: the pose of the smallest stiffness margin (an unstable pose counts as
    0), the smallest delay margin beyond the nominal delay, the smallest force capacity over
    need (or capacity where no need is known); and the pose of the largest condition."""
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


# The coupled loop.

def _coupled_matrices(pose: PoseDynamics, loops: dict[Axis, ContactLoop]
                      ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(A, B, C) of the torque-based coupled plant in joint space, linearised at the pose:
    X = [q, qdot], X' = A X + B u(t - T) with u the commanded wrench on the task's axes
    (tau = J^T u), and C X = [x, v] their positions and velocities. The environment acts
    through the Jacobian (its inertia as mass at the end-effector): every joint mode is kept,
    the null space of a redundant arm included."""
    axes = tuple(loops)
    rows = pose.jacobian[[AXES.index(a) for a in axes], :]
    joints = rows.shape[1]
    env = [loops[a].environment for a in axes]
    added = [loops[a].end_effector.added_inertia for a in axes]
    mass = pose.mass_matrix + rows.T @ np.diag([e.inertia + j for e, j in
                                                zip(env, added, strict=True)]) @ rows
    inverse = np.linalg.inv(mass)
    A = np.zeros((2 * joints, 2 * joints))
    A[:joints, joints:] = np.eye(joints)
    A[joints:, :joints] = -inverse @ rows.T @ np.diag([e.stiffness for e in env]) @ rows
    A[joints:, joints:] = -inverse @ (np.diag(pose.friction)
                                      + rows.T @ np.diag([e.damping for e in env]) @ rows)
    B = np.zeros((2 * joints, len(axes)))
    B[joints:, :] = inverse @ rows.T
    C = np.zeros((2 * len(axes), 2 * joints))
    C[:len(axes), :joints] = rows
    C[len(axes):, joints:] = rows
    return A, B, C


def _servo_matrices(pose: PoseDynamics, loops: dict[Axis, ContactLoop]
                    ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(A, B, C) of the position-based coupled plant in joint space: M q'' + (Kd + B_q) q' +
    Kp q = Kp q_cmd - J^T Ke x, the joints commanded q_cmd = Kp^-1 J^T (J Kp^-1 J^T)^-1 u
    for a commanded end-effector position u on the task's axes (the end-effector's compliance
    through the servos), C X = x the positions. Every joint mode is kept: J G_joint(s) J^-1
    as it is, not reduced to one inertia, damping and stiffness per axis."""
    assert pose.servo_stiffness is not None and pose.servo_damping is not None
    axes = tuple(loops)
    rows = pose.jacobian[[AXES.index(a) for a in axes], :]
    joints = rows.shape[1]
    kp = pose.servo_stiffness
    compliance = rows / kp[None, :]
    to_joints = compliance.T @ np.linalg.inv(compliance @ rows.T)
    env = np.diag([loops[a].environment.stiffness for a in axes])
    inverse = np.linalg.inv(pose.mass_matrix)
    A = np.zeros((2 * joints, 2 * joints))
    A[:joints, joints:] = np.eye(joints)
    A[joints:, :joints] = -inverse @ (np.diag(kp) + rows.T @ env @ rows)
    A[joints:, joints:] = -inverse @ np.diag(pose.servo_damping + pose.friction)
    B = np.zeros((2 * joints, len(axes)))
    B[joints:, :] = inverse @ np.diag(kp) @ to_joints
    C = np.zeros((len(axes), 2 * joints))
    C[:, :joints] = rows
    return A, B, C


def _held_input(A: FloatArray, B: FloatArray, period: float, delay: float
                ) -> tuple[int, FloatArray, FloatArray, FloatArray]:
    """(m, Phi, Gamma0, Gamma1) of x[k+1] = Phi x[k] + Gamma0 u[k-m] + Gamma1 u[k-m-1], the
    delay T = m h + tau (as :mod:`impedtool.analysis.stability.sampled` holds it)."""
    from impedtool.analysis.stability.sampled import hold_integrals, split_delay

    whole, frac = split_delay(delay, period)
    phi_a, gamma_a = hold_integrals(A, B, period - frac)
    if frac > 0:
        phi_b, gamma_b = hold_integrals(A, B, frac)
        return whole, phi_a @ phi_b, gamma_a, phi_a @ gamma_b
    return whole, phi_a, gamma_a, np.zeros_like(gamma_a)


def coupled_position_transition(pose: PoseDynamics, loops: dict[Axis, ContactLoop],
                                designs: dict[Axis, Impedance], period: float, delay: float,
                                filter_name: str) -> FloatArray:
    """The sampled position-based coupled loop's one-period transition: the sensed force
    F[k] = Ke x[k] through each axis's filter B delta(y) + K y = F (backward Euler, or Tustin
    with the last force as a state), the command u[k] = -y[k] held and delayed (the last m + 1
    commands as states), the joint servos' plant exact in the hold integrals."""
    axes = tuple(loops)
    n = len(axes)
    A, B, C = _servo_matrices(pose, loops)
    whole, phi, gamma0, gamma1 = _held_input(A, B, period, delay)
    b = np.array([float(designs[a].damping or 0.0) for a in axes])
    k = np.array([float(designs[a].stiffness or 0.0) for a in axes])
    sense = np.diag([loops[a].environment.stiffness for a in axes]) @ C  # F[k] = Ke x[k]
    tustin = filter_name == "tustin"
    s = A.shape[0]
    y_prev = slice(s, s + n)
    f_prev = slice(s + n, s + 2 * n) if tustin else None
    start = s + (2 * n if tustin else n)
    size = start + n * (whole + 1)

    def block(i: int) -> slice:
        """Buffer block i holds u[k-1-i], i = 0..whole."""
        return slice(start + n * i, start + n * (i + 1))

    # y[k] = Y_x x[k] + Y_y y[k-1] (+ Y_f F[k-1]) as rows over the state.
    y_rows = np.zeros((n, size))
    if tustin:
        scale = 1.0 / (2.0 * b / period + k)
        y_rows[:, :s] = scale[:, None] * sense
        y_rows[:, y_prev] = np.diag(scale * (2.0 * b / period - k))
        assert f_prev is not None
        y_rows[:, f_prev] = np.diag(scale)
    else:
        scale = 1.0 / (b + period * k)
        y_rows[:, :s] = (scale * period)[:, None] * sense
        y_rows[:, y_prev] = np.diag(scale * b)
    u_rows = -y_rows
    T = np.zeros((size, size))
    T[:s, :s] = phi
    if whole == 0:
        T[:s, :] += gamma0 @ u_rows
    else:
        T[:s, block(whole - 1)] += gamma0
    T[:s, block(whole)] += gamma1
    T[y_prev, :] = y_rows
    if tustin:
        assert f_prev is not None
        T[f_prev, :s] = sense
    T[block(0), :] = u_rows
    for i in range(1, whole + 1):
        T[block(i), block(i - 1)] = np.eye(n)
    return T


def _position_generator(pose: PoseDynamics, loops: dict[Axis, ContactLoop],
                        designs: dict[Axis, Impedance]) -> tuple[FloatArray, FloatArray]:
    """(A0, A1) of the continuous position-based coupled loop X' = A0 X + A1 X(t - T), X =
    [joint positions, joint velocities, filter outputs], B y' + K y = Ke x, the command -y
    delayed."""
    axes = tuple(loops)
    n = len(axes)
    A, B, C = _servo_matrices(pose, loops)
    s = A.shape[0]
    b = np.array([float(designs[a].damping or 0.0) for a in axes])
    k = np.array([float(designs[a].stiffness or 0.0) for a in axes])
    env = np.array([loops[a].environment.stiffness for a in axes])
    A0 = np.zeros((s + n, s + n))
    A0[:s, :s] = A
    A0[s:, :s] = np.diag(env / b) @ C
    A0[s:, s:] = -np.diag(k / b)
    A1 = np.zeros((s + n, s + n))
    A1[:s, s:] = -B
    return A0, A1


def _gain(loops: dict[Axis, ContactLoop], designs: dict[Axis, Impedance]) -> FloatArray:
    """G of the design's law u = -G x = -(K x + D v), diagonal along the task's axes."""
    axes = tuple(loops)
    return np.hstack([np.diag([float(designs[a].stiffness or 0.0) for a in axes]),
                      np.diag([float(designs[a].damping or 0.0) for a in axes])])


def coupled_transition(pose: PoseDynamics, loops: dict[Axis, ContactLoop],
                       designs: dict[Axis, Impedance], period: float, delay: float) -> FloatArray:
    """The sampled coupled loop's one-period transition matrix: the plant's joint-space
    state, then the last m + 1 commands (m whole samples of delay), the fraction exact in the
    hold integrals (as :mod:`impedtool.analysis.stability.sampled` builds the single-axis
    loop)."""
    n = len(loops)
    A, B, C = _coupled_matrices(pose, loops)
    gain = _gain(loops, designs) @ C  # u[k] = -(K x[k] + D v[k])
    whole, phi, gamma0, gamma1 = _held_input(A, B, period, delay)
    s = A.shape[0]
    size = s + n * (whole + 1)
    T = np.zeros((size, size))

    def block(i: int) -> slice:
        """Buffer block i holds u[k-1-i], i = 0..whole."""
        return slice(s + n * i, s + n * (i + 1))

    T[:s, :s] = phi
    if whole == 0:
        T[:s, :s] -= gamma0 @ gain
    else:
        T[:s, block(whole - 1)] += gamma0
    T[:s, block(whole)] += gamma1
    T[block(0), :s] = -gain
    for i in range(1, whole + 1):
        T[block(i), block(i - 1)] = np.eye(n)
    return T


NEUTRAL_TOLERANCE = 1e-6
"""How close to z = 1 (s = 0) a null-space mode's eigenvalue must be to be left out (a double
one, position and velocity without friction, splits by about the square root of rounding)."""


def _without_cyclic(values: np.ndarray, count: int, at: complex) -> np.ndarray:
    """``values`` less up to ``count`` eigenvalues of the null space's neutral modes: with the
    torque-based law on n task axes, a redundant arm's N - n null-space coordinates appear in
    no force, so their positions are neutral, exactly at z = 1 (s = 0), and without joint
    friction their velocities too: drift without a force, not an instability. Only eigenvalues
    within NEUTRAL_TOLERANCE of ``at`` are left out (with friction the velocities' decay, and
    stay)."""
    if count <= 0:
        return values
    order = np.argsort(np.abs(values - at))
    near = [i for i in order[:count] if abs(values[i] - at) < NEUTRAL_TOLERANCE]
    return np.delete(values, near)


def _cyclic(pose: PoseDynamics, loops: dict[Axis, ContactLoop]) -> int:
    """How many neutral null-space modes the torque-based coupled loop can have: 2 (N - rank
    J_A), positions and velocities (the velocities only without friction: left out only where
    they are at z = 1)."""
    rows = pose.jacobian[[AXES.index(a) for a in loops], :]
    return 2 * (int(rows.shape[1]) - int(np.linalg.matrix_rank(rows)))


def coupled_radius(pose: PoseDynamics, loops: dict[Axis, ContactLoop],
                   designs: dict[Axis, Impedance]) -> tuple[float, int]:
    """The sampled coupled loop's largest |z| (the null space's neutral modes left out) and
    its transition matrix's size."""
    first = next(iter(loops.values()))
    control = first.controller
    assert control.sample_period is not None
    if control.torque_based:
        T = coupled_transition(pose, loops, designs, control.sample_period, first.arm.delay)
        values = _without_cyclic(np.linalg.eigvals(T), _cyclic(pose, loops), 1.0)
    else:
        T = coupled_position_transition(pose, loops, designs, control.sample_period,
                                        first.arm.delay, control.filter)
        values = np.linalg.eigvals(T)
    return float(np.max(np.abs(values))), T.shape[0]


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
    cyclic = _cyclic(pose, loops)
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

    A, B, C = _coupled_matrices(pose, loops)
    delayed = -B @ _gain(loops, designs) @ C
    if delay == 0:
        values = _without_cyclic(np.linalg.eigvals(A + delayed), cyclic, 0.0)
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
        values = _without_cyclic(generator_eigenvalues(blocks, delay, nodes), cyclic, 0.0)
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
    A0, A1 = _position_generator(pose, loops, designs)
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
