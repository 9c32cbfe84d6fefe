"""Sampled-data stability: the impedance loop as a digital controller runs it.

The continuous part of the loop (arm, load, sensor) is driven through a zero-order hold and
read at the sampling instants t_k = k h (h the sample period). Its input is delayed by the
loop's delay T = m h + tau, 0 <= tau < h, the fraction handled exactly: over one period the
held input switches at kh + tau, so (Astrom & Wittenmark, *Computer-Controlled Systems*,
section 2.3, "systems with time delay")

    x[k+1] = Phi x[k] + Gamma_0 u[k-m] + Gamma_1 u[k-m-1],
    Phi = e^{A h},  Gamma_0 = int_0^{h-tau} e^{A s} ds b,  Gamma_1 = e^{A (h-tau)} int_0^{tau} e^{A s} ds b,

each from one matrix exponential of [[A, b], [0, 0]] (Van Loan). A signal with direct
feedthrough (a sensed force with inertia in the load) is read just before the held input
switches, so that it sees u[k-m-1]: the sensor is read, then the command is computed.

Position-based loop (the report's testbed): the sensed force F[k] is filtered by
B delta(y) + K y = F[k], delta the backward difference (1 - z^-1)/h or Tustin's
(2/h)(z - 1)/(z + 1), and x_cmd = x_ref - y. Torque-based loop: u[k] = -(K x[k] + D v[k]) with
position and velocity sampled (the arm's measured joint state). Either way the closed loop's
characteristic polynomial is linear in the impedance:

    p(z) = P0(z) + B P_B(z) + K P_K(z),

so on the unit circle z = e^{j theta} the boundary is traced as in the continuous case. At a
fixed B the stiffnesses where a root crosses |z| = 1 are K = -q(z)/P_K(z), q = P0 + B P_B, at
the z on the unit circle where q/P_K is real: the unit-circle roots of the polynomial
q(z) P_K~(z) - P_K(z) q~(z) (~ the reversed coefficients), which also has z = +-1 (the real
crossings). Between consecutive crossings the number of roots with |z| >= 1 is constant and is
counted from the roots of p at one point: exact, and cheap, since p has degree m + a few.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.polynomial import polynomial as P

from impedtool.analysis.stability.boundary import Crossing, DampingSlice, DelayMargin
from impedtool.analysis.stability.models import limit_at, torque_stiffness_limit
from impedtool.core.arrays import FloatArray
from impedtool.core.records import ContactLoop

MAX_DELAY_SAMPLES = 400
"""The largest delay, in samples, analysed: the polynomial's degree grows with it (and its
root finding with the cube); beyond it the analysis refuses rather than run for minutes."""
MARGIN_STEPS_PER_SAMPLE = 8
"""The delay-margin scan's resolution: this many delays per sample period (then bisection)."""
MARGIN_MAX_STEPS = 500
"""The most delays the scan tests (a bound by count: the answer is the same on any machine)."""
ADMITTANCE_MARGIN_SAMPLES = 40
"""The admittance law's scan reaches this many sample periods, at two delays per period: its
polynomial is rebuilt at each delay from a transition matrix that grows by a state per sample
of delay, so a longer scan would cost minutes. Beyond it the margin is not determined."""
UNIT_CIRCLE_TOLERANCE = 1e-4
"""A root of the crossing polynomial this close to |z| = 1 is a candidate crossing; a spurious
candidate only splits a stable interval in two (they are merged again), a missed one would be
a wrong verdict, so the tolerance is generous."""


MAX_STIFFNESS = 1e15
"""Crossings beyond this K are not candidates: no input may be larger (`impedtool.core.units`), and
where P_K has a root on the circle (Tustin's z = -1, the limit of K -> inf) rounding puts a
spurious crossing near 1e20."""


@dataclass(frozen=True)
class SampledRootCount:
    """Roots of the characteristic polynomial in z with |z| >= 1, and the rightmost root as
    its continuous-time equivalent s = ln(z) / h (rad/s)."""

    unstable: int
    rightmost: complex


