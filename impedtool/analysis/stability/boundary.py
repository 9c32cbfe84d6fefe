"""Exact stability boundaries in the (B, K) plane, stiffness and delay margins.

Method (D-subdivision, stability crossing curves): a root of f(s; u) crosses the
imaginary axis at s = j w exactly when u = B j w + K solves f(j w; u) = 0, a
polynomial of degree 1 or 2 in u. Each solution branch u(w) traces a curve
K = Re u(w), B = Im u(w) / w; at w = 0 a real root crosses where
f(0; K) = 0, a line of constant K. For a given B the crossings are the w where
Im u(w) = B w, found on a frequency grid and refined by vectorised bisection to
machine precision. Between consecutive crossings the number of right-half-plane
roots is constant; it is counted once per B by spectral discretisation
(:mod:`impedtool.analysis.stability.spectral`) and carried across each crossing by the
crossing direction sign Re(ds/dK) = -Re(f_K / f_s) at s = j w.

The delay margin of a design uses the same idea with z = exp(-j w T): at s = j w
the equation is a polynomial in z whose roots on |z| = 1 give the crossing delays
T = (-arg z + 2 pi n)/w, the smallest of which is the margin.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, overload

import numpy as np
from numpy.polynomial import polynomial as P
from numpy.typing import NDArray

from impedtool.analysis.stability.models import LoopModel
from impedtool.analysis.stability.quasipoly import NeutralTypeError, compose
from impedtool.analysis.stability.spectral import RootCount, count_unstable
from impedtool.core.arrays import FloatArray
from impedtool.core.parallel import Progress, default_jobs, parallel_map

ComplexArray = NDArray[Any]

MAX_GRID = 400_000


def root_count(model: LoopModel, damping: float, stiffness: float,
               delays: Sequence[float] | None = None) -> RootCount:
    """Right-half-plane roots of the closed loop at one impedance (B, K)."""
    f = compose(model.coefficients, damping, stiffness)
    return count_unstable(f.at(model.delays if delays is None else delays))


def _u_coefficients(model: LoopModel, omega: FloatArray) -> list[ComplexArray]:
    s = 1j * omega
    return [c(s) for c in model.numeric]


def _solve_u(coeffs: list[ComplexArray]) -> ComplexArray:
    """Solutions u of sum_m u^m C_m = 0 at each frequency: shape (branches, n)."""
    if len(coeffs) == 2:
        c0, c1 = coeffs
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.asarray([-c0 / c1])
    c0, c1, c2 = coeffs
    if np.all(c0 == 0):
        # The trivial factor u: only the non-trivial branch crosses with B, K > 0.
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.asarray([-c1 / c2])
    root = np.sqrt(c1 * c1 - 4.0 * c2 * c0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray([(-c1 + root) / (2.0 * c2), (-c1 - root) / (2.0 * c2)])


def _track(branches: ComplexArray) -> ComplexArray:
    """Reorder two branches along the grid so that each stays continuous: the swap at each
    step is the running parity of the raw steps where crossing over is the closer match."""
    if branches.shape[0] < 2:
        return branches
    a, c = branches[0], branches[1]
    with np.errstate(invalid="ignore"):
        straight = np.abs(a[1:] - a[:-1]) + np.abs(c[1:] - c[:-1])
        crossed = np.abs(c[1:] - a[:-1]) + np.abs(a[1:] - c[:-1])
    swap = np.concatenate([[False], np.cumsum(crossed < straight) % 2 == 1])
    return np.stack([np.where(swap, c, a), np.where(swap, a, c)])


def frequency_grid(model: LoopModel, damping_min: float, log_points: int = 6000,
                   phase_step: float = math.pi / 32.0,
                   damping_max: float | None = None) -> FloatArray:
    """Frequencies (rad/s) fine enough for every crossing with B >= damping_min.

    Log-spaced from 1e-4 to 1e3 times the loop's frequency scale, then, since a
    crossing needs |u(w)| >= B w, extended linearly up to sup|u| / B_min with a
    step that resolves the delay's phase (pi/32 per tau_max). For a model with a stiffness
    limit K_lim, only up to where |u(w)| <= 2 (K_lim + B_max w), since |u| = |K + j B w|
    at a crossing.
    """
    w0 = model.frequency_scale
    low = np.geomspace(1e-4 * w0, 1e3 * w0, log_points)
    u = _solve_u(_u_coefficients(model, low))
    if model.stiffness_limit is not None:
        b_top = damping_max if damping_max is not None else damping_min
        limit = model.limit_at(b_top)
        assert limit is not None
        reach = np.any(np.abs(u) <= 2.0 * (limit + b_top * low), axis=0)
        top = float(low[np.nonzero(reach)[0].max()] * 1.1) if np.any(reach) else float(low[0])
        if top <= low[-1]:
            return low[low <= top]
        tau = max(model.delays) if model.delays else 0.0
        step = phase_step / tau if tau > 0 else low[-1] * 0.01
        count = int(min((top - low[-1]) / step, MAX_GRID))
        return np.concatenate([low, np.linspace(low[-1], top, max(count, 2))[1:]])
    finite = np.abs(u[np.isfinite(u)])
    u_sup = float(finite.max()) if finite.size else 0.0
    top = min(4.0 * u_sup / damping_min if damping_min > 0 else low[-1], 1e9 * w0)
    tau = max(model.delays) if model.delays else 0.0
    if top <= low[-1]:
        return low
    step = phase_step / tau if tau > 0 else low[-1] * 0.01
    count = int(min((top - low[-1]) / step, MAX_GRID))
    return np.concatenate([low, np.linspace(low[-1], top, max(count, 2))[1:]])


@dataclass(frozen=True)
class Crossing:
    omega: float
    stiffness: float
    direction: int
    """Change in the unstable-root count when K increases through this crossing."""


@dataclass(frozen=True)
class DampingSlice:
    """Everything known along the line of constant damping B."""

    damping: float
    crossings: tuple[Crossing, ...]
    stable_intervals: tuple[tuple[float, float], ...]
    """Intervals (K_lo, K_hi) of stable stiffness, K_hi = inf when unbounded."""
    counts: tuple[int, ...]
    """Unstable-root count in each gap between crossings, lowest K first."""

    @property
    def stiffness_min(self) -> float | None:
        """The lowest stable K (0 when K -> 0+ is stable); None when no K is stable."""
        return self.stable_intervals[0][0] if self.stable_intervals else None


def _bisect_crossings(model: LoopModel, lo: FloatArray, hi: FloatArray, damping: FloatArray,
                      g_lo: FloatArray, ref_lo: ComplexArray, ref_hi: ComplexArray,
                      iterations: int = 48) -> tuple[FloatArray, ComplexArray]:
    """Vectorised bisection of Im u_b(w) - B w = 0 on brackets [lo, hi]."""
    lo, hi, g_lo = lo.copy(), hi.copy(), g_lo.copy()
    ref_lo, ref_hi = ref_lo.copy(), ref_hi.copy()
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        # A bracket around an undamped pole meets u = inf: it ends on a non-finite point,
        # which _genuine rejects.
        return _bisect(model, lo, hi, damping, g_lo, ref_lo, ref_hi, iterations)


def _bisect(model: LoopModel, lo: FloatArray, hi: FloatArray, damping: FloatArray,
            g_lo: FloatArray, ref_lo: ComplexArray, ref_hi: ComplexArray,
            iterations: int) -> tuple[FloatArray, ComplexArray]:
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        u_all = _solve_u(_u_coefficients(model, mid))
        guess = 0.5 * (ref_lo + ref_hi)
        if u_all.shape[0] == 1:
            u_mid = u_all[0]
        else:
            pick = np.argmin(np.abs(u_all - guess[None, :]), axis=0)
            u_mid = u_all[pick, np.arange(mid.size)]
        g_mid = u_mid.imag - damping * mid
        left = np.sign(g_mid) == np.sign(g_lo)
        lo = np.where(left, mid, lo)
        g_lo = np.where(left, g_mid, g_lo)
        ref_lo = np.where(left, u_mid, ref_lo)
        hi = np.where(left, hi, mid)
        ref_hi = np.where(left, ref_hi, u_mid)
    omega = 0.5 * (lo + hi)
    return omega, 0.5 * (ref_lo + ref_hi)


def _zero_frequency_crossings(model: LoopModel) -> list[float]:
    """Stiffnesses K > 0 at which a real root crosses at s = 0: f(0; K) = 0.

    Their direction is not carried; the gaps next to them are counted directly.
    """
    c = [complex(q(0.0, model.delays)).real for q in model.coefficients]
    if not any(c[1:]):
        return []
    roots = np.atleast_1d(P.polyroots(c))
    return [float(k.real) for k in roots if abs(k.imag) <= 1e-9 * (1 + abs(k)) and k.real > 0]


def damping_slices(model: LoopModel, dampings: Sequence[float] | FloatArray,
                   grid: FloatArray | None = None,
                   progress: Callable[[int, int], None] | None = None
                   ) -> Sequence[DampingSlice]:
    """The stable stiffness intervals for each damping B > 0 (exact crossings, counted regions).

    The crossing curves are computed once over frequency and split into pieces on which
    B(w) = Im u(w) / w is monotone; a damping's crossings are then a sorted search on each piece
    that spans it and a few regula-falsi steps, whatever the number of dampings. The unstable
    count is carried up each line across its crossings by their direction, from the count
    below the lowest crossing, which changes with B only where a curve passes K = 0: it is
    counted once per such interval of B. A few lines are counted directly as a check; where
    any disagrees (or a count would turn negative), every line is counted directly instead
    (:func:`damping_slices_direct`).
    """
    b = np.asarray(dampings, dtype=float)
    if b.size == 0:
        return []
    if np.any(~(b > 0)):
        raise ValueError("damping values must be positive (B = 0 is the neutral edge)")
    omega = _phase_resolved(model, frequency_grid(model, float(b.min()),
                                                  damping_max=float(b.max()))) \
        if grid is None else grid
    curves = _CrossingCurves(model, omega)
    crossings = curves.crossing_arrays(b)
    slices: Sequence[DampingSlice] | None = _label_carried(model, b, crossings, curves,
                                                           progress)
    if slices is None:
        # On the grid refined where u jumps: on the coarser one the line-by-line search misses
        # pairs of crossings that one step spans (a resonance of the load).
        slices = damping_slices_direct(model, b, grid=curves.omega, progress=progress)
    if progress is not None:
        progress(len(b), len(b))
    return slices


def _phase_resolved(model: LoopModel, omega: FloatArray,
                    phase_step: float = math.pi / 32.0) -> FloatArray:
    """The grid with points added wherever a step turns the delay's phase by more than
    ``phase_step`` (the log-spaced part at high frequency), so that u(w) is continuous from
    point to point except at its true poles; at most MAX_GRID points."""
    tau = max(model.delays) if model.delays else 0.0
    if tau <= 0 or omega.size < 2:
        return omega
    steps = np.diff(omega)
    pieces = np.maximum(np.ceil(steps * tau / phase_step).astype(int), 1)
    total = int(pieces.sum())
    if total > MAX_GRID:
        pieces = np.maximum((pieces * (MAX_GRID / total)).astype(int), 1)
    if np.all(pieces == 1):
        return omega
    starts = np.repeat(omega[:-1], pieces)
    widths = np.repeat(steps / pieces, pieces)
    offsets = np.arange(int(pieces.sum())) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    return np.concatenate([starts + offsets * widths, omega[-1:]])


CHECK_LINES = 6
"""Dampings whose every gap is also counted directly, to check the carried counts."""
REFINE_LEVELS = 4
"""How many times a grid step across which u jumps is divided in 32 before the curves are
split into pieces."""


class _CrossingCurves:
    """The crossing curves u_b(w) of a model on a frequency grid, split into pieces on which
    B(w) = Im u / w is monotone (continuous intervals), and the intervals where u jumps
    (a pole, a branch cut, u through 0), which are searched per damping as before."""

    def __init__(self, model: LoopModel, omega: FloatArray) -> None:
        self.model = model
        # Where u jumps between grid points it is resolved further (a resonance of an undamped
        # environment sweeps u through thousands of N/m within one step): up to REFINE_LEVELS
        # times 32 points in each such step. What still jumps is a true pole or u through 0.
        u = self._curves(omega)
        for _ in range(REFINE_LEVELS):
            jumping = np.zeros(omega.size - 1, dtype=bool)
            for ub in u:
                jumping |= _jumps(ub)
            where = np.nonzero(jumping)[0]
            if where.size == 0 or omega.size + 31 * where.size > MAX_GRID:
                break
            inserted = (omega[where, None] + (omega[where + 1] - omega[where])[:, None]
                        * np.arange(1, 32)[None, :] / 32.0).ravel()
            omega = np.sort(np.concatenate([omega, inserted]))
            u = self._curves(omega)
        # Where B(w) turns between two grid points, a damping between the grid's largest value
        # and the true one meets the curve twice inside one step, which no search of the grid
        # finds (a fold near K = 0 of a loop with a long delay): each turn is found and put
        # in the grid, so that the pieces end where B(w) truly turns.
        turns = _turning_points(model, omega, u)
        if turns.size and omega.size + turns.size <= MAX_GRID:
            omega = np.unique(np.concatenate([omega, turns]))
            u = self._curves(omega)
        self.omega = omega
        self.u = u
        # (branch, first index, last index, increasing) of each monotone piece.
        self.pieces: list[tuple[int, int, int, bool]] = []
        self.jumps: list[tuple[int, int]] = []  # (branch, interval index)
        for br in range(u.shape[0]):
            bw, good, jump = _branch_steps(u[br], omega)
            self.jumps.extend((br, int(i)) for i in np.nonzero(good & jump)[0])
            clean = good & ~jump
            # Runs of clean intervals, each split where B(w) turns.
            step = np.sign(np.diff(bw))
            i = 0
            n = clean.size
            while i < n:
                if not clean[i]:
                    i += 1
                    continue
                j = i
                while j + 1 < n and clean[j + 1]:
                    j += 1
                # intervals i..j are clean: points i..j+1
                first = i
                for t in range(i + 1, j + 1):
                    if step[t] != step[t - 1] and step[t] != 0:
                        self.pieces.append((br, first, t, bool(bw[t] > bw[first])))
                        first = t
                self.pieces.append((br, first, j + 1, bool(bw[j + 1] > bw[first])))
                i = j + 1
        self.bw = u.imag / omega[None, :]

    def _curves(self, omega: FloatArray) -> ComplexArray:
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            return _track(_solve_u(_u_coefficients(self.model, omega)))

    def stiffness_zero_passages(self) -> tuple[FloatArray, NDArray[np.int_]]:
        """The dampings B > 0 at which a curve passes K = 0 (Re u = 0), each bisected on the
        frequency to machine precision: where the count below the lowest crossing changes;
        and by how much it changes as B increases through each (+2 or -2: the root pair on
        the axis there moves right or left, the sign of Re(ds/dB) at K = 0)."""
        dampings, directions = [], []
        for br in range(self.u.shape[0]):
            k = self.u[br].real
            with np.errstate(invalid="ignore"):
                change = np.nonzero((np.sign(k[:-1]) * np.sign(k[1:]) < 0)
                                    & np.isfinite(self.u[br, :-1]) & np.isfinite(self.u[br, 1:]))[0]
            if change.size == 0:
                continue
            lo, hi = self.omega[change].copy(), self.omega[change + 1].copy()
            u_lo, u_hi = self.u[br, change].copy(), self.u[br, change + 1].copy()
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                for _ in range(60):
                    mid = 0.5 * (lo + hi)
                    u_mid = _pick_branch(self.model, mid, 0.5 * (u_lo + u_hi))
                    left = np.sign(u_mid.real) == np.sign(u_lo.real)
                    lo, u_lo = np.where(left, mid, lo), np.where(left, u_mid, u_lo)
                    hi, u_hi = np.where(left, hi, mid), np.where(left, u_hi, u_mid)
                at = 0.5 * (lo + hi)
                u_at = 0.5 * (u_lo + u_hi)
                b_at = u_at.imag / at
            # A sign change through a pole (u -> infinity) is not a passage through K = 0.
            finite = np.abs(u_at) < 1e6 * (np.abs(self.u[br, change]) + np.abs(self.u[br, change + 1]))
            keep = finite & (b_at > 0)
            dampings.append(b_at[keep])
            # d/dB of f(s; B s + K) is s f_u, so ds/dB = s ds/dK.
            slope = 1j * at[keep] * _root_slopes(self.model, at[keep], b_at[keep], u_at[keep])
            directions.append(np.where(np.real(slope) > 0, 2, -2))
        if not dampings:
            return np.zeros(0), np.zeros(0, dtype=int)
        b_all, d_all = np.concatenate(dampings), np.concatenate(directions)
        order = np.argsort(b_all, kind="stable")
        return b_all[order], d_all[order]

    def crossing_arrays(self, dampings: FloatArray) -> _Found:
        """Every damping's crossings (w > 0, K > 0 below any stiffness limit), unsorted, as
        flat arrays without an object per crossing."""
        model, omega = self.model, self.omega
        order = np.argsort(dampings)
        sorted_b = dampings[order]
        lo_w, hi_w, rows, ref_lo, ref_hi, g_lo = [], [], [], [], [], []
        for br, first, last, increasing in self.pieces:
            values = self.bw[br, first:last + 1]
            low, high = (values[0], values[-1]) if increasing else (values[-1], values[0])
            start = int(np.searchsorted(sorted_b, low, side="right"))
            stop = int(np.searchsorted(sorted_b, high, side="left"))
            if start >= stop:
                continue
            queries = sorted_b[start:stop]
            key = values if increasing else values[::-1]
            at = np.searchsorted(key, queries, side="right") - 1
            at = np.clip(at, 0, key.size - 2)
            if not increasing:
                at = (values.size - 2) - at
            index = first + at
            lo_w.append(omega[index])
            hi_w.append(omega[index + 1])
            rows.append(order[start:stop])
            ref_lo.append(self.u[br, index])
            ref_hi.append(self.u[br, index + 1])
            g_lo.append(self.u[br, index].imag - queries * omega[index])
        tops = stiffness_tops(self.model, dampings)
        parts: list[_Found] = []
        if lo_w:
            lo = np.concatenate(lo_w)
            hi = np.concatenate(hi_w)
            row = np.concatenate(rows)
            w, u = _regula_falsi(model, lo, hi, dampings[row], np.concatenate(ref_lo),
                                 np.concatenate(ref_hi), np.concatenate(g_lo))
            parts.append(self._accepted(w, u, row, dampings, tops))
        if self.jumps:
            parts.extend(self._jump_crossings(dampings, tops))
        return _Found.join(parts)

    def _accepted(self, w: FloatArray, u: ComplexArray, row: NDArray[np.int_],
                  dampings: FloatArray, tops: FloatArray,
                  keep: NDArray[np.bool_] | None = None) -> _Found:
        accept = (u.real > 0) & (u.real < tops[row]) & np.isfinite(u)
        if keep is not None:
            accept &= keep
        directions = _crossing_directions(self.model, w[accept], dampings[row[accept]],
                                          u[accept])
        return _Found(row[accept], w[accept], u[accept].real, directions)

    def _jump_crossings(self, dampings: FloatArray, tops: FloatArray) -> list[_Found]:
        omega = self.omega
        branch = np.array([j[0] for j in self.jumps])
        index = np.array([j[1] for j in self.jumps])
        u_lo, u_hi = self.u[branch, index], self.u[branch, index + 1]
        parts = []
        # In blocks of dampings: memory (jumps x block) whatever the number of dampings.
        for first in range(0, dampings.size, 4096):
            block = np.arange(first, min(first + 4096, dampings.size))
            g_lo = u_lo.imag[:, None] - dampings[None, block] * omega[index][:, None]
            g_hi = u_hi.imag[:, None] - dampings[None, block] * omega[index + 1][:, None]
            jump_i, column = np.nonzero(np.sign(g_lo) * np.sign(g_hi) < 0)
            if jump_i.size == 0:
                continue
            row = block[column]
            w, u = _bisect_crossings(self.model, omega[index[jump_i]],
                                     omega[index[jump_i] + 1], dampings[row],
                                     g_lo[jump_i, column], u_lo[jump_i], u_hi[jump_i])
            parts.append(self._accepted(w, u, row, dampings, tops,
                                        _genuine(self.model, w, u, dampings[row])))
        return parts


@dataclass(frozen=True)
class _Found:
    """Crossings of many damping lines, flat: each one's line (an index into the dampings), its
    frequency (rad/s), its stiffness K and its direction (the change of the unstable count)."""

    row: NDArray[np.int_]
    omega: FloatArray
    stiffness: FloatArray
    direction: NDArray[np.int_]

    @staticmethod
    def join(parts: Sequence[_Found]) -> _Found:
        if not parts:
            return _Found(np.zeros(0, dtype=int), np.zeros(0), np.zeros(0),
                          np.zeros(0, dtype=int))
        return _Found(*(np.concatenate([getattr(p, name) for p in parts])
                        for name in ("row", "omega", "stiffness", "direction")))


def stiffness_tops(model: LoopModel, dampings: FloatArray) -> FloatArray:
    """The largest K analysed at each damping (:meth:`LoopModel.limit_at`; inf: no limit)."""
    if model.stiffness_limit is None:
        return np.full(dampings.shape, math.inf)
    base, per_damping = model.stiffness_limit
    return base + per_damping * dampings


def _jumps(ub: ComplexArray) -> NDArray[np.bool_]:
    """Grid steps across which u changes by more than its size: a pole, a branch cut, u
    through 0, or a resonance the grid does not resolve."""
    with np.errstate(invalid="ignore", over="ignore"):
        return np.abs(ub[1:] - ub[:-1]) > 0.5 * (np.abs(ub[1:]) + np.abs(ub[:-1])) + 1e-300


def _branch_steps(ub: ComplexArray, omega: FloatArray
                  ) -> tuple[FloatArray, NDArray[np.bool_], NDArray[np.bool_]]:
    """B(w) = Im u / w on a branch, whether each grid step has finite ends, and whether u
    jumps across it."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        bw = ub.imag / omega
    valid = np.isfinite(ub) & np.isfinite(bw)
    return bw, valid[:-1] & valid[1:], _jumps(ub)


