"""An insertion task's insertion and lateral axes both have a designed stiffness.

Without them the jamming conditions cannot be judged.

Passes::

    task:
      insertion: {insertion_axis: y, lateral_axis: z, chamfer_angle: 45 deg, friction: 0.3,
                  lateral_misalignment: 3.25 cm, chamfer_end_depth: 3.25 cm,
                  slot_end_depth: 5 cm, reference_final_depth: 8 cm}
    impedance: {y: {stiffness: 0.62 N/cm}, z: {stiffness: 0.035 N/cm}}

Fails (no stiffness on the insertion axis y)::

    impedance: {y: {stiffness: null, damping: 1 N*s/m}}
"""

from __future__ import annotations

from collections.abc import Iterator

from impedtool.check.context import RuleContext, RuleFinding
from impedtool.core.records import Impedance

ID = "insertion-axis-impedance"
SEVERITY = "error"


def check(ctx: RuleContext) -> Iterator[RuleFinding]:
    which = ctx.task_design.insertion_axes
    if which is None or ctx.spec.impedance is None:
        return
    designs = ctx.task_design.impedance
    for key, axis in (("insertion_axis", which.insertion), ("lateral_axis", which.lateral)):
        if designs.get(axis, Impedance()).stiffness is None:
            yield RuleFinding(("task", "insertion", key),
                          f"{key.replace('_', ' ')} '{axis}' has no impedance stiffness; expected "
                          f"impedance.{axis}.stiffness")