@dataclass(frozen=True)
class SampledPolynomials:
    """p(z) = p0 + B pb + K pk (coefficients, highest power first) of one loop and delay."""

    p0: FloatArray
    pb: FloatArray
    pk: FloatArray
    sample_period: float
    stiffness_limit: tuple[float, float] | None = None
    """As the continuous model's (:attr:`LoopModel.stiffness_limit`): the largest K analysed
    at damping B is K_0 + k_B B."""

    def limit_at(self, damping: float) -> float | None:
        return limit_at(self.stiffness_limit, damping)

    def at(self, damping: float, stiffness: float) -> FloatArray:
        return self.p0 + damping * self.pb + stiffness * self.pk

    def stable(self, damping: float, stiffness: float) -> bool:
        """Every root inside the unit circle, by the Schur-Cohn-Jury recursion: O(n^2) where
        the roots cost O(n^3), for the delay-margin scan's many evaluations."""
        return schur_stable(self.at(damping, stiffness))

    def count(self, damping: float, stiffness: float) -> SampledRootCount:
        roots = np.roots(np.trim_zeros(self.at(damping, stiffness), "f"))
        if roots.size == 0:
            return SampledRootCount(0, complex(-math.inf, 0.0))
        mags = np.abs(roots)
        top = roots[int(np.argmax(mags))]
        with np.errstate(divide="ignore"):
            s = complex(np.log(complex(top))) / self.sample_period
        return SampledRootCount(int(np.sum(mags >= 1.0)), s)


def schur_stable(coefficients: FloatArray) -> bool:
    """Whether every root of the real polynomial (highest power first) lies in |z| < 1.

    Schur-Cohn-Jury: with a(z) = sum a_i z^i of degree n, all roots are inside iff
    |a_0| < |a_n| and b(z) = (a_n a(z) - a_0 z^n a(1/z)) / z, of degree n - 1, has all its roots
    inside (Jury, *Theory and Application of the z-Transform Method*, 1964).
    """
    a = np.trim_zeros(np.asarray(coefficients, dtype=float), "f")[::-1]  # lowest power first
    if a.size == 0 or not np.all(np.isfinite(a)):
        return False
    a = a / a[-1]
    while a.size > 1:
        lead, last = a[-1], a[0]
        if not abs(last) < abs(lead):
            return False
        b = lead * a[1:] - last * a[-2::-1]
        top = b[-1]  # lead^2 - last^2 > 0 when lead = 1
        if not (np.isfinite(top) and top > 0):
            return False
        a = b / top
    return True


def schur_stable_rows(rows: FloatArray) -> np.ndarray:
    """:func:`schur_stable` of every row of ``rows`` (real polynomials of one length, highest
    power first, each with a nonzero leading coefficient), the recursion run on all rows at
    once. A row padded with trailing zeros is the polynomial times a power of z: roots at 0
    added, its verdict unchanged."""
    a = np.asarray(rows, dtype=float)[:, ::-1]
    with np.errstate(all="ignore"):
        ok = np.all(np.isfinite(a), axis=1) & (a[:, -1] != 0)
        a = a / np.where(ok, a[:, -1], 1.0)[:, None]
        while a.shape[1] > 1:
            lead, last = a[:, -1], a[:, 0]
            ok &= np.abs(last) < np.abs(lead)
            b = lead[:, None] * a[:, 1:] - last[:, None] * a[:, -2::-1]
            top = b[:, -1]
            ok &= np.isfinite(top) & (top > 0)
            a = b / np.where(ok, top, 1.0)[:, None]
    return ok


def _ascending(values: Sequence[float]) -> FloatArray:
    return P.polytrim(np.asarray(values, dtype=float), 0.0)


