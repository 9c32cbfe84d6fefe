"""Benchmark: one 20 s planar insertion, and a 100-trial sweep on the machine's cores.

Run:  python benchmarks/bench_simulate.py
The insertion is the report's experiment 1 (specs/planar_insertion.yaml) with the reference
sped up to 0.5 cm/s and a 2 s hold, so that it lasts 20 s: 20 000 implicit steps of 1 ms with
contact detection, friction and stick-slip switching, the peg sliding the whole chamfer.
The sweep runs 100 stiffness ratios of the same task through the `simulate` command's run,
serially and on all cores.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from impedtool.commands.simulate import SimulateRequest, run

SPEC = Path(__file__).resolve().parent.parent / "specs" / "planar_insertion.yaml"


def main() -> None:
    text = SPEC.read_text() + "simulation: {insertion_speed: 0.5 cm/s, hold_time: 2 s}\n"
    with tempfile.TemporaryDirectory() as directory:
        spec = Path(directory) / "fast.yaml"
        spec.write_text(text)
        _measure(spec)


def _measure(spec: Path) -> None:
    run(SimulateRequest(spec, duration=1.0))  # warm imports
    start = time.perf_counter()
    single = run(SimulateRequest(spec, duration=20.0))
    one = time.perf_counter() - start
    assert single.results.outcome.success
    print(f"one 20 s insertion (20 000 steps): {one:.2f} s ({20.0 / one:.0f} x real time)")
    ratios = [float(v) for v in np.linspace(0.5, 20.0, 100)]
    for jobs in (1, os.cpu_count() or 1):
        start = time.perf_counter()
        result = run(SimulateRequest(spec, duration=20.0, sweep=("stiffness_ratio", ratios),
                                     jobs=jobs))
        elapsed = time.perf_counter() - start
        assert result.results.sweep is not None
        ok = sum(result.results.sweep.success)
        print(f"100-trial sweep of 20 s insertions, {jobs} process(es): {elapsed:.1f} s "
              f"({ok} of 100 inserted within 20 s)")


if __name__ == "__main__":
    main()
