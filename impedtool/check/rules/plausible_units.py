"""Values are of a plausible size for a manipulator (a plain number is SI: 0.62 is N/m).

Flags translational stiffness outside 1e-3 to 1e8 N/m, damping outside 1e-3 to 1e6 N*s/m,
inertia above 1e4 kg, delays above 1 s and friction above 2: most often a unit left out.

Passes::

    impedance: {z: {stiffness: 0.62 N/cm}}

Fails (0.0001 N/m is far softer than any controller; "1e-4 N/mm" was meant?)::

    impedance: {z: {stiffness: 0.0001}}
"""

from __future__ import annotations

from collections.abc import Iterator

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
