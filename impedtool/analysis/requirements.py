"""Analytic impedance requirements: force-limit bounds and chamfer/slot jamming.

Pure computation on SI floats (report chapter 4, sections 4.1.1 and 4.1.2).

References
----------
.. [R] *Manipulator Design Methodology*, Space Station Definition, Design and
   Development, Task 5 report (``shared/reference/manipulator-design-methodology.txt``).

Notes on the report's equations
-------------------------------
* Eq. 4-19 prints the stiffness ratio as ``0.684 (1 + mu)(1 - mu)``; eq. 4-18
  and the experiments' maximum frictions 0.92/0.72/0.44/0.19 need the quotient
  ``0.684 (1 + mu)/(1 - mu)``, which is what :func:`min_stiffness_ratio` uses.
* Eq. 4-17 prints the slot condition as ``K_z (Z_R - Z_E) > Y_mis mu``, which
  drops the lateral stiffness: the friction force at E is ``mu F_y`` with
  ``F_y = K_y Y_mis``, so the condition is ``K_ins (Z_R - Z_E) > mu K_lat Y_mis``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, ClassVar

from impedtool.core.arrays import FloatArray
from impedtool.core.jsonfields import flattened, omitted_when_none
from impedtool.core.numbers import against
from impedtool.core.records import (
    Axis,
    AxisTask,
    Impedance,
    InsertionGeometry,
    Span,
    TaskDesign,
    span_corners,
)

if TYPE_CHECKING:
    from impedtool.analysis.response import CaseResponse
    from impedtool.analysis.stability.analysis import StabilityReport


@dataclass(frozen=True)
class AxisBounds:
    """Force-limit bounds on one axis, and the design's peak force where a design is given."""

    stiffness_max: float | None
    damping_max: float | None
    inertia_max: float | None
    peak_force: float | None
    within_force_limit: bool | None
    force_margin: float | None
    """F_M minus the design's peak force (N); negative when the limit is exceeded."""
    response: dict[str, CaseResponse] | None = omitted_when_none()
    """The design's step responses against the axis's transient bounds
    (:mod:`impedtool.analysis.response`), where the task states any."""
    json_properties: ClassVar[tuple[str, ...]] = ("passed",)

    @property
    def passed(self) -> bool | None:
        """The verdict on this axis: within its force limit and its transient bounds (None:
        nothing judged; False also where a transient bound is undecided)."""
        verdicts = [self.within_force_limit] if self.within_force_limit is not None else []
        verdicts += [r.passed is True for r in (self.response or {}).values()]
        return all(verdicts) if verdicts else None


def _ratio(force: float | None, error: float | None) -> float | None:
    if force is None or error is None:
        return None
    return math.inf if error == 0 else force / error


Number = float | FloatArray


def eq_4_6(task: AxisTask, stiffness: Number, damping: Number, inertia: Number
           ) -> Number | None:
    """The worst-case interface force J da + B dv + K dx of eq. 4-6 (N, or N*m on a
    rotational axis), on numbers or on arrays of designs alike (the one home of the formula:
    `derive`, `design`'s margins, its table and its figure all take it from here).

    Parameters
    ----------
    task : AxisTask
        The largest errors dx (m), dv (m/s), da (m/s^2), or their rotational units.
    stiffness, damping, inertia : float or array
        K, B, J of the designs (arrays broadcast together).

    Returns
    -------
    float, array or None
        The force; None when the task gives no error at all (a term whose error is not
        given contributes nothing)."""
    dx, dv, da = task.max_position_error, task.max_velocity_error, task.max_acceleration_error
    if dx is None and dv is None and da is None:
        return None
    return inertia * (da or 0.0) + damping * (dv or 0.0) + stiffness * (dx or 0.0)


def peak_force(task: AxisTask, design: Impedance) -> float | None:
    """Worst-case interface force J da + B dv + K dx (eq. 4-6, :func:`eq_4_6`) of one
    design; None when no error is known. A parameter not given contributes nothing."""
    value = eq_4_6(task, design.stiffness or 0.0, design.damping or 0.0, design.inertia or 0.0)
    return None if value is None else float(value)


def axis_bounds(task: AxisTask, design: Impedance | None) -> AxisBounds:
    """Bounds K <= F/dx, B <= F/dv, J <= F/da (eqs. 4-3 to 4-5) and the combined eq. 4-6.

    Parameters
    ----------
    task : AxisTask
        Force limit F_M (N or N*m) and maximum errors dx, dv, da.
    design : Impedance or None
        The proposed impedance, if any.

    Returns
    -------
    AxisBounds
        Each bound is None when its error is unknown and infinite when the error is 0.
    """
    bounds = {
        "stiffness_max": _ratio(task.force_limit, task.max_position_error),
        "damping_max": _ratio(task.force_limit, task.max_velocity_error),
        "inertia_max": _ratio(task.force_limit, task.max_acceleration_error),
    }
    peak = peak_force(task, design) if design is not None else None
    within = margin = None
    if peak is not None and task.force_limit is not None:
        margin = task.force_limit - peak
        within = peak <= task.force_limit
    return AxisBounds(bounds["stiffness_max"], bounds["damping_max"], bounds["inertia_max"],
                      peak_force=peak, within_force_limit=within, force_margin=margin)