TURN_ITERATIONS = 30
"""Golden-section steps for a turn of B(w) in its two grid steps: to 0.618^30 = 5e-7 of them,
where B, flat at its turn, is within about 1e-13 (relative) of its extremum."""


def _turning_points(model: LoopModel, omega: FloatArray, u: ComplexArray) -> FloatArray:
    """The frequencies of the local extrema of B(w) = Im u(w) / w on each branch, one per turn
    seen on the grid (between clean steps), each by golden-section search in its two steps."""
    golden = (math.sqrt(5.0) - 1.0) / 2.0
    found = []
    for ub in u:
        bw, good, jump = _branch_steps(ub, omega)
        clean = good & ~jump
        step = np.sign(np.diff(bw))
        turn = np.nonzero((step[:-1] * step[1:] < 0) & clean[:-1] & clean[1:])[0] + 1
        if turn.size == 0:
            continue
        # +1 where B has a maximum there (it rose into the grid point), -1 a minimum.
        sign = np.where(step[turn - 1] > 0, 1.0, -1.0)
        guess = ub[turn]

        def height(w: FloatArray, guess: ComplexArray = guess, sign: FloatArray = sign
                   ) -> FloatArray:
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                return sign * _pick_branch(model, w, guess).imag / w

        a, b = omega[turn - 1].copy(), omega[turn + 1].copy()
        c, d = b - golden * (b - a), a + golden * (b - a)
        fc, fd = height(c), height(d)
        for _ in range(TURN_ITERATIONS):
            left = fc >= fd  # the extremum lies in [a, d]
            a, b = np.where(left, a, c), np.where(left, d, b)
            c_new = np.where(left, b - golden * (b - a), d)
            d_new = np.where(left, c, a + golden * (b - a))
            evaluate_c, evaluate_d = left, ~left
            fc_new, fd_new = np.where(left, 0.0, fd), np.where(left, fc, 0.0)
            if np.any(evaluate_c):
                fc_new[evaluate_c] = height(c_new[evaluate_c],
                                            guess[evaluate_c], sign[evaluate_c])
            if np.any(evaluate_d):
                fd_new[evaluate_d] = height(d_new[evaluate_d],
                                            guess[evaluate_d], sign[evaluate_d])
            c, d, fc, fd = c_new, d_new, fc_new, fd_new
        at = 0.5 * (a + b)
        found.append(at[np.isfinite(at) & (at > omega[turn - 1]) & (at < omega[turn + 1])])
    return np.concatenate(found) if found else np.zeros(0)


