"""The design's disturbance response meets the task's bounds: the end-effector position after
a step of external force, in free space (`task.axes.<axis>.response.disturbance`).

Computed on the spec's loop as it runs (the ideal impedance where the axis has no manipulator
model), as `derive` reports it (`results.axes.<axis>.response.disturbance`). Reported at the
case.

Passes (the compliance 1/K settles within 1 s: B/K = 0.1 s)::

    impedance: {x: {stiffness: 100 N/m, damping: 10 N*s/m}}
    task: {axes: {x: {response: {disturbance: {settling_time: 1 s, step: 5 N}}}}}

Fails (B/K = 1 s: settles in about 3.9 s)::

    impedance: {x: {stiffness: 100 N/m, damping: 100 N*s/m}}
"""

from __future__ import annotations

from collections.abc import Iterator

from impedtool.check.context import RuleContext, RuleFinding
from impedtool.check.rules.response_shared import case_findings

ID = "response-disturbance"
SEVERITY = "error"


def check(ctx: RuleContext) -> Iterator[RuleFinding]:
    yield from case_findings(ctx, "disturbance")
