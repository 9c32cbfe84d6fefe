"""The whole arm's loop at a pose, in joint space: every task axis's impedance (rotational
ones included) and every joint mode, linearised at the pose, for both architectures; its
one-period transition matrix (sampled: exact for the sampled-data loop, the delay's whole
samples as states, its fraction exact in the hold integrals), and its margins.

* **Stiffness margin**: the factor s on all of the design's stiffnesses at which the loop
  loses stability, above (s_hi) and below (s_lo); the margin is min(s_hi, 1 / s_lo), as the
  per-axis margin is min(K_hi / K, K / K_lo). Scanned in steps of EDGE_FACTOR (at most
  EDGE_STEPS upward, DOWN_STEPS and then s = 0 downward; the downward scan's matrices in one
  batch), then the edge by Brent's method on rho(s) - 1 to a relative EDGE_TOLERANCE.
* **Delay margin**: the smallest delay above the nominal at which the loop is unstable, on a
  scan at DELAY_FRACTIONS of how far the per-axis loops saw the delay beyond the nominal
  (their smallest margin, or their scan's end; up to twice it), then Brent's method; where
  no scanned delay is unstable, the margin is not found and the delay up to which the loop
  was seen stable is given.

Bounded by counts, the same on every machine. Nothing here prints.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from impedtool.analysis.robot import PoseDynamics
from impedtool.core.arrays import FloatArray
from impedtool.core.numbers import against
from impedtool.core.records import AXES, Axis, ContactLoop, Impedance


def coupled_matrices(pose: PoseDynamics, loops: dict[Axis, ContactLoop]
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


def servo_matrices(pose: PoseDynamics, loops: dict[Axis, ContactLoop]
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


def held_input(A: FloatArray, B: FloatArray, period: float, delay: float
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
                                filter_name: str,
                                held: tuple[int, FloatArray, FloatArray, FloatArray] | None = None,
                                plant: tuple[FloatArray, FloatArray, FloatArray] | None = None
                                ) -> FloatArray:
    """The sampled position-based coupled loop's one-period transition: the sensed force
    F[k] = Ke x[k] through each axis's filter B delta(y) + K y = F (backward Euler, or Tustin
    with the last force as a state), the command u[k] = -y[k] held and delayed (the last m + 1
    commands as states), the joint servos' plant exact in the hold integrals."""
    axes = tuple(loops)
    n = len(axes)
    A, B, C = plant if plant is not None else servo_matrices(pose, loops)
    whole, phi, gamma0, gamma1 = held if held is not None else held_input(A, B, period, delay)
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


def position_generator(pose: PoseDynamics, loops: dict[Axis, ContactLoop],
                        designs: dict[Axis, Impedance]) -> tuple[FloatArray, FloatArray]:
    """(A0, A1) of the continuous position-based coupled loop X' = A0 X + A1 X(t - T), X =
    [joint positions, joint velocities, filter outputs], B y' + K y = Ke x, the command -y
    delayed."""
    axes = tuple(loops)
    n = len(axes)
    A, B, C = servo_matrices(pose, loops)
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


def design_gain(loops: dict[Axis, ContactLoop], designs: dict[Axis, Impedance]) -> FloatArray:
    """G of the design's law u = -G x = -(K x + D v), diagonal along the task's axes."""
    axes = tuple(loops)
    return np.hstack([np.diag([float(designs[a].stiffness or 0.0) for a in axes]),
                      np.diag([float(designs[a].damping or 0.0) for a in axes])])


def coupled_transition(pose: PoseDynamics, loops: dict[Axis, ContactLoop],
                       designs: dict[Axis, Impedance], period: float, delay: float,
                       held: tuple[int, FloatArray, FloatArray, FloatArray] | None = None,
                       plant: tuple[FloatArray, FloatArray, FloatArray] | None = None
                       ) -> FloatArray:
    """The sampled coupled loop's one-period transition matrix: the plant's joint-space
    state, then the last m + 1 commands (m whole samples of delay), the fraction exact in the
    hold integrals (as :mod:`impedtool.analysis.stability.sampled` builds the single-axis
    loop). ``held``: :func:`held_input` of the plant at ``delay``, and ``plant``:
    :func:`coupled_matrices`, where already known."""
    n = len(loops)
    A, B, C = plant if plant is not None else coupled_matrices(pose, loops)
    gain = design_gain(loops, designs) @ C  # u[k] = -(K x[k] + D v[k])
    whole, phi, gamma0, gamma1 = held if held is not None else held_input(A, B, period, delay)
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


