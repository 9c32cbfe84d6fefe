"""Benchmark: (B, K) stability boundaries with computational delay, per boundary point.

Run:  python benchmarks/bench_stability.py   (about 50 s)
Compares, in the same run and on the same systems:

1. The report's testbed arm (Jm 10 kg, Bm 600 N*s/m, Km 8000 N/m) against a 50 lbf/in spring
   with a 0.09 s delay, 200 dampings: impedtool's exact boundary, and what a user would
   otherwise write: for each B, bisection on K with the delay replaced by a Pade
   approximation in python-control and a closed-loop pole check (`control.pade`,
   `control.feedback`, `control.poles`), 40 bisection steps on [0, 2e4] N/m. Accuracy is the
   largest relative error of K_min against an independent reference: Brent's method on the
   rightmost root's real part from the spectral discretisation of the exact delay equation
   (`impedtool.analysis.stability.spectral`).
2. Issue 14's scale: the testbed arm against a 5000 N/m spring, T = 0.05 s, B from 1 to 500
   N*s/m at 10 and at 20010 points: the marginal cost per point of impedtool (one
   D-subdivision per loop, every damping a sorted search on its monotone pieces) against the
   Pade(10) + python-control bisection's cost per point (measured at 10 and 60 points: it has
   no set-up to share), and impedtool's peak memory (tracemalloc) at 20010 points; then the
   whole command at 20010 dampings as a new process, JSON report written, per point against
   the same Pade cost.
"""

from __future__ import annotations

import statistics
import time
import tracemalloc
from _bisect import bisect_stiffness_min

import numpy as np
from scipy.optimize import brentq

from impedtool.analysis.stability.boundary import damping_slices
from impedtool.analysis.stability.models import ArmDynamics, Environment, single_arm
from impedtool.analysis.stability.quasipoly import compose
from impedtool.analysis.stability.spectral import count_unstable

ARM = ArmDynamics(10.0, 600.0, 8000.0, 0.09)
ENV = Environment(stiffness=8756.35)
DAMPINGS = np.geomspace(30.0, 330.0, 200)


def impedtool_boundary() -> list[float]:
    return [s.stiffness_min for s in damping_slices(single_arm(ARM, ENV), DAMPINGS)]


def pade_boundary(order: int, steps: int = 40) -> list[float]:
    import control

    num, den = control.pade(ARM.delay, order)
    delay = control.tf(num, den)
    g = control.tf([ARM.stiffness], [ARM.inertia, ARM.damping, ARM.stiffness + ENV.stiffness])
    ze = control.tf([ENV.stiffness], [1.0])
    out = []
    for b in DAMPINGS:
        def unstable(k: float, b: float = float(b)) -> bool:
            loop = g * ze * delay * control.tf([1.0], [b, k])
            poles = control.poles(control.feedback(control.tf([1.0], [1.0]), loop))
            return bool(np.any(np.real(poles) > 0))

        out.append(bisect_stiffness_min(unstable, steps=steps))
    return out


def reference(k_guess: list[float]) -> list[float]:
    model = single_arm(ARM, ENV)

    def alpha(b: float, k: float) -> float:
        return count_unstable(compose(model.coefficients, b, k).at(model.delays)).rightmost.real

    out = []
    for b, k in zip(DAMPINGS, k_guess, strict=True):
        if k == 0:
            out.append(0.0)
            continue
        lo, hi = k * 0.98, k * 1.02
        out.append(brentq(lambda kk, b=float(b): alpha(b, kk), lo, hi, xtol=1e-10, rtol=1e-13))
    return out


def timed(fn, repeats: int):
    times, value = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        value = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), value


def rel_error(a: list[float], ref: list[float]) -> float:
    errs = [abs(x - r) / r for x, r in zip(a, ref, strict=True) if r > 0]
    return max(errs) if errs else 0.0


ISSUE_ARM = ArmDynamics(10.0, 600.0, 8000.0, 0.05)
ISSUE_ENV = Environment(stiffness=5000.0)


def issue_boundary(points: int) -> list[float | None]:
    model = single_arm(ISSUE_ARM, ISSUE_ENV)
    return [s.stiffness_min for s in damping_slices(model, np.linspace(1.0, 500.0, points))]


