"""Benchmark: a 200-point sampled-data stability boundary (the controller as it runs).

Run:  python benchmarks/bench_sampled.py
The report's testbed (Jm 10 kg, Bm 600 N*s/m, Km 8000 N/m) against the 50 lbf/in spring, its
Cartesian controller sampled every 30 ms (report section 3) with the 0.09 s delay as 3
samples, backward-Euler impedance filter. Compared in the same run:

- impedtool: the characteristic polynomial in z, exact unit-circle crossings, one root count
  per gap (`impedtool.analysis.stability.sampled.damping_slices`);
- what a user would otherwise write: for each B, bisection on K (40 steps on [0, 2e4] N/m)
  over python-control's discrete-time closed-loop poles (`control.c2d` with a zero-order
  hold, the delay as z^-3, `control.feedback`, `control.poles`).

The two are independent, so their largest relative difference in K_min is their agreement
(the bisection's own resolution, 2e4 / 2^40 N/m, is far below it).
"""

from __future__ import annotations

import statistics
import time
from _bisect import bisect_stiffness_min

import numpy as np

from impedtool.analysis.stability import sampled
from impedtool.core.records import ArmDynamics, ContactLoop, Controller, Environment

ARM = ArmDynamics(10.0, 600.0, 8000.0, 0.09)
ENV = Environment(stiffness=8756.35)
PERIOD = 0.03
LOOP = ContactLoop(ARM, ENV, controller=Controller(sample_period=PERIOD))
DAMPINGS = np.geomspace(20.0, 330.0, 200)


def impedtool_boundary(delay: float = ARM.delay) -> list[float | None]:
    poly = sampled.polynomials(LOOP, delay)
    return [s.stiffness_min for s in sampled.damping_slices(poly, DAMPINGS)]


def control_boundary(steps: int = 40) -> list[float]:
    import control

    plant = control.tf([ARM.stiffness * ENV.stiffness],
                       [ARM.inertia, ARM.damping, ARM.stiffness + ENV.stiffness])
    discrete = control.c2d(plant, PERIOD, method="zoh")
    samples = round(ARM.delay / PERIOD)
    delay = control.tf([1.0], [1.0] + [0.0] * samples, PERIOD)
    out = []
    for b in DAMPINGS:
        def unstable(k: float, b: float = float(b)) -> bool:
            # B (1 - z^-1)/h + K = (B + K h - B z^-1)/h: the filter 1/(B delta + K).
            filt = control.tf([PERIOD, 0.0], [b + k * PERIOD, -b], PERIOD)
            loop = discrete * delay * filt
            poles = control.poles(control.feedback(control.tf([1.0], [1.0], PERIOD), loop))
            return bool(np.any(np.abs(poles) >= 1.0))

        out.append(bisect_stiffness_min(unstable, steps=steps))
    return out


def _time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    impedtool_boundary()  # warm (scipy's expm import)
    ours = impedtool_boundary()
    reference = control_boundary()
    worst = max(abs(a - b) / b for a, b in zip(ours, reference, strict=True) if a and b)
    t_ours = _time(impedtool_boundary, 5)
    t_control = _time(control_boundary, 1)
    t_frac = _time(lambda: impedtool_boundary(0.1), 5)
    print(f"200-point sampled-data boundary, h = {PERIOD * 1e3:g} ms, delay 3 samples")
    print(f"  impedtool (exact, polynomial in z):      {t_ours * 1e3:8.1f} ms")
    print(f"  python-control c2d + poles, bisection:   {t_control * 1e3:8.1f} ms"
          f"  ({t_control / t_ours:.0f} times slower)")
    print(f"  impedtool, fractional delay 0.1 s:       {t_frac * 1e3:8.1f} ms"
          " (python-control's c2d has no fractional input delay)")
    print(f"  largest relative difference in K_min:    {worst:.2e}")


if __name__ == "__main__":
    main()
