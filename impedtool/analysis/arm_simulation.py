"""The verdict checked on the whole arm: the multi-body model pressing on its environment in
MuJoCo, with the torque-based Cartesian impedance law as the controller runs it.

Every control period h the controller reads the joints, computes the end-effector's position
x and velocity v = J qdot in the task frame, and commands

    tau = J_A^T (K (x_ref - x) - D v) + c(q, qdot)

(J_A the task axes' rows, K and D the design's diagonal gains, c MuJoCo's gravity and Coriolis
torques at that instant); the command reaches the joints ``delay`` later, held until the next
one, each joint's torque saturated at its limit. The environment acts on the end-effector as
the spec's springs and dampers anchored where the run starts, along every task axis; along the
press axis it is a plane (it pushes, never pulls). The reference starts ``depth`` into the
plane. The joints' viscous friction is MuJoCo's joint damping. The physics steps SUBSTEPS
times per control period (semi-implicit Euler).

The run is stable when the contact force's oscillation about its mean decays (the envelope in
the last quarter below ENVELOPE_DECAY of the one after the transient, or below FORCE_FLOOR of
the force itself), unstable when it grows by ENVELOPE_GROWTH, still saturates a joint in the
second half of the run or lifts off the plane after its first quarter, and undecided in
between. With the position-based architecture the joints' own servos run at every physics
step (see :class:`PressSetup`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from impedtool.analysis.robot import Arm
from impedtool.core.arrays import FloatArray
from impedtool.core.jsonfields import figure_data
from impedtool.core.records import AXES, Axis, Environment

SUBSTEPS = 10
"""Physics steps per control period."""
MAX_STEPS = 400_000
"""The most physics steps of one run (a bound by count: the same on every machine)."""
ENVELOPE_DECAY = 0.7
ENVELOPE_GROWTH = 1.4
FORCE_FLOOR = 1e-6
"""An oscillation below this fraction of the mean contact force is at rest."""


@dataclass(frozen=True)
class PressSetup:
    """One run's inputs (SI, the task frame)."""

    configuration: tuple[float, ...]
    stiffness: dict[Axis, float]
    damping: dict[Axis, float]
    environment: dict[Axis, Environment]
    press_axis: Axis
    press_sign: float
    """+1: the plane's inside is along +press_axis; -1: along -press_axis (pressing down)."""
    depth: float
    period: float
    delay: float
    duration: float
    position_based: bool = False
    """The position-based law instead: the sensed force through each axis's filter
    B y' + K y = F (``filter``: backward-euler or tustin, every period), the commanded position
    x_ref - y mapped to the joints' commands (q0 + Kp^-1 J^T (J Kp^-1 J^T)^-1 dx, the
    end-effector's compliance through the joint servos) and each joint's servo
    tau = Kp (q_cmd - q) - Kd qdot + c(q, qdot) at every physics step, the command delayed."""
    filter: str = "backward-euler"


@dataclass(frozen=True)
class PressOutcome:
    """What one run shows: the verdict from the contact force's envelope, and its peaks."""

    stable: bool | None
    growth: float
    """The envelope of the press force's oscillation, late over early."""
    peak_force: dict[Axis, float]
    """The largest |contact force| along each axis (N, or N*m)."""
    mean_force: float
    """The press force's mean over the last quarter (N)."""
    saturated: bool
    lifted_off: bool
    steps: int
    delay_steps: int
    step: float = 0.0
    """The physics step (s): the histories' spacing."""
    press_force: FloatArray | None = figure_data(None)
    """The contact force along the press axis at every physics step (N, or N*m)."""
    deviation: FloatArray | None = figure_data(None)
    """The end-effector's displacement along the press axis from where the run started, at
    every physics step (m, or rad)."""