def _load_polynomials(loop: ContactLoop) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(n_load, d_load, Z_e): the load impedance Z_L = n_load / d_load at the end-effector
    (added inertia, series compliance, environment) and the environment's own, s-polynomials
    lowest power first."""
    env, end = loop.environment, loop.end_effector
    ze = _ascending([env.stiffness, env.damping, env.inertia])
    ja = _ascending([0.0, 0.0, end.added_inertia])
    if end.series_stiffness is None:
        return P.polyadd(ja, ze), np.array([1.0]), ze
    ks = np.array([end.series_stiffness])
    d_load = P.polyadd(ks, ze)
    return P.polyadd(P.polymul(ja, d_load), P.polymul(ks, ze)), d_load, ze


def _plant_denominator(loop: ContactLoop, n_load: FloatArray, d_load: FloatArray
                       ) -> FloatArray:
    arm = loop.arm
    if loop.controller.torque_based:
        body = _ascending([0.0, arm.damping, arm.inertia])
        return P.polyadd(P.polymul(body, d_load), n_load)
    pm = _ascending([arm.stiffness, arm.damping, arm.inertia])
    return P.polyadd(P.polymul(pm, d_load), n_load)


def _plant(loop: ContactLoop) -> tuple[FloatArray, list[FloatArray]]:
    """The continuous part as a denominator and one numerator per sampled signal (s-polynomials,
    lowest power first): the sensed force for the position-based loop, position and velocity
    for the torque-based one."""
    n_load, d_load, _ = _load_polynomials(loop)
    den = _plant_denominator(loop, n_load, d_load)
    if loop.controller.torque_based:
        return den, [d_load, P.polymul([0.0, 1.0], d_load)]
    return den, [loop.arm.stiffness * n_load]


def plant_outputs(loop: ContactLoop
                  ) -> tuple[FloatArray, FloatArray, dict[str, tuple[FloatArray, float]]]:
    """The continuous part of ``loop`` driven by the force w on the arm (the servo's Km x_cmd,
    or the commanded wrench; an external force on the end-effector adds to it): (A, b) and per
    output (c, d): ``position`` and ``velocity`` of the end-effector, ``sensed`` the load's
    force on the sensor Z_L x (the external force not included), ``force`` the contact force
    on the environment."""
    n_load, d_load, ze = _load_polynomials(loop)
    den = _plant_denominator(loop, n_load, d_load)
    series = loop.end_effector.series_stiffness
    contact = P.polymul(ze, d_load) if series is None else series * ze
    names = ("position", "velocity", "sensed", "force")
    A, b, outputs = _state_space(den, [d_load, P.polymul([0.0, 1.0], d_load), n_load, contact])
    return A, b, dict(zip(names, outputs, strict=True))


def split_delay(delay: float, period: float) -> tuple[int, float]:
    """The delay T = m h + tau as (m, tau), 0 <= tau < h (a tau below 1e-12 h is 0)."""
    whole = math.floor(delay / period + 1e-12)
    frac = max(delay - whole * period, 0.0)
    if frac < 1e-12 * period:
        frac = 0.0
    return whole, frac


def split_delays(delays: FloatArray, period: float) -> tuple[np.ndarray, FloatArray]:
    """:func:`split_delay` of each of ``delays``, in the same arithmetic: (m, tau) arrays."""
    whole = np.floor(delays / period + 1e-12).astype(int)
    frac = np.maximum(delays - whole * period, 0.0)
    frac[frac < 1e-12 * period] = 0.0
    return whole, frac


def _state_space(den: FloatArray, nums: list[FloatArray]
                 ) -> tuple[FloatArray, FloatArray, list[tuple[FloatArray, float]]]:
    """Controllable canonical form (A, b) and per output (c, d) of nums[i] / den."""
    den = np.asarray(den, dtype=float)
    n = den.size - 1
    lead = den[-1]
    a = den[:-1] / lead
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1, :] = -a
    b = np.zeros(n)
    b[-1] = 1.0
    outputs = []
    for num in nums:
        num = np.asarray(num, dtype=float) / lead
        full = np.zeros(n + 1)
        full[: num.size] = num
        d = full[n]
        c = full[:n] - d * a
        outputs.append((c, float(d)))
    return A, b, outputs


def _place(coefficients: FloatArray, size: int, shift: int = 0) -> FloatArray:
    """``coefficients`` (highest power first) times z^shift, in an array of ``size``."""
    out = np.zeros(size)
    end = size - shift
    out[end - coefficients.size:end] = coefficients
    return out


def _charpoly(matrix: FloatArray) -> FloatArray:
    """det(zI - M), highest power first, by Faddeev-LeVerrier: exact arithmetic on the small
    (2 to 4 state) matrices of a loop, and many times cheaper than numpy's eigenvalue route
    over the thousands of evaluations of a delay scan."""
    n = matrix.shape[0]
    coefficients = np.empty(n + 1)
    coefficients[0] = 1.0
    work = np.zeros_like(matrix)
    identity = np.eye(n)
    for k in range(1, n + 1):
        work = matrix @ work + coefficients[k - 1] * identity
        coefficients[k] = -np.trace(matrix @ work) / k
    return coefficients


@lru_cache(maxsize=4096)
def _loop_state_space(loop: ContactLoop
                      ) -> tuple[FloatArray, FloatArray, list[tuple[FloatArray, float]]]:
    """The continuous part of ``loop`` in state space (cached: a delay scan asks many times)."""
    return _state_space(*_plant(loop))


def hold_integrals(A: FloatArray, B: FloatArray, t: float) -> tuple[FloatArray, FloatArray]:
    """Phi(t) = e^{A t} and Gamma(t) = int_0^t e^{A s} ds B (B a vector or a matrix of
    inputs), from one matrix exponential of [[A, B], [0, 0]] (Van Loan)."""
    from scipy.linalg import expm

    n = A.shape[0]
    inputs = B.reshape(n, -1)
    m = inputs.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * t
    M[:n, n:] = inputs * t
    E = expm(M)
    gamma = E[:n, n:]
    return E[:n, :n], gamma.reshape(B.shape)


def hold_matrices(A: FloatArray, b: FloatArray, t: FloatArray) -> FloatArray:
    """[[A t, b t], [0, 0]] for each of many (A, b, t) (L, n+1, n+1): e^ of it holds Phi(t)
    and Gamma(t) (:func:`hold_integrals`)."""
    L, n, _ = A.shape
    M = np.zeros((L, n + 1, n + 1))
    M[:, :n, :n] = A * t[:, None, None]
    M[:, :n, n] = b * t[:, None]
    return M


TAYLOR_TERMS = 18
"""Terms of :func:`expm_many`'s series at a scaled norm of at most 1/2 (its remainder below
1e-25)."""


def expm_many(M: FloatArray) -> FloatArray:
    """e^M of each of many small matrices at once: scaling by 2^-s (the largest 1-norm to 1/2),
    the Taylor series in Horner's form, s squarings; all the matrices in one array, where
    scipy's expm takes one matrix at a time (to rounding scipy's: the tests of the batched
    workspace and of the delay scan against each delay's own polynomial)."""
    norm = float(np.max(np.sum(np.abs(M), axis=-2))) if M.size else 0.0
    squarings = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    X = M / 2.0**squarings
    eye = np.broadcast_to(np.eye(M.shape[-1]), M.shape)
    E = eye + X / TAYLOR_TERMS
    for k in range(TAYLOR_TERMS - 1, 0, -1):
        E = eye + (X @ E) / k
    for _ in range(squarings):
        E = E @ E
    return E