def _pick_branch(model: LoopModel, omega: FloatArray, guess: ComplexArray) -> ComplexArray:
    u_all = _solve_u(_u_coefficients(model, omega))
    if u_all.shape[0] == 1:
        return u_all[0]
    pick = np.argmin(np.nan_to_num(np.abs(u_all - guess[None, :]), nan=np.inf), axis=0)
    return u_all[pick, np.arange(omega.size)]


def _regula_falsi(model: LoopModel, lo: FloatArray, hi: FloatArray, damping: FloatArray,
                  u_lo: ComplexArray, u_hi: ComplexArray, g_lo: FloatArray,
                  iterations: int = 60) -> tuple[FloatArray, ComplexArray]:
    """Roots of g(w) = Im u(w) - B w on brackets where u is continuous (Illinois regula falsi:
    superlinear, so a few evaluations of u per crossing reach machine precision)."""
    lo, hi, u_lo, u_hi, g_lo = lo.copy(), hi.copy(), u_lo.copy(), u_hi.copy(), g_lo.copy()
    g_hi = u_hi.imag - damping * hi
    w = 0.5 * (lo + hi)
    u = 0.5 * (u_lo + u_hi)
    side = np.zeros(lo.size, dtype=int)
    active = np.ones(lo.size, dtype=bool)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for _ in range(iterations):
            if not np.any(active):
                break
            a = np.nonzero(active)[0]
            denominator = g_hi[a] - g_lo[a]
            trial = np.where(denominator != 0, (lo[a] * g_hi[a] - hi[a] * g_lo[a]) / denominator,
                             0.5 * (lo[a] + hi[a]))
            bad = ~((trial > lo[a]) & (trial < hi[a]))
            trial = np.where(bad, 0.5 * (lo[a] + hi[a]), trial)
            fraction = (trial - lo[a]) / (hi[a] - lo[a])
            guess = u_lo[a] + fraction * (u_hi[a] - u_lo[a])
            u_t = _pick_branch(model, trial, guess)
            g_t = u_t.imag - damping[a] * trial
            w[a], u[a] = trial, u_t
            left = np.sign(g_t) == np.sign(g_lo[a])
            # Illinois: halve the stale end's value when the same end is kept twice.
            stale_hi = left & (side[a] == 1)
            stale_lo = ~left & (side[a] == -1)
            g_hi[a] = np.where(stale_hi, 0.5 * g_hi[a], g_hi[a])
            g_lo[a] = np.where(stale_lo, 0.5 * g_lo[a], g_lo[a])
            lo[a] = np.where(left, trial, lo[a])
            g_lo[a] = np.where(left, g_t, g_lo[a])
            u_lo[a] = np.where(left, u_t, u_lo[a])
            hi[a] = np.where(left, hi[a], trial)
            g_hi[a] = np.where(left, g_hi[a], g_t)
            u_hi[a] = np.where(left, u_hi[a], u_t)
            side[a] = np.where(left, 1, -1)
            scale = np.maximum(np.abs(u_t), damping[a] * trial) + 1e-300
            done = (np.abs(g_t) <= 1e-13 * scale) | (hi[a] - lo[a] <= 4e-16 * hi[a])
            active[a[done]] = False
    return w, u


