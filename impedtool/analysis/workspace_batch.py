"""The workspace's torque-based sampled loops judged many at a time.

:func:`batch_margins` gives, for many loops of one controller (period, delay), what
:func:`impedtool.analysis.workspace.pose_margins` gives for each: the design's stiffness slice
at its damping, its root count at the nominal delay and its sampled delay margin. The same
polynomials as :mod:`impedtool.analysis.stability.sampled` (p(z) = z^(m+1) D(z) + B QB(z) +
K QK(z), the fraction's hold integrals exact, the scan's from powers of one matrix
exponential), with the matrix exponentials, Schur-Cohn recursions and companion eigenvalues of
all loops computed together; the delay margin's edge is refined by the Illinois method on the
spectral radius instead of Brent's (the same root, to rounding). A test holds the two paths
equal to 1e-9.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from impedtool.analysis.stability import sampled
from impedtool.analysis.stability.analysis import (
    MAX_DELAY_PHASE,
    DesignMargins,
    PlanePoint,
    StabilityOptions,
    design_margins,
)
from impedtool.analysis.stability.boundary import DampingSlice, DelayMargin
from impedtool.analysis.stability.models import _torque_scales, limit_at, torque_stiffness_limit
from impedtool.core.arrays import FloatArray
from impedtool.core.records import ContactLoop, Impedance


def batchable(loops: Sequence[ContactLoop]) -> bool:
    """Loops this module takes: torque-based, sampled, one period and delay, no series
    compliance (so each plant is of the second order: the arm's inertia is positive)."""
    if not loops:
        return False
    first = loops[0]
    control = first.controller
    if not (control.torque_based and control.sampled):
        return False
    return all(loop.controller == control and loop.arm.delay == first.arm.delay
               and loop.end_effector.series_stiffness is None
               and loop.arm.inertia + loop.environment.inertia + loop.end_effector.added_inertia
               > 0 for loop in loops)


class _Loops:
    """The loops' period-only parts, stacked: (A, b), det(zI - Phi) and the adjugate rows."""

    def __init__(self, loops: Sequence[ContactLoop]) -> None:
        # sampled._plant's torque-based loop without series compliance, for all loops at once:
        # den(s) = (J + Je + Ja) s^2 + (b + Be) s + Ke, outputs position 1 / den and velocity
        # s / den; the controllable canonical form of sampled._state_space.
        L = len(loops)
        self.h = h = float(loops[0].controller.sample_period or 0.0)
        self.n = n = 2
        stiff = np.array([loop.environment.stiffness for loop in loops])
        damp = np.array([loop.arm.damping + loop.environment.damping for loop in loops])
        lead = np.array([loop.arm.inertia + (loop.environment.inertia
                                            + loop.end_effector.added_inertia)
                         for loop in loops])
        self.A = np.zeros((L, n, n))
        self.A[:, 0, 1] = 1.0
        self.A[:, 1, 0] = -(stiff / lead)
        self.A[:, 1, 1] = -(damp / lead)
        self.b = np.zeros((L, n))
        self.b[:, 1] = 1.0
        c = np.zeros((L, 2, n))  # per output o (0 position, 1 velocity): c_o
        c[:, 0, 0] = 1.0 / lead
        c[:, 1, 1] = 1.0 / lead
        self.d = np.zeros((L, 2))
        # sampled._loop_discrete: Phi = e^{A h}, det(zI - Phi) by Faddeev-LeVerrier, and the
        # rows C[o][k] = c_o^T B_k of the adjugate.
        phi = sampled.expm_many(sampled.hold_matrices(self.A, self.b, np.full(L, h)))[:, :n, :n]
        eye = np.eye(n)
        den = np.empty((L, n + 1))
        den[:, 0] = 1.0
        work = np.zeros_like(phi)
        for k in range(1, n + 1):
            work = phi @ work + den[:, k - 1, None, None] * eye
            den[:, k] = -np.trace(phi @ work, axis1=1, axis2=2) / k
        self.den = den
        blocks = [np.broadcast_to(eye, phi.shape)]
        for k in range(1, n):
            blocks.append(phi @ blocks[-1] + den[:, k, None, None] * eye)
        self.C = np.stack([np.einsum("loj,ljm->lom", c, block) for block in blocks], axis=2)

    def q(self, gamma0: FloatArray, gamma1: FloatArray, damping: FloatArray,
          stiffness: FloatArray) -> FloatArray:
        """B QB + K QK per loop (n + 2 coefficients, highest power first)."""
        n = self.n
        n0 = np.einsum("lokj,lj->lok", self.C, gamma0)  # (L, 2, n)
        n1 = np.einsum("lokj,lj->lok", self.C, gamma1)
        q = np.zeros((len(self.A), 2, n + 2))
        # _place(n0, n+2, 1): n0 (with its leading zero, n + 1 long) at [0 : n + 1].
        q[:, :, 1:n + 1] += n0
        q[:, :, 2:n + 2] += n1
        q[:, :, 1:] += self.d[:, :, None] * self.den[:, None, :]
        return np.asarray(damping[:, None] * q[:, 1] + stiffness[:, None] * q[:, 0])

    def rows(self, whole: np.ndarray, q: FloatArray, largest: int) -> FloatArray:
        """z^(largest - m) p_m(z) per loop (highest power first, no free leading slot)."""
        n = self.n
        out = np.zeros((len(q), n + largest + 2))
        out[:, :n + 1] = self.den
        for i, m in enumerate(whole):
            out[i, m:m + n + 2] += q[i]
        return out


def _roots(rows: FloatArray) -> np.ndarray:
    """The roots of each row's polynomial (monic leading coefficient assumed nonzero), as
    np.roots finds them: the eigenvalues of the companion matrix, all rows at once."""
    lead = rows[:, 0]
    coeffs = np.asarray(rows[:, 1:] / lead[:, None])
    d = coeffs.shape[1]
    if d == 0:
        return np.zeros((len(rows), 0), dtype=complex)
    comp = np.zeros((len(rows), d, d))
    comp[:, 0, :] = -coeffs
    if d > 1:
        comp[:, 1:, :-1] = np.eye(d - 1)
    return np.asarray(np.linalg.eigvals(comp))


def batch_margins(loops: Sequence[ContactLoop], designs: Sequence[Impedance],
                  options: StabilityOptions) -> list[DesignMargins]:
    """:func:`impedtool.analysis.workspace.pose_margins` of every loop (see the module's
    note); the loops must be :func:`batchable`."""
    data = _Loops(loops)
    L, n, h = len(loops), data.n, data.h
    delay = loops[0].arm.delay
    whole, frac = sampled.split_delay(delay, h)
    damping = np.array([float(d.damping or 0.0) for d in designs])
    stiffness = np.array([float(d.stiffness or 0.0) for d in designs])
    fracs = np.full(L, frac)
    gamma0, gamma1 = sampled.hold_gammas(data.A, data.b, h, fracs)
    # The nominal delay's p(z) = z^(m+1) D + B QB + K QK, as three coefficient arrays.
    zero = np.zeros(L)
    qb = data.q(gamma0, gamma1, np.ones(L), zero)
    qk = data.q(gamma0, gamma1, zero, np.ones(L))
    size = n + whole + 2
    p0 = np.zeros((L, size))
    p0[:, :n + 1] = data.den
    pb = np.zeros((L, size))
    pk = np.zeros((L, size))
    pb[:, whole:whole + n + 2] = qb
    pk[:, whole:whole + n + 2] = qk
    limits = [torque_stiffness_limit(loop, delay) for loop in loops]
    slices = _slices(p0, pb, pk, damping, limits)
    design_rows = p0 + damping[:, None] * pb + stiffness[:, None] * pk
    roots = _roots(design_rows)
    mags = np.abs(roots)
    counts = []
    for i in range(L):
        top = roots[i][int(np.argmax(mags[i]))] if roots.shape[1] else complex(-math.inf)
        with np.errstate(divide="ignore"):
            s = complex(np.log(complex(top))) / h if roots.shape[1] else complex(-math.inf)
        counts.append(sampled.SampledRootCount(int(np.sum(mags[i] >= 1.0)), s))
    # The delay margin's reach, as contact_model's frequency scale gives it (its coefficients
    # are not needed: the margins below are computed here).
    tops = [MAX_DELAY_PHASE / _torque_scales(loop.arm, loop.environment,
                                             loop.end_effector.added_inertia)[0]
            for loop in loops]
    margins = _delay_margins(data, damping, stiffness, tops)
    for i, margin in enumerate(margins):
        if margin is None:  # a scan off the h / 8 grid: the per-loop path
            margins[i] = sampled.delay_margin(loops[i], float(damping[i]),
                                              float(stiffness[i]), tops[i])
    out = []
    for i in range(L):
        point = PlanePoint(float(damping[i]), float(stiffness[i]))
        out.append(design_margins(None, point, slices[i], options, delay, margins[i],
                                  count=counts[i], delays=(delay,)))
    return out


def _polymul_rows(a: FloatArray, b: FloatArray) -> FloatArray:
    """np.polymul of each row of ``a`` by the same row of ``b`` (rows of one length)."""
    L, S = a.shape
    out = np.zeros((L, 2 * S - 1))
    for j in range(S):
        out[:, j:j + S] += a * b[:, j:j + 1]
    return out


def _polyval_rows(p: FloatArray, z: np.ndarray) -> np.ndarray:
    """np.polyval of each row of ``p`` at each of the same row's points ``z`` (L, R)."""
    out = np.zeros(z.shape, dtype=complex)
    for j in range(p.shape[1]):
        out = out * z + p[:, j:j + 1]
    return out


def _slices(p0: FloatArray, pb: FloatArray, pk: FloatArray, damping: FloatArray,
            limits: list[tuple[float, float] | None]) -> list[DampingSlice]:
    """:func:`sampled.damping_slices` at each loop's own damping."""
    L = len(p0)
    q = p0 + damping[:, None] * pb
    crossing = _polymul_rows(q, pk[:, ::-1]) - _polymul_rows(pk, q[:, ::-1])
    # np.trim_zeros(r, "f") of each row: its leading zeros dropped.
    nonzero = crossing != 0
    starts = np.where(nonzero.any(axis=1), np.argmax(nonzero, axis=1), crossing.shape[1])
    found: dict[int, np.ndarray] = {}
    # Grouped by length: the companion eigenvalues of each group at once.
    for first in np.unique(starts):
        members = np.flatnonzero(starts == first)
        if crossing.shape[1] - first > 1:
            roots = _roots(crossing[members, first:])
            found.update(zip(members.tolist(), roots, strict=True))
        else:
            found.update((member, np.zeros(0, dtype=complex)) for member in members.tolist())
    # Each loop's candidate crossings z = +-1 and its roots near the circle (on the circle),
    # padded with NaN to one width, and the stiffness -q(z) / pk(z) at each.
    width = 2 + max((r.size for r in found.values()), default=0)
    points = np.full((L, width), np.nan, dtype=complex)
    points[:, 0], points[:, 1] = 1.0, -1.0
    for i in range(L):
        roots = found[i]
        near = roots[(np.abs(np.abs(roots) - 1.0) < sampled.UNIT_CIRCLE_TOLERANCE)
                     & (roots.imag >= 0)]
        points[i, 2:2 + near.size] = near / np.abs(near)
    den = _polyval_rows(pk, points)
    with np.errstate(all="ignore"):
        k_all = -_polyval_rows(q, points) / den
    ks_all: list[list[float]] = []
    for i in range(L):
        limit = limit_at(limits[i], float(damping[i]))
        top = sampled.MAX_STIFFNESS if limit is None else limit
        k = k_all[i]
        keep = ~np.isnan(points[i].real) & (den[i] != 0) & np.isfinite(k) & (k.real > 0) & (
            k.real < top)
        ks_all.append(sorted({float(v) for v in k.real[keep]}))
    # The unstable roots between consecutive crossings, every sample of every loop at once.
    samples: list[tuple[int, float]] = []
    edges_all = []
    for i in range(L):
        limit = limit_at(limits[i], float(damping[i]))
        top = math.inf if limit is None else limit
        edges = [0.0, *ks_all[i], top]
        edges_all.append(edges)
        samples += [(i, sample) for sample in sampled.gap_samples(edges)]
    rows = np.array([q[i] + k * pk[i] for i, k in samples])
    counted = np.sum(np.abs(_roots(rows)) >= 1.0, axis=1)
    out = []
    at = 0
    for i in range(L):
        gaps = len(edges_all[i]) - 1
        counts = [int(c) for c in counted[at:at + gaps]]
        at += gaps
        out.append(sampled.damping_slice(float(damping[i]), ks_all[i], edges_all[i], counts))
    return out


def _delay_margins(data: _Loops, damping: FloatArray, stiffness: FloatArray,
                   tops: list[float]) -> list[DelayMargin | None]:
    """:func:`sampled.delay_margin` of every loop: the scan on the grid h / 8 (all loops'
    delays of a piece tested together), then the Illinois method on the spectral radius."""
    L, n, h = len(damping), data.n, data.h
    per = sampled.MARGIN_STEPS_PER_SAMPLE
    reach = np.array([min(t, sampled.MAX_DELAY_SAMPLES * h) for t in tops])
    step = np.maximum(h / per, reach / sampled.MARGIN_MAX_STEPS)
    out: list[DelayMargin | None] = [None] * L
    # Unstable with no delay: margin 0.
    zeros = np.zeros(L)
    g0, g1 = sampled.hold_gammas(data.A, data.b, h, zeros)
    q0 = data.q(g0, g1, damping, stiffness)
    at_zero = sampled.schur_stable_rows(data.rows(np.zeros(L, dtype=int), q0, 0))
    for i in range(L):
        if not at_zero[i]:
            out[i] = DelayMargin(0.0, None, False, (0.0,))
    # The scan's grid: fraction j h / per from powers of one exponential per loop.
    E1 = sampled.expm_many(sampled.hold_matrices(data.A, data.b, np.full(L, h / per)))
    powers = [np.broadcast_to(np.eye(n + 1), E1.shape).copy(), E1]
    for _ in range(2, per + 1):
        powers.append(powers[-1] @ E1)
    grid_q = []
    for j in range(per):
        after = powers[per - j]
        gamma0 = after[:, :n, n]
        gamma1 = (np.einsum("lij,lj->li", after[:, :n, :n], powers[j][:, :n, n]) if j
                  else np.zeros((L, n)))
        grid_q.append(data.q(gamma0, gamma1, damping, stiffness))
    grid = np.array(grid_q)  # (per, L, n + 2)
    counts = [math.floor(r / s * (1 + 1e-12) + 1e-9) for r, s in zip(reach, step, strict=True)]
    on_grid = [abs(s - h / per) <= 1e-12 * h for s in step]
    first: dict[int, int] = {}
    active = [i for i in range(L) if out[i] is None and on_grid[i]]
    piece = sampled.SCAN_PIECE
    largest_count = max((counts[i] for i in active), default=0)
    for start in range(0, largest_count, piece):
        active = [i for i in active if i not in first and start < counts[i]]
        if not active:
            break
        stop = start + piece
        loop_of = np.concatenate([np.full(min(stop, counts[i]) - start, i) for i in active])
        k_of = np.concatenate([np.arange(start + 1, min(stop, counts[i]) + 1) for i in active])
        wholes = k_of // per
        rows = np.zeros((len(k_of), n + int(wholes.max()) + 2))
        rows[:, :n + 1] = data.den[loop_of]
        # Each row's Q at its own whole delay: z^(largest - m) p_m(z).
        cols = wholes[:, None] + np.arange(n + 2)[None, :]
        rows[np.arange(len(k_of))[:, None], cols] += grid[k_of % per, loop_of]
        ok = sampled.schur_stable_rows(rows)
        for i, k in zip(loop_of[~ok], k_of[~ok], strict=True):
            if int(i) not in first:  # rows come in increasing k within each loop
                first[int(i)] = int(k)
    for i in range(L):
        if out[i] is not None:
            continue
        if not on_grid[i]:
            continue  # left to the per-loop path by the caller
        if i not in first:
            searched = float(step[i] * counts[i]) if counts[i] else 0.0
            out[i] = DelayMargin(math.nan, None, False, (math.nan,), searched_to=searched)
    refine = [i for i in range(L) if out[i] is None and i in first]
    if refine:
        edges = _illinois(data, damping, stiffness, refine,
                          np.array([step[i] * (first[i] - 1) for i in refine]),
                          np.array([step[i] * first[i] for i in refine]))
        for i, edge in zip(refine, edges, strict=True):
            out[i] = DelayMargin(float(edge), None, False, (float(edge),))
    return out


RADIUS_BUCKET = 4
"""Whole delays (samples) of one companion call in :func:`_radius`."""


def _radius(data: _Loops, damping: FloatArray, stiffness: FloatArray, members: list[int],
            delays: FloatArray) -> FloatArray:
    """Each member loop's largest root |z| at its own delay."""
    h, n = data.h, data.n
    whole, frac = sampled.split_delays(delays, h)
    sub = _Loops.__new__(_Loops)
    sub.A, sub.b, sub.den = data.A[members], data.b[members], data.den[members]
    sub.C, sub.d, sub.h, sub.n = data.C[members], data.d[members], h, n
    g0, g1 = sampled.hold_gammas(sub.A, sub.b, h, frac)
    q = sub.q(g0, g1, damping[members], stiffness[members])
    out = np.empty(len(members))
    # Loops of nearby whole delays together, each row z^(top - m) p_m(z) (its added roots at
    # 0 leave the largest |z| as it is): few companion calls, none much larger than it needs.
    bucket = (whole + RADIUS_BUCKET - 1) // RADIUS_BUCKET
    for b in np.unique(bucket):
        same = np.flatnonzero(bucket == b)
        top = int(whole[same].max())
        rows = np.zeros((len(same), n + top + 2))
        rows[:, :n + 1] = sub.den[same]
        cols = whole[same][:, None] + np.arange(n + 2)[None, :]
        rows[np.arange(len(same))[:, None], cols] += q[same]
        out[same] = np.max(np.abs(_roots(rows)), axis=1)
    return out


def _illinois(data: _Loops, damping: FloatArray, stiffness: FloatArray, members: list[int],
              lo: FloatArray, hi: FloatArray, iterations: int = 100) -> FloatArray:
    """The delay in (lo, hi] of each member where its largest |z| reaches 1 (lo stable, hi
    not), by the Illinois method, to the delay's rounding; the unstable end is returned."""
    f_lo = _radius(data, damping, stiffness, members, lo) - 1.0
    f_hi = _radius(data, damping, stiffness, members, hi) - 1.0
    start_lo = lo.copy()
    wrong_end = f_lo >= 0  # the roots' rounding against the Schur test, as Brent's caller
    lo, hi = lo.copy(), hi.copy()
    done = (f_hi < 0) | wrong_end
    side = np.zeros(len(members))
    for _ in range(iterations):
        width = hi - lo
        done |= width <= 1e-15 + 1e-12 * np.abs(hi)
        if done.all():
            break
        t = np.where(done, hi, hi - f_hi * width / np.where(f_hi - f_lo != 0, f_hi - f_lo, 1))
        t = np.clip(t, lo + 0.0, hi)
        f_t = _radius(data, damping, stiffness, members, t) - 1.0
        # |z| within rounding of 1: t is the edge (a bracket end may stay far in this method).
        converged = (np.abs(f_t) <= 1e-13) & ~done
        hi = np.where(converged, t, hi)
        done |= converged
        up = (f_t >= 0) & ~done
        down = (f_t < 0) & ~done
        hi = np.where(up, t, hi)
        f_hi = np.where(up, f_t, f_hi)
        f_lo = np.where(up & (side == 1), f_lo / 2, f_lo)
        lo = np.where(down, t, lo)
        f_lo = np.where(down, f_t, f_lo)
        f_hi = np.where(down & (side == -1), f_hi / 2, f_hi)
        side = np.where(up, 1, np.where(down, -1, side))
    return np.where(wrong_end, start_lo, hi)
