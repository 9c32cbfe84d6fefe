"""Where a spec lists measurements (`verification.measurements`), they match its impedance.

Runs the identification of `impedtool verify` on them; reported at the list entry of the
failing measurement.

A measurement must lie inside the spec's project (the directory of the nearest pyproject.toml,
or the spec's own directory tree) unless `--allow-path DIR` allows its directory. The examples
are beside `specs/testbed_spring.yaml`, whose record they name.

Passes::

    impedance: {x: {stiffness: 3 lbf/in, damping: 3 lbf*s/in}}
    verification: {excitation: force, parameter_tolerance_percent: 10,
                   measurements: [measurements/testbed_x_force.csv]}

Fails (the record measures another impedance than the spec says)::

    impedance: {x: {stiffness: 10 lbf/in}}
"""

from __future__ import annotations

from collections.abc import Iterator

from impedtool.check.context import RuleContext, RuleFinding
from impedtool.core.errors import ImpedtoolError, SpecError
from impedtool.spec import resolve

ID = "measured-evidence"
SEVERITY = "error"


def check(ctx: RuleContext) -> Iterator[RuleFinding]:
    from impedtool.analysis.verification import VerifyOptions
    from impedtool.evaluation.verify import load_measurements, verify_records

    try:
        paths = resolve.measurement_paths(ctx.loaded, ctx.allowed_paths)
    except SpecError as exc:
        for problem in exc.problems:
            index = int(problem.path.rsplit("[", 1)[1].rstrip("]")) if "[" in problem.path else 0
            yield RuleFinding(("verification", "measurements", index), problem.problem)
        return
    if not paths:
        return
    for i, p in enumerate(paths):
        if not p.is_file():
            yield RuleFinding(("verification", "measurements", i), f"measurement '{p}' not found")
    if not all(p.is_file() for p in paths):
        return
    try:
        result = verify_records(load_measurements(paths, {}), ctx.loaded, VerifyOptions())
    except ImpedtoolError as exc:
        yield RuleFinding(("verification", "measurements"), f"cannot verify: {exc.message()}")
        return
    for axis, entry in result.results.axes.items():
        if entry.passed is False:
            index = next((i for i, p in enumerate(paths) if str(p) in entry.runs), 0)
            failures = (entry.comparison.failures if entry.comparison else None) or list(
                entry.fit_findings) or ["no coherent band to identify from"]
            said = ("measured impedance does not match the spec" if entry.verdict == "fail"
                    else "the record cannot decide whether the measured impedance matches the "
                         "spec (inconclusive)")
            yield RuleFinding(("verification", "measurements", index),
                              f"axis {axis}: {said}: " + "; ".join(failures))
