"""The spec's export target runs the design faithfully and stably at its rate.

With an `export` section (`target`, and `rate` or `controller.sample_period`): the parameters
`impedtool export` would write reproduce the design's K and B within 1 %; for ros2-admittance
the controller's own integration step is stable at the rate and at half of it, and the written
law in contact with the spec's environment (every end of its ranges); for franka, iiwa and
crisp the exported gains are stable on the spec's torque-based loop at the rate (a spec whose
loop cannot be judged, position-based, is a finding). A ros2-admittance target without a rate
is a finding: its stability depends on the rate. Every finding is `export`'s own on the same
spec (`check` judges nothing of its own here), at the place in the spec.

Passes::

    impedance: {x: {stiffness: 180 N/m, damping: 126 N*s/m}}
    export: {target: ros2-admittance, rate: 500 Hz}

Fails (no rate: the file's stability cannot be judged)::

    export: {rate: null}
"""

from __future__ import annotations

from collections.abc import Iterator

from impedtool.check.context import RuleContext, RuleFinding
from impedtool.core.errors import SpecError, UsageError

ID = "export-target"
SEVERITY = "error"
TOLERANCE = 0.01
"""The departure `export` allows by default (its --tolerance): the same judgement."""


def check(ctx: RuleContext) -> Iterator[RuleFinding]:
    from impedtool.evaluation.export import ExportOptions, ExportRefusal, export_spec

    section = ctx.spec.export
    if section is None:
        return
    at_rate = ("export", "rate") if section.rate is not None else (
        ("controller", "sample_period") if ctx.spec.controller is not None
        and ctx.spec.controller.sample_period is not None else ("export", "target"))
    try:
        result = export_spec(ctx.loaded, ExportOptions(None, TOLERANCE),
                             judge_design=False)
    except UsageError as exc:
        yield RuleFinding(("export", "target"), exc.message())
        return
    except SpecError as exc:
        for p in exc.problems:
            yield RuleFinding(tuple(p.path.split(".")) if p.path else (), p.problem)
        return
    results = result.results
    if isinstance(results, ExportRefusal):
        yield RuleFinding(("export", "target"), f"{section.target} cannot run the design: "
                                            f"{results.refused}")
        return
    # Every finding `export` makes on this spec (its judgement, not a second one here), at the
    # spec's place: a departure at the axis's stiffness, the rest at the rate.
    for finding in result.findings:
        where: tuple[str | int, ...] = at_rate
        if finding.where.startswith("results.departures["):
            index = int(finding.where.split("[", 1)[1].split("]", 1)[0])
            where = ctx.impedance_path(results.departures[index].axis, "stiffness")
        elif finding.where == "results.missing_parameters":
            where = ("export", "target")
        yield RuleFinding(where, f"{section.target}: {finding.message}")
