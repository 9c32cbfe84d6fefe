"""Sampled-data stability against an independent method.

The reference here is written separately from :mod:`impedtool.analysis.stability.sampled`: the closed
loop as one state matrix in the physical states (x, xdot), the delay line and the filter state,
built step by step from the controller's update, its spectral radius computed by
``numpy.linalg.eigvals``, and K_min (or the upper edge) found by bisection on K. The tool
instead builds a companion form, the characteristic polynomial in z by the determinant lemma,
and the crossings from unit-circle roots; agreement to 1e-6 relative is the issue's target.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import expm

from impedtool.analysis.stability import sampled
from impedtool.analysis.stability.boundary import damping_slices
from impedtool.analysis.stability.models import contact_model
from impedtool.core.records import ArmDynamics, ContactLoop, Controller, Environment


def _hold(A: np.ndarray, b: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n] = A * t, b * t
    E = expm(M)
    return E[:n, :n], E[:n, n]


def reference_matrix(loop: ContactLoop, delay: float, damping: float, stiffness: float
                     ) -> np.ndarray:
    """The closed loop's one-period state map; state (x, xdot, u[k-1], ..., u[k-m-1], y[k-1],
    F[k-1]), each row written from the controller's update as it runs."""
    arm, env, ctl = loop.arm, loop.environment, loop.controller
    h = ctl.sample_period
    assert h is not None
    mass, fric = arm.inertia + env.inertia, arm.damping + env.damping
    if ctl.torque_based:
        gain, stiff = 1.0, env.stiffness
    else:
        gain, stiff = arm.stiffness, arm.stiffness + env.stiffness
    A = np.array([[0.0, 1.0], [-stiff / mass, -fric / mass]])
    bvec = np.array([0.0, gain / mass])
    m = math.floor(delay / h + 1e-12)
    tau = delay - m * h
    if tau < 1e-12 * h:
        tau = 0.0
    phi_a, g_a = _hold(A, bvec, h - tau)
    phi_b, g_b = _hold(A, bvec, tau)
    phi, g0, g1 = phi_a @ phi_b, g_a, phi_a @ g_b
    n = 2 + (m + 1) + 2
    eye = np.eye(n)
    y_slot, f_slot = n - 2, n - 1

    def u_past(j: int) -> np.ndarray:  # u[k - j], j = 1 .. m + 1
        return eye[2 + j - 1]

    # The sensed force, read before the held input switches (it sees u[k-m-1]):
    # F = Ke x + Be xd + Je xdd.
    force = (env.stiffness * eye[0] + env.damping * eye[1]
             + env.inertia * (A[1, 0] * eye[0] + A[1, 1] * eye[1] + bvec[1] * u_past(m + 1)))
    y_now = np.zeros(n)
    if ctl.torque_based:
        u_now = -(stiffness * eye[0] + damping * eye[1])
    else:
        if ctl.filter == "tustin":
            # (2B/h)(y - y1) + K (y + y1) = F + F1
            c = 2.0 * damping / h
            y_now = ((c - stiffness) * eye[y_slot] + force + eye[f_slot]) / (c + stiffness)
        else:
            # (B/h)(y - y1) + K y = F
            y_now = (damping / h * eye[y_slot] + force) / (damping / h + stiffness)
        u_now = -y_now
    S = np.zeros((n, n))
    u_m = u_now if m == 0 else u_past(m)
    S[:2] = np.hstack([phi, np.zeros((2, n - 2))]) + np.outer(g0, u_m) + np.outer(
        g1, u_past(m + 1))
    S[2] = u_now
    for j in range(2, m + 2):
        S[2 + j - 1] = u_past(j - 1)
    S[y_slot] = y_now
    S[f_slot] = force
    return S


def spectral_radius(loop: ContactLoop, delay: float, b: float, k: float) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(reference_matrix(loop, delay, b, k)))))


