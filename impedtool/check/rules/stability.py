"""The design is stable against the spec's environment with the spec's delay (chapter 5).

Needs `manipulator` and `environment` for the axis; reported at the design's damping (the
boundary is steep in B, section 5.2). With a `controller` section the loop is judged as it
runs: sampled every `sample_period` (sampled-data, exact in z), and torque-based where
`architecture` says so.

Passes::

    impedance: {x: {stiffness: 3 lbf/in, damping: 3 lbf*s/in}}
    manipulator: {delay: 0.09 s, axes: {x: {inertia: 10 kg, damping: 600 N*s/m,
                  stiffness: 8000 N/m}}}
    environment: {axes: {x: {stiffness: 50 lbf/in}}}

Fails::

    impedance: {x: {stiffness: 500 N/m, damping: 50 N*s/m}}
"""

from __future__ import annotations

from collections.abc import Iterator

from impedtool.check.context import RuleContext, RuleFinding
from impedtool.check.rules.shared import designs_judged, show
from impedtool.core.errors import BoundError, SpecError

ID = "stability"
SEVERITY = "error"


def check(ctx: RuleContext) -> Iterator[RuleFinding]:
    result = ctx.stability
    if isinstance(result, BoundError):
        yield RuleFinding(("manipulator", "delay"), f"not analysed: {result.message()}")
        return
    if isinstance(result, SpecError):
        for p in result.problems:
            yield RuleFinding(tuple(p.path.split(".")) if p.path else (), p.problem)
        return
    for axis, design in designs_judged(ctx):
        if not design.stable:
            yield RuleFinding(ctx.impedance_path(axis, "damping"),
                          f"axis {axis}: design B = {design.damping:.4g}, K = "
                          f"{design.stiffness:.4g} is unstable at the {design.delay:g} s "
                          f"delay{_sampling(ctx)} (K_min = {show(design.stiffness_min)} at "
                          "this B)")


def _sampling(ctx: RuleContext) -> str:
    control = ctx.spec.controller
    if control is None or control.sample_period is None:
        return ""
    return f", sampled every {control.sample_period:g} s"
