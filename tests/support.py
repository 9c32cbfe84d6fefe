"""What the tests share: paths of the repository, and running the tool in a subprocess."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"
CORPUS = ROOT / "tests" / "corpus"


@dataclass
class Run:
    exit_code: int
    stdout: str
    stderr: str

    def json(self) -> Any:
        return json.loads(self.stdout)


def run_process(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "impedtool", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=120)


# One axis whose stiffest design within the force limit (4980 N/m at B = 20 N*s/m) the loop
# cannot hold: K_min = 13163 N/m there, against the 1e5 N/m environment at a 0.09 s delay.
# Its stability.damping holds `design`'s damping table to the decade either side of 20 N*s/m
# (from the task alone it would reach 5000 N*s/m, where the loop holds a stiffer design).
STIFF_LOOP_SPEC = """\
name: recommended-but-unstable
task:
  axes:
    x: {force_limit: 50 N, max_position_error: 1 cm, max_velocity_error: 1 cm/s}
impedance:
  x: {damping: 20 N*s/m}
manipulator:
  delay: 0.09 s
  axes:
    x: {inertia: 10 kg, damping: 600 N*s/m, stiffness: 8000 N/m}
environment:
  axes:
    x: {stiffness: 1e5 N/m}
stability:
  damping: [2 N*s/m, 200 N*s/m]
"""