def issue_pade(points: int, order: int = 10) -> list[float]:
    import control

    num, den = control.pade(ISSUE_ARM.delay, order)
    delay = control.tf(num, den)
    arm, env = ISSUE_ARM, ISSUE_ENV
    g = control.tf([arm.stiffness], [arm.inertia, arm.damping, arm.stiffness + env.stiffness])
    ze = control.tf([env.stiffness], [1.0])
    out = []
    for b in np.linspace(1.0, 500.0, points):
        def unstable(k: float, b: float = float(b)) -> bool:
            loop = g * ze * delay * control.tf([1.0], [b, k])
            poles = control.poles(control.feedback(control.tf([1.0], [1.0]), loop))
            return bool(np.any(np.real(poles) > 0))

        out.append(bisect_stiffness_min(unstable))
    return out


def per_point() -> None:
    issue_boundary(10)  # imports and caches
    t_10, _ = timed(lambda: issue_boundary(10), 7)
    t_big, _ = timed(lambda: issue_boundary(20010), 3)
    tracemalloc.start()
    issue_boundary(20010)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    ours = (t_big - t_10) / (20010 - 10)
    p_10, _ = timed(lambda: issue_pade(10), 1)
    p_60, _ = timed(lambda: issue_pade(60), 1)
    theirs = (p_60 - p_10) / 50
    print("testbed arm against 5000 N/m, T = 0.05 s, B = 1..500 N*s/m:")
    print(f"  impedtool: {t_10 * 1e3:.1f} ms at 10 points, {t_big * 1e3:.1f} ms at 20010; "
          f"marginal {ours * 1e6:.2f} us per point; peak traced memory at 20010 "
          f"{peak / 1e6:.1f} MB")
    print(f"  python-control Pade(10) + poles, 40 bisection steps: {p_10:.2f} s at 10 points, "
          f"{p_60:.2f} s at 60; {theirs * 1e3:.2f} ms per point")
    print(f"  per point, impedtool is {theirs / ours:.0f} times faster")
    whole, start = whole_process(20010), whole_process(10)
    print(f"  the whole command (`impedtool stability --damping-range 1:500:N --json -`, a new "
          f"process, best of 3): {start:.2f} s at N = 10, {whole:.2f} s at N = 20010")
    print(f"    whole process per point: {whole / 20010 * 1e6:.1f} us, "
          f"{theirs / (whole / 20010):.0f} times faster per point than the Pade(10) bisection")
    marginal = (whole - start) / 20000
    print(f"    its marginal cost per point (JSON encoding included): {marginal * 1e6:.1f} us, "
          f"{theirs / marginal:.0f} times faster")


ISSUE_SPEC = """\
name: issue-14-scale
impedance: {x: {stiffness: 1000 N/m, damping: 100 N*s/m}}
manipulator:
  delay: 0.05 s
  axes: {x: {inertia: 10 kg, damping: 600 N*s/m, stiffness: 8000 N/m}}
environment: {axes: {x: {stiffness: 5000 N/m}}}
"""


def whole_process(points: int) -> float:
    """The wall time of the whole command, JSON report written, as a user runs it: from an
    install whose modules are byte-compiled, as pip leaves a package (an editable checkout
    under PYTHONDONTWRITEBYTECODE, as on this project's machines, otherwise compiles all of
    impedtool's sources again in every run: about 0.04 s)."""
    import compileall
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    import impedtool

    compileall.compile_dir(Path(impedtool.__file__).parent, quiet=1)
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "issue.yaml"
        spec.write_text(ISSUE_SPEC)
        args = [sys.executable, "-m", "impedtool", "stability", str(spec), "--damping-range",
                f"1:500:{points}", "--json", "-"]
        times = []
        for _ in range(3):
            start = time.perf_counter()
            subprocess.run(args, check=False, capture_output=True)
            times.append(time.perf_counter() - start)
        return min(times)


def main() -> None:
    impedtool_boundary()  # warm caches and imports
    t_ours, ours = timed(impedtool_boundary, 7)
    tracemalloc.start()
    impedtool_boundary()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    ref = reference(ours)
    print(f"system: testbed arm against 50 lbf/in, delay {ARM.delay} s; {len(DAMPINGS)} dampings "
          f"{DAMPINGS[0]:.0f}..{DAMPINGS[-1]:.0f} N*s/m")
    print(f"impedtool exact boundary:        {t_ours * 1e3:8.1f} ms  max rel. error "
          f"{rel_error(ours, ref):.1e}  peak traced memory {peak / 1e6:.1f} MB")
    for order in (3, 6):
        t_pade, pade = timed(lambda order=order: pade_boundary(order), 1)
        print(f"python-control Pade({order}) bisection: {t_pade * 1e3:8.1f} ms  max rel. error "
              f"{rel_error(pade, ref):.1e}")
    per_point()


if __name__ == "__main__":
    main()
