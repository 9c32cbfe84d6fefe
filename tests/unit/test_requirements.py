"""Analytic requirements against the report's worked numbers and closed forms.

Reference values: report section 4.1.2 (eqs. 4-16 to 4-23).
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from impedtool.analysis.requirements import (
    axis_bounds,
    chamfer_max_friction,
    insertion_analysis,
    min_slot_stiffness_ratio,
    min_stiffness_ratio,
    stiffness_budget,
)
from impedtool.core.records import AxisTask, Impedance, InsertionGeometry

CM = 0.01
NCM = 100.0  # N/cm in N/m
REPORT = InsertionGeometry(
    chamfer_angle=math.radians(45), friction=0.3, lateral_misalignment=3.25 * CM,
    chamfer_end_depth=3.25 * CM, slot_end_depth=5.0 * CM, reference_final_depth=8.0 * CM)


def test_geometry_factor_is_the_reports_0684():
    # Eq. 4-18: 0.684 (3.25/4.75 = 0.68421), printed to 3 digits.
    assert REPORT.geometry_factor == pytest.approx(0.684, abs=5e-4)


@pytest.mark.parametrize("mu", [0.0, 0.1, 0.3, 0.6, 0.9])
def test_min_ratio_is_eq_4_18_with_the_quotient(mu):
    # Eq. 4-18 at 45 deg: K_z (1 - mu) > 0.684 K_y (1 + mu), i.e. the quotient form of 4-19.
    expected = (3.25 / 4.75) * (1 + mu) / (1 - mu)
    assert min_stiffness_ratio(REPORT, mu) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(
    ("k_insertion", "k_lateral", "report_mu"),
    [
        # Eqs. 4-20 to 4-23 in the experiments' rotated axes: Y insertion, Z lateral (N/cm).
        (0.62, 0.035, 0.92),
        (0.62, 0.15, 0.72),
        (0.62, 0.35, 0.44),
        (0.18, 0.18, 0.19),
    ],
)
def test_max_friction_of_the_four_experiments(k_insertion, k_lateral, report_mu):
    # The report prints two digits and rounds the first ratio to 17.5 (it is 17.71, which
    # gives 0.9256): tolerance 0.01.
    mu = chamfer_max_friction(REPORT, k_insertion * NCM, k_lateral * NCM)
    assert mu == pytest.approx(report_mu, abs=0.01)


def test_fourth_experiment_jams_and_the_first_three_pass_at_report_friction_044():
    # Section 4.1.2: experiment 4 stuck; the report estimates mu ~ 0.44 from it, and mu < 0.44
    # must still let experiment 3 (max 0.44) through: at mu = 0.3 the first three pass.
    results = [insertion_analysis(REPORT, ki * NCM, kl * NCM)
               for ki, kl in [(0.62, 0.035), (0.62, 0.15), (0.62, 0.35), (0.18, 0.18)]]
    assert [r.chamfer_ok for r in results] == [True, True, True, False]


angles = st.floats(min_value=1.0, max_value=89.0)
frictions = st.floats(min_value=0.0, max_value=3.0)
lengths = st.floats(min_value=1e-4, max_value=1.0)


def geometry(theta_deg, mu, y_mis, z_d, extra):
    return InsertionGeometry(math.radians(theta_deg), mu, y_mis, z_d, z_d + extra / 2,
                             z_d + extra)


@given(angles, frictions, lengths, lengths, lengths)
def test_min_ratio_matches_friction_angle_closed_form(theta, mu, y_mis, z_d, extra):
    # (sin t + mu cos t)/(cos t - mu sin t) = tan(t + atan mu): an independent closed form.
    g = geometry(theta, mu, y_mis, z_d, extra)
    total = math.radians(theta) + math.atan(mu)
    ratio = min_stiffness_ratio(g)
    if total >= math.pi / 2 - 1e-9:
        assert ratio is None or ratio > 1e6
    else:
        assert ratio == pytest.approx(g.geometry_factor * math.tan(total), rel=1e-9)


@given(angles, lengths, lengths, lengths, st.floats(min_value=1e-3, max_value=1e3))
def test_max_friction_inverts_min_ratio(theta, y_mis, z_d, extra, ratio):
    # mu_max(r) = tan(atan(r / g) - t); and min_ratio(mu_max) == r.
    g = geometry(theta, 0.0, y_mis, z_d, extra)
    mu = chamfer_max_friction(g, ratio, 1.0)
    expected = math.tan(math.atan(ratio / g.geometry_factor) - math.radians(theta))
    assert mu == pytest.approx(expected, rel=1e-9, abs=1e-12)
    if mu >= 0:
        assert min_stiffness_ratio(g, mu) == pytest.approx(ratio, rel=1e-7)


@given(angles, frictions, frictions, lengths, lengths, lengths)
def test_min_ratio_grows_with_friction(theta, mu1, mu2, y_mis, z_d, extra):
    g = geometry(theta, 0.0, y_mis, z_d, extra)
    lo, hi = sorted((mu1, mu2))
    r_lo, r_hi = min_stiffness_ratio(g, lo), min_stiffness_ratio(g, hi)
    if r_hi is not None:
        assert r_lo is not None
        assert r_lo <= r_hi * (1 + 1e-12)


@given(angles, angles, frictions, lengths, lengths, lengths)
def test_min_ratio_grows_with_chamfer_angle(t1, t2, mu, y_mis, z_d, extra):
    lo, hi = sorted((t1, t2))
    r_lo = min_stiffness_ratio(geometry(lo, mu, y_mis, z_d, extra))
    r_hi = min_stiffness_ratio(geometry(hi, mu, y_mis, z_d, extra))
    if r_hi is not None:
        assert r_lo is not None
        assert r_lo <= r_hi * (1 + 1e-12)


@given(angles, lengths, lengths, lengths)
def test_friction_at_cot_theta_jams_every_design(theta, y_mis, z_d, extra):
    g = geometry(theta, 0.0, y_mis, z_d, extra)
    cot = 1 / math.tan(g.chamfer_angle)
    assert min_stiffness_ratio(g, cot * (1 + 1e-9)) is None
    # Any finite ratio tolerates strictly less than cot(theta).
    assert chamfer_max_friction(g, 1e9, 1.0) < cot


@given(angles, frictions, lengths, lengths, lengths, st.floats(min_value=1e-3, max_value=1e4),
       st.floats(min_value=1e-3, max_value=1e4), st.floats(min_value=1e-3, max_value=1e3))
def test_jamming_verdicts_invariant_under_unit_scaling(theta, mu, y_mis, z_d, extra, ki, kl, s):
    # Changing length units (all lengths times s) and force units (stiffness times s^2 / s)
    # must not change any verdict or friction bound.
    g1 = geometry(theta, mu, y_mis, z_d, extra)
    g2 = geometry(theta, mu, y_mis * s, z_d * s, extra * s)
    a = insertion_analysis(g1, ki, kl)
    b = insertion_analysis(g2, ki * s, kl * s)
    assert a.max_friction == pytest.approx(b.max_friction, rel=1e-9, abs=1e-12)
    if abs(a.chamfer_margin or 0) > 1e-9 * ki * extra:
        assert a.chamfer_ok == b.chamfer_ok


def test_slot_condition_keeps_lateral_stiffness():
    # K_ins (Z_R - Z_E) > mu K_lat Y_mis: at 0.3 friction, 3.25 cm, 3 cm: ratio 0.325.
    assert min_slot_stiffness_ratio(REPORT) == pytest.approx(0.3 * 3.25 / 3.0, rel=1e-12)
    just_below = insertion_analysis(REPORT, 0.3249 * 100, 100)
    assert just_below.slot_ok is False


@given(st.floats(min_value=0.1, max_value=1e3), st.floats(min_value=1e-4, max_value=1.0),
       st.floats(min_value=1e-4, max_value=1.0), st.floats(min_value=0, max_value=1e3))
def test_force_bounds_and_budget(force, dx, dv, damping):
    task = AxisTask(force, dx, dv)
    bounds = axis_bounds(task, Impedance(force / dx, 0.0))
    assert bounds.stiffness_max == pytest.approx(force / dx)
    assert bounds.damping_max == pytest.approx(force / dv)
    assert bounds.peak_force == pytest.approx(force)
    k = stiffness_budget(task, damping)
    peak = axis_bounds(task, Impedance(k, damping)).peak_force
    assert peak == pytest.approx(max(force, damping * dv), rel=1e-9)