def stiffness_budget(task: AxisTask, damping: float = 0.0, inertia: float = 0.0) -> float | None:
    """The largest K with J da + B dv + K dx <= F for the given B and J (eq. 4-6 solved for K).

    None when the force limit or the position error is unknown; 0 when B and J
    alone use up the force limit.
    """
    if task.force_limit is None or task.max_position_error is None:
        return None
    used = eq_4_6(replace(task, max_position_error=None), 0.0, damping, inertia)
    left = task.force_limit - (float(used) if used is not None else 0.0)
    if left <= 0:
        return 0.0
    return math.inf if task.max_position_error == 0 else left / task.max_position_error


def friction_limit(chamfer_angle: float) -> float:
    """cot(theta): at or above this friction every design jams on the chamfer (eq. 4-13)."""
    return 1.0 / math.tan(chamfer_angle)


def min_stiffness_ratio(geometry: InsertionGeometry, friction: float | None = None) -> float | None:
    """Smallest K_insertion / K_lateral that passes the chamfer without jamming (eq. 4-16).

    ``ratio > (Y_mis / (Z_R - Z_D)) (sin t + mu cos t) / (cos t - mu sin t)``, which at
    45 deg is eq. 4-18's ``0.684 (1 + mu)/(1 - mu)``. None when mu >= cot t.
    """
    mu = geometry.friction if friction is None else friction
    t = geometry.chamfer_angle
    tangential = math.cos(t) - mu * math.sin(t)
    # mu = cot t to rounding (friction 1.0 at 45 deg leaves 1e-16): that is the limit itself.
    if tangential <= 1e-12 * (math.cos(t) + mu * math.sin(t)):
        return None
    return geometry.geometry_factor * (math.sin(t) + mu * math.cos(t)) / tangential


def min_slot_stiffness_ratio(geometry: InsertionGeometry, friction: float | None = None) -> float:
    """Smallest K_insertion / K_lateral that keeps the peg moving in the slot to E.

    ``K_ins (Z_R - Z_E) > mu K_lat Y_mis`` (eq. 4-17 with the lateral stiffness restored).
    """
    mu = geometry.friction if friction is None else friction
    return mu * geometry.lateral_misalignment / (
        geometry.reference_final_depth - geometry.slot_end_depth)


def chamfer_max_friction(geometry: InsertionGeometry, k_insertion: float,
                         k_lateral: float) -> float:
    """Largest friction a design passes the chamfer with (eq. 4-13 at point D, solved for mu).

    ``mu < (F_z cos t - F_y sin t) / (F_z sin t + F_y cos t)`` with
    ``F_z = K_ins (Z_R - Z_D)`` and ``F_y = K_lat Y_mis``. Negative when the design
    jams even without friction.
    """
    t = geometry.chamfer_angle
    f_ins = k_insertion * (geometry.reference_final_depth - geometry.chamfer_end_depth)
    f_lat = k_lateral * geometry.lateral_misalignment
    denominator = f_ins * math.sin(t) + f_lat * math.cos(t)
    if denominator == 0:
        return -math.inf
    return (f_ins * math.cos(t) - f_lat * math.sin(t)) / denominator


def slot_max_friction(geometry: InsertionGeometry, k_insertion: float, k_lateral: float) -> float:
    """Largest friction with which the peg keeps moving in the slot to E."""
    f_lat = k_lateral * geometry.lateral_misalignment
    f_ins = k_insertion * (geometry.reference_final_depth - geometry.slot_end_depth)
    return math.inf if f_lat == 0 else f_ins / f_lat


@dataclass(frozen=True)
class InsertionResult:
    friction_limit: float
    geometry_factor: float
    min_stiffness_ratio: float | None
    """Chamfer: K_ins/K_lat needed at the given friction; None when impossible."""
    min_slot_stiffness_ratio: float
    required_stiffness_ratio: float | None
    """The larger of the chamfer and slot ratios; None when the chamfer is impossible."""
    stiffness_ratio: float | None
    max_friction: float | None
    chamfer_ok: bool | None
    chamfer_margin: float | None
    """Tangential force minus friction force at D (N): F_z (cos - mu sin) - F_y (sin + mu cos)."""
    slot_max_friction: float | None
    slot_ok: bool | None
    slot_margin: float | None
    """K_ins (Z_R - Z_E) - mu K_lat Y_mis (N)."""
    json_properties: ClassVar[tuple[str, ...]] = ("passed",)

    @property
    def passed(self) -> bool | None:
        """The verdict on the insertion: no jamming on the chamfer or in the slot (None: not
        judged, no design on both axes); False also when every design jams."""
        if self.min_stiffness_ratio is None:
            return False
        if self.chamfer_ok is None or self.slot_ok is None:
            return None
        return self.chamfer_ok and self.slot_ok


