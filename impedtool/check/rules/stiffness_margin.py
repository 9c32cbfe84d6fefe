"""The stable design clears the boundary by `stability.required_stiffness_margin` on both sides:
K/K_lo and K_hi/K, (K_lo, K_hi) the stable interval the design is in at its damping.

Passes (K_min = 2910 N/m at B = 150 N*s/m, so K/K_lo = 2.06)::

    impedance: {x: {stiffness: 6000 N/m, damping: 150 N*s/m}}
    manipulator: {delay: 0.09 s, axes: {x: {inertia: 10 kg, damping: 600 N*s/m,
                  stiffness: 8000 N/m}}}
    environment: {axes: {x: {stiffness: 50 lbf/in}}}
    stability: {required_stiffness_margin: 1.5}

Fails (K/K_lo = 1.03: stable, but close to the boundary)::

    impedance: {x: {stiffness: 3000 N/m}}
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
