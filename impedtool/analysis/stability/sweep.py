"""Parameter sweeps of the minimum stable stiffness (figure 2-2 style trade-off studies).

Each sweep point rebuilds the loop with one parameter changed and computes K_min at the
chosen dampings. Points are independent, so long sweeps run on all cores
(:func:`impedtool.core.parallel.parallel_map`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

from impedtool.analysis.stability.loops import contact_slices
from impedtool.core.parallel import Progress, parallel_map
from impedtool.core.records import Axis, ContactLoop, DualArmLoop


@dataclass(frozen=True)
class SweepParameter:
    kind: str
    """The kind of quantity (:data:`impedtool.core.units.KINDS`) its values are read as."""
    description: str

    def label(self, axis: Axis) -> str:
        """The description with the unit the values have on ``axis`` (rotational or not)."""
        units = axis.units
        unit = {"time": "s", "stiffness": units.stiffness, "inertia": units.inertia,
                "damping": units.damping}[self.kind]
        return f"{self.description} [{unit}]"


SWEEP_PARAMETERS = {
    "delay": SweepParameter("time", "computational delay T"),
    "environment_stiffness": SweepParameter("stiffness", "environment stiffness Ke"),
    "environment_inertia": SweepParameter("inertia", "environment inertia Je"),
    "environment_damping": SweepParameter("damping", "environment damping Be"),
    "series_stiffness": SweepParameter(
        "stiffness", "compliant element between sensor and environment Ks"),
    "added_inertia": SweepParameter("inertia", "inertia added outboard of the force sensor"),
    "coupling_stiffness": SweepParameter("stiffness", "dual-arm coupling stiffness Kc"),
}
"""The parameters `stability --sweep` takes: the one list of them."""
DUAL_ARM_SWEEPS = ("delay", "coupling_stiffness")
"""Those that apply to the dual arm (``delay`` scales both arms' delays in proportion)."""
SINGLE_ARM_SWEEPS = tuple(n for n in SWEEP_PARAMETERS if n != "coupling_stiffness")


def with_dual_parameter(loop: DualArmLoop, name: str, value: float) -> DualArmLoop:
    """The dual-arm loop with arm 1's delay (arm 2's in proportion) or the coupling stiffness
    set to ``value``."""
    if name == "delay":
        t1, t2 = loop.arm1.delay, loop.arm2.delay
        second = (t2 if t2 > 0 else value) if t1 <= 0 else t2 * value / t1
        return replace(loop, arm1=replace(loop.arm1, delay=value),
                       arm2=replace(loop.arm2, delay=second))
    if name == "coupling_stiffness":
        return replace(loop, coupling=replace(loop.coupling, stiffness=value))
    raise ValueError(f"sweep parameter {name!r} does not apply to the dual arm")


def with_parameter(loop: ContactLoop, name: str, value: float) -> ContactLoop:
    """The loop with one sweep parameter set to ``value``."""
    if name == "delay":
        return replace(loop, arm=replace(loop.arm, delay=value))
    if name.startswith("environment_"):
        field = name.removeprefix("environment_")
        return replace(loop, environment=replace(loop.environment, **{field: value}))
    if name in ("series_stiffness", "added_inertia"):
        return replace(loop, end_effector=replace(loop.end_effector, **{name: value}))
    raise ValueError(f"unknown sweep parameter {name!r}")


def parameter_value(loop: ContactLoop, name: str) -> float | None:
    """The loop's own value of a sweep parameter (None: a series stiffness it does not have)."""
    if name == "delay":
        return loop.arm.delay
    if name.startswith("environment_"):
        return float(getattr(loop.environment, name.removeprefix("environment_")))
    value: float | None = getattr(loop.end_effector, name)
    return value


def _point(args: tuple[ContactLoop, Sequence[float]]) -> list[float | None]:
    loop, dampings = args
    return [s.stiffness_min for s in contact_slices(loop, loop.arm.delay, dampings)]


def sweep_min_stiffness(loop: ContactLoop, parameter: str, values: Sequence[float],
                        dampings: Sequence[float], jobs: int | None = None,
                        progress: Progress | None = None) -> list[list[float | None]]:
    """K_min at each damping for each value of ``parameter``: rows follow ``values``.

    A row entry is None where no K is stable.
    """
    if parameter not in SWEEP_PARAMETERS:
        raise ValueError(f"unknown sweep parameter {parameter!r}")
    tasks = [(with_parameter(loop, parameter, v), list(dampings)) for v in values]
    return parallel_map(_point, tasks, jobs, progress)
