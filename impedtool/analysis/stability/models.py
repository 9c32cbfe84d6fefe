"""Characteristic functions of impedance-controlled manipulators in contact (report chapter 5).

Each model is written as f(s; u) = sum_m u^m C_m(s), where u = B s + K is the
impedance filter's denominator and the C_m are quasi-polynomials that do not
depend on (B, K). At s = j w the crossing condition f = 0 is then a polynomial
equation in u, which is what makes the stability crossing curves exact.

Single arm (figure 5-4): position dynamics G = Km/(Jm s^2 + Bm s + Km), sensed
load impedance Z_L, impedance filter 1/(B s + K) on the sensed force delayed by T:

    (Jm s^2 + Bm s + Km + Z_L)(B s + K) + Km Z_L exp(-s T) = 0,

which with Z_L = Ze = Je s^2 + Be s + Ke is eq. 5-5's denominator with the delay.
Design options: inertia J_a added outboard of the force sensor (sensed, so it adds
to the load) and a compliant element K_s between sensor and environment:
Z_L = J_a s^2 + K_s Ze/(K_s + Ze); the equation is multiplied through by K_s + Ze.

Dual arm (figure 5-7): arms i = 1, 2 with P_i = Jm_i s^2 + Bm_i s + Km_i,
u_i = B_i s + K_i, delays T_i, joined by a structure Zc = Kc + Bc s. With the
force on the structure f_1 = Zc (x_1 - x_2) = -f_2, eliminating the filter states gives

    P_1 P_2 u_1 u_2 + Zc [P_1 u_1 (u_2 + Km_2 e_2) + P_2 u_2 (u_1 + Km_1 e_1)] = 0,

e_i = exp(-s T_i). With arm 2's impedance fixed this is linear in u_1; with both
arms at the same (B, K) it is quadratic in u (and has the trivial factor u).
For identical arms and delays it factors into P u times the single-arm equation
against 2 Zc: the report's "pushed out by about a factor of two" (figure 5-8).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

from impedtool.analysis.stability.quasipoly import NumericQuasiPolynomial, QuasiPolynomial
from impedtool.core.records import ArmDynamics, ContactLoop, DualArmLoop, Environment


@dataclass(frozen=True)
class LoopModel:
    """f(s; u) = sum_m u^m C_m(s) for the delays ``delays``."""

    coefficients: tuple[QuasiPolynomial, ...]
    delays: tuple[float, ...]
    frequency_scale: float
    """A typical frequency of the loop (rad/s), to place frequency grids."""
    description: str
    stiffness_limit: tuple[float, float] | None = None
    """(K_0, k_B): the largest K analysed at damping B is K_0 + k_B B, for loops with crossings
    at every K however large (|u(j w)| grows without bound: the torque-based loop); None: every
    K. Stable intervals that reach it are reported as reaching it, not beyond."""

    def limit_at(self, damping: float) -> float | None:
        """The largest K analysed at ``damping`` (None: no limit)."""
        return limit_at(self.stiffness_limit, damping)

    @cached_property
    def numeric(self) -> tuple[NumericQuasiPolynomial, ...]:
        """The coefficients C_m with this model's delays (built once: evaluated on every grid)."""
        return tuple(c.at(self.delays) for c in self.coefficients)

    def with_delays(self, delays: tuple[float, ...]) -> LoopModel:
        return LoopModel(self.coefficients, delays, self.frequency_scale, self.description,
                         self.stiffness_limit)


def limit_at(limit: tuple[float, float] | None, damping: float) -> float | None:
    """K_0 + k_B B of a stiffness limit (K_0, k_B); None for no limit."""
    if limit is None:
        return None
    base, per_damping = limit
    return base + per_damping * damping


def _arm_poly(arm: ArmDynamics, nvars: int) -> QuasiPolynomial:
    return QuasiPolynomial.poly([arm.stiffness, arm.damping, arm.inertia], nvars)


def _scale(*rates: float) -> float:
    finite = [r for r in rates if math.isfinite(r) and r > 0]
    return max(finite) if finite else 1.0


def single_arm(arm: ArmDynamics, env: Environment, series_stiffness: float | None = None,
               added_inertia: float = 0.0) -> LoopModel:
    """The single-arm loop of figure 5-4 with the design options of section 5.1.1."""
    _require_arm(arm)
    nvars = 1
    pm = _arm_poly(arm, nvars)
    n_load, d_load = _load(env, series_stiffness, added_inertia, nvars)
    delay = QuasiPolynomial.delay(0, nvars)
    c1 = pm * d_load + n_load
    c0 = n_load * delay * arm.stiffness
    jeq = arm.inertia + env.inertia + added_inertia
    scale = _scale(math.sqrt((arm.stiffness + env.stiffness) / jeq), arm.damping / jeq)
    return LoopModel((c0, c1), (arm.delay,), scale, "single arm")


