"""The design's contact response meets the task's bounds: the contact force after a step of
the commanded position into the spec's environment (`task.axes.<axis>.response.contact`), at
every end of the environment's ranges; its transient peak within the axis's force limit,
which the steady force alone may meet while the peak does not.

Computed on the spec's loop as it runs (the ideal impedance where the axis has no manipulator
model), as `derive` reports it (`results.axes.<axis>.response.contact`). Reported at the case.

Passes (a 1 cm step: steady 0.99 N, no overshoot at zeta = B / (2 sqrt((K + Ke) J)) = 1.2)::

    impedance: {x: {stiffness: 100 N/m, damping: 250 N*s/m, inertia: 1 kg}}
    environment: {axes: {x: {stiffness: 1e4 N/m}}}
    task: {axes: {x: {force_limit: 1.2 N, response: {contact: {step: 1 cm}}}}}

Fails (the same steady force, a peak of about 1.8 N at zeta = 0.05)::

    impedance: {x: {stiffness: 100 N/m, damping: 10 N*s/m, inertia: 1 kg}}
"""

from __future__ import annotations

from collections.abc import Iterator

from impedtool.check.context import RuleContext, RuleFinding
from impedtool.check.rules.response_shared import case_findings

ID = "response-contact"
SEVERITY = "error"


def check(ctx: RuleContext) -> Iterator[RuleFinding]:
    yield from case_findings(ctx, "contact")