def without_cyclic(values: np.ndarray, count: int, at: complex) -> np.ndarray:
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


def neutral_modes(pose: PoseDynamics, loops: dict[Axis, ContactLoop]) -> int:
    """How many neutral null-space modes the torque-based coupled loop can have: 2 (N - rank
    J_A), positions and velocities (the velocities only without friction: left out only where
    they are at z = 1)."""
    rows = pose.jacobian[[AXES.index(a) for a in loops], :]
    return 2 * (int(rows.shape[1]) - int(np.linalg.matrix_rank(rows)))


def spectral_radii(stack: FloatArray, neutral: int) -> FloatArray:
    """The largest |z| of each of a stack of transition matrices, up to ``neutral`` of each
    one's eigenvalues within NEUTRAL_TOLERANCE of z = 1 left out (the null space's neutral
    modes, as :func:`without_cyclic` leaves them out), in one eigenvalue call."""
    values = np.linalg.eigvals(stack)
    size = np.abs(values)
    if neutral:
        near = np.abs(values - 1.0)
        order = np.argsort(near, axis=-1)[..., :neutral]
        left_out = np.take_along_axis(near, order, axis=-1) < NEUTRAL_TOLERANCE
        np.put_along_axis(size, order, np.where(left_out, 0.0,
                                                np.take_along_axis(size, order, axis=-1)),
                          axis=-1)
    largest: FloatArray = np.max(size, axis=-1)
    return largest


def coupled_radius(pose: PoseDynamics, loops: dict[Axis, ContactLoop],
                   designs: dict[Axis, Impedance]) -> tuple[float, int]:
    """The sampled coupled loop's largest |z| (the null space's neutral modes left out) and
    its transition matrix's size."""
    first = next(iter(loops.values()))
    control = first.controller
    assert control.sample_period is not None
    if control.torque_based:
        T = coupled_transition(pose, loops, designs, control.sample_period, first.arm.delay)
        neutral = neutral_modes(pose, loops)
    else:
        T = coupled_position_transition(pose, loops, designs, control.sample_period,
                                        first.arm.delay, control.filter)
        neutral = 0
    return float(spectral_radii(T[None], neutral)[0]), T.shape[0]



EDGE_FACTOR = 2.0
EDGE_STEPS = 20
"""Steps of the stiffness factor's scan each way (2^20 = 1.0e6)."""
EDGE_TOLERANCE = 1e-11
"""Brent's relative tolerance on an edge (of the factor, or of the delay)."""
DELAY_FRACTIONS = (0.25, 0.5, 0.75, 0.9, 0.97, 1.0, 1.03, 1.1, 1.25, 1.5, 2.0)
"""Where the delay margin is scanned: these fractions of the per-axis loops' smallest delay
margin beyond the nominal delay (the coupled loop's lies near it), two periods where the
per-axis loops found none; in one batch."""
DOWN_STEPS = 10
"""Steps of the factor's scan downward (2^-10), then s = 0."""


@dataclass(frozen=True)
class CoupledMargins:
    """The sampled coupled loop at one pose, at the design and at its edges (SI)."""

    stable: bool
    largest_root: float
    """The largest |z| at the design (the null space's neutral modes left out)."""
    stiffness_margin: float | None
    """min(s_hi, 1 / s_lo): None where the design is unstable."""
    stiffness_margin_above: float | None
    """s_hi, the factor on all stiffnesses where the loop turns unstable above (inf: none
    within EDGE_FACTOR^EDGE_STEPS)."""
    stiffness_margin_below: float | None
    """1 / s_lo (inf: stable down to s = 0 at every scanned factor)."""
    delay_margin: float
    """The smallest delay (s) above the nominal at which the loop is unstable (nan: none up to
    ``delay_searched_to``)."""
    delay_searched_to: float | None
    """Where no unstable delay was found: the delay up to which it was seen stable."""
    size: int
    """The transition matrix's states at the nominal delay."""
    nominal_delay: float

    @property
    def delay_margin_excess(self) -> float:
        """The delay beyond the nominal that the loop tolerates (s): to the margin, or at
        least to where the scan saw it stable."""
        if not math.isnan(self.delay_margin):
            return self.delay_margin - self.nominal_delay
        assert self.delay_searched_to is not None
        return self.delay_searched_to - self.nominal_delay


