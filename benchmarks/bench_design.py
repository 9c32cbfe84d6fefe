"""Benchmark: `impedtool design` of a six-axis spec with ranges, the cost by constraint.

Run:  python benchmarks/bench_design.py
The spec is benchmarks/six_axis_design.yaml: six axes with force and torque limits, a position
loop against the environment on each (0.03 s delay, continuous time, the environment's
stiffness a range on every axis), an insertion on z/y with friction, chamfer angle and
misalignment ranges, required stiffness and delay margins. Compared in the same run:

- impedtool: `build_problem` + `solve` (the maximin over 26 dampings x continuous K, the
  feasible region at every damping, the delay margin of the recommendation), its time split
  by where it goes (the stability regions, the delay margins, the jamming corners, the
  feasible-region edges, and the search itself);
- what a user would otherwise write: a grid over the same dampings and 60 stiffnesses per
  axis, each point checked for stability at both ends of the environment range with
  python-control's Pade(6) approximation of the delay and the closed-loop poles, the force and
  tracking margins in closed form, the required margins checked as stability at K / 1.5-like
  ratio and at the delay plus the required delay margin, the best smallest margin kept (no
  jamming coupling, no refinement: less than impedtool does).

The grid's best smallest margin can only be at most impedtool's (a coarser search of fewer
constraints would be larger only if impedtool missed the optimum); the run prints both.
"""

from __future__ import annotations

import statistics
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from impedtool.analysis import design as design_module
from impedtool.evaluation.design import build_problem
from impedtool.spec import load_spec

SPEC = Path(__file__).resolve().parent / "six_axis_design.yaml"
GRID_K = 60


def timed(spent: dict[str, float], name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[name] += time.perf_counter() - start

    return wrapper


def impedtool_design() -> tuple[float, dict[str, float], dict[str, float]]:
    spent: dict[str, float] = defaultdict(float)
    originals = {
        "stability regions": ("_stable_sets", design_module._stable_sets),
        "delay margins": ("_delay_margin", design_module._delay_margin),
        "feasible-region edges": ("_feasible", design_module._feasible),
    }
    jamming = design_module.worst_jamming
    design_module._stable_sets.cache_clear()
    try:
        for name, (attr, fn) in originals.items():
            setattr(design_module, attr, timed(spent, name, fn))
        design_module.worst_jamming = timed(spent, "jamming corners", jamming)
        start = time.perf_counter()
        loaded = load_spec(SPEC)
        problem, _, _ = build_problem(loaded)
        solution = design_module.solve(problem)
        total = time.perf_counter() - start
    finally:
        for attr, fn in originals.values():
            setattr(design_module, attr, fn)
        design_module.worst_jamming = jamming
    spent["search (force, tracking, export, maximin)"] = total - sum(spent.values())
    return total, dict(spent), {str(a): d.smallest_margin for a, d in solution.axes.items()
                                if d.smallest_margin is not None}


def pade_stable(p: Any, b: float, k: float) -> bool:
    """Stable at both environment ends, at K / m (the required stiffness margin m) and at the
    nominal delay plus the required delay margin, by python-control's Pade(6) poles."""
    import control

    m = p.required_stiffness_margin
    delays = [control.tf(*control.pade(t, 6)) for t in (p.delay, p.delay + p.required_delay_margin)]
    for loop in p.loops:
        arm, env = loop.arm, loop.environment
        # Figure 5-4: sensed force -> impedance filter 1/(B s + K) -> position servo loaded by
        # the environment, Km/(Jm s^2 + Bm s + Km + Ke) -> Ke, delayed (as
        # benchmarks/bench_stability.py writes it).
        servo = control.tf([arm.stiffness], [arm.inertia, arm.damping,
                                             arm.stiffness + env.stiffness])
        for kk, delay in ((k / m, delays[0]), (k, delays[1])):
            loop_tf = servo * control.tf([env.stiffness], [1.0]) * delay * control.tf(
                [1.0], [b, kk])
            closed = control.feedback(control.tf([1.0], [1.0]), loop_tf)
            if np.any(np.real(control.poles(closed)) >= 0):
                return False
    return True


def grid_baseline() -> tuple[float, dict[str, float]]:
    loaded = load_spec(SPEC)
    problem, _, _ = build_problem(loaded)
    start = time.perf_counter()
    best_by_axis = {}
    for axis, p in problem.axes.items():
        task = p.task
        assert task.force_limit is not None and task.max_position_error is not None
        dx, dv = task.max_position_error, task.max_velocity_error or 0.0
        k_top = task.force_limit / dx
        ks = np.geomspace(k_top / 1000, k_top, GRID_K)
        best = -np.inf
        for b in p.dampings:
            for k in ks:
                force = 1 - (b * dv + k * dx) / task.force_limit
                tracking = 1 - b * dv / (k * dx)
                if min(force, tracking) <= best:
                    continue
                stable = pade_stable(p, float(b), float(k))
                if stable:
                    best = max(best, min(force, tracking))
        best_by_axis[str(axis)] = float(best)
    return time.perf_counter() - start, best_by_axis


def main() -> None:
    runs = [impedtool_design() for _ in range(5)]
    totals = [r[0] for r in runs]
    median = statistics.median(totals)
    chosen = runs[totals.index(sorted(totals)[len(totals) // 2])]
    print(f"impedtool design, 6 axes with ranges: {median * 1000:.0f} ms (median of 5; "
          f"first run {totals[0] * 1000:.0f} ms)")
    for name, seconds in sorted(chosen[1].items(), key=lambda kv: -kv[1]):
        print(f"  {name}: {seconds * 1000:.0f} ms")
    loaded = load_spec(SPEC)
    problem, _, _ = build_problem(loaded)
    solution = design_module.solve(problem)
    held = all(pade_stable(problem.axes[a], d.recommended.b, d.recommended.k)
               for a, d in solution.axes.items() if d.recommended is not None)
    print(f"impedtool's recommendation stable by the Pade(6) check at every end, with the "
          f"required margins: {held}")
    seconds, best = grid_baseline()
    print(f"grid search with python-control (Pade 6, {GRID_K} K x the same dampings per axis, "
          f"both environment ends, no delay margin or jamming): {seconds:.1f} s")
    print("smallest margin per axis, impedtool (every constraint, the stability and delay "
          "margins' values among them) / grid (min of force and tracking among the points "
          "the Pade check passes: a relaxed objective, an upper bound; y and z also have "
          "jamming in impedtool):")
    for axis, margin in chosen[2].items():
        print(f"  {axis}: {margin:.4f} / {best[axis]:.4f}")


if __name__ == "__main__":
    main()
