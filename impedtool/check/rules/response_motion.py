"""The design's motion response meets the task's bounds: the end-effector position after a
step of the commanded position, in free space (`task.axes.<axis>.response.motion`: settling
time, overshoot, rise time, oscillations).

Computed on the spec's loop as it runs (its architecture, controller period and delay; the
ideal impedance J s^2 + B s + K where the axis has no manipulator model), as `derive` reports
it (`results.axes.<axis>.response.motion`). Reported at the case.

Passes (zeta = B / (2 sqrt(K J)) = 1, no overshoot)::

    impedance: {x: {stiffness: 100 N/m, damping: 20 N*s/m, inertia: 1 kg}}
    task: {axes: {x: {response: {motion: {overshoot: 5, settling_time: 1 s}}}}}

Fails (zeta = 0.2: 53 % overshoot)::

    impedance: {x: {stiffness: 100 N/m, damping: 4 N*s/m, inertia: 1 kg}}
"""

from __future__ import annotations

from collections.abc import Iterator

from impedtool.check.context import RuleContext, RuleFinding
from impedtool.check.rules.response_shared import case_findings

ID = "response-motion"
SEVERITY = "error"


def check(ctx: RuleContext) -> Iterator[RuleFinding]:
    yield from case_findings(ctx, "motion")
