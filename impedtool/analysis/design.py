"""The feasible impedance region of a task and the design with the largest smallest margin.

Pure computation on SI records (report chapter 2, figure 2-2: which impedance meets the force
limits, the jamming conditions and stability with this manipulator, delay and environment, all
at once, and how far from each limit).

Every constraint is written as a normalised margin, >= 0 where it is met:

========== ====================================================================================
force      ``1 - (J da + B dv + K dx) / F`` (eq. 4-6; dx, dv, da at the largest the ranges
           allow)
tracking   ``1 - B dv / (K dx)``: the steady lag ``B dv / K`` of the impedance behind a
           reference moving at the velocity error dv, against the position error dx. The
           report's experiments (section 4.3.2, experiment 5) judge a stiffer design better
           because it tracks closer; without this margin nothing bounds K from below on an axis
           with no stability loop, and the smallest margin would be largest at K = 0, a design
           that never inserts
jamming    ``(K_ins / K_lat) / r_min - 1``, r_min the chamfer and slot ratio (eqs. 4-16, 4-17 as
           corrected) at the corner of the ranges that needs the largest
stability  ``min(K / (m K_lo), K_hi / (m K)) - 1`` for the stable interval (K_lo, K_hi) that
           holds K at every end of the environment's ranges, m the spec's
           ``required_stiffness_margin`` (1 without one): negative outside it, -1 where no K is
           stable at that B
delay      ``(T_margin - T - T_req) / T``: the delay margin beyond the nominal delay T and the
           required ``required_delay_margin`` T_req, per nominal delay (T_req where T = 0; not
           applicable where both are 0)
export     ``1 - K / K_cap``, K_cap the largest stiffness of the export target named in the spec
settling   ``1 - t_s / t_s,max`` of the task's step responses (`task.axes.<axis>.response`, on
           the spec's loop as it runs: :mod:`impedtool.analysis.response`), the smallest over
           its cases and the environment's ends; ``rise`` likewise of the 10-90 % rise time
overshoot  ``1 - (1 + OS) / (1 + OS_max)``, OS in percent (0 % allowed as a bound)
oscillat.  ``(n_max - n) / (n_max + 1)`` of the crossings of the final value beyond the band
transient  ``1 - |F_peak| / F``: the contact case's transient peak against the force limit
========== ====================================================================================

The transient margins (settling to transient) cost a simulation each, so they are evaluated as
the delay margin is: at each damping's best stiffness on the other margins, capping that
damping's smallest margin (best dampings first, until no other can win), and at the final
design; the feasible region's slices are those of the other margins.

The recommendation maximises the smallest of them (over the dampings of the table and
continuous K; the inertia is the design's): per axis, or over both axes of an insertion at once,
where the jamming margin couples them. Where the smallest margin is the same over a range of K,
the stiffest is taken (the report's "highest stiffness values possible", section 4.3.2).
Where the spec has no stability loop and no transient bound on an axis, its damping is the
design's: nothing else would trade against it (force and tracking both favour B -> 0); a
transient bound (an overshoot, a settling time) bounds it from below.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from impedtool.analysis.requirements import (
    ChamferCapture,
    chamfer_capture,
    eq_4_6,
    peak_force,
    worst_jamming,
)
from impedtool.analysis.stability.boundary import DelayMargin
from impedtool.analysis.stability.loops import contact_delay_margin, contact_slices
from impedtool.core.jsonfields import figure_data
from impedtool.core.records import (
    Axis,
    AxisTask,
    ContactLoop,
    Environment,
    Impedance,
    InsertionAxes,
    InsertionGeometry,
    ResponseRequirement,
    Span,
)

CONSTRAINTS = ("force", "tracking", "jamming", "stability", "delay", "export", "settling",
               "rise", "overshoot", "oscillations", "transient_force")
GRID = 241
"""Log-spaced stiffnesses of the first search, per axis (30 a decade over 8 decades)."""
REFINE = 41
"""Stiffnesses of each refinement around the best point."""
REFINEMENTS = 3
"""Refinements: each divides the step by 20, to 1e-5 decade (2e-5 of K) after three."""
EDGE_POINTS = 64
EDGE_LEVELS = 4
"""Each edge of the feasible region is found on four nested grids of 64 points within a
search step (0.033 decade): to 5e-9 decade, 1e-8 of K."""
BINDING = 1e-4
"""Margins within this of the smallest are named binding too (the search's resolution)."""
TIE = 1e-9
"""Smallest margins within this of the best are ties, broken by the stiffer design."""
UNSTABLE = -1.0
"""The stability margin where no stiffness is stable at a damping (its floor otherwise)."""

Array = NDArray[np.float64]


@dataclass(frozen=True)
class AxisProblem:
    """One axis's constraints: its task, the design's inertia, the dampings to choose from, and
    the loops (one per corner of the environment's ranges) that judge its stability."""

    axis: Axis
    task: AxisTask
    inertia: float
    dampings: tuple[float, ...]
    """The table the recommendation chooses from (one value: the design's damping, held)."""
    region_dampings: tuple[float, ...]
    """The table of the feasible region and figure (includes ``dampings``)."""
    loops: tuple[ContactLoop, ...] = ()
    corners: tuple[dict[str, str], ...] = ()
    """Per loop: which end of each environment range it takes."""
    required_stiffness_margin: float = 1.0
    required_delay_margin: float = 0.0
    delay_top: float = 2.0
    """How far a sampled loop's delay margin is searched (s)."""
    stiffness_cap: float | None = None
    cap_source: str | None = None
    """Which export target sets ``stiffness_cap``."""
    responses: tuple[ResponseRequirement, ...] = ()
    """The task's transient bounds, each with its step resolved."""
    response_environments: tuple[tuple[Environment, dict[str, str]], ...] = ()
    """The contact case's environments where the axis has no loop (the loops' otherwise)."""

    @property
    def damping_free(self) -> bool:
        return len(self.dampings) > 1

    @property
    def delay(self) -> float:
        return self.loops[0].arm.delay if self.loops else 0.0


@dataclass(frozen=True)
class JammingProblem:
    """The insertion that couples two axes: its geometry and the ranges of its fields."""

    axes: InsertionAxes
    geometry: InsertionGeometry
    """Each field at the low end of its range."""
    spans: dict[str, Span]


@dataclass(frozen=True)
class DesignProblem:
    axes: dict[Axis, AxisProblem]
    jamming: JammingProblem | None = None


@dataclass(frozen=True)
class AxisMargins:
    """Normalised margins of one axis's design, each >= 0 where met; None where the
    constraint does not apply (see the module's table)."""

    force: float | None = None
    tracking: float | None = None
    jamming: float | None = None
    stability: float | None = None
    delay: float | None = None
    export: float | None = None
    settling: float | None = None
    rise: float | None = None
    overshoot: float | None = None
    oscillations: float | None = None
    transient_force: float | None = None

    def present(self) -> dict[str, float]:
        return {name: v for name in CONSTRAINTS if (v := getattr(self, name)) is not None}

    @property
    def smallest(self) -> float | None:
        values = self.present().values()
        return min(values) if values else None


@dataclass(frozen=True)
class FeasibleSlice:
    """The stiffnesses that meet every constraint at one damping (the delay is judged at the
    recommended design only); ``stiffness`` None where none does."""

    damping: float
    stiffness: tuple[float, float] | None


@dataclass(frozen=True)
class RegionFigure:
    """What the (B, K) figure of one axis draws, computed here (figures never recompute)."""

    dampings: tuple[float, ...]
    force_bound: tuple[float, ...] | None
    tracking_bound: tuple[float, ...] | None
    stability_min: tuple[float, ...] | None
    """The worst-case K_lo with the required margin, per damping (nan: no stable K)."""
    stability_max: tuple[float, ...] | None
    jamming_min: float | None
    jamming_max: float | None
    export_cap: float | None
    feasible_low: tuple[float, ...]
    feasible_high: tuple[float, ...]


@dataclass(frozen=True)
class AxisDesign:
    """The recommended design of one axis, its margins, and its feasible region."""

    recommended: Impedance | None
    margins: AxisMargins | None
    smallest_margin: float | None
    binding: tuple[str, ...]
    damping_held: bool
    """The damping is the design's (no stability loop to trade it against)."""
    feasible: tuple[FeasibleSlice, ...]
    peak_force: float | None
    stiffness_min: float | None
    """The worst-case K_lo of the stable interval at the recommended B (no margin applied)."""
    delay_margin: float | None
    """The smallest delay (s) at which the recommended design is unstable, over the
    environment's ends (a lower bound where ``delay_margin_searched`` is True)."""
    delay_margin_searched: bool
    worst_case: dict[str, dict[str, str]]
    """Per constraint, which end of each range is its worst."""
    unbounded: str | None
    """Why there is no recommendation on this axis, where nothing bounds K on one side."""
    figure: RegionFigure | None = figure_data(None)

    @property
    def passed(self) -> bool | None:
        if self.smallest_margin is None:
            return None
        return self.smallest_margin >= 0


@dataclass(frozen=True)
class JammingResult:
    required_stiffness_ratio: float | None
    """At the worst corner of the ranges; None: every design jams there (mu >= cot theta)."""
    worst_case: dict[str, str]
    stiffness_ratio: float | None
    friction_limit: float
    """cot(theta) at the worst corner."""
    capture: ChamferCapture | None = None
    """Whether the chamfer captures the peg at all; where it does not, no design inserts."""

    @property
    def impossible(self) -> bool:
        """No design inserts: every one jams on the chamfer (mu >= cot theta), or the chamfer
        does not capture the peg."""
        return self.required_stiffness_ratio is None or (
            self.capture is not None and not self.capture.passed)


@dataclass(frozen=True)
class Solution:
    axes: dict[Axis, AxisDesign]
    jamming: JammingResult | None
    smallest_margin: float | None
    feasible: bool | None
    """Every constraint met with a margin >= 0 (None: nothing bounds the design)."""
    binding: tuple[str, ...]
    """``axis.constraint`` (and ``jamming``) at the smallest margin."""
    passed: bool | None = None


# ----------------------------------------------------------------------------------------
# Constraints on arrays of (damping, stiffness)


@dataclass(frozen=True)
class _Stable:
    """The stable stiffness intervals at each damping of a table, at every environment end."""

    intervals: tuple[tuple[tuple[float, float], ...], ...]


def _intersect(a: Sequence[tuple[float, float]], b: Sequence[tuple[float, float]]
               ) -> tuple[tuple[float, float], ...]:
    out = []
    for lo1, hi1 in a:
        for lo2, hi2 in b:
            lo, hi = max(lo1, lo2), min(hi1, hi2)
            if lo < hi:
                out.append((lo, hi))
    return tuple(sorted(out))


def stable_sets(problem: AxisProblem, dampings: Sequence[float]) -> _Stable | None:
    """The stiffnesses stable at every corner of the environment, at each damping."""
    if not problem.loops:
        return None
    return _stable_sets(problem.loops, tuple(dampings))


@functools.lru_cache(maxsize=64)
def _stable_sets(loops: tuple[ContactLoop, ...], dampings: tuple[float, ...]) -> _Stable:
    # Remembered: a remedy that changes a force limit or the friction solves the same loops
    # again, and labelling their regions is most of a solve's time.
    per_corner = [contact_slices(loop, loop.arm.delay, list(dampings)) for loop in loops]
    out = []
    for i in range(len(dampings)):
        common: tuple[tuple[float, float], ...] = ((0.0, math.inf),)
        for slices in per_corner:
            common = _intersect(common, slices[i].stable_intervals)
        out.append(common)
    return _Stable(tuple(out))


def _stability_margin(intervals: Sequence[tuple[float, float]], k: Array, m: float) -> Array:
    best = np.full(k.shape, UNSTABLE)
    with np.errstate(divide="ignore"):
        for lo, hi in intervals:
            below = np.full(k.shape, np.inf) if lo == 0 else k / (m * lo)
            above = np.full(k.shape, np.inf) if math.isinf(hi) else hi / (m * k)
            best = np.maximum(best, np.minimum(below, above) - 1.0)
    return np.asarray(best, dtype=float)


def _margins(problem: AxisProblem, b: Array, k: Array, stable: _Stable | None,
             rows: Sequence[int]) -> dict[str, Array]:
    """Each applicable margin on the grid b[rows] x k (shape len(rows) x len(k))."""
    task = problem.task
    bb = b[list(rows)][:, None]
    kk = k[None, :]
    out: dict[str, Array] = {}
    f, dx, dv = task.force_limit, task.max_position_error, task.max_velocity_error
    peak = eq_4_6(task, kk, bb, problem.inertia)
    if f is not None and peak is not None:
        out["force"] = np.broadcast_to(1.0 - peak / f, (len(rows), k.size)).copy()
    if dv and dx and np.any(bb > 0):
        with np.errstate(divide="ignore"):
            out["tracking"] = 1.0 - bb * dv / (kk * dx)
    if stable is not None:
        out["stability"] = np.vstack([
            _stability_margin(stable.intervals[r], k, problem.required_stiffness_margin)
            for r in rows])
    if problem.stiffness_cap is not None:
        out["export"] = np.broadcast_to(1.0 - kk / problem.stiffness_cap,
                                        (len(rows), k.size)).copy()
    return out


def _smallest(margins: dict[str, Array], shape: tuple[int, int]) -> Array:
    if not margins:
        return np.full(shape, np.inf)
    return np.asarray(np.minimum.reduce(list(margins.values())), dtype=float)


def _stiffness_scale(problem: AxisProblem, stable: _Stable | None) -> tuple[float, float]:
    """A log range of K that holds every bound of this axis with two decades to spare."""
    task = problem.task
    marks = []
    if task.force_limit is not None and task.max_position_error:
        marks.append(task.force_limit / task.max_position_error)
    if task.max_velocity_error and task.max_position_error:
        marks.extend(b * task.max_velocity_error / task.max_position_error
                     for b in problem.region_dampings if b > 0)
    if problem.stiffness_cap is not None:
        marks.append(problem.stiffness_cap)
    if stable is not None:
        for intervals in stable.intervals:
            marks.extend(v for lo, hi in intervals for v in (lo, hi) if 0 < v < math.inf)
    marks = [m for m in marks if m > 0 and math.isfinite(m)]
    if not marks:
        return 1e-3, 1e9
    return min(marks) / 100.0, max(marks) * 100.0


# ----------------------------------------------------------------------------------------
# The search


@dataclass
class _AxisSearch:
    """One axis's margins as functions of K, the best over its dampings."""

    problem: AxisProblem
    table: Array
    rows: list[int]
    stable: _Stable | None
    k_grid: Array
    """The log grid of K the search starts on (:func:`_stiffness_scale`)."""
    delay_cap: dict[int, float] = field(default_factory=dict)
    """Per row: the delay margin at that damping's best K, as a cap on its smallest margin."""
    delay_margins: dict[tuple[float, float], tuple[float, bool]] = field(default_factory=dict)
    """(B, K) -> :func:`_delay_margin`, remembered: the final design is usually a point the
    search already evaluated."""
    transient_cap: dict[int, float] = field(default_factory=dict)
    """Per row: the smallest transient margin at that damping's best K, as a cap."""
    transient_margins: dict[tuple[float, float], dict[str, float]] = field(default_factory=dict)

    def transients(self, b: float, k: float) -> dict[str, float]:
        key = (float(b), float(k))
        if key not in self.transient_margins:
            self.transient_margins[key] = _transient_margins(self.problem, b, k)
        return self.transient_margins[key]

    def delay_margin(self, b: float, k: float) -> tuple[float, bool]:
        key = (float(b), float(k))
        if key not in self.delay_margins:
            self.delay_margins[key] = _delay_margin(self.problem, b, k)
        return self.delay_margins[key]

    def grid(self, k: Array) -> Array:
        """Smallest margin per row of dampings (len(rows) x len(k))."""
        values = _smallest(_margins(self.problem, self.table, k, self.stable, self.rows),
                           (len(self.rows), k.size))
        for j, r in enumerate(self.rows):
            if r in self.delay_cap:
                values[j] = np.minimum(values[j], self.delay_cap[r])
            if r in self.transient_cap:
                values[j] = np.minimum(values[j], self.transient_cap[r])
        return values

    def best_margin(self, k: Array) -> Array:
        return self.profile(k)[0]

    def profile(self, k: Array) -> tuple[Array, Array]:
        """The best smallest margin at each K over the dampings, and which damping (row)."""
        values = self.grid(k)
        best = np.argmax(values, axis=0)
        return values[best, np.arange(k.size)], np.array(self.rows)[best]


def _distinct(values: Sequence[float]) -> list[float]:
    """Sorted, with values within 1e-9 of each other (a log grid's middle, 150.00000000000003
    beside the design's 150) kept once: the design's own."""
    out: list[float] = []
    for v in sorted(values, key=lambda v: (v, -len(repr(v)))):
        if out and abs(v - out[-1]) <= 1e-9 * max(abs(v), 1e-300):
            if len(repr(v)) < len(repr(out[-1])):
                out[-1] = v
            continue
        out.append(v)
    return out


def _axis_search(problem: AxisProblem) -> _AxisSearch:
    table = np.array(_distinct([*problem.region_dampings, *problem.dampings]))
    rows = [int(np.argmin(np.abs(table - b))) for b in problem.dampings]
    stable = stable_sets(problem, table.tolist())
    grid = np.geomspace(*_stiffness_scale(problem, stable), GRID)
    return _AxisSearch(problem, table, rows, stable, grid)


def _refined_argmax(objective: Callable[[Array], Array], k: Array, start: int) -> float:
    """The K maximising a one-dimensional objective near grid point ``start`` (REFINEMENTS
    levels of finer grids around it; ties to the stiffer)."""
    lo = k[max(start - 1, 0)]
    hi = k[min(start + 1, k.size - 1)]
    best = float(k[start])
    for _ in range(REFINEMENTS):
        fine = np.geomspace(lo, hi, REFINE)
        choice = _stiffest_best(objective(fine))
        best = float(fine[choice])
        lo, hi = fine[max(choice - 1, 0)], fine[min(choice + 1, fine.size - 1)]
    return best


def _ties(values: Array) -> NDArray[np.bool_]:
    """Where ``values`` is within TIE of its largest (an infinite largest: where it is that)."""
    top = np.max(values)
    if not np.isfinite(top):
        return values >= top
    return values >= top - TIE * max(1.0, abs(top))


def _stiffest_best(values: Array) -> int:
    return int(np.nonzero(_ties(values))[0][-1])


def solve(problem: DesignProblem, detail: bool = True, floor: float | None = None
          ) -> Solution:
    """The feasible region of every axis, and the design that maximises the smallest margin;
    ``detail`` False: the design and its margins only (no region, figure or worst ends).

    ``floor``: only whether the smallest margin reaches it matters (the remedies ask "feasible
    with this change?", floor 0). A delay or transient margin can only lower a design's other
    margins, so where those are already below the floor on some axis no delay margin is
    computed, and on each axis a damping whose other margins are below it is not capped: the
    margin returned is then exact where it reaches the floor, and below the floor (not
    exact) where it does not."""
    searches = {axis: _axis_search(p) for axis, p in problem.axes.items()}
    jam = _jamming(problem.jamming) if problem.jamming is not None else None
    chosen: dict[Axis, tuple[float, int]] = {}
    pair = problem.jamming.axes if problem.jamming is not None else None
    coupled = pair is not None and pair.insertion in searches and pair.lateral in searches
    for _ in range(3):
        # Further passes only where the delay or a transient margin binds: its value at each
        # damping's best K caps that damping's smallest margin.
        for axis, s in searches.items():
            if coupled and axis in (pair.insertion, pair.lateral):  # type: ignore[union-attr]
                continue
            if s.problem.responses:
                chosen[axis] = _transient_search(s)
                continue
            k = s.k_grid
            prof, _ = s.profile(k)
            start = _stiffest_best(prof)
            kbest = _refined_argmax(s.best_margin, k, start)
            chosen[axis] = (kbest, int(s.profile(np.array([kbest]))[1][0]))
        if coupled:
            assert pair is not None and jam is not None
            chosen.update(_pair(searches[pair.insertion], searches[pair.lateral],
                                jam.required_stiffness_ratio))
        paired = {pair.insertion, pair.lateral} if coupled and pair is not None else set()
        if floor is not None and _below(searches, chosen, floor):
            break  # infeasible whatever the delay margins: none needed
        if not (_cap_delays(searches, chosen, floor)
                | _cap_transients(searches, chosen, paired)):
            break
    return _assemble(problem, searches, chosen, jam, pair if coupled else None, detail)


def _pair(ins: _AxisSearch, lat: _AxisSearch, ratio: float | None
          ) -> dict[Axis, tuple[float, int]]:
    """Both axes of an insertion at once: maximise min(g_ins(K_i), g_lat(K_l), jamming)."""

    def best_on(ki: Array, kl: Array) -> tuple[int, int]:
        gi, _ = ins.profile(ki)
        gl, _ = lat.profile(kl)
        total = np.minimum(gi[:, None], gl[None, :])
        if ratio is None:
            total = np.minimum(total, UNSTABLE)
        else:
            total = np.minimum(total, ki[:, None] / (ratio * kl[None, :]) - 1.0)
        ties = np.argwhere(_ties(total))
        # Ties to the stiffer pair (largest K_ins K_lat).
        score = np.log(ki[ties[:, 0]]) + np.log(kl[ties[:, 1]])
        i, j = ties[int(np.argmax(score))]
        return int(i), int(j)

    ki, kl = ins.k_grid, lat.k_grid
    i, j = best_on(ki, kl)
    for _ in range(REFINEMENTS):
        ki = np.geomspace(ki[max(i - 1, 0)], ki[min(i + 1, ki.size - 1)], REFINE)
        kl = np.geomspace(kl[max(j - 1, 0)], kl[min(j + 1, kl.size - 1)], REFINE)
        i, j = best_on(ki, kl)
    out = {}
    for search, k in ((ins, float(ki[i])), (lat, float(kl[j]))):
        out[search.problem.axis] = (k, int(search.profile(np.array([k]))[1][0]))
    return out


def _delay_margin(problem: AxisProblem, b: float, k: float) -> tuple[float, bool]:
    """The smallest delay margin over the environment's ends, and whether it is a lower
    bound (a sampled loop's bounded scan found no instability). It depends on the loops
    alone: remembered across the solves of one process (the remedies re-solve the same loops
    with another force limit or friction; each delay margin costs tens of ms at long delays)."""
    return _loops_delay_margin(problem.loops, problem.delay, problem.delay_top, b, k)


@functools.lru_cache(maxsize=65536)
def _loops_delay_margin(loops: tuple[ContactLoop, ...], delay: float, top: float, b: float,
                        k: float) -> tuple[float, bool]:
    worst, searched = math.inf, False
    for loop in loops:
        dm: DelayMargin = contact_delay_margin(loop, b, k, top)
        value = dm.searched_to if dm.searched_to is not None else dm.delay
        if dm.lower > 0:
            # Stable only from dm.lower up: the nearer side of the window, as the upper end
            # that would leave the same room above the nominal delay.
            value = min(value, 2 * delay - dm.lower)
        if dm.searched_to is not None:
            searched = True
        if value < worst:
            worst = value
    return worst, searched


def _normalised_delay(problem: AxisProblem, margin: float) -> float | None:
    scale = problem.delay if problem.delay > 0 else problem.required_delay_margin
    if not problem.loops or scale <= 0:
        return None
    return (margin - problem.delay - problem.required_delay_margin) / scale


def _below(searches: dict[Axis, _AxisSearch], chosen: dict[Axis, tuple[float, int]],
           floor: float) -> bool:
    """Whether some axis's chosen design is below ``floor`` before any delay or transient
    cap: caps only lower margins, so the problem cannot reach the floor."""
    for axis, s in searches.items():
        if axis in chosen:
            k, row = chosen[axis]
            if s.grid(np.array([k]))[s.rows.index(row), 0] < floor:
                return True
    return False


def _cap_rows(s: _AxisSearch, caps: dict[int, float],
              margin_at: Callable[[float, float], float], floor: float | None = None) -> None:
    """Cap each damping row's smallest margin by ``margin_at(B, K)`` at its best K, best rows
    first, stopping at the first whose other margins are no better than the best capped value
    found (no row after it can win: a cap can only lower it), or below ``floor``."""
    grid = s.k_grid
    values = s.grid(grid)
    tops = values.max(axis=1)
    best = -math.inf
    for j in np.argsort(-tops):
        if tops[j] <= best or (floor is not None and tops[j] < floor):
            break
        r = s.rows[j]
        kr = float(grid[_stiffest_best(values[j])])
        caps[r] = margin_at(float(s.table[r]), kr)
        best = max(best, min(float(tops[j]), caps[r]))


def _cap_delays(searches: dict[Axis, _AxisSearch], chosen: dict[Axis, tuple[float, int]],
                floor: float | None = None) -> bool:
    """Where the delay margin of the chosen design is below its other margins, evaluate it at
    each damping's best K and cap that damping with it; True when any cap was added.

    Dampings are taken best first, and the evaluation stops at the first whose other margins
    are no better than the best capped value found: no damping after it can win (its delay
    can only lower it)."""
    added = False
    for axis, s in searches.items():
        if axis not in chosen or not s.problem.loops or s.delay_cap:
            continue
        k, row = chosen[axis]
        value = s.grid(np.array([k]))[s.rows.index(row), 0]
        margin = _normalised_delay(s.problem, s.delay_margin(s.table[row], k)[0])
        if margin is None or margin >= value:
            continue

        def delay_at(b: float, k: float, s: _AxisSearch = s) -> float:
            d = _normalised_delay(s.problem, s.delay_margin(b, k)[0])
            return -math.inf if d is None else d

        _cap_rows(s, s.delay_cap, delay_at, floor)
        added = True
    return added


def _transient_margins(problem: AxisProblem, b: float, k: float) -> dict[str, float]:
    """The transient margins of (B, K): per margin the smallest over the task's cases and
    the environment's ends (see the module's table)."""
    from impedtool.analysis.response import case_response

    if not problem.responses:
        return {}
    loop = problem.loops[0] if problem.loops else None
    if loop is not None and not b > 0:
        return {"settling": UNSTABLE}
    design = Impedance(k, b) if loop is not None else Impedance(k, b, problem.inertia)
    contact = (tuple(zip((lp.environment for lp in problem.loops), problem.corners,
                         strict=True)) if problem.loops else problem.response_environments)
    out: dict[str, float] = {}
    for req in problem.responses:
        environments = contact if req.case == "contact" else ((Environment(), {}),)
        assert req.step is not None
        try:
            found = case_response(loop, design, req, req.step, "", environments,
                                  problem.task.force_limit, "", "")
        except ValueError:  # no dynamics at all (K = B = J = 0)
            out["settling"] = UNSTABLE
            continue
        for name, value in found.margins.items():
            out[name] = min(out.get(name, math.inf), value)
    return out


TRANSIENT_COARSE = 9
"""Stiffnesses per damping of the transient search's first grid (log-spaced over the K that
meet the other margins); then TRANSIENT_REFINE points, twice, around the best of the
TRANSIENT_ROWS best dampings."""
TRANSIENT_REFINE = 5
TRANSIENT_ROWS = 1


def _transient_search(s: _AxisSearch) -> tuple[float, int]:
    """The (K, damping row) with the largest smallest margin, the transient margins included:
    each costs a simulation, so they are evaluated on a coarse grid of K per damping (over the
    stiffnesses that meet the other margins, or where they are best), then refined around the
    best damping's best K. Bounded: len(rows) * 9 + 2 * 5 evaluations."""
    grid = s.k_grid
    static = s.grid(grid)

    def objective(j: int, ks: Array) -> Array:
        others = s.grid(ks)[j]
        b = float(s.table[s.rows[j]])
        transient = np.array([min(s.transients(b, float(k)).values(), default=math.inf)
                              for k in ks])
        return np.asarray(np.minimum(others, transient), dtype=float)

    found = []
    for j in range(len(s.rows)):
        row = static[j]
        inside = np.nonzero(row >= min(0.0, float(row.max())) - TIE)[0]
        lo, hi = float(grid[inside[0]]), float(grid[inside[-1]])
        ks = np.geomspace(lo, hi, TRANSIENT_COARSE) if hi > lo else np.array([lo])
        values = objective(j, ks)
        i = _stiffest_best(values)
        found.append((float(values[i]), j, ks, i))
    best_value, best_k, best_row = -math.inf, float(grid[0]), s.rows[0]
    for value, j, ks, i in sorted(found, key=lambda f: -f[0])[:TRANSIENT_ROWS]:
        k_best = float(ks[i])
        lo, hi = float(ks[max(i - 1, 0)]), float(ks[min(i + 1, ks.size - 1)])
        for _ in range(2):
            if hi <= lo:
                break
            fine = np.geomspace(lo, hi, TRANSIENT_REFINE)
            values = objective(j, fine)
            c = _stiffest_best(values)
            if values[c] >= value - TIE * max(1.0, abs(value)):
                value, k_best = float(values[c]), float(fine[c])
            lo, hi = float(fine[max(c - 1, 0)]), float(fine[min(c + 1, fine.size - 1)])
        if value > best_value + TIE * max(1.0, abs(best_value)) or (
                abs(value - best_value) <= TIE * max(1.0, abs(best_value)) and k_best > best_k):
            best_value, best_k, best_row = value, k_best, s.rows[j]
    return best_k, best_row


def _cap_transients(searches: dict[Axis, _AxisSearch], chosen: dict[Axis, tuple[float, int]],
                    paired: set[Axis]) -> bool:
    """For the two axes of an insertion (searched together, on the other margins): the
    transient margins evaluated at each damping's best K as a cap on that damping, best
    dampings first, until no damping left can win; True when any cap was added."""
    added = False
    for axis, s in searches.items():
        if axis not in chosen or not s.problem.responses or s.transient_cap \
                or axis not in paired:
            continue

        def transient_at(b: float, k: float, s: _AxisSearch = s) -> float:
            return min(s.transients(b, k).values(), default=math.inf)

        _cap_rows(s, s.transient_cap, transient_at)
        added = True
    return added


def _jamming(problem: JammingProblem) -> JammingResult:
    geometry, ends, ratio = worst_jamming(problem.geometry, problem.spans)
    return JammingResult(ratio, ends, None, 1.0 / math.tan(geometry.chamfer_angle),
                         chamfer_capture(problem.geometry, problem.spans))


# ----------------------------------------------------------------------------------------
# Results


def _margins_at(problem: AxisProblem, stable: _Stable | None, table: Array, row: int,
                k: float) -> dict[str, float]:
    found = _margins(problem, table, np.array([k]), stable, [row])
    return {name: float(v[0, 0]) for name, v in found.items()}


def _feasible(search: _AxisSearch, extra: Callable[[Array], Array] | None
              ) -> tuple[tuple[FeasibleSlice, ...], list[float], list[float]]:
    """Per damping of the region table, the K interval where every margin is >= 0 (the widest
    one, where there are several), its ends refined by bisection."""
    p = search.problem
    k = search.k_grid
    rows = list(range(search.table.size))
    slices, lows, highs = [], [], []
    for r in rows:

        def smallest(x: Array, r: int = r) -> Array:
            m = _smallest(_margins(p, search.table, x, search.stable, [r]), (1, x.size))[0]
            return np.asarray(np.minimum(m, extra(x)) if extra is not None else m, dtype=float)

        ok = smallest(k) >= 0
        if not ok.any():
            slices.append(FeasibleSlice(float(search.table[r]), None))
            lows.append(math.nan)
            highs.append(math.nan)
            continue
        # Runs of feasible grid points; the longest one is reported.
        edges = np.flatnonzero(np.diff(np.concatenate(([0], ok.astype(int), [0]))))
        runs = list(zip(edges[::2], edges[1::2] - 1, strict=True))
        first, last = max(runs, key=lambda run: run[1] - run[0])
        lo = _edge(smallest, k, first, -1)
        hi = _edge(smallest, k, last, +1)
        slices.append(FeasibleSlice(float(search.table[r]), (lo, hi)))
        lows.append(lo)
        highs.append(hi)
    return tuple(slices), lows, highs


def _edge(smallest: Callable[[Array], Array], k: Array, inside: int, step: int) -> float:
    """The region's edge between a feasible grid point and its infeasible neighbour: finer
    log grids between them, each EDGE_POINTS wide (vectorised, unlike a scalar bisection)."""
    outside = inside + step
    if outside < 0 or outside >= k.size:
        return float(k[inside]) if 0 < inside < k.size - 1 else (
            0.0 if step < 0 else math.inf)
    good, bad = float(k[inside]), float(k[outside])
    for _ in range(EDGE_LEVELS):
        points = np.geomspace(good, bad, EDGE_POINTS)
        ok = smallest(points) >= 0
        # The last feasible point walking from ``good`` towards ``bad``.
        last = int(np.argmin(ok)) - 1 if not ok.all() else EDGE_POINTS - 1
        good, bad = float(points[max(last, 0)]), float(points[min(last + 1, EDGE_POINTS - 1)])
    return good


def _bounded(k: float, grid: Array) -> str | None:
    """Why the search ran to the end of its range (nothing bounds K on that side), or None."""
    if k >= grid[-1] * 0.999:
        return ("nothing bounds the stiffness from above (no force limit with a position error, "
                "no stable-interval end, no export cap): the margins grow without limit with K")
    if k <= grid[0] * 1.001:
        return ("nothing bounds the stiffness from below (no stable interval with a lower end "
                "above 0, and no tracking margin, which needs a damping, a velocity error and a "
                "position error): the smallest margin is largest at K -> 0, a design that does "
                "not follow its reference")
    return None


def _assemble(problem: DesignProblem, searches: dict[Axis, _AxisSearch],
              chosen: dict[Axis, tuple[float, int]], jam: JammingResult | None,
              pair: InsertionAxes | None, detail: bool = True) -> Solution:
    designs: dict[Axis, AxisDesign] = {}
    ratio = None
    if pair is not None and pair.insertion in chosen and pair.lateral in chosen:
        ratio = chosen[pair.insertion][0] / chosen[pair.lateral][0]
    for axis, s in searches.items():
        p = s.problem
        k, row = chosen[axis]
        b = float(s.table[row])
        unbounded = _bounded(k, s.k_grid)
        values = _margins_at(p, s.stable, s.table, row, k)
        jam_bound: Callable[[Array], Array] | None = None
        jam_min = jam_max = None
        if pair is not None and jam is not None and axis in (pair.insertion, pair.lateral):
            r = jam.required_stiffness_ratio
            other = chosen[pair.lateral if axis == pair.insertion else pair.insertion][0]
            if r is None:
                values["jamming"] = UNSTABLE
                jam_bound = lambda x: np.full(x.shape, UNSTABLE)  # noqa: E731
            elif axis == pair.insertion:
                values["jamming"] = k / (r * other) - 1.0
                jam_min = r * other
                jam_bound = lambda x, o=other, r=r: x / (r * o) - 1.0  # noqa: E731
            else:
                values["jamming"] = other / (r * k) - 1.0
                jam_max = other / r
                jam_bound = lambda x, o=other, r=r: o / (r * x) - 1.0  # noqa: E731
        delay_margin, searched = (None, False)
        if p.loops:
            delay_margin, searched = s.delay_margin(b, k)
            normalised = _normalised_delay(p, delay_margin)
            if normalised is not None:
                values["delay"] = normalised
        values.update(s.transients(b, k))
        margins = AxisMargins(**values)
        smallest = margins.smallest
        feasible, lows, highs = _feasible(s, jam_bound) if detail else ((), [], [])
        stiffness_min = None
        worst: dict[str, dict[str, str]] = {}
        if s.stable is not None:
            intervals = s.stable.intervals[row]
            holding = [lo for lo, hi in intervals if lo <= k <= hi]
            stiffness_min = holding[0] if holding else (intervals[0][0] if intervals else None)
            if detail:
                worst["stability"] = _worst_environment(p, b, k)
        if jam is not None and axis in (pair.insertion, pair.lateral if pair else ()):  # type: ignore[union-attr]
            worst["jamming"] = jam.worst_case
        task = p.task
        # Eq. 4-6 at the recommendation, every term the task gives (J da alone included).
        at = eq_4_6(task, k, b, p.inertia)
        peak = None if at is None else float(at)
        tol = TIE * max(1.0, abs(smallest)) if smallest is not None else 0.0
        binding = tuple(n for n, v in margins.present().items()
                        if smallest is not None and v <= smallest + max(tol, BINDING))
        figure = _figure(s, lows, highs, jam_min, jam_max) if detail else None
        recommended = None if unbounded else Impedance(k, b, p.inertia)
        designs[axis] = AxisDesign(
            recommended=recommended, margins=None if unbounded else margins,
            smallest_margin=None if unbounded else smallest,
            binding=() if unbounded else binding, damping_held=not p.damping_free,
            feasible=feasible, peak_force=None if unbounded else peak,
            stiffness_min=stiffness_min, delay_margin=None if unbounded else delay_margin,
            delay_margin_searched=searched, worst_case=worst, unbounded=unbounded,
            figure=figure)
    judged = {a: d.smallest_margin for a, d in designs.items() if d.smallest_margin is not None}
    any_region = any(sl.stiffness is not None for d in designs.values() for sl in d.feasible)
    if judged:
        smallest_all = min(judged.values())
        binding_all = tuple(f"{a}.{n}" for a, d in designs.items() if d.smallest_margin is not None
                            and d.smallest_margin <= smallest_all + BINDING
                            for n in d.binding)
        feasible_all: bool | None = smallest_all >= 0
    else:
        smallest_all, binding_all = None, ()
        feasible_all = None if any_region else False
    if jam is not None and jam.impossible:
        feasible_all = False
    jam_out = replace(jam, stiffness_ratio=ratio) if jam is not None else None
    return Solution(designs, jam_out, smallest_all, feasible_all, binding_all, feasible_all)


def _worst_environment(problem: AxisProblem, b: float, k: float) -> dict[str, str]:
    """The environment end whose stable interval leaves the design the least margin."""
    if len(problem.loops) < 2:
        return {}
    margins = []
    for loop in problem.loops:
        (slice_,) = contact_slices(loop, loop.arm.delay, [b])
        margins.append(float(_stability_margin(slice_.stable_intervals, np.array([k]),
                                               problem.required_stiffness_margin)[0]))
    return dict(problem.corners[int(np.argmin(margins))])


def _figure(s: _AxisSearch, lows: list[float], highs: list[float], jam_min: float | None,
            jam_max: float | None) -> RegionFigure:
    p = s.problem
    task = p.task
    b = s.table
    force = tracking = smin = smax = None
    if task.force_limit is not None and task.max_position_error:
        # Eq. 4-6 solved for K at each damping: the force limit less J da and B dv, over dx.
        used = eq_4_6(replace(task, max_position_error=0.0), 0.0, b, p.inertia)
        left = task.force_limit - (used if used is not None else 0.0)
        force = tuple(float(v) for v in np.maximum(left, 0.0) / task.max_position_error)
    if task.max_velocity_error and task.max_position_error:
        tracking = tuple(float(v) for v in b * task.max_velocity_error / task.max_position_error)
    if s.stable is not None:
        m = p.required_stiffness_margin
        smin = tuple(min((lo for lo, _ in iv), default=math.nan) * m for iv in s.stable.intervals)
        smax = tuple(max((hi for _, hi in iv), default=math.nan) / m for iv in s.stable.intervals)
    return RegionFigure(tuple(float(v) for v in b), force, tracking, smin, smax, jam_min,
                        jam_max, p.stiffness_cap, tuple(lows), tuple(highs))


# ----------------------------------------------------------------------------------------
# A given design (the spec's own) judged on the same constraints


@dataclass(frozen=True)
class JudgedAxis:
    """One axis of a given design: its margins on the problem's constraints (as the
    recommendation's are computed), and whether every one is met."""

    design: Impedance
    margins: AxisMargins
    smallest_margin: float | None
    binding: tuple[str, ...]
    peak_force: float | None
    delay_margin: float | None
    """The smallest delay (s) at which the design is unstable over the environment's ends."""
    json_properties: ClassVar[tuple[str, ...]] = ("passed",)

    @property
    def passed(self) -> bool | None:
        if self.smallest_margin is None:
            return None
        return self.smallest_margin >= 0


@dataclass(frozen=True)
class JudgedDesign:
    """A given design on every axis of a problem it sets a stiffness on."""

    axes: dict[Axis, JudgedAxis]
    stiffness_ratio: float | None
    """K_ins / K_lat of the design, where the problem has an insertion."""
    unset: tuple[Axis, ...]
    """Axes of the problem on which the design gives no stiffness: not judged."""
    smallest_margin: float | None
    binding: tuple[str, ...]
    passed: bool | None


def judge(problem: DesignProblem, designs: dict[Axis, Impedance]) -> JudgedDesign:
    """The margins of ``designs`` (one impedance per axis, SI) on the requirements of
    ``problem`` (force, jamming, stability, delay, export), at the same worst ends of the ranges
    as :func:`solve` judges its recommendation.

    Not ``tracking``: it is the recommendation's preference for a design that follows its
    reference (without it nothing bounds K from below), not a requirement of the task; the
    report's own planar design lags its reference by more than the position error on purpose
    (the reference ends beyond the slot), and `derive` and `check` do not judge it either."""
    jam = _jamming(problem.jamming) if problem.jamming is not None else None
    pair = problem.jamming.axes if problem.jamming is not None else None
    ratio = None
    if pair is not None:
        ins, lat = designs.get(pair.insertion), designs.get(pair.lateral)
        if ins is not None and lat is not None and ins.stiffness is not None \
                and lat.stiffness:
            ratio = ins.k / lat.k
    axes: dict[Axis, JudgedAxis] = {}
    unset = []
    for axis, p in problem.axes.items():
        given = designs.get(axis)
        if given is None or given.stiffness is None:
            unset.append(axis)
            continue
        design = given.filled()
        b, k = design.b, design.k
        problem_here = replace(p, inertia=design.j)
        stable = stable_sets(problem_here, [b])
        values = _margins_at(problem_here, stable, np.array([b]), 0, k)
        values.pop("tracking", None)
        if pair is not None and jam is not None and axis in (pair.insertion, pair.lateral):
            r = jam.required_stiffness_ratio
            if jam.impossible or r is None:
                values["jamming"] = UNSTABLE
            elif ratio is not None:
                values["jamming"] = ratio / r - 1.0
        delay_margin = None
        if p.loops:
            delay_margin, _ = _delay_margin(p, b, k)
            normalised = _normalised_delay(p, delay_margin)
            if normalised is not None:
                values["delay"] = normalised
        values.update(_transient_margins(problem_here, b, k))
        margins = AxisMargins(**values)
        smallest = margins.smallest
        binding = tuple(n for n, v in margins.present().items()
                        if smallest is not None and v <= smallest + BINDING)
        axes[axis] = JudgedAxis(design, margins, smallest, binding, peak_force(p.task, design),
                                delay_margin)
    judged = {a: d.smallest_margin for a, d in axes.items() if d.smallest_margin is not None}
    if not judged:
        return JudgedDesign(axes, ratio, tuple(unset), None, (), None)
    smallest_all = min(judged.values())
    binding_all = tuple(f"{a}.{n}" for a, d in axes.items() if d.smallest_margin is not None
                        and d.smallest_margin <= smallest_all + BINDING for n in d.binding)
    return JudgedDesign(axes, ratio, tuple(unset), smallest_all, binding_all, smallest_all >= 0)
