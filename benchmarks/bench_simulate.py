"""Benchmark: one 20 s planar insertion, and a 100-trial sweep on the machine's cores.

Run:  python benchmarks/bench_simulate.py
The insertion is the report's experiment 1 (specs/planar_insertion.yaml) with the reference
sped up to 0.5 cm/s and a 2 s hold, so that it lasts 20 s: 20 000 implicit steps of 1 ms with
contact detection, friction and stick-slip switching, the peg sliding the whole chamfer.
The sweep runs 100 stiffness ratios of the same task through `run_simulate`, serially and on
all cores.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from impedtool.commands.common import SweepRequest

from impedtool.commands.simulate import run_simulate

SPEC = Path(__file__).resolve().parent.parent / "specs" / "planar_insertion.yaml"


def main() -> None:
    from impedtool.spec import parse_spec

    text = SPEC.read_text() + "simulation: {insertion_speed: 0.5 cm/s, hold_time: 2 s}\n"
    loaded = parse_spec(text, str(SPEC))
    run_simulate(loaded, duration=1.0)  # warm imports
    start = time.perf_counter()
    single = run_simulate(loaded, duration=20.0)
    one = time.perf_counter() - start
    assert single.results["success"]
    print(f"one 20 s insertion (20 000 steps): {one:.2f} s ({20.0 / one:.0f} x real time)")
    request = SweepRequest("stiffness_ratio", 0.5, 20.0, 100)
    for jobs in (1, os.cpu_count() or 1):
        start = time.perf_counter()
        result = run_simulate(loaded, duration=20.0, sweep=request, jobs=jobs)
        elapsed = time.perf_counter() - start
        ok = sum(result.results["sweep"]["success"])
        print(f"100-trial sweep of 20 s insertions, {jobs} process(es): {elapsed:.1f} s "
              f"({ok} of 100 inserted within 20 s)")


if __name__ == "__main__":
    main()
