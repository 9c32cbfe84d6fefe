"""`impedtool stability`: (B, K) stability boundaries with delay, margins, sweeps."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from impedtool.commands.common import SweepRequest
from impedtool.commands.result import CommandResult
from impedtool.errors import SpecError, UsageError
from impedtool.spec.loader import LoadedSpec
from impedtool.stability.boundary import (
    DampingSlice,
    damping_slices,
    delay_margin,
    root_count,
)
from impedtool.stability.models import (
    ArmDynamics,
    Environment,
    LoopModel,
    dual_arm,
    routh_min_stiffness,
    routh_unconditionally_stable,
)
from impedtool.stability.sweep import SWEEP_PARAMETERS, SingleArmCase, sweep_min_stiffness

# Built-in default: a manipulator like the report's testbed (Jm = 10 kg, Bm = 600 N*s/m,
# Km = 8000 N/m: natural frequency sqrt(Km/Jm) = 28.3 rad/s = 4.5 Hz) against the
# spring fixture of section 5.1.1 (50 lbf/in = 8756 N/m), with the testbed's 0.09 s delay.
DEFAULT_ARM = ArmDynamics(inertia=10.0, damping=600.0, stiffness=8000.0, delay=0.09)
DEFAULT_ENVIRONMENT = Environment(stiffness=8756.35)
DEFAULT_AXIS = "z"


@dataclass
class StabilityOptions:
    """Parsed command-line options of `impedtool stability` (SI units)."""

    axis: str | None = None
    delays: list[float] | None = None
    dampings: list[float] | None = None
    sweep: SweepRequest | None = None
    jobs: int | None = None
    progress: Callable[[int, int], None] | None = field(default=None, repr=False)


@dataclass(frozen=True)
class AxisCase:
    axis: str
    case: SingleArmCase
    design: tuple[float, float] | None
    """(B, K) of the spec's impedance on this axis, if both are given."""


def _design(loaded: LoadedSpec | None, axis: str) -> tuple[float, float] | None:
    if loaded is None or loaded.spec.impedance is None:
        return None
    values = loaded.spec.impedance.resolved().get(axis, {})
    b, k = values.get("damping"), values.get("stiffness")
    if b is None or k is None:
        return None
    if values.get("inertia"):
        raise SpecError([loaded.problem(("impedance", axis, "inertia"),
                         "expected no impedance inertia for `stability`: the report's position-"
                         "based filter is 1/(B s + K); model added inertia with "
                         "end_effector.axes.<axis>.added_inertia")])
    return b, k


def axis_cases(loaded: LoadedSpec | None, axis: str | None) -> list[AxisCase]:
    """The single-arm loops to analyse: one per axis with both manipulator and environment."""
    if loaded is None:
        chosen = axis or DEFAULT_AXIS
        return [AxisCase(chosen, SingleArmCase(DEFAULT_ARM, DEFAULT_ENVIRONMENT), None)]
    spec = loaded.spec
    if spec.manipulator is None or spec.manipulator.axes is None:
        raise SpecError([loaded.problem(("manipulator",),
                         "expected a 'manipulator' section with 'axes' for `stability`")])
    arms = spec.manipulator.axes.resolved()
    envs = spec.environment.axes.resolved() if spec.environment and spec.environment.axes else {}
    ends = (spec.end_effector.axes.resolved()
            if spec.end_effector and spec.end_effector.axes else {})
    if axis is not None:
        for section, table in (("manipulator", arms), ("environment", envs)):
            if axis not in table:
                raise SpecError([loaded.problem(
                    (section, "axes"),
                    f"axis '{axis}' has no {section} model; expected it under {section}.axes")])
        names = [axis]
    else:
        names = [a for a in arms if a in envs]
        if not names:
            raise SpecError([loaded.problem(("environment",),
                             "expected at least one axis present in both manipulator.axes and "
                             f"environment.axes; manipulator has {sorted(arms) or 'none'}, "
                             f"environment has {sorted(envs) or 'none'}")])
    cases = []
    for name in names:
        arm_values, env_values = arms[name], envs[name]
        inertia = arm_values.get("inertia") or 0.0
        if inertia <= 0:
            raise SpecError([loaded.problem(("manipulator", "axes", name, "inertia"),
                             "expected a positive manipulator inertia Jm for `stability` (the "
                             "report's analysis requires Jm > 0), got "
                             f"{arm_values.get('inertia')}")])
        arm = ArmDynamics(inertia, arm_values.get("damping") or 0.0,
                          arm_values.get("stiffness") or 0.0, spec.manipulator.delay)
        env = Environment(env_values.get("inertia") or 0.0, env_values.get("damping") or 0.0,
                          env_values.get("stiffness") or 0.0)
        end = ends.get(name, {})
        case = SingleArmCase(arm, env, end.get("series_stiffness"), end.get("added_inertia") or 0.0)
        cases.append(AxisCase(name, case, _design(loaded, name)))
    return cases