def _crossing_directions(model: LoopModel, omega: FloatArray, damping: FloatArray,
                         u: ComplexArray) -> NDArray[np.int_]:
    """+2 where raising K through the crossing adds a root pair to the right half-plane, else
    -2 (the sign of Re(ds/dK) = -Re(f_u / f_s) at s = j w), for many crossings at once."""
    return np.where(np.real(_root_slopes(model, omega, damping, u)) > 0, 2, -2)


def _root_slopes(model: LoopModel, omega: FloatArray, damping: FloatArray,
                 u: ComplexArray) -> ComplexArray:
    """ds/dK of the root s = j w where u = B s + K solves f(s; u) = 0: -f_u / (f_s + B f_u)."""
    s = 1j * omega
    values = [c(s) for c in model.numeric]
    slopes = [c.derivative(s) for c in model.numeric]
    f_u = sum(m * u ** (m - 1) * values[m] for m in range(1, len(values)))
    f_s = sum(u**m * slopes[m] for m in range(len(values))) + damping * f_u
    with np.errstate(invalid="ignore", divide="ignore"):
        return -f_u / f_s


def _zero_frequency_directions(model: LoopModel, dampings: FloatArray, k0: float
                               ) -> NDArray[np.int_]:
    """+1 where raising K through the real crossing at s = 0, K = k0 moves a real root into
    Re s > 0, -1 where out (per damping): ds/dK = -f_u / (f_s + B f_u) at s = 0, u = k0."""
    values = [complex(c(0.0)) for c in model.numeric]
    slopes = [complex(c.derivative(np.array([0.0]))[0]) for c in model.numeric]
    f_u = sum(m * k0 ** (m - 1) * values[m] for m in range(1, len(values)))
    f_s = sum(k0**m * slopes[m] for m in range(len(values)))
    with np.errstate(invalid="ignore", divide="ignore"):
        ds_dk = -f_u / (f_s + dampings * f_u)
    return np.where(np.real(ds_dk) > 0, 1, -1)


def _label_carried(model: LoopModel, dampings: FloatArray, found: _Found,
                   curves: _CrossingCurves, progress: Callable[[int, int], None] | None = None
                   ) -> SliceTable | None:
    """Counts carried up each line from its lowest gap; None where a check fails."""
    n = dampings.size
    parts = [found]
    for k0 in _zero_frequency_crossings(model):
        parts.append(_Found(np.arange(n), np.zeros(n), np.full(n, k0),
                            _zero_frequency_directions(model, dampings, k0)))
    every = _Found.join(parts)
    # By line, and along each line by stiffness; stable, so that crossings at one stiffness
    # keep the order in which they were found.
    order = np.argsort(every.stiffness, kind="stable")
    order = order[np.argsort(every.row[order], kind="stable")]
    row = every.row[order]
    per_line = np.bincount(row, minlength=n)
    offsets = np.concatenate([[0], np.cumsum(per_line)])
    table = SliceTable(dampings, offsets, every.omega[order], every.stiffness[order],
                       every.direction[order], np.zeros(n + row.size, dtype=int),
                       stiffness_tops(model, dampings))
    lowest = _lowest_counts(model, dampings, table, curves, progress)
    # The count above each crossing: the line's lowest, plus the directions crossed so far.
    crossed = np.cumsum(every.direction[order])
    before = np.concatenate([[0], crossed])[offsets[:-1]]
    above = lowest[row] + crossed - np.repeat(before, per_line)
    if np.any(above < 0):
        return None
    table.counts[offsets[:-1] + np.arange(n)] = lowest
    table.counts[np.arange(row.size) + row + 1] = above
    # Check: every gap of a few lines, counted directly.
    check = np.unique(np.linspace(0, n - 1, min(CHECK_LINES, n)).round().astype(int))
    b_check, k_check, expected = [], [], []
    for i in check:
        _, samples = _gap_samples(model, table.crossings_of(int(i)), float(dampings[i]))
        b_check.extend([float(dampings[i])] * len(samples))
        k_check.extend(samples)
        expected.extend(table.counts_of(int(i)))
    # By the argument principle only, where it is reliable: a recount by spectral
    # discretisation of a near-neutral loop costs seconds per point, and the lowest gaps,
    # which everything is carried from, are counted in full already.
    coarse = frequency_grid(model, float(np.min(dampings)), log_points=1500,
                            phase_step=math.pi / 8.0, damping_max=float(np.max(dampings)))
    direct, reliable = argument_counts(model, np.array(b_check), np.array(k_check), coarse)
    if np.any(reliable & (direct != np.array(expected))):
        return None
    return table


LOWEST_CHECKS = 2
"""Intervals of B whose lowest count is counted directly to check the carried ones (the first
and the last), besides the one it is carried from."""


