"""The stable design clears the boundary by `stability.required_stiffness_margin` on both sides:
K/K_lo and K_hi/K, (K_lo, K_hi) the stable interval the design is in at its damping.

Passes::

    stability: {required_stiffness_margin: 1.5}   # and K = 3 K_min at the design's B

Fails::

    stability: {required_stiffness_margin: 1.5}   # and K = 1.2 K_min
"""

from __future__ import annotations

from collections.abc import Iterator

from impedtool.check.context import RuleContext, RuleFinding
from impedtool.check.rules.shared import designs_judged, show

ID = "stiffness-margin"
SEVERITY = "error"


def check(ctx: RuleContext) -> Iterator[RuleFinding]:
    for axis, design in designs_judged(ctx):
        need, margin = design.required_stiffness_margin, design.stiffness_margin
        if design.stable and need is not None and (margin is None or margin < need):
            yield RuleFinding(ctx.impedance_path(axis, "stiffness"),
                          f"axis {axis}: stiffness margin = {show(margin)} below the "
                          f"required {need:g} (K/K_lo = {show(design.stiffness_margin_below)}, "
                          f"K_hi/K = {show(design.stiffness_margin_above)})")
