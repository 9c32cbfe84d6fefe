"""The peg keeps moving in the slot up to its end E: K_ins (Z_R - Z_E) > mu K_lat Y_mis.

Reported at the friction.

Passes::

    task:
      insertion: {insertion_axis: y, lateral_axis: z, chamfer_angle: 45 deg, friction: 0.3,
                  lateral_misalignment: 3.25 cm, chamfer_end_depth: 3.25 cm,
                  slot_end_depth: 5 cm, reference_final_depth: 8 cm}
    impedance: {y: {stiffness: 0.62 N/cm}, z: {stiffness: 0.035 N/cm}}

Fails (the reference barely passes the slot end)::

    task: {insertion: {slot_end_depth: 7.99 cm}}
"""

from __future__ import annotations

from collections.abc import Iterator

from impedtool.analysis.requirements import judged_geometry
from impedtool.check.context import RuleContext, RuleFinding

ID = "slot-jam"
SEVERITY = "error"


def check(ctx: RuleContext) -> Iterator[RuleFinding]:
    ins = ctx.requirements.insertion
    geometry = judged_geometry(ctx.task_design)
    if ins is not None and geometry is not None and ins.analysis.slot_ok is False:
        yield RuleFinding(("task", "insertion", "friction"),
                      f"friction {geometry.friction:g} jams in the slot: the design "
                      f"tolerates up to {ins.analysis.slot_max_friction:.4g}")
