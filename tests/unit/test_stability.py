"""Stability boundaries against independent references.

References: the Routh closed form (report eqs. 5-10, 5-11) at T = 0; at T > 0 a second,
independent method (spectral discretisation of the delay equation's generator with Newton
polishing, then Brent's method on the rightmost root's real part); time-domain simulation of
the delay equation; exact algebraic identities of the models.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from impedtool.analysis.stability.boundary import (
    argument_counts,
    damping_slices,
    delay_margin,
    frequency_grid,
    root_count,
)
from impedtool.analysis.stability.models import (
    ArmDynamics,
    Environment,
    dual_arm,
    routh_min_stiffness,
    routh_unconditionally_stable,
    single_arm,
    torque_based,
)
from impedtool.analysis.stability.quasipoly import compose
from impedtool.analysis.stability.spectral import count_unstable

TESTBED = ArmDynamics(10.0, 600.0, 8000.0, 0.0)
SPRING = Environment(stiffness=8756.35)  # 50 lbf/in
LBF_IN = 175.126835  # N/m

# Ranges around the report's testbed (Jm 10 kg, Bm 600 N*s/m, Km 8000 N/m) and environments from
# soft springs to stiff ones with some inertia; dampings of the report's order (0.5 N*s/cm up).
arms = st.builds(ArmDynamics,
                 inertia=st.floats(2.0, 50.0), damping=st.floats(50.0, 3000.0),
                 stiffness=st.floats(1e3, 5e4), delay=st.just(0.0))
environments = st.builds(Environment,
                         inertia=st.one_of(st.just(0.0), st.floats(0.0, 10.0)),
                         damping=st.one_of(st.just(0.0), st.floats(0.0, 300.0)),
                         stiffness=st.floats(1e3, 1e5))
SLOW = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SLOW
@given(arms, environments, st.floats(5.0, 3000.0))
def test_zero_delay_boundary_is_the_routh_closed_form(arm, env, b):
    exact = routh_min_stiffness(arm, env, b)
    found = damping_slices(single_arm(arm, env), [b])[0].stiffness_min
    assert found is not None
    # Relative 1e-6 (the accuracy), absolute 1e-6 N/m where K_min = 0.
    assert found == pytest.approx(exact, rel=1e-6, abs=1e-6)


def rightmost(model, b, k):
    return count_unstable(compose(model.coefficients, b, k).at(model.delays)).rightmost.real


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(arms, environments, st.floats(0.01, 0.2), st.floats(50.0, 2000.0))
def test_delayed_boundary_agrees_with_spectral_abscissa(arm, env, delay, b):
    model = single_arm(ArmDynamics(arm.inertia, arm.damping, arm.stiffness, delay), env)
    k_min = damping_slices(model, [b])[0].stiffness_min
    if not k_min:
        return
    lo, hi = k_min * (1 - 1e-4), k_min * (1 + 1e-4)
    a_lo, a_hi = rightmost(model, b, lo), rightmost(model, b, hi)
    assert a_lo > 0 > a_hi
    k_second = brentq(lambda k: rightmost(model, b, k), lo, hi, xtol=1e-12 * k_min, rtol=1e-14)
    assert k_min == pytest.approx(k_second, rel=1e-6)


@settings(max_examples=25, deadline=None)
@given(arms, environments, st.floats(0.0, 0.2),
       st.lists(st.tuples(st.floats(30.0, 3000.0), st.floats(1.0, 3e4)), min_size=1, max_size=6))
def test_argument_principle_counts_match_spectral_counts(arm, env, delay, points):
    model = single_arm(ArmDynamics(arm.inertia, arm.damping, arm.stiffness, delay), env)
    b = np.array([p[0] for p in points])
    k = np.array([p[1] for p in points])
    grid = frequency_grid(model, float(b.min()), log_points=1500, phase_step=math.pi / 8)
    counts, reliable = argument_counts(model, b, k, grid)
    for bi, ki, c, ok in zip(b, k, counts, reliable, strict=True):
        spectral = root_count(model, bi, ki)
        if abs(spectral.rightmost.real) < 1e-6:
            continue  # on the boundary itself the count is not defined
        if ok:
            assert c == spectral.unstable


def simulate_growth(model, b, k, t_end, steps_per_delay=200):
    """Integrate the delay equation whose characteristic function is f(s) (companion form)
    by RK4 with history, and return the late-to-early amplitude ratio."""
    f = compose(model.coefficients, b, k).at(model.delays)
    n = f.degree
    lead = f.terms[0.0][n]
    (tau,) = [t for t in f.terms if t] or [0.0]
    a = -f.terms[0.0][:n] / lead
    d = np.zeros(n)
    if tau:
        c = f.terms[tau]
        d[: len(c)] = -c / lead
    h = tau / steps_per_delay
    lag = steps_per_delay
    steps = int(t_end / h)
    hist = np.zeros((steps + lag + 2, n))
    hist[: lag + 1, 0] = 1e-3

    def rhs(x, xd):
        out = np.empty(n)
        out[:-1] = x[1:]
        out[-1] = a @ x + d @ xd
        return out

    for i in range(lag, lag + steps):
        x = hist[i]
        d0, d1 = hist[i - lag], hist[i - lag + 1]
        dm = 0.5 * (d0 + d1)
        k1 = rhs(x, d0)
        k2 = rhs(x + 0.5 * h * k1, dm)
        k3 = rhs(x + 0.5 * h * k2, dm)
        k4 = rhs(x + h * k3, d1)
        hist[i + 1] = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    x = np.abs(hist[lag:lag + steps, 0])
    q = len(x) // 5
    return x[-q:].max() / x[q:2 * q].max()


@pytest.mark.slow
@pytest.mark.parametrize("b", [60.0, 200.0])
def test_time_domain_simulation_just_inside_and_outside(b):
    model = single_arm(ArmDynamics(10.0, 600.0, 8000.0, 0.09), SPRING)
    k_min = damping_slices(model, [b])[0].stiffness_min
    assert k_min > 0
    inside = simulate_growth(model, b, 1.1 * k_min, t_end=40.0)
    outside = simulate_growth(model, b, 0.9 * k_min, t_end=40.0)
    assert inside < 1.0 < outside


def test_unstable_region_grows_with_environment_stiffness():
    # Report figure 5-2: "as the environment stiffness increases, the region of unstable
    # impedance specifications increases dramatically".
    b = [50.0, 100.0, 200.0]
    k = [[s.stiffness_min for s in damping_slices(single_arm(TESTBED, Environment(stiffness=ke)), b)]
         for ke in (5e3, 2e4, 8e4)]
    for lower, higher in itertools.pairwise(k):
        assert all(h >= low for low, h in zip(lower, higher, strict=True))
    assert k[-1][0] > 10 * max(k[0][0], 1.0)


def test_unstable_region_shrinks_with_environment_inertia():
    # Report figure 5-3: environment inertia is stabilising.
    arm = ArmDynamics(10.0, 600.0, 8000.0, 0.09)
    b = [50.0, 150.0]
    k = [[s.stiffness_min for s in damping_slices(
        single_arm(arm, Environment(inertia=je, stiffness=8756.35)), b)] for je in (0.0, 2.0, 8.0)]
    assert k[0][0] > k[1][0] > k[2][0]
    assert k[0][1] > k[1][1] >= k[2][1]


def test_delay_roughly_doubles_minimum_stiffness_for_testbed_like_system():
    # Report section 5.1.1, figure 5-5: at T = 0.1 s "the minimum allowable impedance
    # specification increases by a factor of 2" from zero delay, for a stiffness-and-inertia
    # environment (figure 5-3). The report does not give that environment; for the testbed arm
    # against 5 kg on 2000 N/cm the peak of the boundary over B grows by 2.3 (and the factor is
    # between 2 and 3.5 for the other stiff environments tried), so 1.5 to 3 is asserted.
    env = Environment(inertia=5.0, stiffness=2e5)
    b = np.geomspace(20.0, 400.0, 40)
    k0 = max(s.stiffness_min for s in damping_slices(single_arm(TESTBED, env), b))
    delayed = single_arm(ArmDynamics(10.0, 600.0, 8000.0, 0.1), env)
    k1 = max(s.stiffness_min for s in damping_slices(delayed, b))
    assert 1.5 < k1 / k0 < 3.0


def test_boundary_is_steep_in_damping_near_zero_stiffness():
    # Section 5.2: near the K = 0 crossover a small change in B moves K_min a lot.
    model = single_arm(ArmDynamics(10.0, 600.0, 8000.0, 0.09), SPRING)
    slices = damping_slices(model, np.linspace(200.0, 340.0, 30))
    b = np.array([s.damping for s in slices])
    k = np.array([s.stiffness_min for s in slices])
    positive = k > 0
    slope = np.abs(np.diff(k[positive]) / np.diff(b[positive]))
    # |dK/dB| in N/m per N*s/m, i.e. 1/s: over 10/s means a 10 % change of B moves K more than
    # B's own scale, the "steep" boundary.
    assert slope.max() > 10.0


def test_zero_environment_stiffness_is_always_stable_at_zero_delay():
    # Section 5.1.1: with Ke = 0 the loop is stable for any K, B > 0.
    env = Environment(inertia=3.0, damping=50.0, stiffness=0.0)
    assert routh_unconditionally_stable(TESTBED, env)
    slices = damping_slices(single_arm(TESTBED, env), [1.0, 10.0, 100.0, 1e4])
    assert all(s.stiffness_min == 0.0 for s in slices)


def test_series_compliance_equals_series_spring_environment():
    # A compliant element Ks in series with a pure spring Ke is the spring Ks Ke / (Ks + Ke).
    ks, ke = 5000.0, 1e5
    arm = ArmDynamics(10.0, 600.0, 8000.0, 0.05)
    b = [40.0, 120.0, 300.0]
    a = damping_slices(single_arm(arm, Environment(stiffness=ke), series_stiffness=ks), b)
    e = damping_slices(single_arm(arm, Environment(stiffness=ks * ke / (ks + ke))), b)
    for x, y in zip(a, e, strict=True):
        assert x.stiffness_min == pytest.approx(y.stiffness_min, rel=1e-6, abs=1e-6)


def test_series_compliance_enables_the_reports_example():
    # Section 5.1.1: against 1000 N/cm, K = 10 N/cm, B = 1 N*s/cm is impossible; a 50 N/cm
    # compliant element makes it achievable (zero delay).
    env = Environment(stiffness=1e5)
    assert root_count(single_arm(TESTBED, env), 100.0, 1000.0).unstable > 0
    assert root_count(single_arm(TESTBED, env, series_stiffness=5000.0), 100.0, 1000.0).unstable == 0


def test_added_inertia_is_environment_inertia():
    arm = ArmDynamics(10.0, 600.0, 8000.0, 0.09)
    a = damping_slices(single_arm(arm, Environment(inertia=1.0, stiffness=2e4), added_inertia=2.0),
                       [80.0, 200.0])
    e = damping_slices(single_arm(arm, Environment(inertia=3.0, stiffness=2e4)), [80.0, 200.0])
    for x, y in zip(a, e, strict=True):
        assert x.stiffness_min == pytest.approx(y.stiffness_min, rel=1e-9)


@pytest.mark.parametrize("delay", [0.0, 0.09])
def test_identical_dual_arms_equal_single_arm_against_twice_the_spring(delay):
    # Exact factorisation (models.py): P u [(P + 2 Zc) u + 2 Km Zc e] for identical arms.
    arm = ArmDynamics(10.0, 600.0, 8000.0, delay)
    kc = 18.4 * LBF_IN
    b = [30.0, 80.0, 150.0, 250.0]
    dual = damping_slices(dual_arm(arm, arm, kc), b)
    single = damping_slices(single_arm(arm, Environment(stiffness=2 * kc)), b)
    for x, y in zip(dual, single, strict=True):
        assert x.stiffness_min == pytest.approx(y.stiffness_min, rel=1e-6, abs=1e-6)
    # The report (figure 5-8): the other arm pushes the boundary out.
    alone = damping_slices(single_arm(arm, Environment(stiffness=kc)), b)
    assert all(d.stiffness_min >= a.stiffness_min for d, a in zip(dual, alone, strict=True))


def test_dual_arm_with_rigid_second_arm_is_single_arm_against_coupling():
    # Arm 2 a near-perfect position source with a near-rigid impedance: arm 1 sees the coupling.
    arm = ArmDynamics(10.0, 600.0, 8000.0, 0.05)
    stiff = ArmDynamics(10.0, 1e6, 1e9, 0.05)
    kc = 3000.0
    b = [40.0, 100.0]
    dual = damping_slices(dual_arm(arm, stiff, kc, second_impedance=(1e9, 1e12)), b)
    single = damping_slices(single_arm(arm, Environment(stiffness=kc)), b)
    for x, y in zip(dual, single, strict=True):
        assert x.stiffness_min == pytest.approx(y.stiffness_min, rel=1e-3)


@pytest.mark.parametrize(("b", "k"), [(100.0, 2000.0), (300.0, 100.0), (1000.0, 100.0)])
def test_delay_margin_is_where_the_design_meets_the_boundary(b, k):
    model = single_arm(TESTBED, SPRING)
    margin = delay_margin(model, b, k)
    assert 0 < margin.delay < 1.0
    before = root_count(model, b, k, delays=(margin.delay * (1 - 1e-4),))
    after = root_count(model, b, k, delays=(margin.delay * (1 + 1e-4),))
    assert before.unstable == 0
    assert after.unstable > 0
    on = model.with_delays((margin.delay,))
    crossing = [c for c in damping_slices(on, [b])[0].crossings if c.omega > 0]
    assert any(c.stiffness == pytest.approx(k, rel=1e-6) for c in crossings_near(crossing, k))


def crossings_near(crossings, k):
    return sorted(crossings, key=lambda c: abs(c.stiffness - k))[:1]


def test_delay_margin_infinite_when_no_delay_destabilises():
    # Ke = 0 and Je = 0: |Km Ze| = Km Be w grows slower than |P u| ... a pure damper environment
    # with large B: no crossing frequency exists.
    model = single_arm(TESTBED, Environment(damping=10.0))
    assert math.isinf(delay_margin(model, 2000.0, 5000.0).delay)


def test_multiple_stable_intervals_are_reported():
    # With delay and environment inertia the crossing curves loop; at some dampings the stable
    # stiffnesses form more than one interval. Each interval's inside must be stable and the
    # gaps between them unstable.
    model = single_arm(ArmDynamics(10.0, 600.0, 8000.0, 0.09),
                       Environment(inertia=5.0, damping=50.0, stiffness=2000.0))
    slices = damping_slices(model, np.linspace(35.0, 37.6, 14))
    assert sum(len(s.stable_intervals) > 1 for s in slices) >= 3
    for s in slices:
        for lo, hi in s.stable_intervals:
            mid = 2 * lo if math.isinf(hi) and lo > 0 else (hi * 0.5 if lo == 0 else math.sqrt(lo * hi))
            if math.isinf(mid):
                continue
            assert root_count(model, s.damping, mid).unstable == 0
        for (_lo1, hi1), (lo2, _) in zip(s.stable_intervals, s.stable_intervals[1:], strict=False):
            assert root_count(model, s.damping, math.sqrt(hi1 * lo2)).unstable > 0


def test_stiffness_margin_is_two_sided():
    # A design 10 % below the upper edge of its stable interval [100, 1000) N/m: the margin is
    # K_hi/K = 1.11 (closed form), not K/K_lo = 9 or "inf", and a required 1.5 fails.
    from impedtool.analysis.stability.analysis import PlanePoint, StabilityOptions, design_margins
    from impedtool.analysis.stability.boundary import DampingSlice

    model = single_arm(ArmDynamics(10.0, 600.0, 8000.0, 0.0), SPRING)
    at_design = DampingSlice(300.0, (), ((100.0, 1000.0),), (1, 0, 1))
    margins = design_margins(model, PlanePoint(300.0, 900.0), at_design,
                             StabilityOptions(required_stiffness_margin=1.5), 0.0)
    assert margins.stiffness_margin_below == pytest.approx(9.0)
    assert margins.stiffness_margin_above == pytest.approx(1000.0 / 900.0)
    assert margins.stiffness_margin == pytest.approx(1000.0 / 900.0)
    assert not margins.passed
    assert "upper edge" in margins.problems[0]


light_arms = st.builds(ArmDynamics, inertia=st.floats(1.0, 20.0), damping=st.floats(1.0, 100.0),
                       stiffness=st.floats(500.0, 2e4), delay=st.just(0.0))
massive_springs = st.builds(Environment, inertia=st.floats(1.0, 20.0), damping=st.just(0.0),
                            stiffness=st.floats(1e4, 1e5))


@SLOW
@given(light_arms, massive_springs, st.floats(0.001, 1.0))
def test_small_damping_against_an_undamped_environment_is_the_routh_closed_form(arm, env, b):
    # Near-neutral loops: for small B the crossings lie next to the environment's undamped zero,
    # where u passes through 0 within one grid step. The crossing search used to drop them and
    # call K in (0, K_min) stable (B = 0.01: K_min 0 against Routh's 11.4 N/m). Reference: the
    # Routh closed form (eq. 5-11), and the polynomial's own roots just below K_min.
    exact = routh_min_stiffness(arm, env, b)
    found = damping_slices(single_arm(arm, env), [b])[0].stiffness_min
    assert found == pytest.approx(exact, rel=1e-6, abs=1e-6)
    if exact > 0:
        jeq, beq, keq = arm.inertia + env.inertia, arm.damping + env.damping, \
            arm.stiffness + env.stiffness
        below = 0.9 * exact
        poly = np.polyadd(np.polymul([jeq, beq, keq], [b, below]),
                          np.polymul([arm.stiffness], [env.inertia, env.damping, env.stiffness]))
        assert max(np.roots(poly).real) > 0


def _count_edge(model, b, k, ratio, lo, hi):
    """The delay (arm 1's; arm 2's is ratio times it) where the spectral count changes between
    lo and hi, by bisection to 1e-10 s: the independent reference for delay margins."""
    def unstable(t):
        delays = (t,) if len(model.delays) == 1 else (t, ratio * t)
        return root_count(model, b, k, delays=delays).unstable > 0

    side = unstable(lo)
    assert unstable(hi) != side
    while hi - lo > 1e-10:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if unstable(mid) == side else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("ratio", [2.0, 3.0, 1.5, 2.5, 0.5])
def test_dual_arm_delay_margin_is_exact_for_any_commensurate_ratio(ratio):
    # Issue 14: arm delays 0.05 s and ratio x 0.05 s make the characteristic function a
    # polynomial of degree up to 5 in z = exp(-s tau); only degree 2 was solved, so at 3 : 1 the
    # margin came out infinite (a false pass of any required delay margin) and at 3 : 2 three
    # times too large. Against the spectral count's own edge, to 1e-8 relative.
    arm = ArmDynamics(10.0, 600.0, 8000.0, 0.05)
    model = dual_arm(arm, ArmDynamics(10.0, 600.0, 8000.0, 0.05 * ratio), 3222.0)
    model = model.with_delays((0.05, 0.05 * ratio))
    margin = delay_margin(model, 300.0, 1000.0)
    assert margin.exact and math.isfinite(margin.delay)
    # The count's own edge, bisected from 1e-4 either side of the margin (the bracket must
    # straddle a change of the count, or _count_edge fails).
    edge = _count_edge(model, 300.0, 1000.0, ratio, margin.delay * (1 - 1e-4),
                       margin.delay * (1 + 1e-4))
    assert margin.delay == pytest.approx(edge, rel=1e-8)
    assert margin.delays[1] == pytest.approx(ratio * margin.delay, rel=1e-12)


def test_a_design_stable_only_because_of_its_delay_has_a_window():
    # Issue 14: unstable at T = 0, stable for T in a window: the margin was 0 with a negative
    # excess. Now both ends of the window, each against the spectral count's edge.
    arm = ArmDynamics(14.665, 35.67, 15280.0, 0.07)
    model = single_arm(arm, Environment(inertia=1.3216, damping=46.455, stiffness=10303.9))
    b, k = 420.8, 342.8
    assert root_count(model, b, k, delays=(0.0,)).unstable > 0
    margin = delay_margin(model, b, k)
    assert 0 < margin.lower < 0.07 < margin.delay
    for end in (margin.lower, margin.delay):
        edge = _count_edge(model, b, k, 1.0, end * (1 - 1e-4), end * (1 + 1e-4))
        assert end == pytest.approx(edge, rel=1e-8)


# Environment damping and inertia 0 or at least 0.1 (a Be of 1e-181 N*s/m, which hypothesis
# finds, raises the loop's degree with a leading coefficient of 1e-181: not a physical input).
contacts = st.builds(Environment,
                     inertia=st.one_of(st.just(0.0), st.floats(0.1, 10.0)),
                     damping=st.one_of(st.just(0.0), st.floats(0.1, 300.0)),
                     stiffness=st.floats(1e3, 1e5))
second_arms = st.builds(ArmDynamics, inertia=st.floats(2.0, 50.0),
                        damping=st.floats(50.0, 3000.0), stiffness=st.floats(1e3, 5e4),
                        delay=st.floats(0.0, 0.15))


def _random_loop(arm, env, delay, series, added, second):
    delayed = ArmDynamics(arm.inertia, arm.damping, arm.stiffness, delay)
    if second is None:
        return single_arm(delayed, env, series_stiffness=series, added_inertia=added)
    return dual_arm(delayed, second, env.stiffness, coupling_damping=env.damping)


def _fast_slices(model, dampings):
    """The one-subdivision path itself, asserting that it did not fall back."""
    from impedtool.analysis.stability import boundary

    omega = boundary._phase_resolved(model, boundary.frequency_grid(
        model, float(dampings.min()), damping_max=float(dampings.max())))
    curves = boundary._CrossingCurves(model, omega)
    slices = boundary._label_carried(model, dampings, curves.crossing_arrays(dampings), curves)
    assert slices is not None
    return slices


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(arms, contacts, st.floats(0.0, 0.15), st.one_of(st.none(), st.floats(500.0, 5e4)),
       st.floats(0.0, 20.0), st.one_of(st.none(), second_arms))
def test_carried_counts_are_the_argument_principle_counts(arm, env, delay, series, added,
                                                           second):
    # Issue 14: the counts carried across each line's crossings by their direction, from one
    # count per interval of B below the lowest crossing, against a count of every gap by the
    # argument principle (where it is reliable), on random loops: plain, series compliance,
    # added inertia, dual arm with unequal arms and delays. The fast path must hold.
    from impedtool.analysis.stability import boundary

    model = _random_loop(arm, env, delay, series, added, second)
    dampings = np.geomspace(5.0, 3000.0, 12)
    slices = _fast_slices(model, dampings)
    b, k, expected = [], [], []
    for line in slices:
        _, samples = boundary._gap_samples(model, list(line.crossings), line.damping)
        b += [line.damping] * len(samples)
        k += samples
        expected += list(line.counts)
    grid = frequency_grid(model, 5.0, log_points=1500, phase_step=math.pi / 8,
                          damping_max=3000.0)
    counts, reliable = argument_counts(model, np.array(b), np.array(k), grid)
    assert np.all(counts[reliable] == np.array(expected)[reliable])


# Seeded random loops for the spectral reference (each spectral count costs 0.05 to 1.5 s, so a
# handful, each of a kind; the argument-principle test above covers many more).
SPECTRAL_LOOPS = [
    (ArmDynamics(10.0, 600.0, 8000.0, 0.05), Environment(stiffness=5000.0), None, 0.0, None),
    (ArmDynamics(4.0, 120.0, 3000.0, 0.09), Environment(1.5, 0.0, 20000.0), 2000.0, 0.0, None),
    (ArmDynamics(2.0, 50.0, 1000.0, 0.0), Environment(1.0, 0.0, 1796.0), 506.0, 2.0, None),
    (ArmDynamics(14.7, 35.7, 15280.0, 0.07), Environment(1.32, 46.5, 10304.0), None, 5.0, None),
    (ArmDynamics(10.0, 600.0, 8000.0, 0.05), Environment(stiffness=3222.0), None, 0.0,
     ArmDynamics(20.0, 300.0, 5000.0, 0.10)),
]


@pytest.mark.parametrize("loop", SPECTRAL_LOOPS, ids=["plain", "series", "neutral-ish",
                                                      "window", "dual-unequal"])
def test_one_subdivision_per_loop_against_the_spectral_count(loop):
    # Issue 14: verdicts and edges of the one-subdivision path against the spectral count (an
    # independent method): the count in up to 6 gaps per line, and every finite edge of a
    # stable interval to 1e-7 (the count differs at K (1 - 1e-7) and K (1 + 1e-7)). The third
    # loop is the one where the line-by-line method missed a crossing (at B = 31.1 N*s/m it
    # called every K unstable; K above 23.86 N/m is stable).
    from impedtool.analysis.stability import boundary

    arm, env, series, added, second = loop
    model = (single_arm(arm, env, series_stiffness=series, added_inertia=added) if second is None
             else dual_arm(arm, second, env.stiffness))
    dampings = np.array([12.0, 31.097645211257536, 150.0])
    for line in _fast_slices(model, dampings):
        _, samples = boundary._gap_samples(model, list(line.crossings), line.damping)
        picks = sorted(set(range(min(3, len(samples))))
                       | set(range(max(0, len(samples) - 3), len(samples))))
        for i in picks:
            count = root_count(model, line.damping, samples[i])
            if abs(count.rightmost.real) > 1e-6:
                assert count.unstable == line.counts[i], (line.damping, samples[i])
        for lo, hi in line.stable_intervals[:2]:
            for edge in (lo, hi):
                if 0 < edge < math.inf:
                    below = root_count(model, line.damping, edge * (1 - 1e-7)).unstable
                    above = root_count(model, line.damping, edge * (1 + 1e-7)).unstable
                    assert (below == 0) != (above == 0), (line.damping, edge)


def _coupled_rightmost(arm1, arm2, kc, b1, k1, b2, k2, nodes=40):
    """The rightmost root of figure 5-7's coupled loop from its own 6-state delay equation
    (x1, v1, x2, v2 and the two impedance filters' outputs c1, c2), not from impedtool's
    characteristic quasi-polynomial: Chebyshev collocation of the generator on [-tau_max, 0]
    (Breda, Maset & Vermiglio 2005), written here independently of impedtool.analysis.stability.spectral.

    Arm i: Jm_i x_i'' + Bm_i x_i' + Km_i x_i = Km_i c_i -+ f, f = Kc (x1 - x2) the coupling's
    force; filter i: B_i c_i' + K_i c_i = -+ f(t - T_i) (the sensed force, delayed)."""
    a0 = np.zeros((6, 6))
    a1 = np.zeros((6, 6))
    a2 = np.zeros((6, 6))
    f = np.array([kc, 0.0, -kc, 0.0, 0.0, 0.0])  # f = Kc (x1 - x2)
    a0[0, 1] = a0[2, 3] = 1.0
    a0[1] = (np.array([-arm1.stiffness, -arm1.damping, 0, 0, arm1.stiffness, 0]) - f) / arm1.inertia
    a0[3] = (np.array([0, 0, -arm2.stiffness, -arm2.damping, 0, arm2.stiffness]) + f) / arm2.inertia
    a0[4, 4] = -k1 / b1
    a0[5, 5] = -k2 / b2
    a1[4] = -f / b1
    a2[5] = f / b2
    t1, t2 = arm1.delay, arm2.delay
    tau = max(t1, t2)
    n = nodes
    x = np.cos(np.pi * np.arange(n + 1) / n)
    c = np.ones(n + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(n + 1)
    dx = x[:, None] - x[None, :]
    d = np.outer(c, 1.0 / c) / (dx + np.eye(n + 1))
    d -= np.diag(d.sum(axis=1))
    theta = tau * (x - 1.0) / 2.0

    def interpolation(point):
        # Barycentric weights of the Chebyshev points (second kind).
        w = (-1.0) ** np.arange(n + 1)
        w[0] *= 0.5
        w[-1] *= 0.5
        if np.any(np.isclose(theta, point, atol=1e-15)):
            row = np.zeros(n + 1)
            row[np.argmin(np.abs(theta - point))] = 1.0
            return row
        t = w / (point - theta)
        return t / t.sum()

    big = np.zeros((6 * (n + 1), 6 * (n + 1)))
    big[6:, :] = np.kron((2.0 / tau) * d[1:, :], np.eye(6))
    big[:6, :] = (np.kron(interpolation(0.0)[None, :], a0)
                  + np.kron(interpolation(-t1)[None, :], a1)
                  + np.kron(interpolation(-t2)[None, :], a2))
    return float(np.max(np.linalg.eigvals(big).real))


STIFF_SECOND = (ArmDynamics(10.0, 600.0, 8000.0, 0.05), ArmDynamics(10.0, 600.0, 8000.0, 0.05),
                3222.0, (1e5, 1e6))
UNEQUAL_DELAYS = (ArmDynamics(10.0, 600.0, 8000.0, 0.05), ArmDynamics(10.0, 600.0, 8000.0, 0.10),
                  3222.0, None)


@pytest.mark.parametrize("case", [STIFF_SECOND, UNEQUAL_DELAYS], ids=["stiff-second-arm",
                                                                      "delays-0.05-0.10"])
def test_dual_arm_against_the_coupled_delay_equation(case):
    # Issue 14: the stiff-second-arm case (arm 2 at K = 1e6 N/m, B = 1e5 N*s/m, both delays
    # 0.05 s; it did not finish in 15 minutes) and arm delays of 0.05 and 0.10 s: K_min at
    # B = 20, 50 and 100 N*s/m and the delay margin of (B, K) = (100, 1000), each where the
    # independent 6-state reference's rightmost root crosses 0 (Brent), to 1e-6.
    arm1, arm2, kc, second = case
    model = dual_arm(arm1, arm2, kc, second_impedance=second)

    def rightmost(b, k, scale=1.0):
        b2, k2 = second if second is not None else (b, k)
        a1 = ArmDynamics(arm1.inertia, arm1.damping, arm1.stiffness, arm1.delay * scale)
        a2 = ArmDynamics(arm2.inertia, arm2.damping, arm2.stiffness, arm2.delay * scale)
        return _coupled_rightmost(a1, a2, kc, b, k, b2, k2)

    for line in damping_slices(model, [20.0, 50.0, 100.0]):
        k_min = line.stiffness_min
        assert k_min is not None
        if k_min == 0:  # stable down to K -> 0: so says the reference
            assert rightmost(line.damping, 1.0) < 0
            continue
        reference = brentq(lambda k, b=line.damping: rightmost(b, k), k_min * 0.99,
                           k_min * 1.01, xtol=1e-9 * k_min)
        assert k_min == pytest.approx(reference, rel=1e-6)
    margin = delay_margin(model, 100.0, 1000.0)
    assert margin.exact
    scale = brentq(lambda q: rightmost(100.0, 1000.0, q), 0.5 * margin.delay / arm1.delay,
                   1.5 * margin.delay / arm1.delay, xtol=1e-12)
    assert margin.delay == pytest.approx(scale * arm1.delay, rel=1e-6)


def test_the_bounded_scan_finds_the_same_window_as_the_exact_method():
    # The scan that incommensurate delays fall back on looks both ways from the nominal delay:
    # on the window case it finds the exact method's ends (the commensurate crossings), to
    # 1e-8 (Brent's method on the rightmost root's real part refines each edge), and the same
    # ends whether its counts run in this process or over two.
    from impedtool.analysis.stability.boundary import _scanned_delay_margin

    arm = ArmDynamics(14.665, 35.67, 15280.0, 0.07)
    model = single_arm(arm, Environment(inertia=1.3216, damping=46.455, stiffness=10303.9))
    exact = delay_margin(model, 420.8, 342.8)
    scanned = _scanned_delay_margin(model, 420.8, 342.8, 10.0)
    assert not scanned.exact
    assert scanned.delay == pytest.approx(exact.delay, rel=1e-8)
    assert scanned.lower == pytest.approx(exact.lower, rel=1e-8)
    assert _scanned_delay_margin(model, 420.8, 342.8, 10.0, jobs=2) == scanned


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(arms, contacts, st.floats(0.01, 0.15), st.floats(20.0, 2000.0), st.floats(50.0, 5e3),
       st.one_of(st.none(), st.tuples(second_arms, st.sampled_from([1.0, 2.0, 0.5, 1.5]))))
def test_delay_margins_on_random_loops_are_where_the_spectral_count_changes(arm, env, delay, b,
                                                                           k, dual):
    # Zero wrong margins: just below the exact margin the spectral count finds the design
    # stable, just above unstable (both at 1e-6 of the delay), for random single arms and
    # dual arms with commensurate delay ratios.
    delayed = ArmDynamics(arm.inertia, arm.damping, arm.stiffness, delay)
    if dual is None:
        model, ratio = single_arm(delayed, env), 1.0
    else:
        second, ratio = dual
        second = ArmDynamics(second.inertia, second.damping, second.stiffness, delay * ratio)
        model = dual_arm(delayed, second, env.stiffness, coupling_damping=env.damping)
    if root_count(model, b, k).unstable:
        return
    margin = delay_margin(model, b, k)
    assert margin.exact
    if not math.isfinite(margin.delay):
        return
    # The spectral reference's matrix grows with the delay times the loop's rates (a dual arm
    # at a 0.3 s margin needs 2406 x 2406, seconds each): the check keeps to margins below
    # eight times the loop's time scale, which still covers the random delays of 0.01 to 0.15 s.
    if max(margin.delays) * model.frequency_scale > 8.0:
        return

    def delays(t):
        return (t,) if dual is None else (t, ratio * t)

    assert root_count(model, b, k, delays=delays(margin.delay * (1 - 1e-6))).unstable == 0
    assert root_count(model, b, k, delays=delays(margin.delay * (1 + 1e-6))).unstable > 0


TABLE_LOOPS = {
    # (model, dampings): a plain loop, a loop with two stable intervals on some lines, a
    # torque-based loop (every line ends at its stiffness limit), and a dual arm; the dampings
    # unsorted and one repeated, as a user's --damping list may be.
    "plain": (single_arm(ArmDynamics(10.0, 600.0, 8000.0, 0.05), Environment(stiffness=5000.0)),
              [300.0, 1.0, 50.0, 50.0, 2.0, 499.0, 120.0]),
    "two-windows": (single_arm(ArmDynamics(17.56, 292.2, 12165.0, 0.00889),
                               Environment(1.224, 0.0, 40835.0), series_stiffness=19283.0,
                               added_inertia=19.57), list(np.geomspace(20.0, 300.0, 16))),
    "torque": (torque_based(ArmDynamics(3.0, 2.0, 0.0, 0.002), Environment(stiffness=3e4)),
               list(np.geomspace(1.0, 300.0, 30))),
    # No K stable on any line: the franka example's arm with a 60 ms delay.
    "none-stable": (torque_based(ArmDynamics(3.0, 2.0, 0.0, 0.06), Environment(stiffness=5e3)),
                    [10.0, 40.0]),
    "dual": (dual_arm(ArmDynamics(10.0, 600.0, 8000.0, 0.05),
                      ArmDynamics(12.0, 500.0, 9000.0, 0.1), 2e4), [40.0, 700.0]),
}


@pytest.mark.parametrize("name", TABLE_LOOPS)
def test_the_slice_tables_columns_are_its_lines_and_the_spectral_counts(name):
    # The columns a boundary table reports (lowest stable K, stable intervals) come from the
    # table's arrays without an object per line; references: (1) the same table's lines as
    # DampingSlice objects, each merged by _slice from its own crossings and counts, and (2) the
    # spectral count (an independent method): no unstable root inside any stable interval, some
    # between two of them and above a finite one (where the line has no stiffness limit).
    from impedtool.analysis.stability import boundary

    model, dampings = TABLE_LOOPS[name]
    table = _fast_slices(model, np.array(dampings))
    assert isinstance(table, boundary.SliceTable)
    columns = boundary.table_columns(table)
    lines = list(table)
    assert columns == boundary.table_columns(lines)
    for line in lines:
        limit = model.limit_at(line.damping)
        edges = [0.0, *(c.stiffness for c in line.crossings), math.inf if limit is None else limit]
        merged = boundary._slice(line.damping, list(line.crossings), edges, list(line.counts))
        assert merged == line
    if name == "two-windows":
        assert sum(len(intervals) == 2 for intervals in columns[2]) >= 5
    if name == "none-stable":
        assert columns[1] == (None, None) and columns[2] == ((), ())
    b, k, stable = [], [], []
    for damping, intervals in zip(columns[0], columns[2], strict=True):
        for (lo, hi), after in itertools.zip_longest(intervals, intervals[1:]):
            b.append(damping)
            k.append(math.sqrt(lo * hi) if lo > 0 and math.isfinite(hi) else
                     (hi / 2 if lo == 0 and math.isfinite(hi) else 2 * lo + 1.0))
            stable.append(True)
            if math.isfinite(hi) and (after is not None or model.limit_at(damping) is None):
                b.append(damping)
                k.append(math.sqrt(hi * after[0]) if after is not None else 2 * hi)
                stable.append(False)
    for bi, ki, expected in zip(b, k, stable, strict=True):
        assert (root_count(model, bi, ki).unstable == 0) == expected, (bi, ki)


@pytest.mark.parametrize("name", ["plain", "two-windows", "torque"])
def test_the_fallback_finds_what_the_fast_path_finds(name, monkeypatch):
    # Where the carried counts fail their check, every line is searched and counted on its own
    # (damping_slices_direct). Forced here, it must find the same stable intervals as the fast
    # path (to 1e-9 relative): on the two-windows loop, before the fallback was given the grid
    # refined where u jumps, it missed both crossings of 3 of these 16 lines and called every
    # K stable there (the spectral count says 2 unstable roots between them).
    from impedtool.analysis.stability import boundary

    model, dampings = TABLE_LOOPS[name]
    fast = boundary.table_columns(damping_slices(model, dampings))
    monkeypatch.setattr(boundary, "_label_carried", lambda *args: None)
    fallback = boundary.table_columns(damping_slices(model, dampings))
    for found, reference in zip(fallback[2], fast[2], strict=True):
        assert len(found) == len(reference)
        for (lo, hi), (rlo, rhi) in zip(found, reference, strict=True):
            assert lo == pytest.approx(rlo, rel=1e-9, abs=1e-9)
            assert hi == (pytest.approx(rhi, rel=1e-9) if math.isfinite(rhi) else rhi)


PASSAGE_LOOPS = {
    # Loops whose curves pass K = 0 several times over B = 1..3000 N*s/m (5 to 7 intervals of B
    # with different counts below the lowest crossing).
    "testbed, 0.15 s": single_arm(ArmDynamics(10.0, 600.0, 8000.0, 0.15),
                                  Environment(stiffness=8756.35)),
    "mass-spring-damper": single_arm(ArmDynamics(10.0, 600.0, 8000.0, 0.05),
                                     Environment(inertia=1.0, damping=5.0, stiffness=2e4)),
    "dual, unequal": dual_arm(ArmDynamics(10.0, 600.0, 8000.0, 0.05),
                              ArmDynamics(12.0, 500.0, 9000.0, 0.1), 2e4),
}


@pytest.mark.parametrize("name", PASSAGE_LOOPS)
def test_the_lowest_count_carried_across_passages_is_the_direct_count(name, monkeypatch):
    # The count below each line's lowest crossing is counted directly on one interval of B and
    # carried across the passages of the curves through K = 0 by their direction (Re ds/dB).
    # Reference: every interval's own direct count (argument principle, spectral where that is
    # not reliable), as it was computed before; and the carried counts must have held their
    # checks (no interval counted directly beyond the checks).
    from impedtool.analysis.stability import boundary

    model = PASSAGE_LOOPS[name]
    dampings = np.geomspace(1.0, 3000.0, 60)
    omega = boundary._phase_resolved(model, frequency_grid(model, 1.0, damping_max=3000.0))
    curves = boundary._CrossingCurves(model, omega)
    direct_calls = []
    counted = boundary._direct_counts
    monkeypatch.setattr(boundary, "_direct_counts",
                        lambda *args: direct_calls.append(1) or counted(*args))
    table = _fast_slices(model, dampings)
    monkeypatch.undo()
    # One interval counted and at most LOWEST_CHECKS checked: none fell back to counting all.
    assert len(direct_calls) <= 1 + boundary.LOWEST_CHECKS
    passages, _ = curves.stiffness_zero_passages()
    interval = np.searchsorted(passages, dampings)
    assert np.unique(interval).size >= 5
    direct = []
    for i in range(dampings.size):
        _, samples = boundary._gap_samples(model, table.crossings_of(i), float(dampings[i]))
        direct.append(int(boundary._direct_counts(model, dampings[i:i + 1],
                                                  np.array(samples[:1]))[0]))
    assert [line.counts[0] for line in table] == direct
    assert len(set(direct)) >= 3  # the count does change from interval to interval


def test_a_turn_of_the_curve_inside_one_grid_step_is_found():
    # Where B(w) = Im u / w turns between two grid points, a damping between the grid's largest
    # value and the true one meets the curve twice inside one step. A random loop of a
    # hypothesis-like search (series compliance, added inertia, 8.9 ms delay) at B = 237.86
    # N*s/m: the grid saw no crossing and called every K stable; the spectral count (an
    # independent method) finds 2 unstable roots (Re s = +5e-4 rad/s) at K = 74 150 and 90 000
    # N/m, none at 50 000 or 100 000. With the turns found, the line has both crossings.
    model = single_arm(ArmDynamics(17.555448157164733, 292.20492691625526, 12164.589310540654,
                                   0.008887746351825543),
                       Environment(1.2241322232211134, 0.0, 40835.271380571874),
                       series_stiffness=19282.58549174047, added_inertia=19.574957688224433)
    damping = 237.86145633626938
    (line,) = damping_slices(model, [damping])
    (lo, first), (second, hi) = line.stable_intervals
    assert lo == 0.0 and hi == math.inf
    assert first == pytest.approx(59474.85, rel=1e-6) and second == pytest.approx(92444.46, rel=1e-6)
    for k, unstable in ((5e4, 0), (74150.0, 2), (9e4, 2), (1e5, 0)):
        assert root_count(model, damping, k).unstable == unstable


def test_the_fallbacks_spectral_counts_are_reported_and_agree(monkeypatch):
    # Where the argument principle is not reliable the fallback counts a gap spectrally, which
    # can take seconds a gap on a loop with hundreds of unstable roots: each such count is
    # reported to the progress callback (the command line's bar). Forced here for every gap of
    # the plain loop, the spectral counts must give the table the argument principle gives.
    from impedtool.analysis.stability import boundary

    model, dampings = TABLE_LOOPS["plain"]
    reference = boundary.table_columns(damping_slices(model, dampings))
    counted = boundary.argument_counts
    monkeypatch.setattr(boundary, "_label_carried", lambda *args: None)
    monkeypatch.setattr(boundary, "argument_counts", lambda *args: (
        counted(*args)[0], np.zeros(len(args[1]), dtype=bool)))
    reports: list[tuple[int, int]] = []
    table = damping_slices(model, dampings, progress=lambda done, total: reports.append(
        (done, total)))
    gaps = sum(len(line.counts) for line in table)
    assert reports[:gaps] == [(i + 1, gaps) for i in range(gaps)]
    assert reports[-1] == (len(dampings), len(dampings))
    found = boundary.table_columns(table)
    assert found[1] == pytest.approx(reference[1], rel=1e-9)
    assert [len(line) for line in found[2]] == [len(line) for line in reference[2]]
