"""Benchmark: `impedtool verify` on 10-minute and 1-hour, 1 kHz, 13-column records.

Run:  python benchmarks/bench_verify.py [SECONDS ...]   (default 600 3600; pyarrow, if
installed, is the CSV baseline: `pip install pyarrow`)
Writes a synthetic record (six axes, each a known impedance excited by an independent
band-limited force, 40 dB noise on every channel) to a temporary CSV, then measures, each in
its own process so that the peak resident memory is its own:

- the raw read of the file's bytes, and its read by pyarrow.csv (two threads here) and by
  numpy.loadtxt, the reader impedtool uses;
- the wall time and peak resident memory of the whole `impedtool verify` process (read,
  check, the 6 x 6 impedance matrix and its diagonal fits with model selection, JSON report).
"""

from __future__ import annotations

import json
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


def make(path: Path, duration: float = DURATION) -> None:
    n = int(FS * duration)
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


READERS = {
    "raw bytes": "open(p, 'rb').read()",
    "pyarrow.csv.read_csv": "from pyarrow import csv; csv.read_csv(p)",
    "numpy.loadtxt (impedtool's reader)": "import numpy; numpy.loadtxt(p, delimiter=',', "
                                          "skiprows=1)",
}


def measured(argv: list[str]) -> tuple[float, float, subprocess.CompletedProcess[str]]:
    """Wall time (s) and peak RSS (MB) of one child process."""
    start = time.perf_counter()
    proc = subprocess.run(["/usr/bin/time", "-f", "%M", *argv], capture_output=True, text=True)
    wall = time.perf_counter() - start
    peak = float(proc.stderr.strip().splitlines()[-1]) / 1024
    return wall, peak, proc


def run(duration: float) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "record.csv"
        make(path, duration)
        size = path.stat().st_size / 1e6
        print(f"record: {duration:.0f} s at {FS:.0f} Hz, 13 columns, {size:.0f} MB CSV, "
              f"{duration * FS * 13 * 8 / 1e6:.0f} MB as float64")
        reads = {}
        for name, code in READERS.items():
            wall, peak, proc = measured([sys.executable, "-c", f"p = {str(path)!r}; {code}"])
            if proc.returncode != 0:
                print(f"  {name}: not available ({proc.stderr.strip().splitlines()[-2:]})")
                continue
            reads[name] = wall
            print(f"  {name}: {wall:.2f} s (whole process), peak RSS {peak:.0f} MB")
        report = Path(tmp) / "r.json"
        wall, peak, proc = measured([sys.executable, "-m", "impedtool", "verify", str(path),
                                     "--json", str(report)])
        assert proc.returncode == 0, proc.stderr
        result = json.loads(report.read_text())["results"]
        k_x = result["axes"]["x"]["fit"]["stiffness"]
        versus = ", ".join(f"{wall / t:.1f} x {n.split(' ')[0]}" for n, t in reads.items()
                           if "raw" not in n)
        print(f"  impedtool verify (whole process): {wall:.2f} s ({versus}); "
              f"{duration * FS / wall / 1e3:.0f} k samples/s; peak RSS {peak:.0f} MB")
        print(f"  (sanity: fitted K_x = {k_x:.1f} N/m, true 500)")


def main() -> None:
    for duration in [float(a) for a in sys.argv[1:]] or [DURATION, 3600.0]:
        run(duration)


if __name__ == "__main__":
    main()