@lru_cache(maxsize=256)
def _loop_discrete(loop: ContactLoop
                   ) -> tuple[FloatArray, FloatArray, FloatArray,
                              tuple[tuple[FloatArray, float], ...]]:
    """What p(z) takes from the period alone: (A, b) of the continuous part, det(zI - Phi)
    with Phi = e^{A h}, and per sampled output (C, d) with C the rows c^T B_k of the
    adjugate adj(zI - Phi) = sum_k B_k z^(n-1-k) (B_0 = I, B_k = Phi B_(k-1) + a_k I, a_k the
    determinant's coefficients; Faddeev-LeVerrier): c^T adj(zI - Phi) g = C g, highest power
    first, for any input vector g."""
    h = loop.controller.sample_period
    assert h is not None
    A, b, outputs = _loop_state_space(loop)
    phi, _ = hold_integrals(A, b, h)
    den = _charpoly(phi)
    n = phi.shape[0]
    blocks = [np.eye(n)]
    for k in range(1, n):
        blocks.append(phi @ blocks[-1] + den[k] * np.eye(n))
    rows = tuple((np.array([c @ block for block in blocks]), d) for c, d in outputs)
    return A, b, den, rows


def _numerators(loop: ContactLoop, gamma0: FloatArray, gamma1: FloatArray
                ) -> tuple[FloatArray, tuple[tuple[FloatArray, FloatArray, float], ...]]:
    """det(zI - Phi) and per output the numerators c^T adj(zI - Phi) g of the input held
    before (g = gamma0) and after (g = gamma1) kh + tau, each as n + 1 coefficients with a
    leading zero: c (zI - Phi)^-1 g = c^T adj(zI - Phi) g / det(zI - Phi)."""
    _, _, den, rows = _loop_discrete(loop)
    zero = np.zeros(1)
    return den, tuple((np.concatenate([zero, C @ gamma0]), np.concatenate([zero, C @ gamma1]), d)
                      for C, d in rows)


@lru_cache(maxsize=256)
def _fraction_parts(loop: ContactLoop, frac: float
                    ) -> tuple[FloatArray, tuple[tuple[FloatArray, FloatArray, float], ...]]:
    """What p(z) takes from the delay's fraction tau alone (see the module's note and
    :func:`_numerators`); the whole samples m only shift them. Cached, since a delay scan asks
    for the same few fractions at every m."""
    h = loop.controller.sample_period
    assert h is not None
    A, b, _, _ = _loop_discrete(loop)
    phi_a, gamma_a = hold_integrals(A, b, h - frac)
    if frac > 0:
        _, gamma_b = hold_integrals(A, b, frac)
        gamma0, gamma1 = gamma_a, phi_a @ gamma_b
    else:
        gamma0, gamma1 = gamma_a, np.zeros_like(gamma_a)
    return _numerators(loop, gamma0, gamma1)


