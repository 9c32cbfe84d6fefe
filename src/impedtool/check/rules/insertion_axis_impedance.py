"""An insertion task's insertion and lateral axes both have a designed stiffness.

Without them the jamming conditions cannot be judged.

Passes::

    task: {insertion: {insertion_axis: z, lateral_axis: y, ...}}
    impedance: {z: {stiffness: 1 N/cm}, y: {stiffness: 0.1 N/cm}}

Fails::

    task: {insertion: {insertion_axis: z, lateral_axis: y, ...}}
    impedance: {x: {stiffness: 1 N/cm}}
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
