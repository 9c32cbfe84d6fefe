"""Where a spec has a `simulation` section, its design inserts in `impedtool simulate`'s run:
not jammed, wedged, unstable or undecided, every simulated peak within the task's limits.

The run is `simulate`'s own (the spec's environment as the contact, its controller as it runs,
the worst end of the insertion's ranges), so that `check` fails whatever `simulate` fails.
Reported at the `simulation` section.

Passes::

    task:
      force_limit: 10 N
      insertion: {insertion_axis: y, lateral_axis: z, chamfer_angle: 45 deg, friction: 0.3,
                  lateral_misalignment: 3.25 cm, chamfer_end_depth: 3.25 cm,
                  slot_end_depth: 5 cm, reference_final_depth: 8 cm}
    impedance:
      translational: {damping: 1.5 N*s/cm}
      y: {stiffness: 0.62 N/cm}
      z: {stiffness: 0.035 N/cm}
    simulation: {hold_time: 2 s}

Fails (a peak above the force limit)::

    task: {force_limit: 0.5 N}
"""

from __future__ import annotations

from collections.abc import Iterator

from impedtool.check.context import RuleContext, RuleFinding
from impedtool.core.errors import ImpedtoolError

ID = "simulation"
SEVERITY = "error"


def check(ctx: RuleContext) -> Iterator[RuleFinding]:
    from impedtool.evaluation.simulate import _run, build_case, limit_checks

    if ctx.spec.simulation is None or ctx.spec.task is None or ctx.spec.task.insertion is None:
        return
    try:
        case = build_case(ctx.loaded)
    except ImpedtoolError as exc:
        yield RuleFinding(("simulation",), f"not simulated: {exc.message()}")
        return
    outcome, _ = _run(case)
    if not outcome.success:
        said = outcome.decided_by
        yield RuleFinding(("simulation",), "the simulated insertion: " + (
            said if said.startswith(outcome.outcome) else f"{outcome.outcome}: {said}"))
    for c in limit_checks(ctx.loaded, outcome):
        if not c.passed:
            u = c.axis.units
            yield RuleFinding(("simulation",), (
                f"{c.axis}: simulated peak interface {u.force_name} {c.peak:.4g} {u.force} "
                f"exceeds the task's limit {c.limit:.4g} {u.force}"))
