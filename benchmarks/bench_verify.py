"""Benchmark: `impedtool verify` on a 10-minute, 1 kHz, 12-channel record.

Run:  python benchmarks/bench_verify.py   (pyarrow, if installed, is the CSV baseline)
Writes a synthetic record (six axes, each a known impedance excited by an independent
band-limited force, 40 dB noise on every channel) to a temporary CSV, then measures:

- the time to read the same file with the fastest CSV reader available (pyarrow.csv when
  installed, else numpy.loadtxt), so the ratio shows what the analysis costs over reading;
- the wall time and peak resident memory of the whole `impedtool verify` process (read,
  check, six Welch estimates, fits, the 6 x 6 impedance matrix, JSON report).
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from tests.synthetic import band_limited

FS, DURATION = 1000.0, 600.0
AXES = ["x", "y", "z", "rx", "ry", "rz"]
FORCES = ["fx", "fy", "fz", "tx", "ty", "tz"]


def make(path: Path) -> None:
    n = int(FS * DURATION)
    rng = np.random.default_rng(0)
    w = 2 * np.pi * np.fft.rfftfreq(n, 1 / FS)
    cols = {"t": np.arange(n) / FS}
    for i, (a, f) in enumerate(zip(AXES, FORCES, strict=True)):
        k, b = 500.0 * (i + 1), 400.0 * (i + 1)
        force = band_limited(n, FS, 5.0, rng)
        x = np.fft.irfft(np.fft.rfft(force) / ((k + 1j * w * b) * np.exp(1j * w * 0.09)), n)
        cols[a] = x + rng.standard_normal(n) * x.std() * 0.01
        cols[f] = force + rng.standard_normal(n) * force.std() * 0.01
    names = list(cols)
    np.savetxt(path, np.column_stack([cols[c] for c in names]), delimiter=",",
               header=",".join(names), comments="", fmt="%.9g")


def read_baseline(path: Path) -> tuple[str, float]:
    start = time.perf_counter()
    try:
        from pyarrow import csv

        csv.read_csv(path)
        name = "pyarrow.csv.read_csv"
    except ImportError:
        np.loadtxt(path, delimiter=",", skiprows=1)
        name = "numpy.loadtxt"
    return name, time.perf_counter() - start


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "record.csv"
        make(path)
        size = path.stat().st_size / 1e6
        name, t_read = read_baseline(path)
        start = time.perf_counter()
        np.loadtxt(path, delimiter=",", skiprows=1)
        t_loadtxt = time.perf_counter() - start
        report = Path(tmp) / "r.json"
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "impedtool", "verify", str(path),
                               "--json", str(report)], capture_output=True, text=True)
        t_verify = time.perf_counter() - start
        peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        assert proc.returncode == 0, proc.stderr
        result = json.loads(report.read_text())["results"]
        k_x = result["axes"]["x"]["fit"]["stiffness"]
    print(f"record: {DURATION:.0f} s at {FS:.0f} Hz, 13 columns, {size:.0f} MB CSV")
    print(f"{name}: {t_read:.2f} s (numpy.loadtxt, which impedtool uses: {t_loadtxt:.2f} s)")
    print(f"impedtool verify (whole process): {t_verify:.2f} s = {t_verify / t_read:.1f} x the "
          f"read; {DURATION * FS / t_verify / 1e3:.0f} k samples/s; peak RSS {peak:.0f} MB")
    print(f"(sanity: fitted K_x = {k_x:.1f} N/m, true 500)")


if __name__ == "__main__":
    main()
