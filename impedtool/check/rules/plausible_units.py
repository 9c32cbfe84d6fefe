"""Values are of a plausible size for a manipulator (a plain number is SI: 0.62 is N/m).

Flags translational stiffness outside 1e-3 to 1e8 N/m, damping outside 1e-3 to 1e6 N*s/m,
inertia above 1e4 kg, delays above 1 s, friction above 2 and a lateral misalignment over 10
times the peg's and the chamfer's width: most often a unit left out.

Passes::

    impedance: {z: {stiffness: 0.62 N/cm}}

Fails (0.0001 N/m is far softer than any controller; "1e-4 N/mm" was meant?)::

    impedance: {z: {stiffness: 0.0001}}
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from impedtool.check.context import RuleContext, RuleFinding
from impedtool.core.records import Span
from impedtool.spec.models import EnvironmentAxes, SecondOrderAxes

ID = "plausible-units"
SEVERITY = "warning"
PLAUSIBLE = {
    "stiffness": (1e-3, 1e8, "N/m"), "damping": (1e-3, 1e6, "N*s/m"), "inertia": (0.0, 1e4, "kg"),
}


def check(ctx: RuleContext) -> Iterator[RuleFinding]:
    spec = ctx.spec
    sections: list[tuple[tuple[str, ...], SecondOrderAxes | EnvironmentAxes | None]] = [
        (("impedance",), spec.impedance),
        (("manipulator", "axes"), spec.manipulator.axes if spec.manipulator else None),
        (("environment", "axes"), spec.environment.axes if spec.environment else None)]
    for base, axes in sections:
        if axes is None:
            continue
        for axis, values in axes.resolved().items():
            if axis.rotational:
                continue
            for name, (lo, hi, unit) in PLAUSIBLE.items():
                given = getattr(values, name)
                # Each end of a range is a value the spec claims possible.
                for v in given.ends() if isinstance(given, Span) else (given,):
                    if v is not None and v != 0 and not lo <= v <= hi:
                        yield RuleFinding((*base, *axes.source(axis, name)),
                                      f"{name} {v:.4g} {unit} is implausible for a "
                                      "manipulator; a unit missing?")
                        break
    if spec.manipulator is not None and spec.manipulator.delay > 1.0:
        yield RuleFinding(("manipulator", "delay"), f"delay {spec.manipulator.delay:g} s is "
                      "implausibly long for a control loop; a unit missing (ms)?")
    ins = spec.task.insertion if spec.task else None
    friction = 0.0
    if ins is not None:
        friction = ins.friction.high if isinstance(ins.friction, Span) else ins.friction
    if friction > 2.0:
        yield RuleFinding(("task", "insertion", "friction"),
                      f"friction coefficient {friction:g} is implausibly high")
    if ins is not None:
        yield from _misalignment(spec, ins)


MISALIGNMENT_FACTOR = 10.0
"""A lateral misalignment this many times the larger of the peg's width and the chamfer's
lateral width is no insertion a chamfer captures: a unit left out (0.6 for 0.6 mm)."""


def _misalignment(spec: Any, ins: Any) -> Iterator[RuleFinding]:
    import math

    def largest(value: Any) -> float:
        return max(abs(v) for v in (value.ends() if isinstance(value, Span) else (value,)))

    angle, depth = largest(ins.chamfer_angle), largest(ins.chamfer_end_depth)
    chamfer = depth * math.tan(angle) if angle < math.pi / 2 else math.inf
    peg = spec.simulation.peg.width if spec.simulation is not None else 0.0
    scale = max(peg, chamfer)
    misalignment = largest(ins.lateral_misalignment)
    if scale > 0 and misalignment > MISALIGNMENT_FACTOR * scale:
        yield RuleFinding(("task", "insertion", "lateral_misalignment"),
                          f"lateral misalignment {misalignment:g} m is over "
                          f"{MISALIGNMENT_FACTOR:g} times the peg's width and the chamfer's "
                          f"lateral width (the larger {scale:.4g} m): a unit missing (mm)?")