def default_dampings(design: tuple[float, float] | None, count: int = 12) -> list[float]:
    """Log-spaced dampings around the design's B (a decade each way), else 20 to 5000 N*s/m."""
    if design is not None:
        lo, hi = design[0] / 10.0, design[0] * 10.0
    else:
        lo, hi = 20.0, 5000.0
    return [float(v) for v in np.geomspace(lo, hi, count)]


def _boundary(model: LoopModel, delay: float, dampings: Sequence[float],
              routh: list[float] | None) -> tuple[dict[str, Any], list[DampingSlice]]:
    """The boundary table at one delay (JSON-ready) and the slices it was made from."""
    slices = damping_slices(model.with_delays((delay,) * len(model.delays)), dampings)
    return {
        "delay": delay,
        "damping": [s.damping for s in slices],
        "stiffness_min": [s.stiffness_min for s in slices],
        "stable_intervals": [[list(i) for i in s.stable_intervals] for s in slices],
        "stiffness_min_zero_delay_closed_form": routh,
    }, slices


def _neutral_bound(model: LoopModel) -> float:
    """lim |u(j w)| as w -> infinity: K below which small enough B is unstable (B -> 0 edge)."""
    w = np.array([1e7, 2e7]) * model.frequency_scale
    s = 1j * w
    values = [c(s, model.delays) for c in model.coefficients]
    u = np.abs(values[0] / values[1]) if len(values) == 2 else np.abs(values[1] / values[2])
    return float(u[-1]) if u[-1] > 1e-9 * (1 + u[0]) else 0.0


def _design_json(model: LoopModel, design: tuple[float, float], dampings_slice: DampingSlice,
                 required_k: float | None, required_t: float | None,
                 nominal_delay: float) -> tuple[dict[str, Any], list[str]]:
    b, k = design
    count = root_count(model, b, k)
    k_min = dampings_slice.stiffness_min
    margin = math.inf if k_min == 0 else (None if k_min is None else k / k_min)
    dm = delay_margin(model, b, k)
    excess = dm.delay - nominal_delay
    problems = []
    stable = count.unstable == 0
    if not stable:
        problems.append(f"design B = {b:.4g}, K = {k:.4g} is unstable "
                        f"({count.unstable} roots with Re s > 0, rightmost "
                        f"{count.rightmost.real:.4g}{count.rightmost.imag:+.4g}j rad/s)")
    if required_k is not None and stable and (margin is None or margin < required_k):
        problems.append(f"stiffness margin {margin:.4g} below the required {required_k:g}")
    if required_t is not None and stable and excess < required_t:
        problems.append(f"delay margin {dm.delay:.4g} s leaves {excess:.4g} s beyond the "
                        f"{nominal_delay:g} s delay; required {required_t:g} s")
    containing = next(([lo, hi] for lo, hi in dampings_slice.stable_intervals if lo <= k <= hi),
                      None)
    return {
        "damping": b,
        "stiffness": k,
        "stable": stable,
        "unstable_roots": count.unstable,
        "rightmost_root": [count.rightmost.real, count.rightmost.imag],
        "stiffness_min": k_min,
        "stiffness_margin": margin,
        "stable_interval": containing,
        "delay": nominal_delay,
        "delay_margin": dm.delay,
        "delay_margin_excess": excess,
        "delay_margin_frequency": dm.frequency,
        "delay_margin_exact": dm.exact,
        "required_stiffness_margin": required_k,
        "required_delay_margin": required_t,
        "pass": not problems,
    }, problems


def _requirements(loaded: LoadedSpec | None) -> tuple[float | None, float | None]:
    st = loaded.spec.stability if loaded else None
    return (st.required_stiffness_margin, st.required_delay_margin) if st else (None, None)