@lru_cache(maxsize=64)
def _grid_gammas(loop: ContactLoop, count: int) -> tuple[FloatArray, FloatArray]:
    """Gamma0 and Gamma1 (:func:`hold_gammas`) at every fraction j h / count of a scan, rows j,
    from one matrix exponential: e^{M j h / count} is the j-th power of e^{M h / count} (M the
    hold's augmented matrix), so Gamma and e^{A t} at every grid point come from products."""
    from scipy.linalg import expm

    h = loop.controller.sample_period
    assert h is not None
    A, b, _, _ = _loop_discrete(loop)
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A * (h / count)
    M[:n, n] = b * (h / count)
    powers = [np.eye(n + 1), expm(M)]
    for _ in range(2, count + 1):
        powers.append(powers[-1] @ powers[1])
    gamma0 = np.array([powers[count - j][:n, n] for j in range(count)])  # t = h - tau
    gamma1 = np.array([powers[count - j][:n, :n] @ powers[j][:n, n] if j else np.zeros(n)
                       for j in range(count)])
    return gamma0, gamma1


def polynomials(loop: ContactLoop, delay: float) -> SampledPolynomials:
    """The characteristic polynomial p(z) = P0 + B P_B + K P_K of the loop sampled as its
    controller says (``loop.controller.sample_period`` and ``.filter``) at delay ``delay``."""
    h = loop.controller.sample_period
    if h is None or not h > 0:
        raise ValueError("the sample period must be positive")
    if loop.controller.admittance:
        return _admittance_polynomials(loop, delay)
    whole, frac = split_delay(delay, h)
    den, parts = _fraction_parts(loop, frac)
    # Coefficient arrays highest power first, all of one length: z^(m+1) det(zI - Phi) has
    # degree n + m + 1, and every polynomial below fits in n + m + 3 coefficients.
    size = den.size + whole + 2
    full_den = _place(den, size, shift=whole + 1)
    numerators = [_place(n0, size, 1) + _place(n1, size) + d * _place(den, size)
                  for n0, n1, d in parts]
    if loop.controller.torque_based:
        nx, nv = numerators
        p0, pb, pk = full_den, nv, nx
    else:
        (nf,) = numerators
        up = np.roll(full_den, -1)  # z times, exact: full_den's leading slot is free
        if loop.controller.filter == "tustin":
            pb = 2.0 * (up - full_den)
            pk = h * (up + full_den)
            p0 = h * (np.roll(nf, -1) + nf)
        else:
            pb = up - full_den
            pk = h * up
            p0 = h * np.roll(nf, -1)
    # The torque-based loop crosses at every K however large, like its continuous model; the
    # same limit applies.
    return SampledPolynomials(p0, pb, pk, h, torque_stiffness_limit(loop, delay))


def _admittance_polynomials(loop: ContactLoop, delay: float) -> SampledPolynomials:
    """p(z) = P0 + D P_D + K P_K of admittance_controller's loop (:mod:`impedtool.analysis.
    admittance`), the position servo the spec's manipulator at ``delay``.

    D and K enter the one-update transition matrix only through the acceleration, a row that
    every updated state takes a multiple of: the matrix is M0 + u (D a_D + K a_K)^T, a rank-one
    change, so det(zI - M) = det(zI - M0) - (D a_D + K a_K)^T adj(zI - M0) u is affine in
    (D, K), and its three characteristic polynomials at (0, 0), (1, 0), (0, 1) give it exactly.
    """
    from dataclasses import replace

    from impedtool.analysis.admittance import AdmittanceGains, transition
    from impedtool.core.records import ArmDynamics

    h = loop.controller.sample_period
    assert h is not None
    arm = loop.arm
    servo = replace(loop, arm=ArmDynamics(arm.inertia, arm.damping, arm.stiffness, delay),
                    controller=replace(loop.controller, architecture="position-based"))
    alpha = loop.controller.filter_coefficient

    def charpoly(damping: float, stiffness: float) -> FloatArray:
        gains = AdmittanceGains(loop.admittance_mass, damping, stiffness)
        return _charpoly(transition(gains, 1.0 / h, alpha, loop.environment, servo))

    p0 = charpoly(0.0, 0.0)
    return SampledPolynomials(p0, charpoly(1.0, 0.0) - p0, charpoly(0.0, 1.0) - p0, h, None)


