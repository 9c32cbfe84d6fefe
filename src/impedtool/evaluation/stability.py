"""A spec's loops with its own requirements through :mod:`impedtool.analysis.stability`
(shared by `stability`, `check`, `export` and `design`)."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

from impedtool.analysis.stability.analysis import (
    Coupling,
    DualArmSetup,
    StabilityInputs,
    StabilityOptions,
    StabilityReport,
    analyse,
)
from impedtool.core.parallel import Progress
from impedtool.core.records import Axis, Controller
from impedtool.core.result import CommandResult, Finding
from impedtool.spec import LoadedSpec, resolve

if TYPE_CHECKING:
    pass


StabilityResult = CommandResult[StabilityInputs, StabilityReport]


def spec_analysis(loaded: LoadedSpec, axis: Axis | None, options: StabilityOptions,
                  progress: Progress | None = None, control: Controller | None = None
                  ) -> tuple[StabilityInputs, StabilityReport]:
    """The stability analysis of a spec's loops with its own requirements (also `check`'s),
    under ``control`` (default: the spec's controller section)."""
    control = resolve.controller(loaded) if control is None else control
    loops = resolve.contact_loops(loaded, axis, control)
    designs = {a: resolve.stability_design(loaded, a) for a in loops}
    st = loaded.spec.stability
    if st is not None:
        options = replace(options, required_stiffness_margin=st.required_stiffness_margin,
                          required_delay_margin=st.required_delay_margin,
                          spec_dampings=tuple(st.damping) if st.damping else None)
    dual = None
    if loaded.spec.dual_arm is not None:
        dual_loops = resolve.dual_arm_loops(loaded, axis)
        coupling = loaded.spec.dual_arm.coupling
        dual = DualArmSetup(Coupling(coupling.stiffness, coupling.damping), dual_loops,
                            {a: resolve.stability_design(loaded, a) for a in dual_loops},
                            unjudged=_dual_arm_unjudged(control))
    return analyse(loops, designs, options, dual, progress)


def _dual_arm_unjudged(control: Controller) -> str | None:
    if control.sampled:
        return ("the dual-arm loop is analysed in continuous time only; its sampled-data "
                "stability at the controller's period is not computed, so it is not judged as met")
    if control.torque_based:
        return ("the dual-arm loop is the report's position-based one; with a torque-based "
                "controller it is not judged as met")
    return None


def design_findings(report: StabilityReport) -> tuple[Finding, ...]:
    """Every design that failed, at its place in the JSON report."""
    out = []
    sections: list[tuple[str, Any]] = [(f"results.axes.{a}", e) for a, e in report.axes.items()]
    if report.dual_arm is not None:
        sections += [(f"results.dual_arm.axes.{a}", e) for a, e in report.dual_arm.axes.items()]
    for where, entry in sections:
        each = entry.design_at_each_delay
        designs = ([(f"{where}.design_at_each_delay[{i}]", d) for i, d in enumerate(each)]
                   if each is not None else [(f"{where}.design", entry.design)])
        out += [Finding(path, "; ".join(d.problems) or "the design fails")
                for path, d in designs if d is not None and not d.passed]
    return tuple(out)


