"""The stable design tolerates `stability.required_delay_margin` more delay than it has.

Reported at `manipulator.delay`.

Passes::

    manipulator: {delay: 0.09 s, ...}
    stability: {required_delay_margin: 0.02 s}     # unstable only from 0.18 s

Fails::

    stability: {required_delay_margin: 0.2 s}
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
