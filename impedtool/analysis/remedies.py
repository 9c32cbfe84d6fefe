"""What change of the report's design options makes an infeasible task feasible.

Each remedy is found by solving the design problem again with the option changed (bisection
on the change's size) and is reported only where that solution is feasible: the smallest
change of one option that this search finds, never an estimate. The options are the report's
(sections 4.1 and 5.1.1): a shorter computational delay, a larger force limit, a compliance in
series with the force sensor, inertia added outboard of it, and a lower bound on the friction.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

from impedtool.analysis.design import AxisProblem, DesignProblem, Solution, solve
from impedtool.core.parallel import parallel_map
from impedtool.core.records import Axis, EndEffectorOptions, Span

BISECTIONS = 10
"""Halvings of a bracket (to 0.1 % of a linear one, or of its ratio on a log scale)."""
SERIES_FACTORS = (100.0, 30.0, 10.0, 3.0, 1.0, 0.3, 0.1, 0.03, 0.01, 0.003, 0.001)
"""Series stiffness as a multiple of the environment's, the mildest (stiffest) first."""
INERTIA_FACTORS = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0)
"""Added inertia as a multiple of the arm's, the mildest (smallest) first."""
MAX_SOLVES = 2 * (len(SERIES_FACTORS) + BISECTIONS)
"""Solves of the design problem one option's search may make: its bound by work, never by
time, so that the same spec gives the same remedies on any machine. The longest search (a
scan of the series factors, then a bisection) needs 21; one that would need more says so."""


class _OutOfWorkError(Exception):
    pass


@dataclass(frozen=True)
class Remedy:
    """One change that makes the task feasible, and the margin it leaves."""

    option: str
    """delay, force_limit, series_stiffness, added_inertia or friction."""
    change: str
    """What to change, for a person, with units."""
    values: dict[str, float]
    """The changed spec values, by spec key path (SI)."""
    smallest_margin: float
    """The smallest normalised margin of the design solved with the change (>= 0)."""


OPTIONS = ("force_limit", "friction", "delay", "series_stiffness", "added_inertia")
"""In the order they are searched: the first two leave the loops as they are (their stability
regions are remembered from the first solve), the others label new ones."""


def remedies(problem: DesignProblem, solution: Solution, jobs: int | None = None
             ) -> tuple[tuple[Remedy, ...], tuple[tuple[str, str], ...]]:
    """Every option whose change makes the problem feasible, each at its smallest change, and
    the options whose search ended at a bound, with which ('bound': :data:`MAX_SOLVES`;
    'work': :data:`REMEDY_WORK`), searched on ``jobs`` processes."""
    stability = bool([a for a, p in problem.axes.items() if p.loops])
    options = [o for o in OPTIONS
               if (o not in ("delay", "series_stiffness", "added_inertia") or stability)
               and (o != "friction" or problem.jamming is not None)]
    found = parallel_map(_search, [(o, problem, solution) for o in options], jobs, threshold=2)
    out = tuple(r for r in found if isinstance(r, Remedy))
    unfinished = tuple((o, str(r)) for o, r in zip(options, found, strict=True)
                       if r in ("bound", "work"))
    return out, unfinished


REMEDY_WORK = 4e9
"""The spectral work one option's search may do (the sum of N^3 over its eigenvalue problems
of N states, :func:`impedtool.analysis.stability.spectral.bounded_work`): about 3 s on a
2-core machine of 2026. A heavier change (10 kg added to a loop with a 0.09 s delay costs a
solve of minutes) ends the search there, said to be unfinished."""


def _search(args: tuple[str, DesignProblem, Solution]) -> Remedy | str:
    """One option's search: its remedy, 'none' when no change of it helps, or 'bound' where it
    reached :data:`MAX_SOLVES` or :data:`REMEDY_WORK`."""
    from impedtool.analysis.stability.spectral import WorkBoundError, bounded_work

    option, problem, solution = args
    global _solves
    _solves = 0
    axes = [a for a, p in problem.axes.items() if p.loops]
    try:
        with bounded_work(REMEDY_WORK):
            return _found(option, problem, solution, axes)
    except _OutOfWorkError:
        return "bound"
    except WorkBoundError:
        return "work"