def _lowest_counts(model: LoopModel, dampings: FloatArray, table: SliceTable,
                   curves: _CrossingCurves, progress: Callable[[int, int], None] | None = None
                   ) -> NDArray[np.int_]:
    """Each line's unstable count below its lowest crossing. It changes with B only where a
    curve passes K = 0, by that passage's direction: counted directly on one line (the median
    interval of B's median damping), carried across the passages to every other interval, and
    checked by a direct count in the first and the last; where a check disagrees or a count
    would turn negative, every interval is counted directly. A loop with long delays has
    dozens of passages over a range of B, and a direct count of one of its many unstable roots
    can take seconds (the spectral method): three counts instead of one per interval."""
    passages, steps = curves.stiffness_zero_passages()
    interval = np.searchsorted(passages, dampings)
    groups = np.unique(interval)
    carried = np.concatenate([[0], np.cumsum(steps)])  # [g]: the steps of the first g passages
    picks = {}
    for group in groups:
        members = np.nonzero(interval == group)[0]
        # One line inside the interval, away from its ends: the median damping.
        picks[int(group)] = int(members[np.argsort(dampings[members])[members.size // 2]])

    counted: dict[int, int] = {}

    def direct(group: int) -> int:
        # Each interval counted once: the fallback below reuses the counts of the checks.
        if group not in counted:
            pick = picks[group]
            _, samples = _gap_samples(model, table.crossings_of(pick), float(dampings[pick]))
            counted[group] = int(_direct_counts(model, np.array([dampings[pick]]),
                                                np.array([samples[0]]))[0])
        return counted[group]

    base = int(groups[groups.size // 2])
    base_count = direct(base)
    by_group = {int(g): base_count + int(carried[g] - carried[base]) for g in groups}
    checks = {int(groups[0]), int(groups[-1])} - {base}
    if (min(by_group.values()) < 0
            or any(direct(g) != by_group[g] for g in sorted(checks)[:LOWEST_CHECKS])):
        by_group = {}
        for done, group in enumerate(groups):
            by_group[int(group)] = direct(int(group))
            if progress is not None:
                progress(done + 1, int(groups.size))
    return np.array([by_group[int(g)] for g in interval], dtype=int)


class SliceTable(Sequence[DampingSlice]):
    """Many damping lines in columns: each line a :class:`DampingSlice` when asked for, and the
    columns a boundary table reports (:meth:`stiffness_min`, :meth:`stable_intervals`) without
    an object per line or per crossing (20 010 dampings in a few milliseconds).

    Line i's crossings, lowest stiffness first, are ``omega``, ``stiffness`` and ``direction``
    at ``offsets[i]:offsets[i + 1]``; its gap counts (one more than its crossings) are ``counts``
    at ``offsets[i] + i:offsets[i + 1] + i + 1``; ``tops`` the largest K analysed on each line
    (inf: no limit).
    """

    def __init__(self, dampings: FloatArray, offsets: NDArray[np.int_], omega: FloatArray,
                 stiffness: FloatArray, direction: NDArray[np.int_], counts: NDArray[np.int_],
                 tops: FloatArray) -> None:
        self.dampings, self.offsets, self.omega = dampings, offsets, omega
        self.stiffness, self.direction, self.counts, self.tops = (stiffness, direction, counts,
                                                                  tops)
        self._intervals: tuple[tuple[tuple[float, float], ...], ...] | None = None

    def __len__(self) -> int:
        return int(self.dampings.size)

    @overload
    def __getitem__(self, index: int) -> DampingSlice: ...

    @overload
    def __getitem__(self, index: slice) -> list[DampingSlice]: ...

    def __getitem__(self, index: int | slice) -> DampingSlice | list[DampingSlice]:
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        i = range(len(self))[index]  # negative indices, and IndexError past the end
        return DampingSlice(float(self.dampings[i]), tuple(self.crossings_of(i)),
                            self.stable_intervals()[i], tuple(self.counts_of(i)))

    def __iter__(self) -> Iterator[DampingSlice]:
        return (self[i] for i in range(len(self)))

    def crossings_of(self, i: int) -> list[Crossing]:
        lo, hi = int(self.offsets[i]), int(self.offsets[i + 1])
        return [Crossing(w, k, d) for w, k, d in zip(
            self.omega[lo:hi].tolist(), self.stiffness[lo:hi].tolist(),
            self.direction[lo:hi].tolist(), strict=True)]

    def counts_of(self, i: int) -> list[int]:
        return self.counts[int(self.offsets[i]) + i: int(self.offsets[i + 1]) + i + 1].tolist()

    def stable_intervals(self) -> tuple[tuple[tuple[float, float], ...], ...]:
        """Each line's stable intervals (K_lo, K_hi): its gaps of count 0, neighbours merged
        where one ends at the stiffness the next begins (as :func:`_slice` does)."""
        if self._intervals is None:
            self._intervals = self._merge_stable_gaps()
        return self._intervals

    def stiffness_min(self) -> tuple[float | None, ...]:
        """Each line's lowest stable K (:attr:`DampingSlice.stiffness_min`)."""
        return tuple(line[0][0] if line else None for line in self.stable_intervals())

    def _merge_stable_gaps(self) -> tuple[tuple[tuple[float, float], ...], ...]:
        n, offsets = len(self), self.offsets
        per_line = np.diff(offsets)
        first_gap = offsets[:-1] + np.arange(n)
        line_of_crossing = np.repeat(np.arange(n), per_line)
        gap_above = np.arange(self.stiffness.size) + line_of_crossing + 1
        gap_lo = np.zeros(self.counts.size)
        gap_lo[gap_above] = self.stiffness
        gap_hi = np.empty(self.counts.size)
        gap_hi[gap_above - 1] = self.stiffness
        gap_hi[first_gap + per_line] = self.tops
        gap_line = np.repeat(np.arange(n), per_line + 1)
        stable = np.nonzero(self.counts == 0)[0]
        if stable.size == 0:
            return ((),) * n
        line, lo, hi = gap_line[stable], gap_lo[stable], gap_hi[stable]
        starts = np.ones(stable.size, dtype=bool)
        starts[1:] = (line[1:] != line[:-1]) | (lo[1:] != hi[:-1])
        begin = np.nonzero(starts)[0]
        end = np.append(begin[1:], stable.size) - 1
        pairs = list(zip(lo[begin].tolist(), hi[end].tolist(), strict=True))
        bounds = np.searchsorted(line[begin], np.arange(n + 1)).tolist()
        return tuple(tuple(pairs[bounds[i]:bounds[i + 1]]) for i in range(n))


def table_columns(slices: Sequence[DampingSlice]
                  ) -> tuple[tuple[float, ...], tuple[float | None, ...],
                             tuple[tuple[tuple[float, float], ...], ...]]:
    """The dampings, lowest stable stiffnesses and stable intervals of many lines, as a
    boundary table reports them: from a :class:`SliceTable`'s columns, or line by line."""
    if isinstance(slices, SliceTable):
        return (tuple(slices.dampings.tolist()), slices.stiffness_min(),
                slices.stable_intervals())
    return (tuple(s.damping for s in slices), tuple(s.stiffness_min for s in slices),
            tuple(tuple(s.stable_intervals) for s in slices))


def _direct_counts(model: LoopModel, dampings: FloatArray, stiffness: FloatArray
                   ) -> NDArray[np.int_]:
    """Unstable-root counts at points (B, K): the argument principle, spectral where it is not
    reliable."""
    coarse = frequency_grid(model, float(np.min(dampings)), log_points=1500,
                            phase_step=math.pi / 8.0, damping_max=float(np.max(dampings)))
    counts, reliable = argument_counts(model, dampings, stiffness, coarse)
    for i in np.nonzero(~reliable)[0]:
        counts[i] = root_count(model, float(dampings[i]), float(stiffness[i])).unstable
    return counts


def damping_slices_direct(model: LoopModel, dampings: Sequence[float] | FloatArray,
                   grid: FloatArray | None = None,
                   progress: Callable[[int, int], None] | None = None) -> list[DampingSlice]:
    """The stable stiffness intervals for each damping B > 0, every line on its own: crossings
    by bisection of Im u - B w on the grid, every gap counted (the method before
    :func:`damping_slices`, kept as its fallback and as a second method for the tests)."""
    b = np.asarray(dampings, dtype=float)
    if np.any(~(b > 0)):
        raise ValueError("damping values must be positive (B = 0 is the neutral edge)")
    omega = frequency_grid(model, float(b.min()), damping_max=float(b.max())) \
        if grid is None else grid
    u = _track(_solve_u(_u_coefficients(model, omega)))
    zero_k = _zero_frequency_crossings(model)
    # For every (branch, B): grid intervals where Im u - B w changes sign.
    lo_list, hi_list, b_idx, g_list, rl, rh, flags = [], [], [], [], [], [], []
    for br in range(u.shape[0]):
        ub = u[br]
        valid = np.isfinite(ub)
        g = ub.imag[None, :] - b[:, None] * omega[None, :]
        change = (np.sign(g[:, :-1]) * np.sign(g[:, 1:]) < 0) & valid[None, :-1] & valid[None, 1:]
        # u changes by more than its size over the interval: a pole, a branch cut, or u passing
        # through 0 (an undamped zero of the environment, where the crossings of small B lie).
        # Such brackets are kept, and after bisection accepted only where the equation holds.
        jump = np.abs(ub[1:] - ub[:-1]) > 0.5 * (np.abs(ub[1:]) + np.abs(ub[:-1])) + 1e-300
        bi, wi = np.nonzero(change)
        lo_list.append(omega[wi])
        hi_list.append(omega[wi + 1])
        b_idx.append(bi)
        g_list.append(g[bi, wi])
        rl.append(ub[wi])
        rh.append(ub[wi + 1])
        flags.append(jump[wi])
    lo = np.concatenate(lo_list)
    bi = np.concatenate(b_idx)
    flagged = np.concatenate(flags)
    crossings_by_b: list[list[Crossing]] = [[] for _ in b]
    if lo.size:
        w_star, u_star = _bisect_crossings(model, lo, np.concatenate(hi_list), b[bi],
                                           np.concatenate(g_list),
                                           np.concatenate(rl), np.concatenate(rh))
        genuine = _genuine(model, w_star, u_star, b[bi]) | ~flagged
        directions = _crossing_directions(model, w_star, b[bi], u_star)
        for w, uu, i, keep, direction in zip(w_star, u_star, bi, genuine, directions,
                                              strict=True):
            limit = model.limit_at(float(b[i]))
            if keep and uu.real > 0 and (limit is None or uu.real < limit):
                crossings_by_b[i].append(Crossing(float(w), float(uu.real), int(direction)))
    for cross in crossings_by_b:
        cross.extend(Crossing(0.0, k0, 0) for k0 in zero_k)
        cross.sort(key=lambda c: c.stiffness)
    slices = _label_all(model, b, crossings_by_b, progress)
    if progress is not None:
        progress(len(b), len(b))
    return slices


def _genuine(model: LoopModel, omega: FloatArray, u: ComplexArray,
             damping: FloatArray) -> NDArray[Any]:
    """Whether each bisected point solves the crossing equation: Im u(w) = B w with u finite
    (a bracket around a pole or a branch cut converges to a point where it does not)."""
    if omega.size == 0:
        return np.zeros(0, dtype=bool)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        u_all = _solve_u(_u_coefficients(model, omega))
        pick = np.argmin(np.nan_to_num(np.abs(u_all - u[None, :]), nan=np.inf), axis=0)
        fresh = u_all[pick, np.arange(omega.size)]
        residual = np.abs(fresh.imag - damping * omega)
        scale = np.maximum(np.abs(fresh), damping * omega)
        return (np.isfinite(fresh) & np.isfinite(u) & (residual <= 1e-6 * scale + 1e-12)
                & (np.abs(fresh - u) <= 1e-6 * scale + 1e-12))


def _gap_samples(model: LoopModel, crossings: list[Crossing], damping: float
                 ) -> tuple[list[float], list[float]]:
    """Edges of the gaps between crossings along K, and one stiffness inside each gap."""
    # A model analysed up to a stiffness limit ends there: what lies beyond was not searched.
    limit = model.limit_at(damping)
    top = math.inf if limit is None else limit
    edges = [0.0, *(c.stiffness for c in crossings), top]
    samples = []
    for lo, hi in itertools.pairwise(edges):
        if math.isinf(hi):
            samples.append(2.0 * lo if lo > 0 else model.frequency_scale)
        elif lo == 0:
            samples.append(hi * 0.5)
        else:
            samples.append(math.sqrt(lo * hi))
    return edges, samples


def argument_counts(model: LoopModel, damping: FloatArray, stiffness: FloatArray,
                    omega: FloatArray) -> tuple[NDArray[np.int_], NDArray[np.bool_]]:
    """Unstable-root counts at many (B, K) by the argument principle on the imaginary axis.

    For a retarded quasi-polynomial whose undelayed term has degree n and no root on
    the imaginary axis, the number of roots with Re s > 0 is
    Z = n/2 - (1/pi) * (change of arg f(j w) for w from 0 to infinity). The change is
    accumulated on ``omega`` (extended past the Cauchy radius of every point, beyond
    which f(j w) / (a_n (j w)^n) stays within the unit disc around 1, so that the tail
    is the exact remaining angle). Returns the counts and whether each is reliable
    (within 0.2 of an integer); unreliable points are counted spectrally by the caller.
    """
    b = np.asarray(damping, dtype=float)[:, None]
    k = np.asarray(stiffness, dtype=float)[:, None]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        radius = float(_root_radius_bound(model, b[:, 0], k[:, 0]).max())
    grid = omega
    truncated = not math.isfinite(radius)
    if radius * 2.0 > grid[-1]:
        tau = max(model.delays) if model.delays else 0.0
        step = math.pi / (8.0 * tau) if tau > 0 else grid[-1] * 0.01
        needed = (2.0 * radius - grid[-1]) / step if not truncated else math.inf
        # A leading coefficient near 0 puts the radius out of reach: the tail is then not the
        # exact remaining angle, and every count here is left to the spectral method.
        truncated = truncated or needed > MAX_GRID
        count = int(min(needed, MAX_GRID))
        grid = np.concatenate([grid, grid[-1] + step * np.arange(1, count + 1)])
    s = 1j * grid
    coeffs = [c(s) for c in model.numeric]
    u = k + b * s[None, :]
    f = np.zeros((b.shape[0], grid.size), dtype=complex)
    power = np.ones_like(f)
    for c in coeffs:
        f += power * c[None, :]
        power = power * u
    n, lead = _principal(model, b[:, 0])
    f0 = np.zeros(b.shape[0], dtype=complex)
    power0 = np.ones(b.shape[0], dtype=complex)
    for quasi in model.numeric:
        f0 += power0 * complex(quasi(0.0))
        power0 = power0 * k[:, 0]
    phase = np.unwrap(np.angle(f), axis=1)
    start = np.angle(f[:, 0] / f0)
    top = grid[-1]
    tail = -np.angle(f[:, -1] / (lead * (1j * top) ** n))
    total = start + (phase[:, -1] - phase[:, 0]) + tail
    z = n / 2.0 - total / math.pi
    counts = np.rint(np.nan_to_num(z, nan=-1.0, posinf=-1.0, neginf=-1.0)).astype(int)
    # Unwrapping is trustworthy only where every grid step turns the phase by well under pi;
    # a root close to the axis turns it by ~pi over a span of twice its distance, so a
    # point near such a root is flagged and counted spectrally instead.
    smooth = np.max(np.abs(np.diff(phase, axis=1)), axis=1) < math.pi / 4
    reliable = ((np.abs(z - counts) < 0.2) & (counts >= 0) & smooth
                & np.all(np.isfinite(f), axis=1) & (not truncated))
    return counts, reliable


def _principal(model: LoopModel, damping: FloatArray) -> tuple[int, FloatArray]:
    """Degree n and leading coefficient (per B) of the undelayed term of f(s; B s + K)."""
    # u^m C_m contributes B^m * lead(C_m undelayed) at degree m + deg(C_m undelayed).
    best_degree, parts = -1, []
    for m, c in enumerate(model.coefficients):
        undelayed = c.by_delay(model.delays).get(0.0)
        if undelayed is None:
            continue
        degree = m + len(undelayed) - 1
        if degree > best_degree:
            best_degree, parts = degree, [(m, undelayed[-1])]
        elif degree == best_degree:
            parts.append((m, undelayed[-1]))
    lead = sum(coef * damping**m for m, coef in parts)
    return best_degree, np.asarray(lead, dtype=float)


def _root_radius_bound(model: LoopModel, damping: FloatArray, stiffness: FloatArray) -> FloatArray:
    """Per point, R with no root of Re s >= 0 beyond |s| = R (Fujiwara's bound, at most twice the
    Cauchy radius): 2 max_j (sum_tau |c_tau,j| / |a_n|)^(1/(n-j)), since |exp(-s tau)| <= 1 there."""
    from math import comb

    groups: dict[float, list[tuple[int, FloatArray]]] = {}
    for m, c in enumerate(model.coefficients):
        for tau, poly in c.by_delay(model.delays).items():
            groups.setdefault(tau, []).append((m, poly))
    degree = max(m + len(poly) - 1 for parts in groups.values() for m, poly in parts)
    per_tau = []
    for tau, parts in groups.items():
        coeff = np.zeros((damping.size, degree + 1))
        for m, poly in parts:
            for i in range(m + 1):
                weight = comb(m, i) * stiffness ** (m - i) * damping**i
                coeff[:, i: i + len(poly)] += weight[:, None] * poly[None, :]
        per_tau.append((tau, coeff))
    lead = np.abs(np.sum([c[:, degree] for tau, c in per_tau if tau == 0.0], axis=0))
    bound = np.sum([np.abs(c) for _, c in per_tau], axis=0)
    ratios = bound[:, :degree] / lead[:, None]
    exponents = 1.0 / (degree - np.arange(degree))
    return 2.0 * np.max(ratios ** exponents[None, :], axis=1)


def _label_all(model: LoopModel, dampings: FloatArray, crossings: list[list[Crossing]],
               progress: Callable[[int, int], None] | None = None) -> list[DampingSlice]:
    """Count the unstable roots in every gap of every damping line, vectorised."""
    gaps = [_gap_samples(model, c, float(d)) for c, d in zip(crossings, dampings, strict=True)]
    b_all = np.concatenate([[d] * len(g[1]) for d, g in zip(dampings, gaps, strict=True)])
    k_all = np.concatenate([g[1] for g in gaps])
    # The phase of f(j w) away from its zeros varies slowly: a coarser grid than the
    # crossing search's is enough, and any count that is not near an integer is redone.
    coarse = frequency_grid(model, float(np.min(dampings)), log_points=1500,
                            phase_step=math.pi / 8.0, damping_max=float(np.max(dampings)))
    # In chunks, so that memory stays bounded however many dampings are asked for.
    chunk = 64
    parts = [argument_counts(model, b_all[i: i + chunk], k_all[i: i + chunk], coarse)
             for i in range(0, b_all.size, chunk)]
    counts = np.concatenate([p[0] for p in parts])
    reliable = np.concatenate([p[1] for p in parts])
    # A loop with a long delay and hundreds of unstable roots can leave hundreds of gaps to the
    # spectral count, seconds each: each one is reported, for the command line's bar.
    unreliable = np.nonzero(~reliable)[0]
    for done, i in enumerate(unreliable):
        counts[i] = root_count(model, float(b_all[i]), float(k_all[i])).unstable
        if progress is not None:
            progress(done + 1, int(unreliable.size))
    out, at = [], 0
    for d, (edges, samples), cross in zip(dampings, gaps, crossings, strict=True):
        slice_counts = [int(c) for c in counts[at: at + len(samples)]]
        at += len(samples)
        out.append(_slice(float(d), cross, edges, slice_counts))
    return out


def _slice(damping: float, crossings: list[Crossing], edges: list[float],
           counts: list[int]) -> DampingSlice:
    intervals: list[tuple[float, float]] = []
    for gap, n in enumerate(counts):
        if n == 0:
            lo, hi = edges[gap], edges[gap + 1]
            if intervals and intervals[-1][1] == lo:
                intervals[-1] = (intervals[-1][0], hi)
            else:
                intervals.append((lo, hi))
    return DampingSlice(damping, tuple(crossings), tuple(intervals), tuple(counts))


def boundary_curves(model: LoopModel, omega: FloatArray | None = None
                    ) -> list[tuple[FloatArray, FloatArray]]:
    """The crossing curves as (B, K) arrays per branch, restricted to B > 0 (for plotting)."""
    if omega is None:
        omega = np.geomspace(1e-3 * model.frequency_scale, 1e3 * model.frequency_scale, 20000)
    u = _track(_solve_u(_u_coefficients(model, omega)))
    curves = []
    for ub in u:
        b = ub.imag / omega
        k = ub.real
        keep = np.isfinite(b) & np.isfinite(k)
        curves.append((np.where(keep, b, np.nan), np.where(keep, k, np.nan)))
    return curves


@dataclass(frozen=True)
class DelayMargin:
    delay: float
    """The upper end of the stable delay window that holds the nominal delays: the smallest
    delay (s) of the first arm above the nominal at which the design is unstable, the delays
    scaled in proportion; inf if none. For a design unstable at its nominal delays, the
    smallest delay at which it is unstable (0 when unstable without delay)."""
    frequency: float | None
    """The crossing frequency (rad/s) at that delay."""
    exact: bool
    """True for the z-polynomial method; False for a scan (incommensurate delays)."""
    delays: tuple[float, ...] = ()
    """Every arm's delay (s) at that point (the dual arm: arm 1, arm 2)."""
    searched_to: float | None = None
    """A scan that found no instability: the largest delay (of the largest-delay arm) it
    reached; the design is known stable only up to there. None: exact, or found."""
    lower: float = 0.0
    """The lower end of the window (s, the first arm's delay): the largest delay below the
    nominal at which the design is unstable; 0 when it is stable from no delay up."""
    lower_delays: tuple[float, ...] = ()
    """Every arm's delay at the lower end (empty when it is 0)."""
    lower_frequency: float | None = None


MAX_COMMENSURATE = 12
"""Delays in a ratio n_1 : n_2 with n_i up to this are exact (a polynomial in
z = exp(-s tau) of degree up to a few times this); others are scanned."""


def commensurate(delays: Sequence[float]) -> tuple[tuple[int, ...], float] | None:
    """Integers n_i and tau with delays[i] = n_i tau (zero delays get n_i = 0), or None when
    the nonzero delays are not in a ratio of small integers."""
    from fractions import Fraction

    nonzero = [d for d in delays if d > 0]
    if not nonzero:
        return tuple(0 for _ in delays), 0.0
    base = min(nonzero)
    fractions = []
    for d in delays:
        f = Fraction(d / base).limit_denominator(MAX_COMMENSURATE)
        if abs(float(f) - d / base) > 1e-9 * (d / base):
            return None
        fractions.append(f)
    q = math.lcm(*(f.denominator for f in fractions))
    ns = tuple(int(f * q) for f in fractions)
    if max(ns) > MAX_COMMENSURATE:
        return None
    return ns, base / q


def delay_margin(model: LoopModel, damping: float, stiffness: float,
                 max_delay: float = 10.0, progress: Progress | None = None,
                 jobs: int | None = 1) -> DelayMargin:
    """The stable window of delays, scaled in proportion, that holds the model's delays.

    Commensurate delays n_i tau (single arm, or dual arm in a ratio of small integers): exact.
    At s = j w the characteristic function is a polynomial in z = exp(-j w tau) of any degree;
    a root of it crosses |z| = 1 exactly where the number of roots inside the circle changes
    (so no tracking of roots along w is needed), and each crossing frequency w gives the
    delays tau = (arg(1/z) + 2 pi n) / w at which a pair of roots crosses the imaginary axis,
    in the direction of Re(ds/dtau) = -Re(f_tau / f_s). Counting from the roots without delay,
    the windows where none is unstable follow; the one holding the nominal delays is returned,
    its count checked against a direct count there. Incommensurate delays are scanned (their
    root counts over ``jobs`` processes; None: every core).
    """
    nvars = len(model.delays)
    ratio = commensurate(model.delays)
    if ratio is None:
        return _scanned_delay_margin(model, damping, stiffness, max_delay, progress, jobs)
    multiples, tau_nominal = ratio
    if all(n == 0 for n in multiples):  # no delay at all: scale them as equal
        multiples, tau_nominal = (1,) * nvars, 0.0
    window = _exact_window(model, damping, stiffness, multiples, tau_nominal)
    if window is None:
        # The counts carried across the crossings disagree with a direct count: a crossing
        # was missed (a double root on |z| = 1, a tangency). The scan decides instead.
        return _scanned_delay_margin(model, damping, stiffness, max_delay, progress, jobs)
    return window


UNIT_CIRCLE_GRID = 40_000
"""Frequencies (log-spaced over ten decades around the loop's scale) on which the roots inside
|z| = 1 are counted; each change is then bisected to machine precision."""


def _z_polynomial(model: LoopModel, damping: float, stiffness: float,
                  multiples: tuple[int, ...]) -> list[FloatArray]:
    """Coefficients (polynomials in s, ascending) of z^0 .. z^d, z = exp(-s tau)."""
    f = compose(model.coefficients, damping, stiffness)
    by_power: dict[int, FloatArray] = {}
    for key, c in f.terms.items():
        power = int(sum(k * n for k, n in zip(key, multiples, strict=True)))
        by_power[power] = P.polyadd(by_power[power], c) if power in by_power else c
    degree = max(by_power)
    return [by_power.get(p, np.zeros(1)) for p in range(degree + 1)]


def _z_roots_at(coefficients: list[FloatArray], omega: FloatArray) -> ComplexArray:
    """Roots in z at each frequency: shape (n, degree); roots at infinity (a vanishing leading
    coefficient) are inf."""
    s = 1j * np.asarray(omega, dtype=float)
    c = np.stack([P.polyval(s, q) for q in coefficients], axis=-1)  # (n, d + 1), ascending
    degree = c.shape[-1] - 1
    lead = c[:, -1]
    safe = np.abs(lead) > 1e-300
    with np.errstate(divide="ignore", invalid="ignore"):
        monic = c[:, :-1] / np.where(safe, lead, 1.0)[:, None]
    roots: ComplexArray
    if degree == 1:
        roots = -monic[:, :1]
    else:
        companion = np.zeros((s.size, degree, degree), dtype=complex)
        companion[:, 1:, :-1] = np.eye(degree - 1)
        companion[:, :, -1] = -monic
        roots = np.linalg.eigvals(np.where(np.isfinite(companion), companion, 0.0))
    roots[~safe] = np.inf
    return roots


def _inside(roots: ComplexArray) -> NDArray[np.int_]:
    return np.sum(np.abs(roots) < 1.0, axis=-1)


def _crossing_frequencies(coefficients: list[FloatArray], scale: float
                          ) -> list[tuple[float, complex]]:
    """(w, z) where a root z(w) crosses |z| = 1: each change of the count inside the circle on
    the grid, bisected (60 halvings: to about 1e-18 of the bracket)."""
    omega = np.geomspace(1e-5 * scale, 1e5 * scale, UNIT_CIRCLE_GRID)
    with np.errstate(over="ignore", invalid="ignore"):
        counts = _inside(_z_roots_at(coefficients, omega))
    changes = np.nonzero(np.diff(counts))[0]
    if changes.size == 0:
        return []
    lo, hi = omega[changes].copy(), omega[changes + 1].copy()
    count_lo = counts[changes].copy()
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            same = _inside(_z_roots_at(coefficients, mid)) == count_lo
            lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
        at = 0.5 * (lo + hi)
        roots = _z_roots_at(coefficients, at)
    out = []
    for w, r in zip(at, roots, strict=True):
        nearest = r[np.argmin(np.abs(np.abs(r) - 1.0))]
        out.append((float(w), complex(nearest)))
    return out


def _tau_direction(coefficients: list[FloatArray], omega: float, tau: float) -> int:
    """+1 when the root at s = j w moves into Re s > 0 as tau grows, -1 when out."""
    s = 1j * omega
    f_s = f_tau = 0j
    for p, c in enumerate(coefficients):
        value = complex(P.polyval(s, c))
        slope = complex(P.polyval(s, P.polyder(c))) if c.size > 1 else 0j
        rot = np.exp(-p * s * tau)
        f_s += (slope - p * tau * value) * rot
        f_tau += -p * s * value * rot
    return 1 if (-f_tau / f_s).real > 0 else -1


def _exact_window(model: LoopModel, damping: float, stiffness: float,
                  multiples: tuple[int, ...], tau_nominal: float) -> DelayMargin | None:
    nvars = len(model.delays)

    def delays_at(tau: float) -> tuple[float, ...]:
        return tuple(n * tau if n else 0.0 for n in multiples)

    zero = root_count(model, damping, stiffness, delays=(0.0,) * nvars).unstable
    coefficients = _z_polynomial(model, damping, stiffness, multiples)
    crossings = [] if len(coefficients) == 1 else _crossing_frequencies(
        coefficients, model.frequency_scale)
    # Every crossing recurs with period 2 pi / w in tau: the window that holds the nominal
    # delay is decided by the crossings below it and each frequency's first one above it.
    events: list[tuple[float, int, float]] = []
    for w, z in crossings:
        phase = float((-np.angle(z)) % (2 * math.pi)) or 2 * math.pi
        reach = tau_nominal + 2 * math.pi / w
        n_max = min(int((reach * w - phase) / (2 * math.pi)) + 1, 10_000)
        for n in range(n_max + 1):
            tau = (phase + 2 * math.pi * n) / w
            events.append((tau, 2 * _tau_direction(coefficients, w, tau), w))
    events.sort()
    count = zero
    lower, lower_w = 0.0, None
    first_unstable: tuple[float, float | None] = (0.0, None) if zero else (math.inf, None)
    after = len(events)
    for i, (tau, change, w) in enumerate(events):
        if tau > tau_nominal:
            after = i
            break
        count += change
        if count < 0:
            return None
        if count > 0 and math.isinf(first_unstable[0]):
            first_unstable = (tau, w)
        if count == 0:
            lower, lower_w = tau, w
    nominal_count = count
    upper: tuple[float, float | None] = (math.inf, None)
    if nominal_count == 0 and after < len(events):
        tau, change, w = events[after]
        if change < 0:
            return None
        upper = (tau, w)
    if tau_nominal > 0 or nominal_count:
        direct = root_count(model, damping, stiffness, delays=delays_at(tau_nominal)).unstable
        if direct != nominal_count:
            return None
    if nominal_count:
        at = delays_at(first_unstable[0])
        return DelayMargin(at[0], first_unstable[1], True, at)
    at = delays_at(upper[0]) if math.isfinite(upper[0]) else (math.inf,) * nvars
    low = delays_at(lower) if lower > 0 else ()
    return DelayMargin(at[0], upper[1], True, at, lower=low[0] if low else 0.0,
                       lower_delays=low, lower_frequency=lower_w)


SCAN_STEPS = 60
"""Root counts of the proportional scan before its edges' refinement (incommensurate delays
only)."""
EDGE_COUNTS = 30
"""Root counts at most for one edge's refinement (Brent's method, and the checks of its ends)."""
SCAN_PHASE = 40.0
"""The scan goes up to the largest delay times the loop's frequency scale equal to this (the
analysis bound of `impedtool.analysis.stability.analysis.MAX_DELAY_PHASE`)."""


def _scanned_delay_margin(model: LoopModel, damping: float, stiffness: float,
                          max_delay: float, progress: Progress | None = None,
                          jobs: int | None = 1) -> DelayMargin:
    """The stable window around the delays as given, the delays kept in proportion
    (incommensurate delays): root counts in SCAN_STEPS steps of the largest delay up to
    SCAN_PHASE / frequency scale (or ``max_delay``), upward from the nominal delays for the
    upper end and downward for the lower end, each edge refined by Brent's method on the
    rightmost root's real part: a bounded count of root counts, never a time limit, so the
    answer is the same on every machine (and for any ``jobs``: the scan's counts are spread
    over that many processes, in order). Where no instability is found above, the margin is
    not determined (nan), never infinite, and ``searched_to`` says how far the design is known
    to be stable."""
    base = np.asarray(model.delays, dtype=float)
    top = float(base.max())

    counts: dict[float, RootCount] = {}
    # At most SCAN_STEPS down, SCAN_STEPS up, and EDGE_COUNTS for each edge: the bar's whole.
    whole = 2 * SCAN_STEPS + 2 * EDGE_COUNTS

    def count(t: float) -> RootCount:
        if t not in counts:
            counts[t] = root_count(model, damping, stiffness, delays=at(t))
            if progress is not None:
                progress(min(len(counts), whole), whole)
        return counts[t]

    def unstable(t: float) -> bool:
        return count(t).unstable > 0

    def at(t: float) -> tuple[float, ...]:
        return tuple(float(d) for d in base * t / top)

    def edge(stable_t: float, unstable_t: float) -> float:
        """The delay between a stable and an unstable one where the rightmost root crosses
        the imaginary axis: Brent's method on its real part (continuous in the delay, where
        the counts' bisection needed 30 counts; each count is a spectral discretisation), to
        1e-12 of the delay; the unstable end is returned, as a bisection's would be."""
        from scipy.optimize import brentq

        def real_part(t: float) -> float:
            return float(count(t).rightmost.real)

        if not (real_part(stable_t) < 0 < real_part(unstable_t)):
            return unstable_t  # the polished roots' rounding against the counts: keep the step
        t = float(brentq(real_part, min(stable_t, unstable_t), max(stable_t, unstable_t),
                         xtol=1e-15, rtol=1e-12, maxiter=EDGE_COUNTS - 3, disp=False))
        if unstable(t):
            return t
        nudged = t + math.copysign(1e-12 * abs(t) + 1e-16, unstable_t - stable_t)
        return nudged if unstable(nudged) else unstable_t

    workers = max(1, jobs if jobs is not None else default_jobs())

    def first_unstable(ts: list[float]) -> int | None:
        """The index of the first unstable delay of ``ts``, counted in order in batches of
        two per worker (a batch past the first unstable one costs at most its own counts)."""
        batch = 2 * workers if workers > 1 else 1
        for start in range(0, len(ts), batch):
            piece = ts[start:start + batch]
            missing = [t for t in piece if t not in counts]
            found = parallel_map(_count_at, [(model, damping, stiffness, at(t)) for t in missing],
                                 workers, threshold=2, chunksize=1)
            counts.update(zip(missing, found, strict=True))
            if progress is not None:
                progress(min(len(counts), whole), whole)
            for i, t in enumerate(piece):
                if counts[t].unstable > 0:
                    return start + i
        return None

    def steps(first: float, delta: float, keep: Callable[[float], bool]) -> list[float]:
        out, t = [], first
        while keep(t):
            out.append(t)
            t += delta
        return out

    reach = min(max_delay, SCAN_PHASE / model.frequency_scale)
    nan = (math.nan,) * len(base)
    if reach <= 0:
        return DelayMargin(math.nan, None, False, nan, searched_to=0.0)
    step = reach / SCAN_STEPS
    if unstable(top):
        # Unstable as given: the smallest delay at which it is, from no delay up.
        ts = steps(step, step, lambda t: t <= top)
        i = first_unstable(ts)
        if i is None:
            return DelayMargin(at(top)[0], None, False, at(top))
        hi = edge(ts[i - 1], ts[i]) if i > 0 else ts[i]
        return DelayMargin(at(hi)[0], None, False, at(hi))
    lower = 0.0
    down = steps(top - step, -step, lambda t: t > 0)
    i = first_unstable(down)
    if i is not None:
        lower = edge(down[i - 1] if i > 0 else top, down[i])
    limit = max(reach, top + step) + 1e-12
    up = steps(top + step, step, lambda t: t <= limit)
    i = first_unstable(up)
    if i is not None:
        hi = edge(up[i - 1] if i > 0 else top, up[i])
        return DelayMargin(at(hi)[0], None, False, at(hi),
                           lower=at(lower)[0] if lower else 0.0,
                           lower_delays=at(lower) if lower else ())
    return DelayMargin(math.nan, None, False, nan, searched_to=up[-1] if up else top,
                       lower=at(lower)[0] if lower else 0.0,
                       lower_delays=at(lower) if lower else ())


def _count_at(item: tuple[LoopModel, float, float, tuple[float, ...]]) -> RootCount:
    """:func:`root_count` at given delays (a worker's piece of a delay scan)."""
    model, damping, stiffness, delays = item
    return root_count(model, damping, stiffness, delays=delays)


__all__ = [
    "Crossing",
    "DampingSlice",
    "DelayMargin",
    "NeutralTypeError",
    "boundary_curves",
    "damping_slices",
    "delay_margin",
    "root_count",
]
