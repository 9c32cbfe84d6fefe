"""The design's worst-case force stays within the task's force limit on every axis.

Eq. 4-6 of the report: J da + B dv + K dx <= F_M, with the errors of `task.axes` (and, for an
insertion, the misalignment and reference overshoot). Reported at the design's stiffness.

Passes::

    task: {force_limit: 10 N, axes: {z: {max_position_error: 1 cm}}}
    impedance: {z: {stiffness: 5 N/cm}}

Fails (peak force 20 N)::

    task: {force_limit: 10 N, axes: {z: {max_position_error: 1 cm}}}
    impedance: {z: {stiffness: 20 N/cm}}
"""

from __future__ import annotations

from collections.abc import Iterator

from impedtool.check.context import RuleContext, RuleFinding

ID = "force-limit"
SEVERITY = "error"


def check(ctx: RuleContext) -> Iterator[RuleFinding]:
    tasks = ctx.task_design.task
    for axis, bounds in ctx.requirements.axes.items():
        limit = tasks[axis].force_limit
        if bounds.within_force_limit is False and limit is not None:
            u = axis.units
            yield RuleFinding(ctx.impedance_path(axis, "stiffness"),
                          f"peak {u.force_name} {bounds.peak_force:.4g} {u.force} exceeds the "
                          f"{u.force_name} limit {limit:.4g} {u.force} on axis {axis} "
                          "(J da + B dv + K dx <= F, eq. 4-6)")