def _found(option: str, problem: DesignProblem, solution: Solution, axes: list[Axis]
           ) -> Remedy | str:
    if option == "delay":
        found = _delay(problem)
    elif option == "series_stiffness":
        found = _series(problem, axes)
    elif option == "added_inertia":
        found = _added_inertia(problem, axes)
    elif option == "force_limit":
        found = _force_limit(problem, solution)
    else:
        found = _friction(problem)
    return "none" if found is None else found


_solves = 0
"""Solves made by the search running in this process (each search runs in one process)."""


def _margin(problem: DesignProblem) -> float:
    global _solves
    if _solves >= MAX_SOLVES:
        raise _OutOfWorkError
    _solves += 1
    # Feasible or not is the question: margins below 0 need no delay margin (floor 0). Where
    # the floor's answer is feasible, the full solve decides (the two can differ near 0 by the
    # refinement of the design's grid, and the remedy must hold when applied and re-solved).
    s = solve(problem, detail=False, floor=0.0)
    if s.smallest_margin is not None and s.smallest_margin >= 0:
        s = solve(problem, detail=False)
    if s.smallest_margin is None:
        return -math.inf
    if s.jamming is not None and s.jamming.required_stiffness_ratio is None:
        return -math.inf
    return s.smallest_margin


def _bisect(feasible_at: Callable[[float], DesignProblem], good: float, bad: float,
            margin: float, log: bool = False) -> tuple[float, float]:
    """The value nearest ``bad`` at which the problem is feasible (``good`` is, with
    ``margin``; ``bad`` is not), and the margin there."""
    for _ in range(BISECTIONS):
        mid = math.sqrt(good * bad) if log else 0.5 * (good + bad)
        m = _margin(feasible_at(mid))
        if m >= 0:
            good, margin = mid, m
        else:
            bad = mid
    return good, margin


def _with_loops(problem: DesignProblem, change: Callable[[Axis, AxisProblem], AxisProblem],
                axes: list[Axis]) -> DesignProblem:
    return replace(problem, axes={a: change(a, p) if a in axes else p
                                  for a, p in problem.axes.items()})


def _delay(problem: DesignProblem) -> Remedy | None:
    nominal = max(p.delay for p in problem.axes.values() if p.loops)
    if nominal <= 0:
        return None

    def at(t: float) -> DesignProblem:
        def change(_: Axis, p: AxisProblem) -> AxisProblem:
            loops = tuple(replace(lp, arm=replace(lp.arm, delay=t)) for lp in p.loops)
            return replace(p, loops=loops)

        return _with_loops(problem, change, [a for a, p in problem.axes.items() if p.loops])

    at_zero = _margin(at(0.0))
    if at_zero < 0:
        return None
    value, margin = _bisect(at, 0.0, nominal, at_zero)
    return Remedy("delay", f"computational delay at most {value:.4g} s (now {nominal:.4g} s)",
                  {"manipulator.delay": value}, margin)


def _series(problem: DesignProblem, axes: list[Axis]) -> Remedy | None:
    def environment_stiffness(p: AxisProblem) -> float:
        return max((lp.environment.stiffness for lp in p.loops), default=0.0) or max(
            lp.arm.stiffness for lp in p.loops) or 1.0

    scale = {a: environment_stiffness(problem.axes[a]) for a in axes}

    def at(factor: float) -> DesignProblem:
        def change(a: Axis, p: AxisProblem) -> AxisProblem:
            loops = tuple(replace(lp, end_effector=EndEffectorOptions(
                factor * scale[a], lp.end_effector.added_inertia)) for lp in p.loops)
            return replace(p, loops=loops)

        return _with_loops(problem, change, axes)

    return _grid_remedy(at, SERIES_FACTORS, "series_stiffness", axes, scale, "stiffness",
                        "a compliance in series with the force sensor")