def bisect_edge(loop: ContactLoop, delay: float, b: float, lo: float, hi: float) -> float:
    """The K in [lo, hi] where stability changes, by bisection on the reference."""
    s_lo = spectral_radius(loop, delay, b, lo) < 1.0
    assert s_lo != (spectral_radius(loop, delay, b, hi) < 1.0), "no change in the bracket"
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if (spectral_radius(loop, delay, b, mid) < 1.0) == s_lo:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * hi:
            break
    return 0.5 * (lo + hi)


def _random_position_loop(rng: np.random.Generator, filter_name: str) -> tuple[ContactLoop, float,
                                                                               float]:
    h = float(rng.uniform(0.002, 0.03))
    whole = int(rng.integers(0, 4))
    frac = float(rng.choice([0.0, rng.uniform(0.05, 0.95)]))
    arm = ArmDynamics(float(rng.uniform(2, 20)), float(rng.uniform(100, 800)),
                      float(rng.uniform(2000, 2e4)), 0.0)
    env = Environment(float(rng.choice([0.0, rng.uniform(0.1, 3.0)])),
                      float(rng.uniform(0, 100)), float(rng.uniform(1000, 2e4)))
    loop = ContactLoop(arm, env, controller=Controller(sample_period=h, filter=filter_name))
    return loop, (whole + frac) * h, float(rng.uniform(10, 400))


def _assert_verdicts_agree(loop: ContactLoop, delay: float, b: float,
                           intervals: tuple[tuple[float, float], ...],
                           rng: np.random.Generator) -> None:
    """At random K from 1 to 1e6 N/m the tool's intervals and the reference agree (points
    within 1e-6 of an edge excepted)."""
    edges = [e for iv in intervals for e in iv if math.isfinite(e)]
    for k in np.exp(rng.uniform(0.0, math.log(1e6), 12)):
        if any(abs(k - e) <= 1e-6 * e for e in edges):
            continue
        tool = any(lo <= k < hi for lo, hi in intervals)
        assert tool == (spectral_radius(loop, delay, b, float(k)) < 1.0), (loop, delay, b, k)


@pytest.mark.parametrize("filter_name", ["backward-euler", "tustin"])
def test_sampled_stiffness_min_matches_independent_bisection(filter_name: str) -> None:
    """K_min of the sampled position-based loop against the state-matrix bisection, 1e-6 rel.,
    on random arms, environments (with inertia: a force with feedthrough), periods and whole
    and fractional delays."""
    rng = np.random.default_rng(20261213 if filter_name == "backward-euler" else 7)
    compared = 0
    for _ in range(100):
        loop, delay, b = _random_position_loop(rng, filter_name)
        poly = sampled.polynomials(loop, delay)
        (slice_,) = sampled.damping_slices(poly, [b])
        _assert_verdicts_agree(loop, delay, b, slice_.stable_intervals, rng)
        k_min = slice_.stiffness_min
        if k_min is None or k_min == 0 or k_min > 1e8:
            # No physical stiffness is stable, or every one is: nothing to compare.
            continue
        edge = bisect_edge(loop, delay, b, 0.5 * k_min, 1.5 * k_min) if spectral_radius(
            loop, delay, b, 1.5 * k_min) < 1 else None
        if edge is None:
            continue
        assert edge == pytest.approx(k_min, rel=1e-6)
        compared += 1
    assert compared >= 20


def test_torque_based_upper_edge_matches_independent_bisection() -> None:
    """The torque-based loop (u = -(K x + D v), sampled, delayed) is stable for K in [0, K_hi):
    K_hi against the state-matrix bisection, 1e-6 relative, whole and fractional delays."""
    rng = np.random.default_rng(99)
    compared = 0
    for _ in range(40):
        h = float(rng.uniform(0.0005, 0.004))
        delay = h * (int(rng.integers(0, 4)) + float(rng.choice([0.0, rng.uniform(0.1, 0.9)])))
        arm = ArmDynamics(float(rng.uniform(1, 10)), float(rng.uniform(0, 20)), 0.0, 0.0)
        env = Environment(0.0, float(rng.uniform(0, 20)), float(rng.uniform(0, 5000)))
        loop = ContactLoop(arm, env, controller=Controller("torque-based", h))
        d = float(rng.uniform(5, 100))
        (slice_,) = sampled.damping_slices(sampled.polynomials(loop, delay), [d])
        _assert_verdicts_agree(loop, delay, d, slice_.stable_intervals, rng)
        if not slice_.stable_intervals:
            continue
        lo, hi = slice_.stable_intervals[0]
        if math.isinf(hi):
            continue
        edge = bisect_edge(loop, delay, d, 0.5 * (lo + hi), 1.5 * hi)
        assert edge == pytest.approx(hi, rel=1e-6)
        compared += 1
    assert compared >= 20