class _Loop:
    """The coupled loop of one pose: its radius at a stiffness factor and at a delay."""

    def __init__(self, pose: PoseDynamics, loops: dict[Axis, ContactLoop],
                 designs: dict[Axis, Impedance]) -> None:
        first = next(iter(loops.values()))
        control = first.controller
        assert control.sample_period is not None
        self.pose, self.loops, self.designs = pose, loops, designs
        self.period, self.delay = control.sample_period, first.arm.delay
        self.torque = control.torque_based
        self.filter = control.filter
        self.cyclic = neutral_modes(pose, loops) if self.torque else 0
        self.plant = (coupled_matrices if self.torque else servo_matrices)(pose, loops)
        self.held = held_input(*self.plant[:2], self.period, self.delay)
        if self.torque:
            # The law u = -(s K x + D v) enters the transition affinely: T(s) = T0 + s dT.
            self.t0 = self._transition(0.0, self.delay, self.held)
            self.dt = self._transition(1.0, self.delay, self.held) - self.t0

    def _scaled(self, factor: float) -> dict[Axis, Impedance]:
        return {a: replace(d, stiffness=float(d.stiffness or 0.0) * factor)
                for a, d in self.designs.items()}

    def _transition(self, factor: float, delay: float,
                    held: tuple[int, FloatArray, FloatArray, FloatArray]) -> FloatArray:
        designs = self._scaled(factor)
        if self.torque:
            return coupled_transition(self.pose, self.loops, designs, self.period, delay,
                                      held, self.plant)
        return coupled_position_transition(self.pose, self.loops, designs, self.period, delay,
                                           self.filter, held, self.plant)

    def radii(self, stack: FloatArray) -> FloatArray:
        return spectral_radii(stack, self.cyclic)

    def at_factors(self, factors: FloatArray) -> FloatArray:
        if self.torque:
            return self.radii(self.t0[None] + factors[:, None, None] * self.dt[None])
        return self.radii(np.stack([self._transition(float(f), self.delay, self.held)
                                    for f in factors]))

    def at_factor(self, factor: float) -> float:
        return float(self.at_factors(np.array([factor]))[0])

    def at_delays(self, delays: FloatArray) -> FloatArray:
        """The radius at each of ``delays``, the hold integrals and eigenvalues in batches of
        the same size (the same whole samples of delay)."""
        out = np.empty(delays.size)
        mats = [self._transition(1.0, float(d), held_input(*self.plant[:2], self.period, float(d)))
                for d in delays]
        for size in sorted({m.shape[0] for m in mats}):
            which = [i for i, m in enumerate(mats) if m.shape[0] == size]
            out[which] = self.radii(np.stack([mats[i] for i in which]))
        return out

    def at_delay(self, delay: float) -> float:
        return float(self.at_delays(np.array([delay]))[0])


def _edge(radius: Callable[[float], float], stable: float, unstable: float) -> float:
    """Where rho - 1 changes sign between ``stable`` and ``unstable`` (Brent's method)."""
    from scipy.optimize import brentq

    return float(brentq(lambda x: radius(x) - 1.0, stable, unstable,
                        xtol=EDGE_TOLERANCE * abs(unstable), rtol=4 * np.finfo(float).eps,
                        maxiter=200))