def run_stability(loaded: LoadedSpec | None, options: StabilityOptions) -> CommandResult:
    """Boundaries, design margins, sweeps and the dual-arm analysis for one spec (or the default)."""
    cases = axis_cases(loaded, options.axis)
    if options.sweep is not None and options.sweep.parameter not in SWEEP_PARAMETERS:
        raise UsageError("--sweep", f"unknown parameter '{options.sweep.parameter}'; expected "
                                    f"one of {', '.join(SWEEP_PARAMETERS)}")
    required_k, required_t = _requirements(loaded)
    spec_dampings = (loaded.spec.stability.damping
                     if loaded and loaded.spec.stability and loaded.spec.stability.damping else None)
    notes: list[str] = []
    axes: dict[str, Any] = {}
    inputs: dict[str, Any] = {"axes": {}}
    plot_data: dict[str, Any] = {}
    passed = True
    for ac in cases:
        case = ac.case
        model = case.model()
        delays = options.delays if options.delays is not None else [case.arm.delay]
        dampings = options.dampings or spec_dampings or default_dampings(ac.design)
        if ac.design is not None and ac.design[0] not in dampings:
            dampings = sorted([*dampings, ac.design[0]])
        plain = case.series_stiffness is None
        env_eff = Environment(case.environment.inertia + case.added_inertia,
                              case.environment.damping, case.environment.stiffness)
        routh = ([routh_min_stiffness(case.arm, env_eff, b) for b in dampings] if plain else None)
        tables = [_boundary(model, t, dampings, routh) for t in delays]
        boundaries = [table for table, _ in tables]
        entry: dict[str, Any] = {
            "boundaries": boundaries,
            "zero_delay_unconditionally_stable": (routh_unconditionally_stable(case.arm, env_eff)
                                                  if plain else None),
            "neutral_stiffness_bound": _neutral_bound(model),
        }
        if not plain:
            notes.append(f"{ac.axis}: with a series compliance the Routh closed form (eq. 5-11) "
                         "does not apply; the zero-delay column is left empty")
        if ac.design is not None:
            design_model = model.with_delays((delays[0],))
            design_slice = tables[0][1][dampings.index(ac.design[0])]
            design, problems = _design_json(design_model, ac.design, design_slice, required_k,
                                            required_t, delays[0])
            entry["design"] = design
            passed &= design["pass"]
            notes.extend(f"{ac.axis}: {p}" for p in problems)
        if options.sweep is not None:
            entry["sweep"] = _sweep(case, ac, options, dampings)
        axes[ac.axis] = entry
        inputs["axes"][ac.axis] = {
            "manipulator": asdict(case.arm), "environment": asdict(case.environment),
            "series_stiffness": case.series_stiffness, "added_inertia": case.added_inertia,
            "delays": delays, "impedance": None if ac.design is None else
            {"damping": ac.design[0], "stiffness": ac.design[1]},
        }
        plot_data[ac.axis] = {"model": model, "delays": delays, "dampings": dampings,
                              "design": ac.design}
    results: dict[str, Any] = {"axes": axes}
    if loaded is not None and loaded.spec.dual_arm is not None:
        dual, dual_plots, dual_pass, dual_notes = _dual(loaded, options, required_k, required_t)
        results["dual_arm"] = dual
        plot_data.update({f"dual {k}": v for k, v in dual_plots.items()})
        passed &= dual_pass
        notes.extend(dual_notes)
    return CommandResult("stability", loaded.file if loaded else None, inputs, results, passed,
                         notes, extra={"plot": plot_data})