def test_sampled_boundary_converges_to_continuous() -> None:
    """As h -> 0 (delay fixed, so ever more samples) the sampled K_min tends to the continuous
    one; the error shrinks about in proportion to h (the hold's h/2 extra lag)."""
    arm, env = ArmDynamics(10.0, 600.0, 8000.0, 0.0), Environment(0.0, 0.0, 8756.35)
    delay, b = 0.03, 40.0
    cont = damping_slices(contact_model(ContactLoop(arm, env)).with_delays((delay,)), [b])[0]
    assert cont.stiffness_min is not None and cont.stiffness_min > 0
    errors = []
    for h in (0.01, 0.003, 0.001, 0.0003):
        loop = ContactLoop(arm, env, controller=Controller(sample_period=h))
        k = sampled.damping_slices(sampled.polynomials(loop, delay), [b])[0].stiffness_min
        assert k is not None
        errors.append(abs(k - cont.stiffness_min) / cont.stiffness_min)
    assert all(later < earlier for earlier, later in itertools.pairwise(errors))
    assert errors[-1] < 0.01


def test_testbed_at_30_ms_moves_the_boundary_as_the_issue_measured() -> None:
    """Report section 3's 30 ms controller with the 0.09 s delay as 3 samples against the spring
    fixture: the sampled K_min is 2 % below the continuous one at B = 20 N*s/m and 14 % at 150
    (issue 10's figures, from an analysis made separately)."""
    arm, env = ArmDynamics(10.0, 600.0, 8000.0, 0.09), Environment(0.0, 0.0, 8756.35)
    loop = ContactLoop(arm, env, controller=Controller(sample_period=0.03))
    poly = sampled.polynomials(loop, 0.09)
    cont = damping_slices(contact_model(loop).with_delays((0.09,)), [20.0, 150.0])
    for (s, c), expected in zip(zip(sampled.damping_slices(poly, [20.0, 150.0]), cont,
                                    strict=True), (0.025, 0.141), strict=True):
        assert s.stiffness_min is not None and c.stiffness_min is not None
        assert 1 - s.stiffness_min / c.stiffness_min == pytest.approx(expected, abs=0.005)


def test_torque_based_continuous_and_sampled_agree_as_h_shrinks() -> None:
    """Two separate methods for the torque-based loop: the continuous D-subdivision of
    (Lambda s^2 + Bm s + Ze) + (D s + K) e^{-sT} and the sampled polynomial at h -> 0 give the
    same upper stiffness edge in the limit (the hold adds about h/2 of lag: within 0.3 %
    at h = T/200, the error shrinking with h)."""
    arm, env = ArmDynamics(3.0, 5.0, 0.0, 0.0), Environment(0.0, 0.0, 2000.0)
    delay, d = 0.004, 30.0
    torque = Controller("torque-based")
    cont = damping_slices(contact_model(ContactLoop(arm, env, controller=torque))
                          .with_delays((delay,)), [d])[0]
    assert len(cont.stable_intervals) == 1 and math.isfinite(cont.stable_intervals[0][1])
    k_hi = cont.stable_intervals[0][1]
    errors = []
    for samples in (10, 50, 200):
        loop = ContactLoop(arm, env, controller=replace(torque, sample_period=delay / samples))
        (s,) = sampled.damping_slices(sampled.polynomials(loop, delay), [d])
        errors.append(abs(s.stable_intervals[0][1] / k_hi - 1))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.003


