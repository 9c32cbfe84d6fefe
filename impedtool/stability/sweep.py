"""Parameter sweeps of the minimum stable stiffness (figure 2-2 style trade-off studies).

Each sweep point rebuilds the loop with one parameter changed and computes K_min at
the chosen dampings. Points are independent, so long sweeps run in worker
processes (fork start method, so workers inherit the loaded modules and start in
milliseconds).
"""

from __future__ import annotations

import math
import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace

from impedtool.stability.boundary import damping_slices
from impedtool.stability.models import ArmDynamics, Environment, LoopModel, single_arm

SWEEP_PARAMETERS = {
    "delay": "computational delay T (s)",
    "environment_stiffness": "environment stiffness Ke (N/m)",
    "environment_inertia": "environment inertia Je (kg)",
    "environment_damping": "environment damping Be (N*s/m)",
    "series_stiffness": "compliant element between sensor and environment Ks (N/m)",
    "added_inertia": "inertia added outboard of the force sensor (kg)",
}
PARALLEL_THRESHOLD = 16
"""Sweeps with fewer points run in this process (workers cost more than they save)."""


@dataclass(frozen=True)
class SingleArmCase:
    """A single-arm loop as plain parameters (picklable; rebuilt in each worker)."""

    arm: ArmDynamics
    environment: Environment
    series_stiffness: float | None = None
    added_inertia: float = 0.0

    def model(self) -> LoopModel:
        return single_arm(self.arm, self.environment, self.series_stiffness, self.added_inertia)

    def with_parameter(self, name: str, value: float) -> SingleArmCase:
        if name == "delay":
            return replace(self, arm=replace(self.arm, delay=value))
        if name.startswith("environment_"):
            field = name.removeprefix("environment_")
            return replace(self, environment=replace(self.environment, **{field: value}))
        if name == "series_stiffness":
            return replace(self, series_stiffness=value)
        if name == "added_inertia":
            return replace(self, added_inertia=value)
        raise ValueError(f"unknown sweep parameter {name!r}")


def _point(args: tuple[SingleArmCase, Sequence[float]]) -> list[float | None]:
    case, dampings = args
    return [s.stiffness_min for s in damping_slices(case.model(), dampings)]


def sweep_min_stiffness(case: SingleArmCase, parameter: str, values: Sequence[float],
                        dampings: Sequence[float], jobs: int | None = None,
                        progress: Callable[[int, int], None] | None = None
                        ) -> list[list[float | None]]:
    """K_min at each damping for each value of ``parameter``: rows follow ``values``.

    ``jobs`` worker processes (default: the machine's cores) for sweeps of at least
    :data:`PARALLEL_THRESHOLD` points; a row entry is None where no K is stable.
    """
    if parameter not in SWEEP_PARAMETERS:
        raise ValueError(f"unknown sweep parameter {parameter!r}")
    tasks = [(case.with_parameter(parameter, v), list(dampings)) for v in values]
    workers = jobs if jobs is not None else (os.cpu_count() or 1)
    rows: list[list[float | None]] = []
    if workers <= 1 or len(tasks) < PARALLEL_THRESHOLD:
        for i, task in enumerate(tasks):
            rows.append(_point(task))
            if progress is not None:
                progress(i + 1, len(tasks))
        return rows
    context = multiprocessing.get_context("fork")
    chunk = max(1, math.ceil(len(tasks) / (workers * 4)))
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        for i, row in enumerate(pool.map(_point, tasks, chunksize=chunk)):
            rows.append(row)
            if progress is not None:
                progress(i + 1, len(tasks))
    return rows
