"""Step responses of one axis's loop as it runs, and the transient bounds judged on them.

The report's design flow starts from static *and dynamic* requirements (section 2.2.1): how
long the end-effector takes to reach a new position, how far it overshoots, how many times it
oscillates, and how it answers a force disturbance. Three step responses carry them
(:data:`impedtool.core.records.RESPONSE_CASES`):

- ``motion``: the end-effector position after a step of the commanded position, free space;
- ``disturbance``: the position after a step of external force on the end-effector, free space;
- ``contact``: the contact force after a step of the commanded position into the environment.

The loop is the one the stability analysis judges (:mod:`impedtool.analysis.stability`), with
the same plant (:func:`impedtool.analysis.stability.sampled.plant_outputs`): arm, added
inertia, series compliance and environment driven by one input w, the servo's force
Km x_cmd (position-based) or the commanded wrench (torque-based), to which an external force
adds. Its closed loop is written as a discrete-time linear system

    Z[k+1] = M Z[k] + N (r, f),   y(k h + s_j) = E_j Z[k] + D_j (r, f),

with r the commanded position and f the external force (steps), Z the plant's state, the
commands still in the delay line, and the filter's state, and j = 0 .. S-1 the output points
within a period (the plant's state between samples is exact: the held input is constant on
each part of the period). Built:

- sampled (a ``controller.sample_period``): the controller's update as
  :mod:`~impedtool.analysis.stability.sampled` writes it, the delay T = m h + tau exact (the
  held input switches at k h + tau), the sensed force read just before the switch;
- continuous with no delay: the continuous closed loop, discretised exactly (the inputs are
  steps, constant after t = 0) at a step chosen from its eigenvalues;
- continuous with a delay T: a digital loop of period h = T / 64 (Tustin filter), whose delay
  is T - h/2, the hold's mean lag h/2 restoring T: it converges to the continuous loop at
  second order in h (tested); the continuous delay's step response has no finite state;
- no manipulator model on the axis: the ideal impedance J x'' + B x' + K (x - r) = f, and
  (J s^2 + B s + K + Z_e) x = K r + f against the environment Z_e, continuous.

The samples are the discrete system's, taken in blocks of powers of its transition matrix
(:func:`step_response`; python-control's :func:`control.step_response` of the same system is
the reference method, ``method="python-control"``, and the tests hold one to the other), the
final value its DC gain (exact), the horizon the samples in which the slowest mode decays by
:data:`DECAY`, bounded by :data:`MAX_SAMPLES` and :data:`MAX_WORK`.

Definitions (as :func:`control.step_info`, with the settling band the requirement's):
rise time from 10 % to 90 % of the final value (first crossings, interpolated); peak the
largest |y| and its time; overshoot (y_extreme - y_final) / |y_final| in percent, the extreme
in the final value's direction (0 if below it); settling time the first time after which
|y - y_final| <= band |y_final| for good (interpolated); oscillations the crossings of the
final value from outside the band on one side to outside it on the other, after the peak.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from impedtool.core.arrays import FloatArray
from impedtool.core.jsonfields import figure_data, renamed
from impedtool.core.records import (
    ContactLoop,
    Controller,
    Environment,
    Impedance,
    ResponseRequirement,
)

DECAY = 1e-6
"""The horizon: the samples in which the slowest mode of the loop decays by this factor."""
MAX_SAMPLES = 200_000
"""The most controller samples simulated per response."""
MAX_WORK = 4e9
"""The most multiply-adds per response (samples times the state's size squared): a delay of
hundreds of samples shortens the horizon rather than run for minutes."""
POINTS = 4000
"""The output points aimed for over the horizon (a period is split to reach them)."""
MAX_SUBSTEPS = 64
CONTINUOUS_DELAY_STEPS = 64
"""Periods per delay of the digital loop that stands for a continuous loop with a delay."""

OUTPUTS = {"motion": ("position", 0), "disturbance": ("position", 1), "contact": ("force", 0)}
"""Per case: the output and the input (0 the commanded position, 1 the external force)."""


@dataclass(frozen=True)
class ClosedLoop:
    """One axis's closed loop as a discrete-time system (see the module's note)."""

    transition: FloatArray
    inputs: FloatArray
    """(states, 2): the commanded position r and the external force f."""
    outputs: dict[str, tuple[FloatArray, FloatArray]]
    """Per output ('position', 'force'): (E, D), one row per point within a period."""
    period: float
    description: str

    @property
    def substeps(self) -> int:
        return int(next(iter(self.outputs.values()))[0].shape[0])

    @property
    def spectral_radius(self) -> float:
        if self.transition.size == 0:
            return 0.0
        return float(np.max(np.abs(np.linalg.eigvals(self.transition))))


@dataclass(frozen=True)
class StepResponse:
    """One response on its time grid (s), the exact final value, and whether the horizon was
    cut short by :data:`MAX_SAMPLES` or :data:`MAX_WORK` before the slowest mode decayed."""

    time: FloatArray
    value: FloatArray
    final_value: float | None
    """None: the loop is unstable (no final value)."""
    truncated: bool
    spectral_radius: float


@dataclass(frozen=True)
class ResponseMetrics:
    """The measures of one step response (s, percent, the case's own unit)."""

    rise_time: float | None
    settling_time: float | None
    overshoot: float | None
    peak: float
    peak_time: float
    final_value: float | None
    oscillations: int | None


@dataclass(frozen=True)
class CaseResponse:
    """One case's response on the spec's design and its verdict."""

    case: str
    output: str
    """'position' or 'force'."""
    step: float
    step_source: str
    model: str
    rise_time: float | None
    settling_time: float | None
    overshoot: float | None
    peak: float | None
    peak_time: float | None
    final_value: float | None
    oscillations: int | None
    requirement: ResponseRequirement
    force_limit: float | None
    """The axis's force limit the contact case's peak is judged against."""
    passed: bool | None = renamed("pass")
    """None: the evidence cannot decide (a horizon cut short)."""
    problems: tuple[str, ...] = ()
    environment: dict[str, str] | None = None
    """Which end of each environment range the reported (worst) response takes."""
    time: FloatArray | None = figure_data()
    value: FloatArray | None = figure_data()
    margins: dict[str, float] = figure_data(default=None)


# ----------------------------------------------------------------------------------------
# The closed loops


def _hold(A: FloatArray, B: FloatArray, t: float) -> tuple[FloatArray, FloatArray]:
    """e^{A t} and int_0^t e^{A s} ds B for a matrix B (:func:`sampled.hold_integrals`)."""
    from impedtool.analysis.stability.sampled import hold_integrals

    return hold_integrals(A, B, t)


def _free_space(loop: ContactLoop) -> ContactLoop:
    return replace(loop, environment=Environment())


def _continuous_step(A: FloatArray, samples: int = POINTS) -> float:
    """An output step for a continuous loop: the horizon (slowest mode decays by DECAY) in
    ``samples`` points, fine enough for its fastest oscillation."""
    eig = np.linalg.eigvals(A) if A.size else np.array([-1.0])
    slow = float(np.min(-eig.real))
    if not slow > 0:
        slow = float(np.max(np.abs(eig))) or 1.0  # unstable or marginal: any scale
    horizon = math.log(1.0 / DECAY) / slow
    dt = horizon / samples
    fast = float(np.max(np.abs(eig)))
    if fast > 0:
        dt = min(dt, 0.05 * 2 * math.pi / fast)
    return max(dt, horizon / MAX_SAMPLES)


def _continuous_system(A: FloatArray, Bin: FloatArray,
                       outputs: dict[str, tuple[FloatArray, FloatArray]], description: str
                       ) -> ClosedLoop:
    """A continuous closed loop x' = A x + Bin (r, f), y = C x + D (r, f), exact at its grid."""
    if A.size == 0:
        return ClosedLoop(np.zeros((0, 0)), np.zeros((0, 2)),
                          {k: (c.reshape(1, -1), d.reshape(1, -1)) for k, (c, d) in
                           outputs.items()}, 1e-3, description)
    dt = _continuous_step(A)
    phi, gamma = _hold(A, Bin, dt)
    return ClosedLoop(phi, gamma, {k: (c.reshape(1, -1), d.reshape(1, -1))
                                   for k, (c, d) in outputs.items()}, dt, description)


def _ideal(impedance: Impedance, environment: Environment) -> ClosedLoop:
    """(J s^2 + B s + K + Z_e) x = K r + f; the contact force Z_e x."""
    from impedtool.analysis.stability.sampled import _ascending, _state_space

    k, b, j = impedance.k, impedance.b, impedance.j
    env = environment
    den = _ascending([k + env.stiffness, b + env.damping, j + env.inertia])
    ze = _ascending([env.stiffness, env.damping, env.inertia])
    description = ("the ideal impedance J s^2 + B s + K (no manipulator model on this axis), "
                   "continuous")
    if den.size <= 1:
        raise ValueError("the impedance has no dynamics (K, B and J all zero)")
    A, bvec, outs = _state_space(den, [np.array([1.0]), ze])
    (cx, dx), (cf, df) = outs
    w = np.array([k, 1.0])  # w = K r + f
    return _continuous_system(A, np.outer(bvec, w),
                              {"position": (cx, dx * w), "force": (cf, df * w)}, description)


def _continuous_loop(loop: ContactLoop, impedance: Impedance) -> ClosedLoop:
    """The continuous closed loop with no delay, exact."""
    from impedtool.analysis.stability.sampled import plant_outputs

    A, bvec, outs = plant_outputs(loop)
    k, b = impedance.k, impedance.b
    n = A.shape[0]
    cx, _ = outs["position"]
    cc, dc = outs["force"]
    if loop.controller.torque_based:
        cv, _ = outs["velocity"]
        # w = K (r - x) - D v + f
        Acl = A + np.outer(bvec, -k * cx - b * cv)
        win = np.array([k, 1.0])
        return _continuous_system(
            Acl, np.outer(bvec, win),
            {"position": (cx, np.zeros(2)),
             "force": (cc + dc * (-k * cx - b * cv), dc * win)},
            "torque-based, continuous, no delay")
    km = loop.arm.stiffness
    cs, ds = outs["sensed"]
    # States (x_p, y): w = Km (r - y) + f; B y' = F_s - K y, F_s = cs x_p + ds w - f.
    Acl = np.zeros((n + 1, n + 1))
    Acl[:n, :n] = A
    Acl[:n, n] = -km * bvec
    Acl[n, :n] = cs / b
    Acl[n, n] = (-ds * km - k) / b
    Bin = np.zeros((n + 1, 2))
    Bin[:n, 0] = km * bvec
    Bin[:n, 1] = bvec
    Bin[n, 0] = ds * km / b
    Bin[n, 1] = (ds - 1.0) / b
    pad = np.zeros(1)
    force_c = np.concatenate([cc, [-dc * km]])
    return _continuous_system(
        Acl, Bin, {"position": (np.concatenate([cx, pad]), np.zeros(2)),
                   "force": (force_c, dc * np.array([km, 1.0]))},
        "position-based, continuous, no delay")


@dataclass(frozen=True)
class _PlantHold:
    """The plant over one period under the held input (switching at tau), and at each output
    point within it: x(kh + s_j) = P_j x[k] + q_old_j w_old + q_new_j w_new."""

    phi: FloatArray
    g_new: FloatArray
    g_old: FloatArray
    points: tuple[tuple[FloatArray, FloatArray, FloatArray, bool], ...]
    """Per point: (P_j, q_old_j, q_new_j, whether the new input is already held there)."""


@functools.lru_cache(maxsize=256)
def _plant_hold(loop: ContactLoop, h: float, frac: float, substeps: int) -> _PlantHold:
    """:class:`_PlantHold` of ``loop``'s plant (which no impedance changes: cached, for the
    many impedances `design` judges on one loop)."""
    from impedtool.analysis.stability.sampled import plant_outputs

    A, bvec, _ = plant_outputs(loop)
    b = bvec.reshape(-1, 1)
    n = A.shape[0]
    if frac > 0:
        phi_a, gamma_a = _hold(A, b, h - frac)
        phi_b, gamma_b = _hold(A, b, frac)
        phi, g_new, g_old = phi_a @ phi_b, gamma_a[:, 0], (phi_a @ gamma_b)[:, 0]
    else:
        phi, gamma = _hold(A, b, h)
        phi_b, gamma_b = np.eye(n), np.zeros((n, 1))
        g_new, g_old = gamma[:, 0], np.zeros(n)
    points = []
    for j in range(substeps):
        s = j * h / substeps
        if s < frac or (frac > 0 and s == 0.0):
            ph, gm = _hold(A, b, s)
            points.append((ph, gm[:, 0], np.zeros(n), False))
        else:
            ph2, gm2 = _hold(A, b, s - frac)
            points.append((ph2 @ phi_b, (ph2 @ gamma_b)[:, 0], gm2[:, 0], True))
    return _PlantHold(phi, g_new, g_old, tuple(points))


@dataclass(frozen=True)
class _Rows:
    """Row vectors over a digital loop's full vector (its ``size`` states, then the inputs r
    and f), the plant's ``n`` states first."""

    size: int
    n: int

    @property
    def width(self) -> int:
        return self.size + 2

    def unit(self, i: int) -> FloatArray:
        e = np.zeros(self.width)
        e[i] = 1.0
        return e

    def plant(self, c: FloatArray) -> FloatArray:
        e = np.zeros(self.width)
        e[:self.n] = c
        return e


def _held_loop(plant: _PlantHold, outs: dict[str, tuple[FloatArray, float]], rows: _Rows,
               w_old: FloatArray, w_new: FloatArray, updated: dict[int, FloatArray],
               period: float, description: str) -> ClosedLoop:
    """A digital loop from one update's rows: the plant under the held input (``w_old`` before
    the switch, ``w_new`` after), every other state as ``updated`` gives it, and the position
    and contact force at each point of the period."""
    n, size = rows.n, rows.size
    full = np.zeros((size, rows.width))
    full[:n, :n] = plant.phi
    full[:n] += np.outer(plant.g_new, w_new) + np.outer(plant.g_old, w_old)
    for i, row in updated.items():
        full[i] = row
    found: dict[str, tuple[list[FloatArray], list[FloatArray]]] = {"position": ([], []),
                                                                     "force": ([], [])}
    for ph, q_old, q_new, switched in plant.points:
        state = np.zeros((n, rows.width))
        state[:, :n] = ph
        state += np.outer(q_old, w_old) + np.outer(q_new, w_new)
        w_now = w_new if switched else w_old
        for name in found:
            c, d = outs[name]
            row = c @ state + d * w_now
            found[name][0].append(row[:size])
            found[name][1].append(row[size:])
    outputs = {name: (np.array(e), np.array(dd)) for name, (e, dd) in found.items()}
    return ClosedLoop(full[:, :size], full[:, size:], outputs, period, description)


def _sampled_loop(loop: ContactLoop, impedance: Impedance, period: float, delay: float,
                  filter_name: str, substeps: int, description: str) -> ClosedLoop:
    """The digital loop at ``period`` with ``delay``: the update of
    :mod:`impedtool.analysis.stability.sampled`, with the plant between samples exact."""
    from impedtool.analysis.stability.sampled import plant_outputs, split_delay

    A, _, outs = plant_outputs(loop)
    h = period
    whole, frac = split_delay(delay, h)
    plant = _plant_hold(loop, h, frac, substeps)
    k, b = impedance.k, impedance.b
    torque = loop.controller.torque_based
    gain = 1.0 if torque else loop.arm.stiffness
    n = A.shape[0]
    hist = whole + 1  # u[k-1] .. u[k-m-1]
    tustin = not torque and filter_name == "tustin"
    extra = 0 if torque else (2 if tustin else 1)
    size = n + hist + extra
    # Columns of the full vector (Z, r, f).
    rows = _Rows(size, n)
    unit, plant_row = rows.unit, rows.plant
    R, F = size, size + 1
    H0 = n
    Y = n + hist
    FP = n + hist + 1

    oldest = unit(H0 + whole)  # u[k-m-1]
    w_old = gain * oldest + unit(F)  # the input held before the switch
    if torque:
        cx, _ = outs["position"]
        cv, _ = outs["velocity"]
        u_now = k * (unit(R) - plant_row(cx)) - b * plant_row(cv)
    else:
        cs, ds = outs["sensed"]
        sensed = plant_row(cs) + ds * w_old - unit(F)
        if tustin:
            lead = 2.0 * b / h + k
            y_now = ((2.0 * b / h - k) * unit(Y) + sensed + unit(FP)) / lead
        else:
            y_now = (b * unit(Y) + h * sensed) / (b + h * k)
        u_now = unit(R) - y_now
    newest = u_now if whole == 0 else unit(H0 + whole - 1)  # u[k-m]
    w_new = gain * newest + unit(F)
    updated = {H0: u_now, **{H0 + i: unit(H0 + i - 1) for i in range(1, hist)}}
    if not torque:
        updated[Y] = y_now
        if tustin:
            updated[FP] = sensed
    return _held_loop(plant, outs, rows, w_old, w_new, updated, h, description)


def _substeps(period: float, horizon: float | None) -> int:
    """Output points per period: enough for POINTS over the horizon (one when unknown)."""
    if horizon is None:
        return 1
    return int(min(MAX_SUBSTEPS, max(1, math.ceil(period * POINTS / horizon))))


def closed_loop(loop: ContactLoop | None, impedance: Impedance, case: str,
                environment: Environment | None = None, horizon: float | None = None
                ) -> ClosedLoop:
    """The closed loop of ``case`` on ``loop`` (None: the ideal impedance) at ``impedance``;
    ``environment`` the contact case's (the loop's own by default). ``horizon`` (s), where
    known, sets the points per period of a sampled loop."""
    if loop is None:
        env = environment if case == "contact" and environment is not None else Environment()
        return _ideal(impedance, env)
    loop = (replace(loop, environment=environment)
            if case == "contact" and environment is not None else loop)
    if case != "contact":
        loop = _free_space(loop)
    control: Controller = loop.controller
    delay = loop.arm.delay
    arch = "torque-based" if control.torque_based else "position-based"
    if control.admittance:
        from impedtool.analysis.admittance import AdmittanceGains
        from impedtool.analysis.admittance import closed_loop as admittance_loop

        assert control.sample_period is not None
        h = control.sample_period
        return admittance_loop(
            AdmittanceGains(loop.admittance_mass, impedance.b, impedance.k), 1.0 / h,
            control.filter_coefficient, loop, _substeps(h, horizon),
            f"admittance_controller's law every {h:g} s (filter_coefficient "
            f"{control.filter_coefficient:g}), the manipulator's servo, delay {delay:g} s")
    if control.sample_period is not None:
        h = control.sample_period
        return _sampled_loop(loop, impedance, h, delay, control.filter, _substeps(h, horizon),
                             f"{arch}, sampled every {h:g} s, delay {delay:g} s")
    if delay > 0:
        h = delay / CONTINUOUS_DELAY_STEPS
        return _sampled_loop(
            loop, impedance, h, delay - h / 2, "tustin", 1,
            f"{arch}, continuous with delay {delay:g} s (a digital loop of period T/"
            f"{CONTINUOUS_DELAY_STEPS}, its delay less the hold's mean lag)")
    return _continuous_loop(loop, impedance)


# ----------------------------------------------------------------------------------------
# Responses and their measures


def _horizon(system: ClosedLoop, radius: float, least_time: float) -> tuple[int, bool]:
    """The samples simulated: those in which the slowest mode decays by DECAY (at least
    ``least_time``), within the bounds; and whether the bounds cut them short."""
    n = system.transition.shape[0]
    stable = radius < 1.0 - 1e-13
    wanted = (math.ceil(math.log(DECAY) / math.log(radius)) + 1 if stable and radius > 0
              else 200)
    wanted = max(wanted, 50, math.ceil(least_time / system.period) + 1)
    bound = int(min(MAX_SAMPLES, max(50, MAX_WORK / max(n * n, 1))))
    return min(wanted, bound), wanted > bound


BLOCK = (16, 1024)
"""The samples per block of :func:`_block_samples`: about the square root of the samples,
within these (the loop's Python steps and the powers' products balanced)."""


def _block_samples(transition: FloatArray, gain: FloatArray, E: FloatArray, D: FloatArray,
                   samples: int) -> FloatArray:
    """The step response's outputs (samples x rows of E) of Z[k+1] = M Z[k] + g, Z[0] = 0,
    y[k] = E Z[k] + D: the state with the constant input appended, Za[k] = Ma^k Za[0], taken
    block by block, y[kB + j] = (E Ma^j) Za[kB] for j < B, so that the loop runs once per
    block and the outputs are one matrix product (the same arithmetic as a sample loop, in
    1/B of its Python steps)."""
    n = transition.shape[0]
    Ma = np.zeros((n + 1, n + 1))
    Ma[:n, :n] = transition
    Ma[:n, n] = gain
    Ma[n, n] = 1.0
    Ea = np.zeros((E.shape[0], n + 1))
    Ea[:, :n] = E
    Ea[:, n] = D
    size = int(min(max(math.isqrt(samples), BLOCK[0]), BLOCK[1]))
    powers = [np.eye(n + 1)]
    for _ in range(1, size):
        powers.append(Ma @ powers[-1])
    step = Ma @ powers[-1]  # Ma^B
    gains = np.concatenate([Ea @ p for p in powers])  # (B * rows, n + 1)
    blocks = -(-samples // size)
    starts = np.empty((blocks, n + 1))
    z = np.zeros(n + 1)
    z[n] = 1.0
    for i in range(blocks):
        starts[i] = z
        z = step @ z
    y = (starts @ gains.T).reshape(blocks * size, E.shape[0])
    return np.asarray(y[:samples], dtype=float)


def step_response(system: ClosedLoop, case: str, amplitude: float,
                  least_time: float = 0.0, method: str = "blocks") -> StepResponse:
    """The response of ``case`` to a step of ``amplitude``, over the horizon (see the module's
    note), at least ``least_time`` (s) where the bounds allow.

    ``method``: ``"blocks"`` (:func:`_block_samples`), or ``"python-control"``
    (:func:`control.step_response` of the same discrete system: scipy's ``dlsim``, one Python
    step per sample, about 40 times slower at 10^5 samples: the reference the tests hold the
    first to). The final value is the system's DC gain (:func:`control.dcgain`'s formula,
    E (I - M)^-1 N + D), exact."""
    output, which = OUTPUTS[case]
    E, D = system.outputs[output]
    radius = system.spectral_radius
    h = system.period
    n = system.transition.shape[0]
    if n == 0:
        value = (D[:, which] * amplitude)
        return StepResponse(np.zeros(1), value[:1], float(value[0]), False, 0.0)
    stable = radius < 1.0 - 1e-13
    samples, truncated = _horizon(system, radius, least_time)
    t = np.arange(samples) * h
    gain = system.inputs[:, which]
    if method == "python-control":
        import control

        sys = control.ss(system.transition, gain.reshape(-1, 1), E, D[:, [which]], dt=h)
        data = control.step_response(sys, T=t, squeeze=False)
        y = np.asarray(data.outputs)[:, 0, :].T  # (samples, substeps)
    elif method == "blocks":
        with np.errstate(over="ignore", invalid="ignore"):
            y = _block_samples(system.transition, gain, E, D[:, which], samples)
    else:
        raise ValueError(f"unknown method {method!r}: expected 'blocks' or 'python-control'")
    sub = E.shape[0]
    grid = (t[None, :] + (np.arange(sub) * h / sub)[:, None]).T.reshape(-1)
    values = y.reshape(-1) * amplitude
    final = None
    if stable:
        dc = E @ np.linalg.solve(np.eye(n) - system.transition, gain) + D[:, which]
        final = float(dc[0]) * amplitude
    if not np.all(np.isfinite(values)):
        keep = np.isfinite(values)
        grid, values = grid[keep], values[keep]
    return StepResponse(grid, values, final, truncated and stable, radius)


def _crossing(t: FloatArray, y: FloatArray, level: float, start: int = 0) -> float | None:
    """The first time at or after index ``start`` that y reaches ``level`` (interpolated)."""
    above = y[start:] >= level if level >= 0 else y[start:] <= level
    hits = np.nonzero(above)[0]
    if hits.size == 0:
        return None
    i = int(hits[0]) + start
    if i == 0:
        return float(t[0])
    y0, y1 = y[i - 1], y[i]
    frac = (level - y0) / (y1 - y0) if y1 != y0 else 0.0
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def measure(response: StepResponse, band_percent: float) -> ResponseMetrics:
    """The measures of a response (see the module's note for their definitions)."""
    t, y = response.time, response.value
    top = int(np.argmax(np.abs(y)))
    peak, peak_time = float(y[top]), float(t[top])
    final = response.final_value
    if final is None:
        return ResponseMetrics(None, None, None, peak, peak_time, None, None)
    if final == 0.0:
        return ResponseMetrics(None, 0.0, 0.0, peak, peak_time, final, 0)
    sign = 1.0 if final > 0 else -1.0
    extreme = float(np.max(sign * y)) * sign
    overshoot = (extreme - final) / abs(final) * 100.0
    # Below 1e-9 % is the arithmetic's rounding of a response that does not overshoot.
    overshoot = overshoot if overshoot > 1e-9 else 0.0
    r10 = _crossing(t, y, 0.1 * final)
    r90 = _crossing(t, y, 0.9 * final)
    rise = r90 - r10 if r10 is not None and r90 is not None else None
    tol = band_percent / 100.0 * abs(final)
    outside = np.nonzero(np.abs(y - final) > tol)[0]
    if outside.size == 0:
        settling: float | None = float(t[0])
    else:
        last = int(outside[-1])
        if last == y.size - 1:
            settling = None  # never inside for good within the horizon
        else:
            e0, e1 = abs(y[last] - final), abs(y[last + 1] - final)
            frac = (e0 - tol) / (e0 - e1) if e0 != e1 else 1.0
            settling = float(t[last] + frac * (t[last + 1] - t[last]))
    # Crossings beyond the band after the peak of the final value's direction.
    start = int(np.argmax(sign * y))
    side = np.where(y[start:] - final > tol, 1, np.where(y[start:] - final < -tol, -1, 0))
    sides = side[side != 0]
    oscillations = int(np.count_nonzero(np.diff(sides) != 0)) if sides.size > 1 else 0
    return ResponseMetrics(rise, settling, overshoot, peak, peak_time, final, oscillations)


def judge(metrics: ResponseMetrics, requirement: ResponseRequirement, truncated: bool,
          force_limit: float | None, unit: str, force_name: str
          ) -> tuple[bool | None, tuple[str, ...], dict[str, float]]:
    """The verdict on one case: (pass, True/False/None for inconclusive; the problems; the
    normalised margins, >= 0 where met, as `design` weighs them). On a horizon cut short
    (``truncated``) a settling time or oscillation count that is met within it is undecided:
    the slow mode still running could leave the band, or cross the final value, later."""
    problems: list[str] = []
    margins: dict[str, float] = {}
    failed = undecided = False

    def fail(problem: str) -> None:
        nonlocal failed
        failed = True
        problems.append(problem)

    if metrics.final_value is None:
        return False, ("the loop is unstable: no final value",), dict.fromkeys(
            _bounded(requirement, force_limit), -1.0)
    req = requirement
    if req.settling_time is not None:
        ts = metrics.settling_time
        margins["settling"] = -1.0 if ts is None else 1.0 - ts / req.settling_time
        if ts is not None and ts > req.settling_time:
            fail(f"settling time {ts:.4g} s exceeds {req.settling_time:.4g} s "
                 f"({req.band:g} % band)")
        elif truncated:
            undecided = True
            problems.append("the bounded horizon ends before the slowest mode decays: the "
                            "settling time is undecided")
        elif ts is None:
            fail(f"does not settle into {req.band:g} % (required within "
                 f"{req.settling_time:.4g} s)")
    if req.rise_time is not None:
        tr = metrics.rise_time
        margins["rise"] = -1.0 if tr is None else 1.0 - tr / req.rise_time
        if tr is None or tr > req.rise_time:
            fail(f"rise time {'undefined' if tr is None else f'{tr:.4g} s'} exceeds "
                 f"{req.rise_time:.4g} s")
    if req.overshoot is not None and metrics.overshoot is not None:
        margins["overshoot"] = 1.0 - (1.0 + metrics.overshoot) / (1.0 + req.overshoot)
        if metrics.overshoot > req.overshoot:
            fail(f"overshoot {metrics.overshoot:.4g} % exceeds {req.overshoot:.4g} %")
    if req.oscillations is not None and metrics.oscillations is not None:
        margins["oscillations"] = ((req.oscillations - metrics.oscillations)
                                   / (req.oscillations + 1.0))
        if metrics.oscillations > req.oscillations:
            fail(f"{metrics.oscillations} oscillations exceed {req.oscillations}")
        elif truncated:
            undecided = True
            problems.append("the bounded horizon ends before the slowest mode decays: the "
                            "oscillations after it are not counted")
    if force_limit is not None:
        peak = abs(metrics.peak)
        margins["transient_force"] = 1.0 - peak / force_limit
        if peak > force_limit:
            fail(f"transient peak {force_name} {peak:.4g} {unit} exceeds the limit "
                 f"{force_limit:.4g} {unit}")
    if failed:
        return False, tuple(problems), margins
    return (None if undecided else True), tuple(problems), margins


def _bounded(req: ResponseRequirement, force_limit: float | None) -> list[str]:
    names = [n for n, v in (("settling", req.settling_time), ("rise", req.rise_time),
                            ("overshoot", req.overshoot), ("oscillations", req.oscillations))
             if v is not None]
    if force_limit is not None:
        names.append("transient_force")
    return names


def response_of(loop: ContactLoop | None, impedance: Impedance, case: str,
                environment: Environment | None, amplitude: float, least_time: float = 0.0
                ) -> tuple[StepResponse, ClosedLoop]:
    """The response of ``case`` and the loop it was computed on: a sampled loop is built once
    to find its horizon, then again with the points per period that horizon needs."""
    system = closed_loop(loop, impedance, case, environment)
    sampled = loop is not None and loop.controller.sample_period is not None
    if sampled and system.transition.size:
        samples, _ = _horizon(system, system.spectral_radius, least_time)
        finer = closed_loop(loop, impedance, case, environment, samples * system.period)
        if finer.substeps > 1:
            system = finer
    return step_response(system, case, amplitude, least_time), system


def case_response(loop: ContactLoop | None, impedance: Impedance,
                  requirement: ResponseRequirement, step: float, step_source: str,
                  environments: Sequence[tuple[Environment, dict[str, str]]],
                  force_limit: float | None, force_unit: str, force_name: str
                  ) -> CaseResponse:
    """One case judged at every environment given (the contact case's corners of its ranges;
    one, free space, for the others): the worst, the one with the smallest margin."""
    output, _ = OUTPUTS[requirement.case]
    limit = force_limit if requirement.case == "contact" else None
    least = 2.0 * max(requirement.settling_time or 0.0, requirement.rise_time or 0.0)
    worst: CaseResponse | None = None
    worst_key = (2, math.inf)
    for env, corner in environments:
        response, system = response_of(loop, impedance, requirement.case, env, step, least)
        metrics = measure(response, requirement.band)
        passed, problems, margins = judge(metrics, requirement, response.truncated, limit,
                                          force_unit, force_name)
        if response.final_value is None:
            problems = (f"the loop is unstable (spectral radius {response.spectral_radius:.6g}"
                        " per period): no final value",)
        smallest = min(margins.values(), default=math.inf)
        key = ({False: 0, None: 1, True: 2}[passed], smallest)
        entry = CaseResponse(
            requirement.case, output, step, step_source, system.description, metrics.rise_time,
            metrics.settling_time, metrics.overshoot, metrics.peak, metrics.peak_time,
            metrics.final_value, metrics.oscillations, requirement, limit, passed, problems,
            corner or None, response.time, response.value, margins)
        if worst is None or key < worst_key:
            worst, worst_key = entry, key
    assert worst is not None
    return worst
