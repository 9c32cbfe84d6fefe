"""Benchmark: step responses of a sampled loop, as `derive` and `design` compute them.

Run:  python benchmarks/bench_response.py
The shipped torque-based Franka example (3 kg, 2 N*s/m, 1 ms period and delay; K 400 N/m,
D 40 N*s/m) stepping 5 mm into its 5000 N/m spring, and the report's testbed at 30 ms with a
0.1 s delay (3 1/3 samples). Compared in the same run, on the same discrete system:

- impedtool: the samples taken in blocks of powers of the transition matrix
  (`impedtool.analysis.response.step_response`, method "blocks");
- what a user would otherwise write: python-control's `control.step_response` of the same
  `control.ss(..., dt=h)` (scipy's `dlsim`, one Python step per sample).

The largest difference of the two responses, relative to the response's peak, is their
agreement. Then the cost of `design`'s transient search on the Franka spec (a count of
simulations, each timed).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from impedtool.analysis import response as R
from impedtool.core.records import ArmDynamics, ContactLoop, Controller, Environment, Impedance

ROOT = Path(__file__).resolve().parent.parent
CASES = {
    "franka contact (1 ms)": (ContactLoop(ArmDynamics(3.0, 2.0, 0.0, 1e-3),
                                          Environment(stiffness=5000.0),
                                          controller=Controller("torque-based", 1e-3)),
                              Impedance(400.0, 40.0)),
    "testbed contact (30 ms, 0.1 s delay)": (
        ContactLoop(ArmDynamics(10.0, 600.0, 8000.0, 0.1), Environment(stiffness=8756.35),
                    controller=Controller("position-based", 0.03)),
        Impedance(525.4, 525.4)),
}


def best_of(fn, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    import control  # noqa: F401  (imported once, outside the timings)

    print("| loop | samples | impedtool (blocks) | python-control step_response | ratio | "
          "largest difference / peak |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name, (loop, imp) in CASES.items():
        system = R.closed_loop(loop, imp, "contact")
        ours = R.step_response(system, "contact", 1.0)
        theirs = R.step_response(system, "contact", 1.0, method="python-control")
        agree = float(np.max(np.abs(ours.value - theirs.value)) / np.max(np.abs(ours.value)))
        t_ours = best_of(lambda s=system: R.step_response(s, "contact", 1.0))
        t_theirs = best_of(lambda s=system: R.step_response(s, "contact", 1.0,
                                                           method="python-control"), 3)
        print(f"| {name} | {ours.time.size} | {t_ours * 1e3:.2f} ms | {t_theirs * 1e3:.1f} ms "
              f"| {t_theirs / t_ours:.0f} | {agree:.1e} |")
    from impedtool.analysis import design as AD
    from impedtool.evaluation.design import build_problem
    from impedtool.spec import load_spec

    problem, _, _ = build_problem(load_spec(ROOT / "specs" / "franka_torque_spring.yaml"))
    (axis,) = problem.axes
    start = time.perf_counter()
    search = AD._axis_search(problem.axes[axis])
    AD._transient_search(search)
    took = time.perf_counter() - start
    count = len(search.transient_margins)
    cases = len(problem.axes[axis].responses)
    print(f"\ndesign's transient search on specs/franka_torque_spring.yaml: {count} designs x "
          f"{cases} cases in {took:.2f} s ({took / (count * cases) * 1e3:.2f} ms per response)")


if __name__ == "__main__":
    main()