def worst_jamming(base: InsertionGeometry, spans: dict[str, Span]
                  ) -> tuple[InsertionGeometry, dict[str, str], float | None]:
    """The corner of the ranges that needs the largest stiffness ratio K_ins/K_lat (chamfer and
    slot, eq. 4-16 and eq. 4-17 as corrected), which end of each range it takes, and that
    ratio (None: at that corner every design jams on the chamfer, mu >= cot theta)."""
    worst: tuple[InsertionGeometry, dict[str, str], float | None] | None = None
    for geometry, ends in span_corners(base, spans):
        chamfer = min_stiffness_ratio(geometry)
        ratio = None if chamfer is None else max(chamfer, min_slot_stiffness_ratio(geometry))
        if worst is None or ratio is None or (worst[2] is not None and ratio > worst[2]):
            worst = (geometry, ends, ratio)
            if ratio is None:
                break
    assert worst is not None
    return worst


def judged_geometry(inputs: TaskDesign) -> InsertionGeometry | None:
    """The insertion as derive judges it: where fields are ranges, the corner of them that
    needs the largest stiffness ratio (:func:`worst_jamming`)."""
    if inputs.insertion is None:
        return None
    if not inputs.insertion_ranges:
        return inputs.insertion
    return worst_jamming(inputs.insertion, inputs.insertion_ranges)[0]


def range_notes(base: InsertionGeometry, spans: dict[str, Span]) -> list[str]:
    """What a command that takes one value of each parameter made of the insertion's ranges."""
    if not spans:
        return []
    _, ends, _ = worst_jamming(base, spans)
    shown = ", ".join(f"{name} at its {end}" for name, end in sorted(ends.items()))
    return [f"ranges: jamming is judged at the corner that needs the largest stiffness ratio "
            f"({shown}); the force bounds at the largest position errors; `impedtool design` "
            "judges every constraint at its own worst end"]


def insertion_analysis(geometry: InsertionGeometry, k_insertion: float | None,
                       k_lateral: float | None) -> InsertionResult:
    """Chamfer and slot jamming for the geometry, and for a design where both stiffnesses are known."""
    mu = geometry.friction
    t = geometry.chamfer_angle
    chamfer_ratio = min_stiffness_ratio(geometry)
    slot_ratio = min_slot_stiffness_ratio(geometry)
    required = None if chamfer_ratio is None else max(chamfer_ratio, slot_ratio)
    ratio = max_mu = chamfer_margin = slot_mu = slot_margin = None
    chamfer_ok = slot_ok = None
    if k_insertion is not None and k_lateral is not None:
        ratio = math.inf if k_lateral == 0 else k_insertion / k_lateral
        max_mu = chamfer_max_friction(geometry, k_insertion, k_lateral)
        f_ins_d = k_insertion * (geometry.reference_final_depth - geometry.chamfer_end_depth)
        f_lat = k_lateral * geometry.lateral_misalignment
        chamfer_margin = f_ins_d * (math.cos(t) - mu * math.sin(t)) - f_lat * (
            math.sin(t) + mu * math.cos(t))
        chamfer_ok = chamfer_margin > 0
        slot_mu = slot_max_friction(geometry, k_insertion, k_lateral)
        slot_margin = k_insertion * (geometry.reference_final_depth - geometry.slot_end_depth) - (
            mu * f_lat)
        slot_ok = slot_margin > 0
    return InsertionResult(
        friction_limit=friction_limit(t),
        geometry_factor=geometry.geometry_factor,
        min_stiffness_ratio=chamfer_ratio,
        min_slot_stiffness_ratio=slot_ratio,
        required_stiffness_ratio=required,
        stiffness_ratio=ratio,
        max_friction=max_mu,
        chamfer_ok=chamfer_ok,
        chamfer_margin=chamfer_margin,
        slot_max_friction=slot_mu,
        slot_ok=slot_ok,
        slot_margin=slot_margin,
    )


