"""The stability analysis of a spec's loops: boundaries per delay, design margins, sweeps,
the dual arm, and the curves a figure draws (report chapter 5).

Pure: records in, frozen result records out (SI units). The command `impedtool stability`
(:mod:`impedtool.evaluation.stability`) builds the loops from a spec and renders the result.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from impedtool.analysis.stability import sampled
from impedtool.analysis.stability.boundary import (
    DampingSlice,
    DelayMargin,
    boundary_curves,
    damping_slices,
    delay_margin,
    root_count,
    table_columns,
)
from impedtool.analysis.stability.loops import contact_delay_margin, contact_root_count, contact_slices
from impedtool.analysis.stability.models import (
    LoopModel,
    contact_model,
    dual_arm_model,
    routh_min_stiffness,
    routh_unconditionally_stable,
)
from impedtool.analysis.stability.spectral import RootCount
from impedtool.analysis.stability.sweep import (
    DUAL_ARM_SWEEPS,
    SINGLE_ARM_SWEEPS,
    SWEEP_PARAMETERS,
    parameter_value,
    sweep_min_stiffness,
    with_dual_parameter,
    with_parameter,
)
from impedtool.core.errors import BoundError
from impedtool.core.jsonfields import figure_data, omitted_when_none
from impedtool.core.parallel import Progress
from impedtool.core.records import (
    ArmDynamics,
    Axis,
    ContactLoop,
    Controller,
    DualArmLoop,
    Environment,
    Impedance,
)
from impedtool.data.observations import Observation

if TYPE_CHECKING:
    from impedtool.analysis.workspace import WorkspaceStability


@dataclass(frozen=True)
class PlanePoint:
    """A point (B, K) of the impedance plane."""

    damping: float
    stiffness: float


@dataclass(frozen=True)
class SweepSpec:
    """A parameter sweep: N evenly spaced values from ``low`` to ``high``."""

    parameter: str
    low: float
    high: float
    count: int

    def values(self) -> list[float]:
        return [float(v) for v in np.linspace(self.low, self.high, self.count)]


@dataclass(frozen=True)
class StabilityOptions:
    """What to compute (SI): the delays (None: each arm's own), the table's dampings (None: the
    spec's, else a decade around the design's B), a sweep, and whether a figure is wanted."""

    delays: tuple[float, ...] | None = None
    dampings: tuple[float, ...] | None = None
    spec_dampings: tuple[float, ...] | None = None
    sweep: SweepSpec | None = None
    required_stiffness_margin: float | None = None
    required_delay_margin: float | None = None
    jobs: int | None = None
    figure: bool = False
    observations: tuple[Observation, ...] = ()
    """Measured (B, K, stable) points to compare with the boundary at the first delay."""


@dataclass(frozen=True)
class AxisLoopInputs:
    """One axis's loop as the report's `inputs` show it."""

    manipulator: ArmDynamics
    environment: Environment
    series_stiffness: float | None
    added_inertia: float
    delays: tuple[float, ...]
    impedance: PlanePoint | None
    controller: Controller = field(default_factory=Controller)


@dataclass(frozen=True)
class StabilityInputs:
    axes: dict[Axis, AxisLoopInputs]


@dataclass(frozen=True)
class Boundary:
    """K_min(B) and the stable K intervals at one delay, over the table's dampings."""

    delay: float
    damping: tuple[float, ...]
    stiffness_min: tuple[float | None, ...]
    """None where no K is stable."""
    stable_intervals: tuple[tuple[tuple[float, float], ...], ...]
    stiffness_min_zero_delay_closed_form: tuple[float, ...] | None
    """Eq. 5-11 at each damping (single arm without series compliance only)."""
    sample_period: float | None = omitted_when_none()
    """A digital controller's period (s): ``stiffness_min`` is then the sampled loop's."""
    filter: str | None = omitted_when_none()
    """How the impedance filter is discretised (position-based, sampled)."""
    continuous_stiffness_min: tuple[float | None, ...] | None = omitted_when_none()
    """Sampled loops: the continuous-time K_min at the same delay, beside the sampled one."""
    stiffness_searched_to: tuple[float, ...] | None = omitted_when_none()
    """Torque-based loops: the largest K analysed at each damping; an interval that ends there
    is known stable up to there, not beyond."""


@dataclass(frozen=True)
class DesignMargins:
    """The design against the boundary at the first delay: stable or not, and its margins."""

    damping: float
    stiffness: float
    stable: bool
    unstable_roots: int
    rightmost_root: tuple[float, float]
    """(Re, Im) of the rightmost root, rad/s."""
    stiffness_min: float | None
    stiffness_margin: float | None
    """The nearer of K / K_lo and K_hi / K, (K_lo, K_hi) the stable interval the design is in
    at its B: how far K can be scaled either way before it is unstable; None when unstable."""
    stable_interval: tuple[float, float] | None
    delay: float
    delay_margin: float
    """The smallest delay (s) at which the design is unstable; inf if none."""
    delay_margin_excess: float
    delay_margin_frequency: float | None
    delay_margin_exact: bool
    required_stiffness_margin: float | None
    required_delay_margin: float | None
    passed: bool
    stiffness_margin_below: float | None = None
    """K / K_lo (inf when K_lo = 0)."""
    stiffness_margin_above: float | None = None
    """K_hi / K (inf when the interval is unbounded above)."""
    delay_margin_by_arm: tuple[float, ...] | None = omitted_when_none()
    """Dual arm: each arm's delay (s) at the margin, the delays growing in proportion."""
    delay_margin_excess_by_arm: tuple[float, ...] | None = omitted_when_none()
    """Dual arm: each arm's delay beyond its own; ``delay_margin_excess`` is the smallest."""
    delay_window: tuple[float, float] | None = omitted_when_none()
    """The stable window of delays (s, the first arm's) that holds the nominal delay, where it
    does not reach down to no delay: a design stable only because of its delay."""
    delay_margin_excess_below: float | None = omitted_when_none()
    """With a ``delay_window``: how far the delay may fall below the nominal (s); a required
    delay margin is checked against the nearer of this and ``delay_margin_excess``."""
    delay_margin_searched_to: float | None = omitted_when_none()
    """A bounded scan found no instability up to this delay (s, the largest arm's): the margin
    is at least that, not known to be infinite; the excess is the lower bound it gives."""
    problems: tuple[str, ...] = figure_data(())
    """What failed, for the notes."""


@dataclass(frozen=True)
class ObservedPoint:
    """A measured point against the model: seen stable or not, and what the model says at the
    first delay given."""

    damping: float
    stiffness: float
    observed_stable: bool
    predicted_stable: bool

    @property
    def agrees(self) -> bool:
        return self.observed_stable == self.predicted_stable

    json_properties: ClassVar[tuple[str, ...]] = ("agrees",)


@dataclass(frozen=True)
class SweepResult:
    parameter: str
    description: str
    values: tuple[float, ...]
    damping: tuple[float, ...]
    stiffness_min: tuple[tuple[float | None, ...], ...]
    """Rows follow ``values``, columns ``damping``."""
    delay: float | None = None
    """The delay (s) every point was computed at; None for a delay sweep."""
    nominal: float | None = None
    """The loop's own value of the parameter (the design's place on the sweep)."""
    design_stiffness: float | None = None


@dataclass(frozen=True)
class BoundaryFigure:
    """The curves a figure draws: K_min over a dense damping grid at each delay, and the raw
    crossing curves (B(w), K(w)) of each branch."""

    title: str
    grid: tuple[float, ...]
    delays: tuple[float, ...]
    stiffness_min: tuple[tuple[float, ...], ...]
    """K_min per delay over ``grid`` (nan where no K is stable)."""
    crossing_curves: tuple[tuple[tuple[np.ndarray, np.ndarray], ...], ...]
    design: PlanePoint | None
    stiffness_max: tuple[tuple[float, ...], ...] = ()
    """The upper edge of the lowest stable interval per delay over ``grid`` (nan where it is
    unbounded or nothing is stable): the torque-based loop is unstable above it."""
    axis: Axis | None = None
    zero_delay: tuple[float, ...] | None = None
    """Eq. 5-11's K_min at T = 0 over ``grid`` (where the table prints it)."""
    family_parameter: str | None = None
    """A sweep's parameter (its label with units), for the family of boundaries."""
    family: tuple[tuple[float, tuple[float, ...]], ...] = ()
    """(parameter value, K_min over ``grid``) for up to FAMILY_SIZE of the sweep's values,
    as the report's figures 5-2 and 5-3 draw them."""
    observed: tuple[ObservedPoint, ...] = ()
    sample_period: float | None = None
    """The controller's period (s) where the curves are the sampled loop's (None: the
    continuous loop's)."""


@dataclass(frozen=True)
class AxisStability:
    boundaries: tuple[Boundary, ...]
    zero_delay_unconditionally_stable: bool | None
    neutral_stiffness_bound: float
    design: DesignMargins | None = omitted_when_none()
    """The design at the first delay given."""
    design_at_each_delay: tuple[DesignMargins, ...] | None = omitted_when_none()
    """The design at every delay given, when more than one: each one is judged."""
    sweep: SweepResult | None = omitted_when_none()
    figure: BoundaryFigure | None = figure_data()
    observations: tuple[ObservedPoint, ...] = ()
    """The measured points given for this axis, each against the model."""


@dataclass(frozen=True)
class DualArmAxis:
    boundaries: tuple[Boundary, ...]
    design: DesignMargins | None = omitted_when_none()
    design_at_each_delay: tuple[DesignMargins, ...] | None = omitted_when_none()
    figure: BoundaryFigure | None = figure_data()
    sweep: SweepResult | None = omitted_when_none()
    """A sweep of arm 1's delay (arm 2's in proportion) or the coupling stiffness."""


@dataclass(frozen=True)
class Coupling:
    stiffness: float
    damping: float


@dataclass(frozen=True)
class DualArmStability:
    coupling: Coupling
    mode: str
    axes: dict[Axis, DualArmAxis]


@dataclass(frozen=True)
class StabilityReport:
    axes: dict[Axis, AxisStability]
    dual_arm: DualArmStability | None = omitted_when_none()
    robot: WorkspaceStability | None = omitted_when_none()
    """With a robot model: the design at every pose of the workspace (the ``axes`` above are
    its loops at the nominal pose)."""

    @property
    def passed(self) -> bool | None:
        """Every design judged passes, at every delay given and every pose of a workspace;
        None when no design was judged (boundaries alone are information, not a verdict)."""
        entries: list[AxisStability | DualArmAxis] = list(self.axes.values()) \
            if self.per_axis_judged else []
        if self.dual_arm is not None:
            entries += list(self.dual_arm.axes.values())
        verdicts = [d.passed for e in entries for d in judged(e)]
        if self.robot is not None:
            verdicts.append(self.robot.passed)
        return all(verdicts) if verdicts else None


    @property
    def per_axis_judged(self) -> bool:
        """The single-arm axes' designs are a verdict: not where a robot's whole-arm loop is
        judged at every pose (then they explain it)."""
        return self.robot is None or not self.robot.whole_arm_governs


def judged(entry: AxisStability | DualArmAxis) -> tuple[DesignMargins, ...]:
    """The design margins judged on one axis: at each delay given."""
    if entry.design_at_each_delay is not None:
        return entry.design_at_each_delay
    return (entry.design,) if entry.design is not None else ()


def default_dampings(design: PlanePoint | None, count: int = 12) -> list[float]:
    """Log-spaced dampings around the design's B (a decade each way), else 20 to 5000 N*s/m."""
    lo, hi = (design.damping / 10.0, design.damping * 10.0) if design else (20.0, 5000.0)
    return [float(v) for v in np.geomspace(lo, hi, count)]


def _table_dampings(options: StabilityOptions, design: PlanePoint | None,
                    use_spec: bool = True) -> list[float]:
    dampings = list(options.dampings or (options.spec_dampings if use_spec else None)
                    or default_dampings(design))
    if design is not None and design.damping not in dampings:
        dampings = sorted([*dampings, design.damping])
    return dampings


BOUNDARY_CHUNK = 1000
"""Dampings per piece of a long boundary table: the pieces go to the worker processes and
advance the progress bar."""


def _sampled_piece(task: tuple[ContactLoop, float, tuple[float, ...]]
                   ) -> Sequence[DampingSlice]:
    """One piece of a sampled loop's table (:func:`_boundary`)."""
    loop, delay, dampings = task
    return contact_slices(loop, delay, dampings)


def _boundary(model: LoopModel, delays: tuple[float, ...], delay: float,
              dampings: Sequence[float], routh: list[float] | None,
              loop: ContactLoop | None = None, jobs: int | None = None,
              progress: Progress | None = None) -> tuple[Boundary, Sequence[DampingSlice]]:
    """The boundary of ``model`` at ``delays``; of the sampled loop when ``loop`` is sampled,
    with the continuous one beside it. The continuous table is one D-subdivision shared by
    every damping; a sampled loop's costs per damping, so a long one is computed in pieces of
    BOUNDARY_CHUNK dampings over ``jobs`` processes, each piece reported to ``progress``."""
    from impedtool.core.parallel import parallel_map

    continuous: Sequence[DampingSlice]
    if loop is not None and loop.controller.admittance:
        # No continuous loop to put beside it: the admittance law exists per update only.
        continuous = []
    else:
        continuous = damping_slices(model.with_delays(delays), dampings, progress=progress)
    if loop is None or not loop.controller.sampled:
        slices, beside = continuous, None
    else:
        values = tuple(float(b) for b in dampings)
        pieces = [(loop, delay, values[i:i + BOUNDARY_CHUNK])
                  for i in range(0, len(values), BOUNDARY_CHUNK)]
        found = parallel_map(_sampled_piece, pieces, jobs, progress, threshold=4, chunksize=1)
        slices = [s for piece in found for s in piece]
        beside = table_columns(continuous)[1] if continuous else None
    controller = loop.controller if loop is not None else Controller()
    damping, stiffness_min, stable_intervals = table_columns(slices)
    return Boundary(
        delay=delay,
        damping=damping,
        stiffness_min=stiffness_min,
        stable_intervals=stable_intervals,
        stiffness_min_zero_delay_closed_form=None if routh is None else tuple(routh),
        sample_period=controller.sample_period,
        filter=(controller.filter if controller.sampled and not controller.torque_based
                else None),
        continuous_stiffness_min=beside,
        stiffness_searched_to=(None if model.stiffness_limit is None else
                               tuple(float(model.limit_at(b) or 0.0) for b in damping)),
    ), slices


def neutral_bound(model: LoopModel) -> float:
    """lim |u(j w)| as w -> infinity: K below which small enough B is unstable (B -> 0 edge).

    Read at two frequencies an octave apart far above the loop's: a limit that is not 0 (Km
    Je / Jeq, with an environment inertia Je) holds |u| still between them; a |u| that still
    falls there (as 1/w where Je = 0) goes to 0, whatever its value at either."""
    w = np.array([1e7, 2e7]) * model.frequency_scale
    s = 1j * w
    values = [c(s, model.delays) for c in model.coefficients]
    u = np.abs(values[0] / values[1]) if len(values) == 2 else np.abs(values[1] / values[2])
    if not u[-1] > 1e-9 * (1 + u[0]) or u[-1] < NEUTRAL_SETTLED * u[0]:
        return 0.0
    return float(u[-1])


NEUTRAL_SETTLED = 0.99
"""|u| at twice the frequency above this fraction of its value: settled at its limit (a decay
as 1/w halves it)."""


def design_margins(model: LoopModel | None, design: PlanePoint, at_design: DampingSlice,
                   options: StabilityOptions, nominal_delay: float,
                   dm: DelayMargin | None = None, several: bool = False,
                   count: RootCount | sampled.SampledRootCount | None = None,
                   progress: Progress | None = None,
                   delays: tuple[float, ...] | None = None) -> DesignMargins:
    """Stability, K/K_min and the delay margin of the design at ``nominal_delay``, against the
    required margins. ``dm``: the delay margin if already known (a sampled loop's scan, which
    does not depend on the nominal delay; the exact window does, and is found here);
    ``several``: the problems name the delay (several delays are judged);
    ``count``: the design's unstable roots if already known (a sampled loop's). With both
    known the model is not needed: ``model`` None and ``delays`` the loop's delays."""
    b, k = design.damping, design.stiffness
    required_k, required_t = options.required_stiffness_margin, options.required_delay_margin
    model_delays = model.delays if model is not None else delays
    assert model_delays is not None
    if count is None:
        assert model is not None
        count = root_count(model, b, k)
    k_min = at_design.stiffness_min
    containing = next(((lo, hi) for lo, hi in at_design.stable_intervals if lo <= k <= hi), None)
    # Two-sided: the distance to the nearer edge of the stable interval the design is in, so
    # that a design just below an upper edge has a small margin, not an infinite one.
    below = above = None
    if containing is not None:
        lo, hi = containing
        below = math.inf if lo == 0 else k / lo
        above = math.inf if math.isinf(hi) else hi / k
    margin = None if below is None or above is None else min(below, above)
    if dm is None:
        assert model is not None
        dm = delay_margin(model, b, k, progress=progress, jobs=options.jobs)
    excess = dm.delay - nominal_delay
    by_arm = excess_by_arm = None
    if len(model_delays) > 1 and len(dm.delays) == len(model_delays) and dm.searched_to is None:
        # Each arm's own excess; the requirement must hold for the arm with the least (arm 2's
        # delay may be the larger, so arm 1's alone would overstate it).
        by_arm = dm.delays
        excess_by_arm = tuple(at - own for at, own in zip(dm.delays, model_delays, strict=True))
        positive = [e for e, own in zip(excess_by_arm, model_delays, strict=True) if own > 0]
        excess = min(positive) if positive else excess
    problems = []
    stable = count.unstable == 0
    window = below_excess = None
    if stable and dm.lower > 0:
        window = (dm.lower, dm.delay)
        below_excess = nominal_delay - dm.lower
        if dm.lower_delays and len(dm.lower_delays) == len(model_delays) > 1:
            below_excess = min(own - at for own, at in
                               zip(model_delays, dm.lower_delays, strict=True) if own > 0)
    if not stable:
        region = "|z| >= 1" if isinstance(count, sampled.SampledRootCount) else "Re s > 0"
        problems.append(f"design B = {b:.4g}, K = {k:.4g} is unstable "
                        f"({count.unstable} roots with {region}, rightmost "
                        f"{count.rightmost.real:.4g}{count.rightmost.imag:+.4g}j rad/s)")
    if required_k is not None and stable and (margin is None or margin < required_k):
        side = ("the upper edge of its stable interval" if above is not None and below is not None
                and above < below else "K_min")
        shown = "none" if margin is None else f"{margin:.4g}"
        problems.append(f"stiffness margin {shown} (to {side}) below the required "
                        f"{required_k:g}")
    undetermined = None
    if dm.searched_to is not None and len(model_delays) > 0:
        # Known stable only up to where the scan reached: the excess is at least that much.
        scale = dm.searched_to / max(model_delays) if max(model_delays) > 0 else 0.0
        known = [d * scale - d for d in model_delays if d > 0]
        undetermined = min(known) if known else 0.0
        excess = undetermined
    if required_t is not None and stable and undetermined is not None and excess < required_t:
        problems.append(f"delay margin not determined beyond {dm.searched_to:.4g} s (a bounded "
                        f"scan of incommensurate delays), {excess:.4g} s beyond the nominal; "
                        f"required {required_t:g} s: not judged as met")
    elif required_t is not None and stable and excess < required_t:
        problems.append(f"delay margin {dm.delay:.4g} s leaves {excess:.4g} s beyond the "
                        f"{nominal_delay:g} s delay; required {required_t:g} s")
    elif (required_t is not None and stable and below_excess is not None
          and below_excess < required_t):
        problems.append(f"the design is stable only for delays from {dm.lower:.4g} s up: "
                        f"{below_excess:.4g} s below the {nominal_delay:g} s delay; required "
                        f"{required_t:g} s either way")
    if several:
        problems = [f"at T = {nominal_delay:g} s: {p}" for p in problems]
    return DesignMargins(
        damping=b, stiffness=k, stable=stable, unstable_roots=count.unstable,
        rightmost_root=(count.rightmost.real, count.rightmost.imag), stiffness_min=k_min,
        stiffness_margin=margin, stable_interval=containing, delay=nominal_delay,
        delay_margin=dm.delay, delay_margin_excess=excess, delay_margin_frequency=dm.frequency,
        delay_margin_exact=dm.exact, required_stiffness_margin=required_k,
        required_delay_margin=required_t, passed=not problems,
        delay_margin_by_arm=by_arm, delay_margin_excess_by_arm=excess_by_arm,
        stiffness_margin_below=below, stiffness_margin_above=above,
        delay_window=window, delay_margin_excess_below=below_excess,
        delay_margin_searched_to=dm.searched_to, problems=tuple(problems))


FAMILY_SIZE = 6
"""The most boundaries a sweep's family panel draws (evenly chosen among the sweep's values)."""


def _figure(title: str, model: LoopModel, delay_sets: Sequence[tuple[float, ...]],
            delays: Sequence[float], dampings: Sequence[float],
            design: PlanePoint | None, loop: ContactLoop | None = None,
            axis: Axis | None = None, sweep: SweepSpec | None = None) -> BoundaryFigure:
    """The figure's curves, with exactly the delays the table used (of the sampled loop when
    ``loop`` is sampled); with a sweep, the family of boundaries over its values."""
    lo, hi = min(dampings) / 2.0, max(dampings) * 2.0
    grid = np.geomspace(lo, hi, 160) if hi / lo > 20 else np.linspace(lo, hi, 160)
    zero_delay = family_label = None
    family: list[tuple[float, tuple[float, ...]]] = []
    if loop is not None:
        if loop.end_effector.series_stiffness is None and not loop.controller.torque_based:
            zero_delay = tuple(routh_min_stiffness(loop.arm, loop.sensed_environment, float(b))
                               for b in grid)
        if sweep is not None and axis is not None:
            family_label = SWEEP_PARAMETERS[sweep.parameter].label(axis)
            values = sweep.values()
            n = min(FAMILY_SIZE, len(values))
            picks = sorted({round(i * (len(values) - 1) / max(n - 1, 1)) for i in range(n)})
            base = loop if sweep.parameter == "delay" else with_parameter(loop, "delay",
                                                                          delays[0])
            for i in picks:
                member = with_parameter(base, sweep.parameter, values[i])
                family.append((values[i], tuple(
                    math.nan if s.stiffness_min is None else s.stiffness_min
                    for s in contact_slices(member, member.arm.delay, grid))))
    curves, kmins, kmaxs = [], [], []
    for delay_set in delay_sets:
        slices: Sequence[DampingSlice]
        if loop is not None and loop.controller.sampled:
            poly = sampled.polynomials(loop, delay_set[0])
            slices = sampled.damping_slices(poly, grid)
            curves.append(tuple(sampled.crossing_curves(poly)))
        else:
            m = model.with_delays(delay_set)
            slices = damping_slices(m, grid)
            curves.append(tuple(boundary_curves(m)))
        kmins.append(tuple(math.nan if s.stiffness_min is None else s.stiffness_min
                           for s in slices))
        kmaxs.append(tuple(s.stable_intervals[0][1] if s.stable_intervals
                           and math.isfinite(s.stable_intervals[0][1]) else math.nan
                           for s in slices))
    period = (loop.controller.sample_period if loop is not None and loop.controller.sampled
              else None)
    return BoundaryFigure(title, tuple(float(g) for g in grid), tuple(delays), tuple(kmins),
                          tuple(curves), design, tuple(kmaxs), axis, zero_delay, family_label,
                          tuple(family), sample_period=period)


def _point(design: Impedance | None) -> PlanePoint | None:
    if design is None or design.damping is None or design.stiffness is None:
        return None
    return PlanePoint(design.damping, design.stiffness)


MAX_DELAY_PHASE = 40.0
"""The largest delay, times the loop's frequency scale, that is analysed: the work grows with
about the cube of it (the testbed loop, w0 = 60 rad/s: 0.7 s of computing at 0.3 s of delay,
3.6 s at 0.6 s, 18 s at 1 s), so larger delays are refused with the bound rather than run for
minutes. At that bound the delay is already 6 periods of the loop's own frequency."""


def require_bounded(axis: Axis, model: LoopModel, delays: Sequence[float],
                    sample_period: float | None = None) -> None:
    """Raise the BoundError of a delay (the loop's own or one of ``delays``) beyond what the
    analysis answers in bounded work: every command applies it before any work."""
    worst = max((*delays, *model.delays), default=0.0)
    if sample_period is not None and worst / sample_period > sampled.MAX_DELAY_SAMPLES:
        raise BoundError(f"axis {axis}", (
            f"a delay of {worst:g} s is {worst / sample_period:.4g} sample periods of "
            f"{sample_period:g} s; the sampled-data analysis is bounded to "
            f"{sampled.MAX_DELAY_SAMPLES} samples (its polynomial's degree grows with the delay)"))
    if worst * model.frequency_scale > MAX_DELAY_PHASE:
        raise BoundError(f"axis {axis}", (
            f"a delay of {worst:g} s is {worst * model.frequency_scale:.3g} times the loop's time "
            f"scale 1/{model.frequency_scale:.3g} s; the analysis is bounded to "
            f"{MAX_DELAY_PHASE:g} (here {MAX_DELAY_PHASE / model.frequency_scale:.3g} s), beyond "
            "which it would run for minutes"))


def analyse_contact(axis: Axis, loop: ContactLoop, design: Impedance | None,
                    options: StabilityOptions, progress: Progress | None = None
                    ) -> tuple[AxisLoopInputs, AxisStability]:
    """Boundaries at every delay, the design's margins, a sweep: one single-arm axis."""
    model = contact_model(loop)
    point = _point(design)
    delays = options.delays if options.delays is not None else (loop.arm.delay,)
    period = loop.controller.sample_period
    require_bounded(axis, model, delays, period)
    if options.sweep is not None and options.sweep.parameter == "delay":
        require_bounded(axis, model, (options.sweep.high,), period)
    dampings = _table_dampings(options, point)
    # Eq. 5-11 is the continuous position-based loop's, without a series compliance.
    plain = (loop.end_effector.series_stiffness is None and not loop.controller.torque_based
             and not loop.controller.admittance)
    sensed = loop.sensed_environment
    routh = [routh_min_stiffness(loop.arm, sensed, b) for b in dampings] if plain else None
    tables = [_boundary(model, (t,), t, dampings, routh, loop, options.jobs, progress)
              for t in delays]
    every: list[DesignMargins] = []
    if point is not None:
        at = dampings.index(point.damping)
        dm = None
        if loop.controller.sampled:
            dm = contact_delay_margin(loop, point.damping, point.stiffness,
                                      MAX_DELAY_PHASE / model.frequency_scale)
        for t, (_, slices) in zip(delays, tables, strict=True):
            count = (contact_root_count(loop, t, point.damping, point.stiffness)
                     if loop.controller.sampled else None)
            every.append(design_margins(model.with_delays((t,)), point, slices[at], options, t,
                                        dm, several=len(delays) > 1, count=count))
            if not loop.controller.sampled:
                # The window that holds the nominal delay depends on that delay: each one's own.
                dm = None
            else:
                dm = DelayMargin(every[0].delay_margin, every[0].delay_margin_frequency,
                                 every[0].delay_margin_exact,
                                 searched_to=every[0].delay_margin_searched_to)
    sweep = None
    if options.sweep is not None and options.sweep.parameter in SINGLE_ARM_SWEEPS:
        # A sweep of another parameter runs at the delay given (the first, where several are).
        swept = loop
        sweep_delay: float | None = None
        if options.sweep.parameter != "delay":
            sweep_delay = delays[0]
            swept = with_parameter(loop, "delay", sweep_delay)
        sweep = _sweep(axis, swept, options.sweep, point, dampings, options.jobs, progress,
                       sweep_delay, parameter_value(loop, options.sweep.parameter))
    observed = tuple(
        ObservedPoint(o.damping, o.stiffness, o.stable,
                      contact_root_count(loop, delays[0], o.damping, o.stiffness).unstable == 0)
        for o in options.observations if o.axis in (None, axis))
    figure = (_figure(str(axis), model, [(t,) for t in delays], delays, dampings, point, loop,
                      axis, options.sweep if sweep is not None else None)
              if options.figure else None)
    if figure is not None and observed:
        figure = replace(figure, observed=observed)
    entry = AxisStability(
        boundaries=tuple(b for b, _ in tables),
        zero_delay_unconditionally_stable=(routh_unconditionally_stable(loop.arm, sensed)
                                           if plain else None),
        neutral_stiffness_bound=0.0 if loop.controller.torque_based else neutral_bound(model),
        design=every[0] if every else None,
        design_at_each_delay=tuple(every) if len(every) > 1 else None,
        sweep=sweep, figure=figure, observations=observed)
    inputs = AxisLoopInputs(loop.arm, loop.environment, loop.end_effector.series_stiffness,
                            loop.end_effector.added_inertia, tuple(delays), point,
                            loop.controller)
    return inputs, entry


def _sweep(axis: Axis, loop: ContactLoop, request: SweepSpec, design: PlanePoint | None,
           dampings: list[float], jobs: int | None, progress: Progress | None,
           delay: float | None, nominal: float | None) -> SweepResult:
    values = request.values()
    if design is not None:
        sweep_dampings = [design.damping]
    elif len(dampings) <= 3:
        sweep_dampings = list(dampings)
    else:
        sweep_dampings = [dampings[0], dampings[len(dampings) // 2], dampings[-1]]
    rows = sweep_min_stiffness(loop, request.parameter, values, sweep_dampings, jobs, progress)
    return SweepResult(request.parameter, SWEEP_PARAMETERS[request.parameter].label(axis),
                       tuple(values), tuple(sweep_dampings), tuple(tuple(r) for r in rows), delay,
                       nominal, design.stiffness if design is not None else None)


def dual_delays(t1: float, t2: float, t: float) -> tuple[float, float]:
    """Both arms' delays when arm 1's is set to t: arm 2 keeps its ratio to arm 1."""
    if t1 <= 0:
        return (t, t2 if t2 > 0 else t)
    return (t, t2 * t / t1)


def analyse_dual_arm(axis: Axis, loop: DualArmLoop, design: Impedance | None,
                     options: StabilityOptions, progress: Progress | None = None
                     ) -> DualArmAxis:
    """Boundaries and the design's margins of the coupled two-arm loop on one axis."""
    model = dual_arm_model(loop)
    point = _point(design)
    delays = options.delays if options.delays is not None else (loop.arm1.delay,)
    dampings = _table_dampings(options, point, use_spec=False)
    delay_sets = [dual_delays(loop.arm1.delay, loop.arm2.delay, t) for t in delays]
    require_bounded(axis, model, [d for ds in delay_sets for d in ds])
    boundaries = tuple(_boundary(model, ds, t, dampings, None)[0]
                       for ds, t in zip(delay_sets, delays, strict=True))
    every: list[DesignMargins] = []
    if point is not None:
        dm = None
        for ds, t in zip(delay_sets, delays, strict=True):
            design_model = model.with_delays(ds)
            at_design = damping_slices(design_model, [point.damping])[0]
            every.append(design_margins(design_model, point, at_design, options, t, dm,
                                        several=len(delays) > 1, progress=progress))
            dm = None  # each delay's own window (the exact method is cheap)
    figure = (_figure(f"dual {axis}", model, delay_sets, delays, dampings, point, axis=axis)
              if options.figure else None)
    sweep = None
    if options.sweep is not None and options.sweep.parameter in DUAL_ARM_SWEEPS:
        sweep = _dual_sweep(axis, loop, options.sweep, point, dampings, delays)
    return DualArmAxis(boundaries, every[0] if every else None,
                       tuple(every) if len(every) > 1 else None, figure, sweep)


def _dual_sweep(axis: Axis, loop: DualArmLoop, request: SweepSpec, design: PlanePoint | None,
                dampings: list[float], delays: Sequence[float]) -> SweepResult:
    """K_min of the coupled loop against arm 1's delay (arm 2's in proportion) or the coupling
    stiffness (at the delay given): one D-subdivision per value, fast enough to run in line."""
    values = request.values()
    sweep_dampings = ([design.damping] if design is not None else
                      list(dampings) if len(dampings) <= 3 else
                      [dampings[0], dampings[len(dampings) // 2], dampings[-1]])
    base, delay = loop, None
    if request.parameter != "delay":
        delay = delays[0]
        base = with_dual_parameter(loop, "delay", delay)
    rows = []
    for value in values:
        model = dual_arm_model(with_dual_parameter(base, request.parameter, value))
        rows.append(tuple(s.stiffness_min for s in damping_slices(model, sweep_dampings)))
    nominal = loop.arm1.delay if request.parameter == "delay" else loop.coupling.stiffness
    label = SWEEP_PARAMETERS[request.parameter].label(axis)
    if request.parameter == "delay":
        label += ", arm 1's (arm 2's in proportion)"
    return SweepResult(request.parameter, label,
                       tuple(values), tuple(sweep_dampings), tuple(rows), delay, nominal,
                       design.stiffness if design is not None else None)


def _unjudged(entry: DualArmAxis, reason: str | None) -> DualArmAxis:
    """The entry with every design failed for ``reason`` (a verdict that could not be earned)."""
    if reason is None:
        return entry

    def fail(d: DesignMargins | None) -> DesignMargins | None:
        return None if d is None else replace(d, passed=False, problems=(*d.problems, reason))

    each = entry.design_at_each_delay
    return replace(entry, design=fail(entry.design),
                   design_at_each_delay=None if each is None else tuple(
                       d for d in (fail(x) for x in each) if d is not None))


def dual_arm_mode(loops: dict[Axis, DualArmLoop]) -> str:
    fixed = any(loop.second_impedance is not None for loop in loops.values())
    return "arm 2 impedance fixed" if fixed else "both arms at (B, K)"


@dataclass(frozen=True)
class DualArmSetup:
    """The dual-arm section of a spec: the coupling, and per axis the loop and arm 1's design."""

    coupling: Coupling
    loops: dict[Axis, DualArmLoop]
    designs: dict[Axis, Impedance | None]
    unjudged: str | None = None
    """Why the dual-arm designs cannot be judged with this controller (None: they can)."""


def analyse(loops: dict[Axis, ContactLoop], designs: dict[Axis, Impedance | None],
            options: StabilityOptions, dual: DualArmSetup | None = None,
            progress: Progress | None = None) -> tuple[StabilityInputs, StabilityReport]:
    """Every single-arm axis, and the dual arm where there is one."""
    inputs, axes = {}, {}
    for axis, loop in loops.items():
        inputs[axis], axes[axis] = analyse_contact(axis, loop, designs.get(axis), options,
                                                   progress)
    dual_report = None
    if dual is not None:
        dual_report = DualArmStability(
            dual.coupling, dual_arm_mode(dual.loops),
            {a: _unjudged(analyse_dual_arm(a, loop, dual.designs.get(a), options, progress),
                          dual.unjudged)
             for a, loop in dual.loops.items()})
    return StabilityInputs(inputs), StabilityReport(axes, dual_report)