def press(arm: Arm, setup: PressSetup) -> PressOutcome:
    """Simulate one run (see the module's note)."""
    import mujoco

    # The arm's own data: its Jacobian and end-effector pose read it.
    model, data = arm.model, arm.data
    mujoco.mj_resetData(model, data)
    saved = (model.opt.timestep, model.opt.integrator, np.array(model.dof_damping))
    substeps = physics_substeps(arm, setup)
    dt = setup.period / substeps
    steps = min(math.ceil(setup.duration / dt), MAX_STEPS)
    delay_steps = round(setup.delay / dt)
    try:
        model.opt.timestep = dt
        model.opt.integrator = int(mujoco.mjtIntegrator.mjINT_EULER)
        # Joint damping, which MuJoCo's Euler step integrates implicitly: the friction, and the
        # position servo's Kd (a distal joint's Kd over its inertia is far beyond what an
        # explicit step at any affordable rate holds).
        model.dof_damping[:] = arm.friction + (
            arm.servo_damping if setup.position_based and arm.servo_damping is not None else 0.0)
        data.qpos[:] = setup.configuration
        mujoco.mj_forward(model, data)
        rows = [AXES.index(a) for a in setup.stiffness]
        axes = tuple(setup.stiffness)
        k = np.array([setup.stiffness[a] for a in axes])
        d = np.array([setup.damping[a] for a in axes])
        start = arm.end_rotation()
        turns = any(a.rotational for a in (*setup.stiffness, *setup.environment))
        origin = _task_pose(arm, start, turns)
        reference = origin.copy()
        p = AXES.index(setup.press_axis)
        reference[p] += setup.press_sign * setup.depth
        env_axes = tuple(setup.environment)
        env_rows = [AXES.index(a) for a in env_axes]
        ke = np.array([setup.environment[a].stiffness for a in env_axes])
        be = np.array([setup.environment[a].damping for a in env_axes])
        press_index = env_axes.index(setup.press_axis) if setup.press_axis in env_axes else None
        limits = arm.torque_limits
        pending: list[tuple[int, np.ndarray]] = []
        q0 = np.array(setup.configuration, dtype=float)
        if setup.position_based:
            assert arm.servo_stiffness is not None and arm.servo_damping is not None
            kp = arm.servo_stiffness
            rows0 = arm.jacobian()[rows]
            compliance = rows0 / kp[None, :]
            to_joints = compliance.T @ np.linalg.inv(compliance @ rows0.T)
            filtered = np.zeros(len(axes))
            sensed_before = np.zeros(len(axes))
            held = q0.copy()  # the joints hold the start until the first command arrives
        else:
            held = np.array(data.qfrc_bias)  # gravity held until the first command arrives
        sensed_of = [env_axes.index(a) if a in env_axes else None for a in axes]
        forces = np.zeros((steps, len(env_axes)))
        moved = np.zeros(steps)
        saturated = lifted = False
        for step in range(steps):
            mujoco.mj_step1(model, data)
            jac = arm.jacobian()
            x = _task_pose(arm, start, turns)
            v = jac @ data.qvel
            penetration = x[env_rows] - origin[env_rows]
            contact = -ke * penetration - be * v[env_rows]
            if press_index is not None:
                inside = setup.press_sign * penetration[press_index] > 0
                if not inside:
                    contact[press_index] = 0.0
                    if step * dt > 0.25 * setup.duration:
                        lifted = True
            if step % substeps == 0:
                if setup.position_based:
                    # The sensor reads the environment's push on the tool (+ into it).
                    sensed = np.array([-contact[i] if i is not None else 0.0
                                       for i in sensed_of])
                    h = setup.period
                    if setup.filter == "tustin":
                        filtered = ((2 * d / h - k) * filtered + sensed + sensed_before) / (
                            2 * d / h + k)
                    else:
                        filtered = (d * filtered + h * sensed) / (d + h * k)
                    sensed_before = sensed
                    target = reference[rows] - filtered - origin[rows]
                    pending.append((step + delay_steps, q0 + to_joints @ target))
                else:
                    force = k * (reference[rows] - x[rows]) - d * v[rows]
                    command = jac[rows].T @ force + data.qfrc_bias
                    if np.any(np.abs(command) > limits) and step * dt > 0.5 * setup.duration:
                        saturated = True  # still saturating in the second half
                    pending.append((step + delay_steps, np.clip(command, -limits, limits)))
            while pending and pending[0][0] <= step:
                held = pending.pop(0)[1]
            if setup.position_based:
                servo = kp * (held - data.qpos) + data.qfrc_bias  # Kd qdot: joint damping
                if np.any(np.abs(servo) > limits) and step * dt > 0.5 * setup.duration:
                    saturated = True  # still saturating in the second half: not a transient
                torque = np.clip(servo, -limits, limits)
            else:
                torque = held
            forces[step] = contact
            moved[step] = x[p] - origin[p]
            wrench = np.zeros(6)
            wrench[env_rows] = contact
            data.qfrc_applied[:] = torque + jac.T @ wrench
            mujoco.mj_step2(model, data)
            if not np.all(np.isfinite(data.qpos)):
                forces, moved = forces[:step + 1], moved[:step + 1]
                break
    finally:
        model.opt.timestep, model.opt.integrator = saved[0], saved[1]
        model.dof_damping[:] = saved[2]
    outcome = _judge(forces, press_index, env_axes, saturated, lifted, len(forces),
                     delay_steps)
    column = forces[:, press_index] if press_index is not None else np.zeros(len(forces))
    return replace(outcome, step=dt, press_force=column, deviation=moved)