def _crossing_stiffnesses(poly: SampledPolynomials, damping: float) -> list[float]:
    """Every K > 0 at which a root of p crosses |z| = 1 at this B (see the module's note)."""
    q = poly.p0 + damping * poly.pb
    pk = poly.pk
    r = np.polysub(np.polymul(q, pk[::-1]), np.polymul(pk, q[::-1]))
    r = np.trim_zeros(r, "f")
    candidates: list[complex] = [1.0 + 0j, -1.0 + 0j]
    if r.size > 1:
        roots = np.roots(r)
        near = roots[np.abs(np.abs(roots) - 1.0) < UNIT_CIRCLE_TOLERANCE]
        candidates += [complex(z) / abs(z) for z in near if z.imag >= 0]
    out = []
    for z in candidates:
        den = np.polyval(pk, z)
        if den == 0:
            continue
        k = -np.polyval(q, z) / den
        limit = poly.limit_at(damping)
        top = MAX_STIFFNESS if limit is None else limit
        if np.isfinite(k) and 0 < k.real < top:
            out.append(float(k.real))
    return sorted(set(out))


def gap_samples(edges: Sequence[float]) -> list[float]:
    """A stiffness inside each gap between consecutive crossings (``edges`` from 0 to the top,
    inf where unbounded), where the gap's unstable roots are counted."""
    return [(2.0 * lo if lo > 0 else 1.0) if math.isinf(hi) else (
        0.5 * hi if lo == 0 else math.sqrt(lo * hi)) for lo, hi in itertools.pairwise(edges)]


def damping_slice(damping: float, ks: Sequence[float], edges: Sequence[float],
                  counts: Sequence[int]) -> DampingSlice:
    """The slice at ``damping`` from its crossings and each gap's count: the stable gaps,
    neighbours merged."""
    intervals: list[tuple[float, float]] = []
    for (lo, hi), n in zip(itertools.pairwise(edges), counts, strict=True):
        if n == 0:
            if intervals and intervals[-1][1] == lo:
                intervals[-1] = (intervals[-1][0], hi)
            else:
                intervals.append((lo, hi))
    crossings = tuple(Crossing(math.nan, k, 0) for k in ks)
    return DampingSlice(float(damping), crossings, tuple(intervals), tuple(counts))


def damping_slices(poly: SampledPolynomials, dampings: Sequence[float] | FloatArray
                   ) -> list[DampingSlice]:
    """The stable stiffness intervals at each damping B > 0 (exact crossings, counted gaps)."""
    out = []
    for damping in dampings:
        ks = _crossing_stiffnesses(poly, float(damping))
        limit = poly.limit_at(float(damping))
        top = math.inf if limit is None else limit
        edges = [0.0, *ks, top]
        counts = [poly.count(float(damping), sample).unstable for sample in gap_samples(edges)]
        out.append(damping_slice(float(damping), ks, edges, counts))
    return out


def delay_margin(loop: ContactLoop, damping: float, stiffness: float, top: float
                 ) -> DelayMargin:
    """The smallest delay (s) at which the sampled design is unstable, the delay growing from 0.

    A scan of MARGIN_STEPS_PER_SAMPLE delays per period (at most MARGIN_MAX_STEPS) up to
    ``top``, then bisection on the first unstable step: bounded by counts, so the answer is the
    same on every machine. Where no instability is found, the margin is not determined beyond
    the last delay reached (``searched_to``), never infinite.
    """
    h = loop.controller.sample_period
    assert h is not None
    top = min(top, MAX_DELAY_SAMPLES * h)

    def unstable(t: float) -> bool:
        return not polynomials(loop, t).stable(damping, stiffness)

    if unstable(0.0):
        return DelayMargin(0.0, None, False, (0.0,))
    step = max(h / MARGIN_STEPS_PER_SAMPLE, top / MARGIN_MAX_STEPS)
    if loop.controller.admittance:
        top = min(top, ADMITTANCE_MARGIN_SAMPLES * h)
        step = h / 2
    count = math.floor(top / step * (1 + 1e-12) + 1e-9)
    delays = step * np.arange(1, count + 1)
    first: int | None = None
    if not loop.controller.admittance:
        # In pieces, all of a piece at once, up to the first unstable one: the first pieces
        # short (a scan that ends within a few samples costs a few rows), doubling to
        # SCAN_PIECE.
        start, piece = 0, FIRST_SCAN_PIECE
        while start < delays.size:
            stop = min(start + piece, delays.size)
            verdicts = _stable_at_delays(loop, damping, stiffness, delays, start, stop)
            if not verdicts.all():
                first = start + int(np.argmin(verdicts))
                break
            start, piece = stop, min(2 * piece, SCAN_PIECE)
    else:  # one delay at a time, up to the first unstable one
        first = next((i for i, t in enumerate(delays) if unstable(float(t))), None)
    if first is None:
        return DelayMargin(math.nan, None, False, (math.nan,),
                           searched_to=float(delays[-1]) if delays.size else 0.0)
    edge = _first_crossing(loop, damping, stiffness, float(delays[first]) - step,
                           float(delays[first]))
    return DelayMargin(edge, None, False, (edge,))


