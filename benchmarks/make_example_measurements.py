"""Regenerate the synthetic example measurements shipped in specs/measurements/.

Run:  python benchmarks/make_example_measurements.py
They stand in for the report's chapter-6 analyser records (which are not available): sampled
at the testbed's 33 Hz control rate, 15 minutes each, 40 dB noise on both channels.

- testbed_x_force.csv: the arm's impedance along X under force excitation, as specified in
  the chapter-6 test (3 lbf/in, 3 lbf*s/in) with a 0.09 s force-path delay.
- spring_fixture_position.csv: the spring fixture (50 lbf/in) under position excitation.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from tests.synthetic import record, write_csv  # noqa: E402

LBF_IN = 175.126835
OUT = ROOT / "specs" / "measurements"


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    t, x, f = record(3 * LBF_IN, 3 * LBF_IN, delay=0.09, fs=33.0, duration=900.0, cutoff=3.0,
                     seed=2026)
    write_csv(OUT / "testbed_x_force.csv", {"t": t, "x[mm]": x * 1e3, "fx[N]": f})
    t, x, f = record(50 * LBF_IN, 0.0, fs=33.0, duration=900.0, cutoff=3.0, excitation="position",
                     seed=2027)
    write_csv(OUT / "spring_fixture_position.csv", {"t": t, "x[mm]": x * 1e3, "fx[N]": f})


if __name__ == "__main__":
    main()