def contact_model(loop: ContactLoop) -> LoopModel:
    """The continuous-time model of a contact loop record: :func:`single_arm` for the
    position-based architecture, :func:`torque_based` for the torque-based one."""
    # The admittance controller's loop is sampled only (its law runs once per update, see
    # impedtool.analysis.admittance); its servo and load's model stands in for the time scale
    # that bounds the delays analysed.
    build = torque_based if loop.controller.torque_based else single_arm
    return build(loop.arm, loop.environment, loop.end_effector.series_stiffness,
                 loop.end_effector.added_inertia)


def _load(env: Environment, series_stiffness: float | None, added_inertia: float,
          nvars: int) -> tuple[QuasiPolynomial, QuasiPolynomial]:
    """The load impedance Z_L = n_load / d_load at the end-effector (section 5.1.1's options)."""
    ze = QuasiPolynomial.poly([env.stiffness, env.damping, env.inertia], nvars)
    ja = QuasiPolynomial.poly([0.0, 0.0, added_inertia], nvars)
    if series_stiffness is None:
        return ja + ze, QuasiPolynomial.poly([1.0], nvars)
    ks = QuasiPolynomial.poly([series_stiffness], nvars)
    d_load = ks + ze
    return ja * d_load + ks * ze, d_load


def torque_based(arm: ArmDynamics, env: Environment, series_stiffness: float | None = None,
                 added_inertia: float = 0.0) -> LoopModel:
    """A torque-controlled arm's Cartesian impedance loop (franka, KUKA iiwa).

    The commanded wrench K (x_ref - x) - D v, delayed by T, acts on the arm's Cartesian inertia
    Lambda (``arm.inertia``) with its own viscous friction Bm (``arm.damping``) against the load
    Z_L; no force is fed back, and the position servo's Km does not enter:

        (Lambda s^2 + Bm s + Z_L) + (D s + K) exp(-s T) = 0,

    multiplied through by d_load; u = D s + K plays the part of B s + K, so the achieved
    impedance without load and delay is Lambda s^2 + (D + Bm) s + K.
    """
    if not arm.inertia > 0:
        raise ValueError("the arm's Cartesian inertia must be positive")
    if arm.damping < 0 or arm.delay < 0:
        raise ValueError("the arm's damping and delay must not be negative")
    nvars = 1
    n_load, d_load = _load(env, series_stiffness, added_inertia, nvars)
    body = QuasiPolynomial.poly([0.0, arm.damping, arm.inertia], nvars)
    c0 = body * d_load + n_load
    c1 = d_load * QuasiPolynomial.delay(0, nvars)
    scale, limit = _torque_scales(arm, env, added_inertia)
    return LoopModel((c0, c1), (arm.delay,), scale, "torque-based arm", limit)


def _torque_scales(arm: ArmDynamics, env: Environment, added_inertia: float
                   ) -> tuple[float, tuple[float, float]]:
    """The torque-based loop's frequency scale and stiffness limit (K_0, k_B).

    |u(j w)| grows like Lambda w^2, so there are crossings at every K; the analysis covers K up
    to 100 times the loop's own stiffness scales: the load's, Lambda w0^2, and (D + Bm) w0 (w0
    the delay's or the loop's frequency): for a small delay the first crossing, the upper edge
    of the stable interval, is near K = (D + Bm) / T.
    """
    mass = arm.inertia + env.inertia + added_inertia
    scale = _scale(math.sqrt(max(env.stiffness, 1.0) / mass), arm.damping / mass,
                   1.0 / arm.delay if arm.delay > 0 else math.nan)
    base = 1e2 * max(env.stiffness, mass * scale**2, arm.damping * scale, 1.0)
    return scale, (base, 1e2 * scale)


def torque_stiffness_limit(loop: ContactLoop, delay: float) -> tuple[float, float] | None:
    """The stiffness limit of ``loop`` at ``delay`` (None for the position-based loop)."""
    if not loop.controller.torque_based:
        return None
    arm = ArmDynamics(loop.arm.inertia, loop.arm.damping, loop.arm.stiffness, delay)
    return _torque_scales(arm, loop.environment, loop.end_effector.added_inertia)[1]


def dual_arm_model(loop: DualArmLoop) -> LoopModel:
    """:func:`dual_arm` of a dual-arm loop record."""
    second = loop.second_impedance
    return dual_arm(loop.arm1, loop.arm2, loop.coupling.stiffness, loop.coupling.damping,
                    None if second is None else (second.b, second.k))