def _first_crossing(loop: ContactLoop, damping: float, stiffness: float, lo: float, hi: float
                    ) -> float:
    """The delay in (lo, hi] where the design's largest root |z| reaches 1, lo stable and hi
    not: Brent's method on the spectral radius less one (continuous in the delay), to the
    delay's rounding; the result is the unstable end, as a bisection's would be."""
    from scipy.optimize import brentq

    def excess(t: float) -> float:
        p = np.trim_zeros(polynomials(loop, t).at(damping, stiffness), "f")
        return float(np.max(np.abs(np.roots(p)))) - 1.0 if p.size > 1 else -1.0

    low, high = excess(lo), excess(hi)
    if high < 0 or low >= 0:  # the roots' rounding against the Schur test's verdicts
        return hi if low < 0 else lo
    edge = float(brentq(excess, lo, hi, xtol=1e-15, rtol=1e-12, maxiter=100))
    return edge if not polynomials(loop, edge).stable(damping, stiffness) else min(
        hi, edge * (1 + 1e-13) + 1e-16)


SCAN_PIECE = 64
"""Delays of a scan tested together at most (one Schur-Cohn recursion over the piece)."""
FIRST_SCAN_PIECE = 8
"""Delays of a scan's first piece (then twice as many each piece, up to SCAN_PIECE)."""


def _numerator_rows(loop: ContactLoop, gamma0: FloatArray, gamma1: FloatArray) -> FloatArray:
    """Per fraction f (rows of ``gamma0``, ``gamma1``) and sampled output o, the held input's
    polynomial z N0 + N1 + d det(zI - Phi) (n + 2 coefficients, highest power first;
    :func:`_numerators` with ``_place``'s shifts), all fractions at once: (F, outputs, n + 2)."""
    _, _, den, rows = _loop_discrete(loop)
    size = den.size + 1
    out = np.zeros((gamma0.shape[0], len(rows), size))
    for o, (C, d) in enumerate(rows):
        # N0 = [0, C gamma0] placed one power up, N1 = [0, C gamma1], then d det(zI - Phi).
        out[:, o, 1:size - 1] += gamma0 @ C.T
        out[:, o, 2:] += gamma1 @ C.T
        out[:, o, 1:] += d * den
    return out


def hold_gammas(A: FloatArray, b: FloatArray, h: float, frac: FloatArray
                ) -> tuple[FloatArray, FloatArray]:
    """Gamma0 = int_0^(h-tau) e^{As} ds b and Gamma1 = e^{A(h-tau)} int_0^tau e^{As} ds b, the
    input held before and after kh + tau, for each of many (A, b) (L, n, n) and fractions tau
    (L,), from two batched matrix exponentials (:func:`expm_many`)."""
    n = A.shape[1]
    after = expm_many(hold_matrices(A, b, h - frac))
    before = expm_many(hold_matrices(A, b, frac))
    gamma1 = np.einsum("lij,lj->li", after[:, :n, :n], before[:, :n, n])
    gamma1[frac <= 0] = 0.0
    return after[:, :n, n], gamma1


def _fraction_gammas(loop: ContactLoop, fracs: FloatArray) -> tuple[FloatArray, FloatArray]:
    """:func:`hold_gammas` of ``loop`` at each of ``fracs``."""
    h = loop.controller.sample_period
    assert h is not None
    A, b, _, _ = _loop_discrete(loop)
    return hold_gammas(np.broadcast_to(A, (fracs.size, *A.shape)),
                       np.broadcast_to(b, (fracs.size, *b.shape)), h, fracs)


