"""The spec's export target runs the design faithfully and stably at its rate.

With an `export` section (`target`, and `rate` or `controller.sample_period`): the parameters
`impedtool export` would write reproduce the design's K and B within 1 %; for ros2-admittance
the controller's own integration step is stable at the rate and at half of it; for franka and
iiwa with a torque-based controller, the exported gains are stable on the spec's loop at the
rate. A ros2-admittance target without a rate is a finding: its stability depends on the rate.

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


def check(ctx: RuleContext) -> Iterator[RuleFinding]:
    from impedtool.analysis.export_targets import RATE_MARGIN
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
    for d in results.departures:
        if d.worst_relative > TOLERANCE:
            yield RuleFinding(ctx.impedance_path(d.axis, "stiffness"), (
                f"axis {d.axis}: {section.target} would run K = {d.stiffness_exported:.4g}, "
                f"B = {d.damping_exported:.4g} against the design's {d.stiffness_spec:.4g}, "
                f"{d.damping_spec:.4g} ({d.worst_relative:.1%} off)"))
    for u in results.update:
        if not u.stable:
            yield RuleFinding(at_rate, (
                f"axis {u.axis}: the controller's update diverges at {u.rate / RATE_MARGIN:g} Hz "
                f"(half the rate {u.rate:g} Hz; spectral radius "
                f"{u.spectral_radius_at_margin:.4g} with mass {u.mass:.4g})"))
    for c in results.torque_loop:
        if not c.passed:
            state = "unstable" if not c.stable else (
                f"stiffness margin {c.stiffness_margin:.4g} below the required "
                f"{c.required_stiffness_margin:g}")
            yield RuleFinding(at_rate, f"axis {c.axis}: the exported K = {c.stiffness:.4g}, D = "
                                   f"{c.damping:.4g} is {state} on the torque-based loop at "
                                   f"{c.rate:g} Hz")
