"""`design`'s recommendation against each constraint computed independently, and against a grid
search for a larger smallest margin.

References: the chamfer ratio of eq. 4-18 as corrected (0.684 (1 + mu)/(1 - mu) at 45 deg), the
force bound of eq. 4-6, the zero-delay stability bound of eqs. 5-10 and 5-11 (Routh), and a
root of the maximin's equalities found by scipy's brentq.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from impedtool.analysis.design import AxisProblem, DesignProblem, JammingProblem, solve
from impedtool.analysis.stability.models import routh_min_stiffness
from impedtool.core.records import (
    ArmDynamics,
    Axis,
    AxisTask,
    ContactLoop,
    Environment,
    InsertionAxes,
    InsertionGeometry,
    Span,
)

CM = 0.01
GEOMETRY = InsertionGeometry(
    chamfer_angle=math.radians(45), friction=0.2, lateral_misalignment=3.25 * CM,
    chamfer_end_depth=3.25 * CM, slot_end_depth=5.0 * CM, reference_final_depth=8.0 * CM)
B = 150.0  # the report's 1.5 N*s/cm
DV = 0.002  # 0.2 cm/s
TASK_Y = AxisTask(10.0, 8.0 * CM - 3.25 * CM, DV)  # dx = Z_R - Z_D (insertion axis)
TASK_Z = AxisTask(8.0, 3.25 * CM, DV)  # dx = Y_mis (lateral axis)


def planar(friction: Span) -> DesignProblem:
    axes = {Axis.Y: AxisProblem(Axis.Y, TASK_Y, 0.0, (B,), (B,)),
            Axis.Z: AxisProblem(Axis.Z, TASK_Z, 0.0, (B,), (B,))}
    return DesignProblem(axes, JammingProblem(InsertionAxes(Axis.Y, Axis.Z), GEOMETRY,
                                              {"friction": friction}))


def closed_form_margins(k_y: np.ndarray, k_z: np.ndarray, ratio_min: float) -> np.ndarray:
    """The smallest of the five margins of the planar task, from the module docstring's
    formulas written out here (eq. 4-6 with B and dv; tracking lag; chamfer ratio)."""
    force_y = 1 - (B * DV + k_y * TASK_Y.max_position_error) / 10.0
    force_z = 1 - (B * DV + k_z * TASK_Z.max_position_error) / 8.0
    track_y = 1 - B * DV / (k_y * TASK_Y.max_position_error)
    track_z = 1 - B * DV / (k_z * TASK_Z.max_position_error)
    jam = k_y / (ratio_min * k_z) - 1
    return functools.reduce(np.minimum, [force_y, force_z, track_y, track_z, jam])


def test_uncertain_friction_recommendation_meets_the_worst_end_with_margin():
    solution = solve(planar(Span(0.2, 0.5)))
    # Eq. 4-18 corrected, at the worst end mu = 0.5: (3.25/4.75) * 1.5 / 0.5 = 2.0526.
    ratio_min = (3.25 / 4.75) * 1.5 / 0.5
    jam = solution.jamming
    assert jam is not None
    assert jam.required_stiffness_ratio == pytest.approx(ratio_min, rel=1e-12)
    assert jam.worst_case == {"friction": "max"}
    y, z = solution.axes[Axis.Y], solution.axes[Axis.Z]
    assert y.recommended is not None and z.recommended is not None
    k_y, k_z = y.recommended.k, z.recommended.k
    # Above the worst-case minimum, and above the report's experimental 1.8 (section 4.1.2).
    assert k_y / k_z > ratio_min > 1.8
    assert solution.feasible is True
    # Every margin is the closed form at the recommended design, and positive.
    assert y.margins is not None and z.margins is not None
    assert y.margins.force == pytest.approx(1 - (B * DV + k_y * 0.0475) / 10.0, rel=1e-12)
    assert z.margins.force == pytest.approx(1 - (B * DV + k_z * 0.0325) / 8.0, rel=1e-12)
    assert z.margins.tracking == pytest.approx(1 - B * DV / (k_z * 0.0325), rel=1e-12)
    assert y.margins.jamming == pytest.approx(k_y / (ratio_min * k_z) - 1, rel=1e-12)
    assert min(y.margins.present().values()) > 0 and min(z.margins.present().values()) > 0
    assert y.margins.stability is None and y.margins.delay is None


def test_no_grid_point_has_a_larger_smallest_margin():
    solution = solve(planar(Span(0.2, 0.5)))
    ratio_min = (3.25 / 4.75) * 1.5 / 0.5
    k = np.geomspace(1.0, 400.0, 900)
    grid = closed_form_margins(k[:, None], k[None, :], ratio_min)
    assert solution.smallest_margin is not None
    # The search is exact to its refinement (2e-5 of K): no grid point beats it.
    assert grid.max() <= solution.smallest_margin + 1e-9
    # And the grid comes within its own step (0.7 % of K) of it.
    assert grid.max() >= solution.smallest_margin - 0.01


def test_maximin_is_where_force_y_tracking_z_and_jamming_are_equal():
    # The optimum equalises y's force margin, z's tracking margin and the jamming margin:
    # K_z = B dv / (dx_z (1 - m)), K_y = (1 - B dv / F_y - m) F_y / dx_y, K_y = r (1 + m) K_z.
    r = (3.25 / 4.75) * 1.5 / 0.5

    def gap(m: float) -> float:
        k_z = B * DV / (0.0325 * (1 - m))
        k_y = (1 - B * DV / 10.0 - m) * 10.0 / 0.0475
        return k_y - r * (1 + m) * k_z

    m = brentq(gap, 0.0, 0.95, xtol=1e-14)
    solution = solve(planar(Span(0.2, 0.5)))
    assert solution.smallest_margin == pytest.approx(m, abs=1e-5)
    assert set(solution.binding) >= {"y.force", "z.tracking", "y.jamming"}


def test_friction_at_cot_theta_makes_every_design_infeasible():
    # mu >= cot(45 deg) = 1: the chamfer jams for every ratio (eq. 4-13).
    solution = solve(planar(Span(0.2, 1.0)))
    assert solution.feasible is False
    assert solution.jamming is not None and solution.jamming.required_stiffness_ratio is None


ARM = ArmDynamics(10.0, 600.0, 8000.0, 0.0)
ENV = Environment(0.0, 0.0, 1e5)
TASK_X = AxisTask(200.0, 1 * CM, 0.5)
# Damping is expensive here (B dv uses the force limit), so the design sits at low B, where the
# zero-delay loop against the 1e5 N/m environment needs K >= K_min > 0 (4165 N/m at 20 N*s/m).


def stability_problem() -> DesignProblem:
    table = tuple(float(v) for v in np.geomspace(20.0, 2000.0, 16))
    axis = AxisProblem(Axis.X, TASK_X, 0.0, table, table, (ContactLoop(ARM, ENV),), ({},),
                       required_stiffness_margin=1.5)
    return DesignProblem({Axis.X: axis})


def test_stability_margin_is_the_routh_bound_with_the_required_margin():
    solution = solve(stability_problem())
    x = solution.axes[Axis.X]
    assert x.recommended is not None and x.margins is not None
    b, k = x.recommended.b, x.recommended.k
    k_min = routh_min_stiffness(ARM, ENV, b)  # eqs. 5-10, 5-11 at zero delay
    assert x.stiffness_min == pytest.approx(k_min, rel=1e-6)
    assert x.margins.stability == pytest.approx(k / (1.5 * k_min) - 1, rel=1e-5)
    assert x.margins.delay is None  # no delay and no required delay margin: not applicable
    assert "stability" in x.binding
    assert solution.feasible is True


def test_stability_design_is_not_beaten_on_the_damping_table():
    problem = stability_problem()
    solution = solve(problem)
    assert solution.smallest_margin is not None
    k = np.geomspace(100.0, 3e4, 1500)
    best = -math.inf
    for b in problem.axes[Axis.X].dampings:
        k_min = routh_min_stiffness(ARM, ENV, b)
        force = 1 - (b * 0.5 + k * 0.01) / 200.0
        tracking = 1 - b * 0.5 / (k * 0.01)
        with np.errstate(divide="ignore"):
            stability = k / (1.5 * k_min) - 1 if k_min > 0 else np.full(k.shape, np.inf)
        best = max(best, float(np.max(functools.reduce(np.minimum,
                                                       [force, tracking, stability]))))
    assert best <= solution.smallest_margin + 1e-9
    assert best >= solution.smallest_margin - 0.01


def test_an_export_cap_is_a_constraint_with_its_own_margin():
    # Held B = 100 N*s/m, dv = dx = 1 cm: tracking 1 - 100/K; franka's 400 N/m cap: 1 - K/400.
    # They are equal at K = 200 N/m, margin 0.5 (the force limit of 1000 N is far away).
    axis = AxisProblem(Axis.X, AxisTask(1000.0, 0.01, 0.01), 0.0, (100.0,), (100.0,),
                       stiffness_cap=400.0, cap_source="franka")
    solution = solve(DesignProblem({Axis.X: axis}))
    x = solution.axes[Axis.X]
    assert x.recommended is not None and x.margins is not None
    assert x.recommended.k == pytest.approx(200.0, rel=1e-4)
    assert x.margins.export == pytest.approx(0.5, abs=1e-4)
    assert set(x.binding) == {"tracking", "export"}


def test_an_axis_nothing_bounds_from_below_gets_no_recommendation():
    # No damping: no tracking margin, no loop: the force margin alone is largest at K -> 0.
    axis = AxisProblem(Axis.X, AxisTask(10.0, 0.01, 0.01), 0.0, (0.0,), (0.0,))
    solution = solve(DesignProblem({Axis.X: axis}))
    x = solution.axes[Axis.X]
    assert x.recommended is None and x.passed is None
    assert x.unbounded is not None and "from below" in x.unbounded
    # The region (K <= F / dx) is reported, but no design is judged: no verdict.
    assert x.feasible[0].stiffness is not None
    assert x.feasible[0].stiffness[1] == pytest.approx(10.0 / 0.01, rel=1e-6)
    assert solution.feasible is None and solution.smallest_margin is None