def dual_arm(arm1: ArmDynamics, arm2: ArmDynamics, coupling_stiffness: float,
             coupling_damping: float = 0.0,
             second_impedance: tuple[float, float] | None = None) -> LoopModel:
    """Two arms joined by a spring-damper (section 5.1.2).

    ``second_impedance`` = (B_2, K_2) fixes arm 2's impedance and leaves arm 1's
    (B, K) free; None puts both arms at the same (B, K), as in the report's experiment.
    """
    _require_arm(arm1)
    _require_arm(arm2)
    nvars = 2
    p1, p2 = _arm_poly(arm1, nvars), _arm_poly(arm2, nvars)
    zc = QuasiPolynomial.poly([coupling_stiffness, coupling_damping], nvars)
    e1 = QuasiPolynomial.delay(0, nvars) * arm1.stiffness
    e2 = QuasiPolynomial.delay(1, nvars) * arm2.stiffness
    scale = _scale(math.sqrt((arm1.stiffness + coupling_stiffness) / arm1.inertia),
                   math.sqrt((arm2.stiffness + coupling_stiffness) / arm2.inertia))
    delays = (arm1.delay, arm2.delay)
    if second_impedance is None:
        c2 = p1 * p2 + zc * (p1 + p2)
        c1 = zc * (p1 * e2 + p2 * e1)
        c0 = QuasiPolynomial(nvars)
        return LoopModel((c0, c1, c2), delays, scale, "dual arm, both arms at (B, K)")
    b2, k2 = second_impedance
    u2 = QuasiPolynomial.poly([k2, b2], nvars)
    c1 = p1 * p2 * u2 + zc * (p1 * (u2 + e2) + p2 * u2)
    c0 = zc * p2 * u2 * e1
    return LoopModel((c0, c1), delays, scale, "dual arm, arm 2 impedance fixed")


def _require_arm(arm: ArmDynamics) -> None:
    if not arm.inertia > 0:
        raise ValueError("the manipulator's effective inertia Jm must be positive "
                         "(the report's Routh analysis requires Jm > 0)")
    if arm.stiffness < 0 or arm.damping < 0 or arm.delay < 0:
        raise ValueError("manipulator damping, stiffness and delay must not be negative")


def routh_min_stiffness(arm: ArmDynamics, env: Environment, damping: float) -> float:
    """Zero-delay minimum stable K at damping B (eqs. 5-10 and 5-11), 0 when every K > 0 is stable.

    Stability of the cubic eq. 5-6 with all coefficients positive is a1 a2 - a0 a3 > 0,
    a quadratic a K^2 + b K + c in K (eq. 5-10); K_min is its larger root, or 0.
    """
    jeq = arm.inertia + env.inertia
    beq = arm.damping + env.damping
    keq = arm.stiffness + env.stiffness
    km, je, be, ke, b = arm.stiffness, env.inertia, env.damping, env.stiffness, damping
    qa = jeq * beq
    qb = jeq * be * km + beq**2 * b + beq * je * km
    qc = (beq * b + je * km) * (keq * b + be * km) - jeq * b * km * ke
    if qc >= 0 and qb >= 0:
        return 0.0
    if qa == 0:
        # No damping in the loop (Bm = Be = 0): the condition is linear, qb K + qc > 0.
        return max(-qc / qb, 0.0) if qb > 0 else math.inf
    disc = qb * qb - 4.0 * qa * qc
    if disc < 0:
        return 0.0
    root = (-qb + math.sqrt(disc)) / (2.0 * qa)
    return max(root, 0.0)


def routh_unconditionally_stable(arm: ArmDynamics, env: Environment) -> bool:
    """Whether every B, K > 0 is stable at zero delay: eq. 5-12 holds for every B > 0.

    Eq. 5-12's margin c(B) = (Beq B + Je Km)(Keq B + Be Km) - Jeq B Km Ke is
    alpha B^2 + beta B + gamma with alpha, gamma >= 0; it is positive for all B > 0
    iff beta >= 0 or beta^2 < 4 alpha gamma.
    """
    jeq = arm.inertia + env.inertia
    beq = arm.damping + env.damping
    keq = arm.stiffness + env.stiffness
    km = arm.stiffness
    alpha = beq * keq
    beta = beq * env.damping * km + env.inertia * km * keq - jeq * km * env.stiffness
    gamma = env.inertia * env.damping * km * km
    return beta >= 0 or beta * beta < 4.0 * alpha * gamma