def _scan_rows(loop: ContactLoop, damping: float, stiffness: float, numerators: FloatArray
               ) -> tuple[FloatArray, FloatArray]:
    """p(z) = z^(m+1) L(z) + Q(z) of the design at any whole delay m, from each fraction's
    :func:`_numerator_rows`: L of the period alone, and Q per fraction with one coefficient
    more than L, highest power first: what :func:`polynomials` builds, split by its shift.

    Torque-based: L = det(zI - Phi), Q = B QB + K QK. Position-based, the impedance filter's
    (B, K) on the delayed force: L = det(zI - Phi) (B (z - 1) + K h z) and Q = h z N_F
    (backward Euler), L = det(zI - Phi) (2 B (z - 1) + K h (z + 1)) and Q = h (z + 1) N_F
    (Tustin), N_F the sensed force's numerator."""
    _, _, den, _ = _loop_discrete(loop)
    if loop.controller.torque_based:
        # outputs: position (K's), velocity (B's)
        return den, damping * numerators[:, 1] + stiffness * numerators[:, 0]
    h = loop.controller.sample_period
    assert h is not None
    size = den.size + 1
    nf = numerators[:, 0]
    up, full = _place(den, size, 1), _place(den, size)  # z det(zI - Phi) and det(zI - Phi)
    shifted = np.zeros((nf.shape[0], size + 1))
    shifted[:, :size] = nf  # z N_F
    if loop.controller.filter == "tustin":
        lead = damping * (2.0 * (up - full)) + stiffness * (h * (up + full))
        plain = np.zeros_like(shifted)
        plain[:, 1:] = nf
        return lead, h * (shifted + plain)
    return damping * (up - full) + stiffness * (h * up), h * shifted


def _stable_at_delays(loop: ContactLoop, damping: float, stiffness: float, delays: FloatArray,
                      start: int = 0, stop: int | None = None) -> np.ndarray:
    """Whether the design is stable at each of ``delays[start:stop]``, all at once:
    p(z) = z^(m+1) L(z) + Q(z) (:func:`_scan_rows`), each row padded to the piece's largest
    m. ``delays`` whole steps of h / n (the scan's grid) take their fractions' parts from
    powers of one exponential (:func:`_grid_gammas`); any other delays are split each on its
    own, their fractions' hold integrals batched. Torque- and position-based loops (the
    admittance law's polynomial is built otherwise)."""
    assert not loop.controller.admittance
    h = loop.controller.sample_period
    assert h is not None
    delays = np.asarray(delays, dtype=float)
    per_sample = h / float(delays[0]) if delays.size else 0.0
    if delays.size and abs(per_sample - round(per_sample)) < 1e-9 and np.allclose(
            delays, delays[0] * np.arange(1, delays.size + 1), rtol=1e-12, atol=0.0):
        # Whole steps of h / n: each fraction one of n values, exactly (and computed once).
        n = round(per_sample)
        index = np.arange(1, delays.size + 1)[start:stop]
        whole, slot = index // n, index % n
        gamma0, gamma1 = _grid_gammas(loop, n)
        used, which = np.unique(slot, return_inverse=True)
        numerators = _numerator_rows(loop, gamma0[used], gamma1[used])
    else:
        whole, fracs = split_delays(delays[start:stop], h)
        used, which = np.unique(fracs, return_inverse=True)
        numerators = _numerator_rows(loop, *_fraction_gammas(loop, used))
    lead, q = _scan_rows(loop, damping, stiffness, numerators)
    largest = int(whole.max())
    # z^(largest - m) p_m(z), highest power first: L(z) leads, then Q(z) shifted by m, the
    # padding only roots at z = 0.
    rows = np.zeros((whole.size, lead.size + largest + 1))
    rows[:, :lead.size] = lead
    cols = whole[:, None] + np.arange(q.shape[1])[None, :]
    rows[np.arange(whole.size)[:, None], cols] += q[which]
    return schur_stable_rows(rows)


def crossing_curves(poly: SampledPolynomials, points: int = 4000
                    ) -> list[tuple[FloatArray, FloatArray]]:
    """The crossing curve (B(theta), K(theta)) for theta in (0, pi), where p(e^{j theta}) = 0
    is two real equations linear in (B, K) (for plotting)."""
    theta = np.linspace(0.0, math.pi, points + 2)[1:-1]
    z = np.exp(1j * theta)
    v0, vb, vk = (np.polyval(c, z) for c in (poly.p0, poly.pb, poly.pk))
    det = vb.real * vk.imag - vk.real * vb.imag
    with np.errstate(divide="ignore", invalid="ignore"):
        b = (-v0.real * vk.imag + vk.real * v0.imag) / det
        k = (-vb.real * v0.imag + v0.real * vb.imag) / det
    keep = np.isfinite(b) & np.isfinite(k) & (b > 0)
    return [(np.where(keep, b, np.nan), np.where(keep, k, np.nan))]


__all__ = [
    "MAX_DELAY_SAMPLES",
    "SampledPolynomials",
    "SampledRootCount",
    "crossing_curves",
    "damping_slices",
    "delay_margin",
    "polynomials",
]