def physics_substeps(arm: Arm, setup: PressSetup) -> int:
    """Physics steps per control period: SUBSTEPS, or more where the joint servos are stiff:
    the step at most 0.2 / w of their fastest mode w (the square root of the largest
    eigenvalue of M^-1 Kp at the start), well inside semi-implicit Euler's limit 2 / w (their
    damping is integrated implicitly, as joint damping)."""
    if not setup.position_based or arm.servo_stiffness is None:
        return SUBSTEPS
    from impedtool.analysis.robot import full_inertia

    arm.forward(setup.configuration)
    mass = full_inertia(arm.model, arm.data)
    fastest = math.sqrt(float(np.max(np.linalg.eigvals(
        np.linalg.solve(mass, np.diag(arm.servo_stiffness))).real)))
    return max(SUBSTEPS, math.ceil(setup.period * fastest / 0.2))


def _task_pose(arm: Arm, origin_rotation: np.ndarray, turns: bool = True) -> np.ndarray:
    """The end-effector's pose in the task frame: its position, and (``turns``: a rotational
    axis is among the task's) its rotation from where the run started as a rotation vector
    (rad), both on the task's axes."""
    out = np.zeros(6)
    out[:3] = arm.rotation.T @ arm.end_position()
    if turns:
        from scipy.spatial.transform import Rotation

        turned = Rotation.from_matrix(arm.end_rotation() @ origin_rotation.T).as_rotvec()
        out[3:] = arm.rotation.T @ turned
    return out


def _judge(forces: np.ndarray, press_index: int | None, axes: tuple[Axis, ...],
           saturated: bool, lifted: bool, steps: int, delay_steps: int) -> PressOutcome:
    peak = {a: float(np.max(np.abs(forces[:, i]))) if forces.size else math.nan
            for i, a in enumerate(axes)}
    column = forces[:, press_index if press_index is not None else 0]
    n = column.size
    early = column[n // 4: n // 2]
    late = column[3 * n // 4:]
    mean = float(np.mean(late)) if late.size else math.nan
    if not np.all(np.isfinite(column)) or late.size == 0 or early.size == 0:
        return PressOutcome(False, math.inf, peak, mean, saturated, lifted, steps, delay_steps)
    a_early = float(np.max(np.abs(early - np.mean(early))))
    a_late = float(np.max(np.abs(late - np.mean(late))))
    growth = a_late / a_early if a_early > 0 else (0.0 if a_late == 0 else math.inf)
    if saturated or lifted or growth > ENVELOPE_GROWTH:
        stable: bool | None = False
    elif growth < ENVELOPE_DECAY or a_late <= FORCE_FLOOR * max(abs(mean), 1e-12):
        stable = True
    else:
        stable = None
    return PressOutcome(stable, growth, peak, mean, saturated, lifted, steps, delay_steps)


def run_duration(largest_root: float, period: float, low: float = 0.5, high: float = 8.0
                 ) -> float:
    """How long a run must last for the envelope to change by e^3 either way, from the
    analysis's largest root |z| of the loop at that design: 3 / |ln|z|| periods, within
    [low, high] s."""
    rate = abs(math.log(largest_root)) / period if largest_root > 0 else math.inf
    return min(max(3.0 / rate if rate > 0 else high, low), high)
