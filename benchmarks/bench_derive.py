"""Benchmark: `impedtool --help` start-up and `derive` over 200 spec files.

Run:  python benchmarks/bench_derive.py
Prints wall-clock figures (median of repeats) and compares `derive` with what a user would
otherwise write: a plain script that reads the YAML with PyYAML and evaluates the same
formulas with no units, validation or report (the baseline's numbers are checked against
impedtool's so that the comparison is of equal work).
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TEMPLATE = (ROOT / "specs" / "planar_insertion.yaml").read_text()
N_SPECS = 200


def make_specs(directory: Path) -> list[Path]:
    paths = []
    for i in range(N_SPECS):
        k = 0.02 + 0.6 * i / N_SPECS
        text = TEMPLATE.replace("z: {stiffness: 0.035 N/cm", f"z: {{stiffness: {k:.5f} N/cm")
        path = directory / f"spec_{i:03d}.yaml"
        path.write_text(text)
        paths.append(path)
    return paths


def timed(cmd: list[str], repeats: int, env: dict[str, str] | None = None
          ) -> tuple[float, subprocess.CompletedProcess[str]]:
    times = []
    proc = None
    for _ in range(repeats):
        start = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
        times.append(time.perf_counter() - start)
    assert proc is not None
    return statistics.median(times), proc


BASELINE = r'''
import json, math, sys, yaml
UNITS = {"cm": 0.01, "mm": 0.001, "m": 1.0}
def length(text):
    value, unit = text.split()
    return float(value) * UNITS[unit]
out = []
for path in sys.argv[1:]:
    d = yaml.safe_load(open(path))
    ins = d["task"]["insertion"]
    t = math.radians(float(ins["chamfer_angle"].split()[0]))
    mu = ins["friction"]
    ymis, zd, zr = (length(ins[k]) for k in
                    ("lateral_misalignment", "chamfer_end_depth", "reference_final_depth"))
    k_ins = float(d["impedance"][ins["insertion_axis"]]["stiffness"].split()[0]) * 100
    k_lat = float(d["impedance"][ins["lateral_axis"]]["stiffness"].split()[0]) * 100
    fz, fy = k_ins * (zr - zd), k_lat * ymis
    out.append((fz * math.cos(t) - fy * math.sin(t)) / (fz * math.sin(t) + fy * math.cos(t)))
print(json.dumps(out))
'''


def main() -> None:
    exe = [sys.executable, "-m", "impedtool"]
    help_time, _ = timed([*exe, "--help"], 15)
    version_time, _ = timed([*exe, "--version"], 15)
    with tempfile.TemporaryDirectory() as tmp:
        paths = make_specs(Path(tmp))
        args = [str(p) for p in paths]
        # One run first: pint writes its own cache of its definitions, as any first run does.
        subprocess.run([*exe, "derive", *args], capture_output=True, check=False)
        derive_time, proc = timed([*exe, "derive", *args, "--json", "-"], 5)
        reports = json.loads(proc.stdout)["reports"]
        ours = [r["results"]["insertion"]["max_friction"] for r in reports]
        one_time, _ = timed([*exe, "derive", args[0], "--json", "-"], 5)
        base_time, base = timed([sys.executable, "-c", BASELINE, *args], 5)
        theirs = json.loads(base.stdout)
        worst = max(abs(a - b) for a, b in zip(ours, theirs, strict=True))
        assert worst < 1e-9, worst
        null_time, _ = timed([sys.executable, "-c", "pass"], 15)
    print(f"python start-up (python -c pass):          {null_time * 1e3:7.1f} ms")
    print(f"impedtool --help:                          {help_time * 1e3:7.1f} ms")
    print(f"impedtool --version:                       {version_time * 1e3:7.1f} ms")
    print(f"impedtool derive, 1 spec:                  {one_time * 1e3:7.1f} ms")
    print(f"impedtool derive, {N_SPECS} specs, one process:   {derive_time * 1e3:7.1f} ms "
          f"({(derive_time - one_time) / (N_SPECS - 1) * 1e3:.2f} ms per extra spec)")
    print(f"baseline PyYAML script, {N_SPECS} specs:         {base_time * 1e3:7.1f} ms "
          f"(max |difference| in max_friction: {worst:.1e})")
    print("(median of repeats; the baseline does no unit checking, validation or report)")


if __name__ == "__main__":
    main()
