"""The stable design tolerates `stability.required_delay_margin` more delay than it has.

Reported at `manipulator.delay`.

Passes::

    impedance: {x: {stiffness: 3 lbf/in, damping: 3 lbf*s/in}}
    manipulator: {delay: 0.09 s, axes: {x: {inertia: 10 kg, damping: 600 N*s/m,
                  stiffness: 8000 N/m}}}
    environment: {axes: {x: {stiffness: 50 lbf/in}}}
    stability: {required_delay_margin: 0.02 s}

Fails (the same arm asked for more delay than it tolerates)::

    stability: {required_delay_margin: 0.5 s}
"""

from __future__ import annotations

from collections.abc import Iterator

from impedtool.check.context import RuleContext, RuleFinding
from impedtool.check.rules.shared import designs_judged

ID = "delay-margin"
SEVERITY = "error"


def check(ctx: RuleContext) -> Iterator[RuleFinding]:
    for axis, design in designs_judged(ctx):
        need = design.required_delay_margin
        if design.stable and need is not None and design.delay_margin_excess < need:
            yield RuleFinding(("manipulator", "delay"),
                          f"axis {axis}: the design becomes unstable at a delay of "
                          f"{design.delay_margin:.4g} s, only "
                          f"{design.delay_margin_excess:.4g} s beyond this one; "
                          f"required {need:g} s")