def _sweep(case: SingleArmCase, ac: AxisCase, options: StabilityOptions,
           dampings: list[float]) -> dict[str, Any]:
    assert options.sweep is not None
    request = options.sweep
    values = request.values()
    if ac.design is not None:
        sweep_dampings = [ac.design[0]]
    elif len(dampings) <= 3:
        sweep_dampings = list(dampings)
    else:
        sweep_dampings = [dampings[0], dampings[len(dampings) // 2], dampings[-1]]
    if request.parameter == "delay" and options.delays is not None:
        raise UsageError("--sweep", "a delay sweep and --delay exclude each other")
    rows = sweep_min_stiffness(case, request.parameter, values, sweep_dampings, options.jobs,
                               options.progress)
    return {"parameter": request.parameter, "description": SWEEP_PARAMETERS[request.parameter],
            "values": values, "damping": sweep_dampings, "stiffness_min": rows}


def _dual(loaded: LoadedSpec, options: StabilityOptions, required_k: float | None,
          required_t: float | None) -> tuple[dict[str, Any], dict[str, Any], bool, list[str]]:
    spec = loaded.spec
    dual = spec.dual_arm
    if dual is None or spec.manipulator is None or spec.manipulator.axes is None:
        raise SpecError([loaded.problem(("dual_arm",), "expected 'dual_arm' and 'manipulator.axes'")])
    first = spec.manipulator.axes.resolved()
    second_manip = dual.second_arm.manipulator
    second = (second_manip.axes.resolved() if second_manip and second_manip.axes else first)
    second_delay = (second_manip.delay if second_manip and "delay" in
                    second_manip.model_fields_set else spec.manipulator.delay)
    fixed = dual.second_arm.impedance.resolved() if dual.second_arm.impedance else None
    names = [options.axis] if options.axis else list(first)
    out: dict[str, Any] = {"coupling": {"stiffness": dual.coupling.stiffness,
                                        "damping": dual.coupling.damping},
                           "mode": "arm 2 impedance fixed" if fixed else "both arms at (B, K)",
                           "axes": {}}
    passed, notes = True, []
    plots: dict[str, Any] = {}
    for name in names:
        if name not in first or name not in second:
            raise SpecError([loaded.problem(("dual_arm",),
                             f"axis '{name}' needs a manipulator model for both arms")])
        a1, a2 = first[name], second[name]
        arm1 = ArmDynamics(a1.get("inertia") or 0.0, a1.get("damping") or 0.0,
                           a1.get("stiffness") or 0.0, spec.manipulator.delay)
        arm2 = ArmDynamics(a2.get("inertia") or 0.0, a2.get("damping") or 0.0,
                           a2.get("stiffness") or 0.0, second_delay)
        for arm, path in ((arm1, ("manipulator",)), (arm2, ("dual_arm", "second_arm"))):
            if arm.inertia <= 0:
                raise SpecError([loaded.problem(path, f"axis '{name}': expected a positive "
                                                      "manipulator inertia Jm")])
        second_impedance = None
        if fixed is not None:
            values = fixed.get(name, {})
            if values.get("damping") is None or values.get("stiffness") is None:
                raise SpecError([loaded.problem(("dual_arm", "second_arm", "impedance"),
                                 f"expected stiffness and damping for axis '{name}'")])
            second_impedance = (values["damping"], values["stiffness"])
        model = dual_arm(arm1, arm2, dual.coupling.stiffness, dual.coupling.damping,
                         second_impedance)
        design = _design(loaded, name)
        delays = options.delays if options.delays is not None else [arm1.delay]
        dampings = options.dampings or default_dampings(design)
        if design is not None and design[0] not in dampings:
            dampings = sorted([*dampings, design[0]])
        boundaries = []
        for t in delays:
            scaled = model.with_delays(_dual_delays(arm1.delay, arm2.delay, t))
            slices = damping_slices(scaled, dampings)
            boundaries.append({"delay": t, "damping": [s.damping for s in slices],
                               "stiffness_min": [s.stiffness_min for s in slices],
                               "stable_intervals": [[list(i) for i in s.stable_intervals]
                                                    for s in slices],
                               "stiffness_min_zero_delay_closed_form": None})
        entry: dict[str, Any] = {"boundaries": boundaries}
        if design is not None:
            design_model = model.with_delays(_dual_delays(arm1.delay, arm2.delay, delays[0]))
            design_slice = damping_slices(design_model, [design[0]])[0]
            entry["design"], problems = _design_json(design_model, design, design_slice,
                                                     required_k, required_t, delays[0])
            passed &= entry["design"]["pass"]
            notes.extend(f"dual arm {name}: {p}" for p in problems)
        out["axes"][name] = entry
        plots[name] = {"model": model, "delays": delays, "dampings": dampings, "design": design}
    return out, plots, passed, notes


def _dual_delays(t1: float, t2: float, t: float) -> tuple[float, float]:
    """Both arms' delays when arm 1's is set to t: arm 2 keeps its ratio to arm 1."""
    if t1 <= 0:
        return (t, t2 if t2 > 0 else t)
    return (t, t2 * t / t1)