def _added_inertia(problem: DesignProblem, axes: list[Axis]) -> Remedy | None:
    scale = {a: max(lp.arm.inertia for lp in problem.axes[a].loops) for a in axes}

    def at(factor: float) -> DesignProblem:
        def change(a: Axis, p: AxisProblem) -> AxisProblem:
            loops = tuple(replace(lp, end_effector=EndEffectorOptions(
                lp.end_effector.series_stiffness, factor * scale[a])) for lp in p.loops)
            return replace(p, loops=loops)

        return _with_loops(problem, change, axes)

    return _grid_remedy(at, INERTIA_FACTORS, "added_inertia", axes, scale, "inertia",
                        "inertia added outboard of the force sensor")


def _first_feasible(at: Callable[[float], DesignProblem], factors: tuple[float, ...],
                    previous: float | None = None) -> tuple[float, float] | None:
    """The mildest factor of the grid that is feasible, refined by bisection (on a log scale)
    towards the infeasible one before it; None when none is."""
    for factor in factors:
        try:
            margin = _margin(at(factor))
        except ValueError:
            return None
        if margin >= 0:
            if previous is None:
                return factor, margin
            return _bisect(at, factor, previous, margin, log=True)
        previous = factor
    return None


def _grid_remedy(at: Callable[[float], DesignProblem], factors: tuple[float, ...],
                 option: str, axes: list[Axis], scale: dict[Axis, float], unit_name: str,
                 what: str) -> Remedy | None:
    found = _first_feasible(at, factors)
    if found is None:
        return None
    value, margin = found
    values = {f"end_effector.axes.{a}.{option}": value * scale[a] for a in axes}
    shown = ", ".join(f"{a}: {value * scale[a]:.4g} {getattr(a.units, unit_name)}" for a in axes)
    return Remedy(option, f"{what}, {option} {shown}", values, margin)


FORCE_FACTORS = (1.01, 1.03, 1.1, 1.3, 2.0, 3.0, 10.0, 30.0, 100.0, 1000.0)
"""Force limits as multiples of the spec's, the mildest first."""


def _force_limit(problem: DesignProblem, solution: Solution) -> Remedy | None:
    limited = [a for a, p in problem.axes.items() if p.task.force_limit is not None]
    if not limited:
        return None
    # The binding axes' limits first; all of them where that is not enough.
    first = [a for a in limited if f"{a}.force" in solution.binding] or limited
    for axes in ([first, limited] if first != limited else [limited]):
        def at(factor: float, axes: list[Axis] = axes) -> DesignProblem:
            def change(_: Axis, p: AxisProblem) -> AxisProblem:
                assert p.task.force_limit is not None
                return replace(p, task=replace(p.task, force_limit=p.task.force_limit * factor))

            return _with_loops(problem, change, axes)

        found = _first_feasible(at, FORCE_FACTORS, previous=1.0)
        if found is None:
            continue
        factor, margin = found
        values = {}
        parts = []
        for a in axes:
            limit = problem.axes[a].task.force_limit
            assert limit is not None
            values[f"task.axes.{a}.force_limit"] = limit * factor
            parts.append(f"{a}: {limit:.4g} -> {limit * factor:.4g} {a.units.force}")
        return Remedy("force_limit", f"force limits raised by {100 * (factor - 1):.3g} % ("
                      f"{', '.join(parts)})", values, margin)
    return None


def _friction(problem: DesignProblem) -> Remedy | None:
    jam = problem.jamming
    assert jam is not None
    span = jam.spans.get("friction")
    top = span.high if span is not None else jam.geometry.friction
    low = span.low if span is not None else 0.0

    def at(mu: float) -> DesignProblem:
        spans = dict(jam.spans)
        geometry = jam.geometry
        if span is not None and mu > span.low:
            spans["friction"] = Span(span.low, mu)
        else:
            spans.pop("friction", None)
            geometry = replace(geometry, friction=mu)
        return replace(problem, jamming=replace(jam, geometry=geometry, spans=spans))

    if top <= 0:
        return None
    at_low = _margin(at(low))
    if at_low < 0:
        return None
    value, margin = _bisect(at, low, top, at_low)
    return Remedy("friction", f"friction at most {value:.4g} (now up to {top:.4g}): a "
                  "smoother or lubricated surface", {"task.insertion.friction": value}, margin)