def coupled_margins(pose: PoseDynamics, loops: dict[Axis, ContactLoop],
                    designs: dict[Axis, Impedance], per_axis_delay_margin: float | None
                    ) -> CoupledMargins:
    """The sampled coupled loop's stability, stiffness margin and delay margin at ``pose``
    (see the module's note). ``per_axis_delay_margin``: how far the per-axis loops saw the
    delay there (s): their smallest delay margin, or where their scan stopped having found
    none (None: unknown; the scan then reaches one period), which sets how far this scan
    reaches."""
    loop = _Loop(pose, loops, designs)
    rho = loop.at_factor(1.0)
    size = (loop.t0 if loop.torque else loop._transition(1.0, loop.delay, loop.held)).shape[0]
    if rho >= 1.0:
        return CoupledMargins(False, rho, None, None, None, loop.delay, None, size,
                              loop.delay)
    above = math.inf
    low = 1.0
    for _ in range(EDGE_STEPS):
        high = low * EDGE_FACTOR
        if loop.at_factor(high) >= 1.0:
            above = _edge(loop.at_factor, low, high)
            break
        low = high
    below = math.inf
    factors = np.append(EDGE_FACTOR ** -np.arange(1.0, DOWN_STEPS + 1), 0.0)
    unstable = np.nonzero(loop.at_factors(factors) >= 1.0)[0]
    if unstable.size:
        first = int(unstable[0])
        below = 1.0 / _edge(loop.at_factor, 1.0 if first == 0 else float(factors[first - 1]),
                            float(factors[first]))
    guide = per_axis_delay_margin
    reach = guide - loop.delay if guide is not None and math.isfinite(guide) else 0.0
    reach = max(reach, loop.period)
    delays = loop.delay + reach * np.array(DELAY_FRACTIONS)
    margin, searched = math.nan, float(delays[-1])
    hit = np.nonzero(loop.at_delays(delays) >= 1.0)[0]
    if hit.size:
        first = int(hit[0])
        margin = _edge(loop.at_delay, loop.delay if first == 0 else float(delays[first - 1]),
                       float(delays[first]))
    return CoupledMargins(True, rho, min(above, below), above, below, margin,
                          searched if math.isnan(margin) else None, size, loop.delay)


def coupled_applies(loops: dict[Axis, ContactLoop]) -> str | None:
    """Why the sampled coupled loop's margins cannot be computed for ``loops`` (None: they
    can): a continuous controller, a series compliance, or a position-based loop against more
    than a spring."""
    first = next(iter(loops.values()))
    if first.controller.sample_period is None:
        return "the controller is continuous (the coupled margins are the sampled loop's)"
    if any(loop.end_effector.series_stiffness is not None for loop in loops.values()):
        return "a series compliance is not modelled in the coupled loop"
    if not first.controller.torque_based and any(
            loop.environment.inertia or loop.environment.damping
            or loop.end_effector.added_inertia for loop in loops.values()):
        return ("the position-based coupled loop is built for a spring environment (no "
                "environment inertia, damping or added inertia)")
    return None


def coupled_problems(m: CoupledMargins, required_stiffness: float | None,
                     required_delay: float | None) -> list[str]:
    """What fails of the whole arm's loop against the required margins."""
    if not m.stable:
        return [f"the whole arm's loop is unstable at the design (largest root "
                f"{against(m.largest_root, 1.0)} >= 1)"]
    out = []
    if required_stiffness is not None and (m.stiffness_margin is None
                                           or m.stiffness_margin < required_stiffness):
        out.append(f"the whole arm's stiffness margin {m.stiffness_margin:.4g} (the factor on "
                   f"every stiffness at its edge) is below the required {required_stiffness:g}")
    if required_delay is not None and m.delay_margin_excess < required_delay:
        if math.isnan(m.delay_margin):
            out.append(f"the whole arm's delay margin is not determined beyond "
                       f"{m.delay_searched_to:.4g} s ({m.delay_margin_excess:.4g} s beyond the "
                       f"nominal); required {required_delay:g} s: not judged as met")
        else:
            out.append(f"the whole arm's delay margin {m.delay_margin:.6g} s leaves "
                       f"{m.delay_margin_excess:.4g} s beyond the {m.nominal_delay:g} s "
                       f"delay; required {required_delay:g} s")
    return out