@dataclass(frozen=True)
class RecommendedAxis:
    """`design`'s recommendation on one axis, as `derive` shows it: the design with the largest
    smallest normalised margin over every constraint (:mod:`impedtool.analysis.design`)."""

    stiffness: float
    damping: float
    inertia: float
    peak_force: float | None
    force_margin: float | None
    """F_M minus the peak force (N or N*m)."""
    limited_by: str
    """The binding constraints ('force', 'jamming', 'stability', ...), comma-separated."""
    smallest_margin: float | None = None
    """The smallest normalised margin (>= 0: every constraint met)."""
    stable: bool | None = None
    """Against the spec's manipulator and environment at its delay, at every end of the
    environment's ranges (None: no loop to judge it with)."""
    stiffness_min: float | None = None
    """The loop's K_min at this damping, where it was judged."""


@dataclass(frozen=True)
class ChamferCapture:
    """Whether the chamfer captures the peg (figure 4-2): the peg's leading corner, Y_mis to the
    side of the slot's entrance, lands on the chamfer face only where the chamfer's lateral
    width Z_D tan(theta) is at least Y_mis; beyond it the corner meets the flat face around the
    chamfer and no impedance guides it in. Judged at the end of the ranges that leaves the
    least width to spare (largest Y_mis, smallest Z_D and theta), before any jamming ratio."""

    chamfer_width: float
    """Z_D tan(theta) (m) at the worst end."""
    lateral_misalignment: float
    """Y_mis (m) at the worst end."""
    margin: float
    """chamfer_width - lateral_misalignment (m): >= 0 where the chamfer captures the peg."""
    worst_case: dict[str, str]
    json_properties: ClassVar[tuple[str, ...]] = ("passed",)

    @property
    def passed(self) -> bool:
        # Equality (the corner at the chamfer's outer edge) is captured, to rounding.
        return self.margin >= -1e-9 * max(self.chamfer_width, self.lateral_misalignment)

    def shortfall(self) -> str:
        """The failure in words: the misalignment against the width, at which ends."""
        ends = ", ".join(f"{n} at its {e}" for n, e in sorted(self.worst_case.items()))
        return (f"the misalignment "
                f"{against(self.lateral_misalignment * 1e3, self.chamfer_width * 1e3)} mm is "
                f"beyond the chamfer's lateral width Z_D tan(theta) = "
                f"{self.chamfer_width * 1e3:.4g} mm"
                + (f" ({ends})" if ends else ""))


def chamfer_capture(base: InsertionGeometry, spans: dict[str, Span] | None = None
                    ) -> ChamferCapture:
    """:class:`ChamferCapture` of the insertion at the worst corner of its ranges."""
    worst = None
    for geometry, ends in span_corners(base, spans or {}):
        width = geometry.chamfer_end_depth * math.tan(geometry.chamfer_angle)
        found = ChamferCapture(width, geometry.lateral_misalignment,
                               width - geometry.lateral_misalignment,
                               {n: e for n, e in ends.items()
                                if n in ("chamfer_angle", "chamfer_end_depth",
                                         "lateral_misalignment")})
        if worst is None or found.margin < worst.margin:
            worst = found
    assert worst is not None
    return worst


@dataclass(frozen=True)
class InsertionReport:
    insertion_axis: Axis
    lateral_axis: Axis
    analysis: InsertionResult = flattened()
    capture: ChamferCapture | None = None
    """Whether the chamfer captures the peg at all, judged before the jamming ratios."""


@dataclass(frozen=True)
class RequirementsReport:
    """Every `derive` analysis of one task and design."""

    axes: dict[Axis, AxisBounds]
    insertion: InsertionReport | None
    recommended: dict[Axis, RecommendedAxis] | None = None
    """Filled by `derive` from `design` (None: no recommendation, or not asked for)."""
    stability: StabilityReport | None = omitted_when_none()
    """Filled by `derive` where the spec has a loop: the spec's own design on it, at the
    controller's rate and delay, with the spec's required margins (what `stability` gives)."""


def analyse(inputs: TaskDesign) -> RequirementsReport:
    """Force-limit bounds per axis and the insertion's jamming conditions (report section
    4.1); the recommendation is `design`'s (:mod:`impedtool.analysis.design`)."""
    axes = {axis: axis_bounds(task, inputs.impedance.get(axis))
            for axis, task in inputs.task.items()}
    insertion = None
    geometry = judged_geometry(inputs)
    if geometry is not None and inputs.insertion_axes is not None:
        which = inputs.insertion_axes
        k_ins = inputs.impedance.get(which.insertion, Impedance()).stiffness
        k_lat = inputs.impedance.get(which.lateral, Impedance()).stiffness
        analysis = insertion_analysis(geometry, k_ins, k_lat)
        assert inputs.insertion is not None
        insertion = InsertionReport(which.insertion, which.lateral, analysis,
                                    chamfer_capture(inputs.insertion, inputs.insertion_ranges))
    return RequirementsReport(axes, insertion)