@pytest.mark.parametrize("filter_name", ["backward-euler", "tustin"])
def test_sampled_delay_margin_against_the_reference_state_matrix(filter_name: str) -> None:
    """The sampled delay margin of designs on random loops: the reference loop is stable at
    every delay on a grid of h/40 below it and unstable just above it (the delay entering the
    reference's hold exactly, fractional part included). The scan tests its delays in batches
    (:func:`sampled._stable_at_delays`), the reference one state matrix at a time."""
    rng = np.random.default_rng(5)
    judged = 0
    for _ in range(12):
        loop, _, b = _random_position_loop(rng, filter_name)
        h = loop.controller.sample_period
        assert h is not None
        poly = sampled.polynomials(loop, 0.0)
        (slice_,) = sampled.damping_slices(poly, [b])
        if not slice_.stable_intervals:
            continue
        lo, hi = slice_.stable_intervals[0]
        k = 2.0 * lo if lo > 0 else 0.5 * min(hi, 5000.0)
        margin = sampled.delay_margin(loop, b, k, 40 * h)
        if not math.isfinite(margin.delay) or margin.delay == 0:
            continue
        below = np.arange(0.0, margin.delay * (1 - 1e-6), h / 40)
        assert all(spectral_radius(loop, t, b, k) < 1.0 for t in below)
        assert spectral_radius(loop, margin.delay * (1 + 1e-6), b, k) >= 1.0 - 1e-9
        judged += 1
    assert judged >= 5


def test_schur_cohn_agrees_with_the_roots() -> None:
    """The delay-margin scan's O(n^2) stability test against numpy's roots, on polynomials with
    known roots up to degree 200 (roots kept 1e-6 away from the circle)."""
    rng = np.random.default_rng(3)
    for n in (1, 3, 10, 40, 100):
        for _ in range(100):
            half = rng.uniform(0.2, 1.1, n) * np.exp(1j * rng.uniform(0, math.pi, n))
            roots = np.concatenate([half, half.conj()])
            if np.min(np.abs(np.abs(roots) - 1.0)) < 1e-6:
                continue
            assert sampled.schur_stable(np.real(np.poly(roots))) == bool(
                np.all(np.abs(roots) < 1.0))


@pytest.mark.parametrize("filter_name", ["backward-euler", "tustin"])
def test_the_batched_delay_scan_equals_each_delays_own_polynomial(filter_name: str) -> None:
    """The scan's rows z^(M - m) (z^(m+1) L + Q), built for a whole batch of delays (the
    fractions' hold integrals by one batched exponential), against :func:`sampled.polynomials`
    built at each delay on its own (scipy's expm, one matrix at a time): the same coefficients
    to 1e-14 and the same Schur-Cohn verdict, on random position-based loops at random delays
    (whole samples and fractions), dampings and stiffnesses."""
    rng = np.random.default_rng(11)
    unstable = stable = 0
    for _ in range(20):
        loop, _, b = _random_position_loop(rng, filter_name)
        h = loop.controller.sample_period
        assert h is not None
        k = float(rng.uniform(100, 3e4))
        delays = np.sort(rng.uniform(0.0, 12 * h, 10))
        batched = sampled._stable_at_delays(loop, b, k, delays)
        for t, verdict in zip(delays, batched, strict=True):
            own = sampled.polynomials(loop, float(t)).at(b, k)
            whole, frac = sampled.split_delay(float(t), h)
            numerators = sampled._numerator_rows(
                loop, *sampled._fraction_gammas(loop, np.array([frac])))
            lead, (q,) = sampled._scan_rows(loop, b, k, numerators)
            row = np.zeros(lead.size + whole + 1)
            row[:lead.size] = lead
            row[whole:whole + q.size] += q
            own, row = np.trim_zeros(own, "f"), np.trim_zeros(row, "f")
            assert own.size == row.size
            assert np.max(np.abs(own - row)) <= 1e-14 * np.max(np.abs(own))
            assert bool(verdict) == sampled.schur_stable(own)
            stable += bool(verdict)
            unstable += not verdict
    assert stable > 20 and unstable > 20  # both verdicts met
