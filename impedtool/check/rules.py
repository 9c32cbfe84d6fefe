"""The rules of `impedtool check`. Each rule's docstring is its documentation
(`impedtool check --list-rules`): what it checks, then a passing and a failing example.

A rule takes a :class:`RuleContext` (one loaded spec, with the analyses computed once and
shared by all rules) and yields :class:`Finding` records located at a key path; the runner
turns key paths into file, line and column.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from impedtool.spec.loader import LoadedSpec
from impedtool.spec.yamlpos import KeyPath

ERROR, WARNING = "error", "warning"


@dataclass(frozen=True)
class Finding:
    path: KeyPath
    message: str


@dataclass(frozen=True)
class Rule:
    id: str
    severity: str
    check: Callable[[RuleContext], Iterator[Finding]] | None
    """None for the rules the spec loader itself applies (schema, chamfer-geometry)."""
    doc: str


@dataclass
class RuleContext:
    """One spec and its analyses, each computed at most once."""

    loaded: LoadedSpec

    @property
    def spec(self) -> Any:
        return self.loaded.spec

    @cached_property
    def derive(self) -> Any:
        from impedtool.commands.derive import run_derive

        return run_derive(self.loaded)

    @cached_property
    def stability(self) -> Any:
        """The `stability` result at the spec's own delay and the design's damping, or None when
        the spec has no manipulator/environment pair to analyse."""
        from impedtool.commands.stability import StabilityOptions, run_stability
        from impedtool.errors import SpecError

        spec = self.spec
        if spec.manipulator is None or spec.manipulator.axes is None or spec.impedance is None:
            return None
        try:
            designs = spec.impedance.resolved()
            dampings = sorted({v["damping"] for v in designs.values()
                               if v.get("damping") and v.get("stiffness") is not None})
            if not dampings:
                return None
            return run_stability(self.loaded, StabilityOptions(dampings=dampings))
        except SpecError as exc:
            return exc


def _impedance_path(ctx: RuleContext, axis: str, name: str) -> KeyPath:
    return ("impedance", *ctx.spec.impedance.source(axis, name))


def rule_force_limit(ctx: RuleContext) -> Iterator[Finding]:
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
    result = ctx.derive
    for axis, bounds in result.results["axes"].items():
        if bounds["within_force_limit"] is False:
            limit = result.inputs["task"][axis]["force_limit"]
            yield Finding(_impedance_path(ctx, axis, "stiffness"),
                          f"peak force {bounds['peak_force']:.4g} exceeds the force limit "
                          f"{limit:.4g} on axis {axis} (J da + B dv + K dx <= F, eq. 4-6)")


def rule_chamfer_jam(ctx: RuleContext) -> Iterator[Finding]:
    """The peg slides along the chamfer instead of sticking (eq. 4-13 at point D).

    Needs K_ins (Z_R - Z_D)(cos t - mu sin t) > K_lat Y_mis (sin t + mu cos t). Reported at the
    friction, with the largest friction the design tolerates and the ratio it would need.

    Passes (max friction 0.93)::

        task: {insertion: {insertion_axis: y, lateral_axis: z, chamfer_angle: 45 deg,
               friction: 0.3, lateral_misalignment: 3.25 cm, chamfer_end_depth: 3.25 cm,
               slot_end_depth: 5 cm, reference_final_depth: 8 cm}}
        impedance: {y: {stiffness: 0.62 N/cm}, z: {stiffness: 0.035 N/cm}}

    Fails (the report's experiment 4, max friction 0.19)::

        impedance: {y: {stiffness: 0.18 N/cm}, z: {stiffness: 0.18 N/cm}}
    """
    ins = ctx.derive.results.get("insertion")
    if not ins:
        return
    path = ("task", "insertion", "friction")
    if ins["min_stiffness_ratio"] is None:
        yield Finding(path, f"friction {ctx.spec.task.insertion.friction:g} >= cot(chamfer angle) "
                            f"= {ins['friction_limit']:.4g}: every design jams on the chamfer")
    elif ins["chamfer_ok"] is False:
        yield Finding(path, f"friction {ctx.spec.task.insertion.friction:g} jams on the chamfer: "
                            f"the design tolerates up to {ins['max_friction']:.4g} "
                            f"(K_{ins['insertion_axis']}/K_{ins['lateral_axis']} = "
                            f"{ins['stiffness_ratio']:.4g}, needs >= "
                            f"{ins['min_stiffness_ratio']:.4g}; eq. 4-16)")


def rule_slot_jam(ctx: RuleContext) -> Iterator[Finding]:
    """The peg keeps moving in the slot up to its end E: K_ins (Z_R - Z_E) > mu K_lat Y_mis.

    Reported at the friction.

    Passes::

        ... slot_end_depth: 5 cm, reference_final_depth: 8 cm, friction: 0.3
        impedance: {y: {stiffness: 0.62 N/cm}, z: {stiffness: 0.035 N/cm}}

    Fails (the reference barely passes the slot end)::

        ... slot_end_depth: 7.99 cm, reference_final_depth: 8 cm
    """
    ins = ctx.derive.results.get("insertion")
    if ins and ins["slot_ok"] is False:
        yield Finding(("task", "insertion", "friction"),
                      f"friction {ctx.spec.task.insertion.friction:g} jams in the slot: the design "
                      f"tolerates up to {ins['slot_max_friction']:.4g}")


def rule_insertion_axis_impedance(ctx: RuleContext) -> Iterator[Finding]:
    """An insertion task's insertion and lateral axes both have a designed stiffness.

    Without them the jamming conditions cannot be judged.

    Passes::

        task: {insertion: {insertion_axis: z, lateral_axis: y, ...}}
        impedance: {z: {stiffness: 1 N/cm}, y: {stiffness: 0.1 N/cm}}

    Fails::

        task: {insertion: {insertion_axis: z, lateral_axis: y, ...}}
        impedance: {x: {stiffness: 1 N/cm}}
    """
    ins = ctx.spec.task.insertion if ctx.spec.task else None
    if ins is None or ctx.spec.impedance is None:
        return
    designs = ctx.spec.impedance.resolved()
    for key, axis in (("insertion_axis", ins.insertion_axis), ("lateral_axis", ins.lateral_axis)):
        if designs.get(axis, {}).get("stiffness") is None:
            yield Finding(("task", "insertion", key),
                          f"{key.replace('_', ' ')} '{axis}' has no impedance stiffness; expected "
                          f"impedance.{axis}.stiffness")


PLAUSIBLE = {
    "stiffness": (1e-3, 1e8, "N/m"), "damping": (1e-3, 1e6, "N*s/m"), "inertia": (0.0, 1e4, "kg"),
}


def rule_plausible_units(ctx: RuleContext) -> Iterator[Finding]:
    """Values are of a plausible size for a manipulator (a plain number is SI: 0.62 is N/m).

    Flags translational stiffness outside 1e-3 to 1e8 N/m, damping outside 1e-3 to 1e6 N*s/m,
    inertia above 1e4 kg, delays above 1 s and friction above 2: most often a unit left out.

    Passes::

        impedance: {z: {stiffness: 0.62 N/cm}}

    Fails (0.0001 N/m is far softer than any controller; "1e-4 N/mm" was meant?)::

        impedance: {z: {stiffness: 0.0001}}
    """
    sections = [("impedance", ctx.spec.impedance),
                ("manipulator", ctx.spec.manipulator.axes if ctx.spec.manipulator else None),
                ("environment", ctx.spec.environment.axes if ctx.spec.environment else None)]
    for section, axes in sections:
        if axes is None:
            continue
        base = (section,) if section == "impedance" else (section, "axes")
        for axis, values in axes.resolved().items():
            if axis.startswith("r"):
                continue
            for name, (lo, hi, unit) in PLAUSIBLE.items():
                v = values.get(name)
                if v is not None and v != 0 and not lo <= v <= hi:
                    yield Finding((*base, *axes.source(axis, name)),
                                  f"{name} {v:.4g} {unit} is implausible for a manipulator; "
                                  "a unit missing?")
    if ctx.spec.manipulator is not None and ctx.spec.manipulator.delay > 1.0:
        yield Finding(("manipulator", "delay"), f"delay {ctx.spec.manipulator.delay:g} s is "
                      "implausibly long for a control loop; a unit missing (ms)?")
    ins = ctx.spec.task.insertion if ctx.spec.task else None
    if ins is not None and ins.friction > 2.0:
        yield Finding(("task", "insertion", "friction"),
                      f"friction coefficient {ins.friction:g} is implausibly high")


def _stability_findings(ctx: RuleContext, kind: str) -> Iterator[Finding]:
    from impedtool.errors import SpecError

    result = ctx.stability
    if result is None:
        return
    if isinstance(result, SpecError):
        if kind == "stability":
            for p in result.problems:
                yield Finding(tuple(p.path.split(".")) if p.path else (), p.problem)
        return
    for axis, entry in result.results["axes"].items():
        design = entry.get("design")
        if not design:
            continue
        if kind == "stability" and not design["stable"]:
            yield Finding(_impedance_path(ctx, axis, "damping"),
                          f"axis {axis}: design B = {design['damping']:.4g}, K = "
                          f"{design['stiffness']:.4g} is unstable at the {design['delay']:g} s "
                          f"delay (K_min = {_show(design['stiffness_min'])} at this B)")
        if kind == "stiffness-margin" and design["stable"]:
            need = design["required_stiffness_margin"]
            margin = design["stiffness_margin"]
            if need is not None and (margin is None or margin < need):
                yield Finding(_impedance_path(ctx, axis, "stiffness"),
                              f"axis {axis}: stiffness margin K/K_min = {_show(margin)} below "
                              f"the required {need:g}")
        if kind == "delay-margin" and design["stable"]:
            need = design["required_delay_margin"]
            if need is not None and design["delay_margin_excess"] < need:
                yield Finding(("manipulator", "delay"),
                              f"axis {axis}: the design becomes unstable at a delay of "
                              f"{design['delay_margin']:.4g} s, only "
                              f"{design['delay_margin_excess']:.4g} s beyond this one; "
                              f"required {need:g} s")


def _show(value: float | None) -> str:
    if value is None:
        return "none"
    return "inf" if math.isinf(value) else f"{value:.4g}"


def rule_stability(ctx: RuleContext) -> Iterator[Finding]:
    """The design is stable against the spec's environment with the spec's delay (chapter 5).

    Needs `manipulator` and `environment` for the axis; reported at the design's damping (the
    boundary is steep in B, section 5.2).

    Passes::

        impedance: {x: {stiffness: 3 lbf/in, damping: 3 lbf*s/in}}
        manipulator: {delay: 0.09 s, axes: {x: {inertia: 10 kg, damping: 600 N*s/m,
                      stiffness: 8000 N/m}}}
        environment: {axes: {x: {stiffness: 50 lbf/in}}}

    Fails::

        impedance: {x: {stiffness: 500 N/m, damping: 50 N*s/m}}
    """
    yield from _stability_findings(ctx, "stability")


def rule_stiffness_margin(ctx: RuleContext) -> Iterator[Finding]:
    """The stable design clears the boundary by `stability.required_stiffness_margin` (K/K_min).

    Passes::

        stability: {required_stiffness_margin: 1.5}   # and K = 3 K_min at the design's B

    Fails::

        stability: {required_stiffness_margin: 1.5}   # and K = 1.2 K_min
    """
    yield from _stability_findings(ctx, "stiffness-margin")


def rule_delay_margin(ctx: RuleContext) -> Iterator[Finding]:
    """The stable design tolerates `stability.required_delay_margin` more delay than it has.

    Reported at `manipulator.delay`.

    Passes::

        manipulator: {delay: 0.09 s, ...}
        stability: {required_delay_margin: 0.02 s}     # unstable only from 0.18 s

    Fails::

        stability: {required_delay_margin: 0.2 s}
    """
    yield from _stability_findings(ctx, "delay-margin")


def rule_measured_evidence(ctx: RuleContext) -> Iterator[Finding]:
    """Where a spec lists measurements (`verification.measurements`), they match its impedance.

    Runs `impedtool verify` on them; reported at the list entry of the failing measurement.

    Passes::

        verification: {measurements: [measurements/testbed_x_force.csv]}

    Fails (a file that is missing, unreadable, or measures another impedance)::

        verification: {measurements: [measurements/other_arm.csv]}
    """
    from impedtool.commands.verify import VerifyOptions, load_all, run_verify
    from impedtool.errors import ImpedtoolError

    v = ctx.spec.verification
    if v is None or not v.measurements:
        return
    base = Path(ctx.loaded.file).parent
    paths = [base / m for m in v.measurements]
    for i, p in enumerate(paths):
        if not p.is_file():
            yield Finding(("verification", "measurements", i), f"measurement '{p}' not found")
    if not all(p.is_file() for p in paths):
        return
    try:
        result = run_verify(load_all(paths, {}), ctx.loaded, VerifyOptions())
    except ImpedtoolError as exc:
        yield Finding(("verification", "measurements"), f"cannot verify: {exc.message()}")
        return
    for axis, entry in result.results["axes"].items():
        if entry.get("pass") is False:
            runs = entry.get("runs", [])
            index = next((i for i, p in enumerate(paths) if str(p) in runs), 0)
            failures = entry.get("comparison", {}).get("failures") or [
                "no coherent band to identify from"]
            yield Finding(("verification", "measurements", index),
                          f"axis {axis}: measured impedance does not match the spec: "
                          + "; ".join(failures))


def _doc(text: str | None) -> str:
    return text or ""


RULES: dict[str, Rule] = {}


def _register(rule_id: str, severity: str, fn: Callable[[RuleContext], Iterator[Finding]] | None,
              doc: str | None = None) -> None:
    RULES[rule_id] = Rule(rule_id, severity, fn, _doc(doc if doc is not None else fn.__doc__
                                                          if fn else ""))


_register("schema", ERROR, None, """The file is a valid spec: known keys, quantities of the right
    dimension, finite, non-negative where physical (applied while loading).

    Passes::

        impedance: {z: {stiffness: 0.62 N/cm}}

    Fails::

        impedance: {z: {stiffness: 3 kg}}
    """)
_register("chamfer-geometry", ERROR, None, """The chamfer geometry is self-consistent: a chamfer
    angle strictly between 0 and 90 deg, insertion and lateral axes distinct, and
    Z_D <= Z_E < Z_R(t_f) (applied while loading).

    Passes::

        chamfer_end_depth: 3.25 cm, slot_end_depth: 5 cm, reference_final_depth: 8 cm

    Fails::

        chamfer_end_depth: 3.25 cm, slot_end_depth: 5 cm, reference_final_depth: 4 cm
    """)
_register("force-limit", ERROR, rule_force_limit)
_register("chamfer-jam", ERROR, rule_chamfer_jam)
_register("slot-jam", ERROR, rule_slot_jam)
_register("insertion-axis-impedance", ERROR, rule_insertion_axis_impedance)
_register("plausible-units", WARNING, rule_plausible_units)
_register("stability", ERROR, rule_stability)
_register("stiffness-margin", ERROR, rule_stiffness_margin)
_register("delay-margin", ERROR, rule_delay_margin)
_register("measured-evidence", ERROR, rule_measured_evidence)
_register("suppression-reason", WARNING, None, """A suppression comment gives its reason:
    ``# impedtool: ignore[rule-id] reason`` (a suppression without one is itself reported, and
    does not suppress).

    Passes::

        friction: 0.3  # impedtool: ignore[chamfer-jam] the report's experiment 4 jammed

    Fails::

        friction: 0.3  # impedtool: ignore[chamfer-jam]
    """)
