"""Benchmark: `impedtool check` over a repository of 1000 spec files.

Run:  python benchmarks/bench_check.py
The specs are variants of the shipped examples (derive-only insertion specs, and stability
specs with a manipulator, an environment and required margins), with varied stiffnesses so
that no two files are alike. Compared with the same files checked by one `impedtool derive`
and one `impedtool stability` process per file, which is what a shell loop in CI would do.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
N = 1000


def make(directory: Path) -> list[Path]:
    insertion = (ROOT / "specs" / "planar_insertion.yaml").read_text()
    stability = (ROOT / "specs" / "testbed_spring.yaml").read_text()
    stability = stability[: stability.index("verification:")]
    paths = []
    for i in range(N):
        if i % 2:
            text = insertion.replace("0.035 N/cm", f"{0.02 + 0.001 * i:.4f} N/cm")
        else:
            text = stability.replace("stiffness: 3 lbf/in", f"stiffness: {2 + 0.004 * i:.4f} lbf/in")
        path = directory / f"spec_{i:04d}.yaml"
        path.write_text(text)
        paths.append(path)
    return paths


def timed(cmd: list[str]) -> tuple[float, int]:
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    return time.perf_counter() - start, proc.returncode


def main() -> None:
    exe = [sys.executable, "-m", "impedtool"]
    with tempfile.TemporaryDirectory() as tmp:
        paths = make(Path(tmp))
        runs = {jobs: [timed([*exe, "check", tmp, "--jobs", str(jobs)])[0] for _ in range(3)]
                for jobs in (1, 2)}
        sample = paths[:20]
        loop = sum(timed([*exe, "derive", str(p)])[0] + (timed([*exe, "stability", str(p)])[0]
                   if i % 2 == 0 else 0.0) for i, p in enumerate(sample))
    for jobs, times in runs.items():
        print(f"impedtool check, {N} specs, --jobs {jobs}: {statistics.median(times):.2f} s")
    print(f"one derive/stability process per spec (shell loop), measured on 20: "
          f"{loop / len(sample) * N:.0f} s extrapolated to {N}")


if __name__ == "__main__":
    main()
