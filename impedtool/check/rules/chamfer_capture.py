"""The chamfer captures the peg: the misalignment Y_mis is within the chamfer's lateral width
Z_D tan(theta) (figure 4-2), at the end of the ranges that leaves the least.

Beyond it the peg's corner lands on the flat face around the chamfer, and no impedance guides
it in; the jamming rules assume a captured peg, so this one is judged before them. Reported at
the misalignment.

Passes (the chamfer is 3.25 cm wide, the misalignment 3.25 cm)::

    task: {insertion: {insertion_axis: y, lateral_axis: z, chamfer_angle: 45 deg,
           friction: 0.3, lateral_misalignment: 3.25 cm, chamfer_end_depth: 3.25 cm,
           slot_end_depth: 5 cm, reference_final_depth: 8 cm}}
    impedance: {y: {stiffness: 0.62 N/cm}, z: {stiffness: 0.035 N/cm}}

Fails (a 40 deg chamfer to the same depth is 2.73 cm wide)::

    task: {insertion: {chamfer_angle: 40 deg}}
"""

from __future__ import annotations

from collections.abc import Iterator

from impedtool.check.context import RuleContext, RuleFinding

ID = "chamfer-capture"
SEVERITY = "error"


def check(ctx: RuleContext) -> Iterator[RuleFinding]:
    ins = ctx.requirements.insertion
    if ins is None or ins.capture is None or ins.capture.passed:
        return
    yield RuleFinding(("task", "insertion", "lateral_misalignment"),
                      f"{ins.capture.shortfall()}: the peg lands on the flat face, not the "
                      "chamfer")
