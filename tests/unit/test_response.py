"""The step responses of `impedtool.analysis.response` against independent references: the
second- and first-order closed forms, the loop simulated by hand (difference equations and the
plant's exact discretisation, written here from the equations of motion), the stability
analysis's characteristic polynomial, and convergence to the continuous loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from impedtool.analysis import response as R
from impedtool.analysis.stability import sampled
from impedtool.core.records import (
    ArmDynamics,
    ContactLoop,
    Controller,
    Environment,
    Impedance,
    ResponseRequirement,
)


def _second_order(t: np.ndarray, zeta: float, wn: float) -> np.ndarray:
    """The unit step response of wn^2 / (s^2 + 2 zeta wn s + wn^2), 0 < zeta < 1."""
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    return 1 - np.exp(-zeta * wn * t) / math.sqrt(1 - zeta**2) * np.sin(wd * t + phi)


def _settling(t: np.ndarray, y: np.ndarray, band: float) -> float:
    outside = np.nonzero(np.abs(y - 1.0) > band)[0]
    return float(t[outside[-1] + 1])


def test_torque_based_second_order_matches_the_closed_form():
    # The case: Lambda 2 kg, D 40 N*s/m, K 800 N/m, 0.1 ms period, no delay:
    # wn = 20 rad/s, zeta = 0.5. Closed form: overshoot exp(-pi zeta / sqrt(1 - zeta^2)),
    # 2 % settling from the closed-form response on a 1 us grid. Tolerances the issue's: 0.5 %
    # relative on the overshoot, 1 ms on the settling time (the sampled loop lags the
    # continuous one by about half a period, 0.05 ms).
    loop = ContactLoop(ArmDynamics(2.0, 0.0, 0.0, 0.0), Environment(),
                       controller=Controller("torque-based", 1e-4))
    response, _ = R.response_of(loop, Impedance(800.0, 40.0), "motion", None, 1.0)
    m = R.measure(response, 2.0)
    zeta, wn = 0.5, 20.0
    overshoot = 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert m.overshoot == pytest.approx(overshoot, rel=5e-3)
    t = np.arange(0, 2.0, 1e-6)
    assert m.settling_time == pytest.approx(_settling(t, _second_order(t, zeta, wn), 0.02),
                                            abs=1e-3)
    assert m.final_value == pytest.approx(1.0, rel=1e-9)
    # Peak time of the closed form: pi / wd.
    assert m.peak_time == pytest.approx(math.pi / (wn * math.sqrt(1 - zeta**2)), abs=2e-4)


def test_ideal_first_order_rise_and_settling_match_the_closed_form():
    # B x' + K x = f: x = f/K (1 - exp(-t/tau)), tau = B/K. Rise 10-90 % is tau ln 9, the 2 %
    # settling time tau ln 50 (exact); the loop is discretised exactly, so only the crossing's
    # interpolation between grid points errs (below 1e-5 s here).
    tau = 10.0 / 100.0
    response, _ = R.response_of(None, Impedance(100.0, 10.0), "disturbance", None, 5.0)
    m = R.measure(response, 2.0)
    assert m.final_value == pytest.approx(5.0 / 100.0, rel=1e-12)
    assert m.rise_time == pytest.approx(tau * math.log(9.0), abs=1e-5)
    assert m.settling_time == pytest.approx(tau * math.log(50.0), abs=1e-5)
    assert m.overshoot == 0.0 and m.oscillations == 0


def _hand_simulation(arm: ArmDynamics, env: Environment, b: float, k: float, h: float,
                     delay: float, steps: int, torque: bool, case: str) -> np.ndarray:
    """The loop written from its equations of motion, one sample at a time: the body
    (J x'' + Bt x' + Kt x = w, w the servo's force Km x_cmd or the commanded wrench, plus the
    external force), held between samples and switching at k h + tau, the controller reading
    its sensors at k h. Returns the sampled output (position or contact force)."""
    j = arm.inertia + env.inertia
    bt = arm.damping + env.damping
    kt = env.stiffness + (0.0 if torque else arm.stiffness)
    A = np.array([[0.0, 1.0], [-kt / j, -bt / j]])
    g = np.array([0.0, 1.0 / j])

    def advance(x: np.ndarray, w: float, t: float) -> np.ndarray:
        if t == 0:
            return x
        block = np.zeros((3, 3))
        block[:2, :2] = A * t
        block[:2, 2] = g * t
        e = expm(block)
        return e[:2, :2] @ x + e[:2, 2] * w

    whole = math.floor(delay / h + 1e-12)
    frac = delay - whole * h
    r = 1.0 if case != "disturbance" else 0.0
    f = 1.0 if case == "disturbance" else 0.0
    commands = [0.0] * (whole + 2)  # u[k-m-1] .. u[k]; zero before the start
    x = np.zeros(2)
    y_filter = 0.0
    out = []
    for _ in range(steps):
        out.append(env.stiffness * x[0] + env.damping * x[1] if case == "contact" else x[0])
        if torque:
            u = k * (r - x[0]) - b * x[1]
        else:
            sensed = env.stiffness * x[0] + env.damping * x[1] - f
            y_filter = (b * y_filter + h * sensed) / (b + h * k)
            u = r - y_filter
        commands.append(u)
        commands.pop(0)
        old, new = commands[0], commands[1]  # u[k-m-1], u[k-m]
        gain = 1.0 if torque else arm.stiffness
        x = advance(x, gain * old + f, frac)
        x = advance(x, gain * new + f, h - frac)
    return np.array(out)


@pytest.mark.parametrize(("torque", "case", "delay"), [
    (False, "contact", 0.1), (False, "motion", 0.1), (False, "disturbance", 0.09),
    (True, "contact", 0.0045), (True, "disturbance", 0.004)])
def test_sampled_loop_equals_its_hand_simulation_at_every_sample(torque, case, delay):
    # The testbed's position-based loop (30 ms, a delay of 3 1/3 samples: the fractional part
    # switches the held input within the period) and a torque-based arm at 1 ms: the module's
    # samples equal the hand simulation to 1e-9 of the response's scale.
    if torque:
        arm, h, b, k = ArmDynamics(3.0, 5.0, 0.0, delay), 1e-3, 60.0, 800.0
        env = Environment(0.0, 10.0, 2e4)
    else:
        arm, h, b, k = ArmDynamics(10.0, 600.0, 8000.0, delay), 0.03, 525.4, 525.4
        env = Environment(0.0, 5.0, 8756.0)
    loop = ContactLoop(arm, env, controller=Controller(
        "torque-based" if torque else "position-based", h))
    system = R.closed_loop(loop, Impedance(k, b), case, env)
    assert system.substeps == 1
    response = R.step_response(system, case, 1.0)
    steps = min(response.time.size, 600)
    expected = _hand_simulation(arm, env if case == "contact" else Environment(), b, k, h,
                                delay, steps, torque, case)
    scale = np.max(np.abs(expected))
    np.testing.assert_allclose(response.value[:steps], expected, rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("torque", [False, True])
def test_closed_loop_poles_are_the_stability_polynomials_roots(torque):
    # The response's transition matrix and the stability analysis's p(z) = P0 + B PB + K PK
    # are built apart; their spectral radii agree to 1e-9.
    if torque:
        loop = ContactLoop(ArmDynamics(3.0, 5.0, 0.0, 0.0045), Environment(0.0, 10.0, 2e4),
                           controller=Controller("torque-based", 1e-3))
        b, k = 60.0, 800.0
    else:
        loop = ContactLoop(ArmDynamics(10.0, 600.0, 8000.0, 0.1), Environment(0.0, 0.0, 8756.0),
                           controller=Controller("position-based", 0.03))
        b, k = 525.4, 525.4
    system = R.closed_loop(loop, Impedance(k, b), "contact")
    roots = np.roots(np.trim_zeros(sampled.polynomials(loop, loop.arm.delay).at(b, k), "f"))
    assert system.spectral_radius == pytest.approx(float(np.max(np.abs(roots))), rel=1e-9)


def test_sampled_loop_converges_to_the_continuous_loop_as_the_period_shrinks():
    # The torque-based loop with no delay: the continuous closed loop is discretised exactly;
    # the sampled loop's hold lags it by about half a period, so its error halves with the
    # period (first order).
    arm = ArmDynamics(2.0, 1.0, 0.0, 0.0)
    imp = Impedance(800.0, 10.0)
    exact, _ = R.response_of(ContactLoop(arm, Environment(), controller=Controller(
        "torque-based")), imp, "motion", None, 1.0)
    errors = []
    for h in (4e-3, 2e-3, 1e-3):
        got, _ = R.response_of(ContactLoop(arm, Environment(), controller=Controller(
            "torque-based", h)), imp, "motion", None, 1.0)
        errors.append(abs(R.measure(got, 2.0).overshoot - R.measure(exact, 2.0).overshoot))
    assert errors[0] > errors[1] > errors[2]
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.15)
    assert errors[1] / errors[2] == pytest.approx(2.0, rel=0.15)


def test_continuous_delay_stand_in_converges_at_second_order():
    # The continuous loop with a delay is a digital loop of period T/64 with the hold's mean lag
    # h/2 taken off the delay. Against the same construction at T/512: at T/64 its overshoot
    # is within 1e-3 of the error the uncompensated hold makes (0.11 percent points, first
    # order), and from T/128 to T/256 its error falls by more than 3 (second order: 4).
    arm = ArmDynamics(2.0, 1.0, 0.0, 0.01)
    imp = Impedance(800.0, 30.0)
    loop = ContactLoop(arm, Environment(), controller=Controller("torque-based"))

    def overshoot(steps: int, compensated: bool = True) -> float:
        h = arm.delay / steps
        system = R._sampled_loop(R._free_space(loop), imp, h,
                                 arm.delay - (h / 2 if compensated else 0.0), "tustin", 1, "")
        return float(R.measure(R.step_response(system, "motion", 1.0), 2.0).overshoot)

    fine = overshoot(512)
    uncompensated = abs(overshoot(64, compensated=False) - fine)
    assert abs(overshoot(64) - fine) < 1e-3 * uncompensated
    assert abs(overshoot(128) - fine) / abs(overshoot(256) - fine) > 3.0
    base = R.closed_loop(loop, imp, "motion")
    assert "continuous with delay" in base.description
    assert R.measure(R.step_response(base, "motion", 1.0), 2.0).overshoot == pytest.approx(
        overshoot(64), rel=1e-12)


def test_unstable_loop_fails_every_bound_with_its_radius():
    loop = ContactLoop(ArmDynamics(8.0, 400.0, 2e4, 0.03), Environment(0.0, 0.0, 1e4),
                       controller=Controller("position-based", 0.03))
    req = ResponseRequirement("contact", settling_time=5.0)
    found = R.case_response(loop, Impedance(500.0, 100.0), req, 0.01, "", [(loop.environment,
                            {})], 50.0, "N", "force")
    assert found.passed is False
    assert "unstable" in found.problems[0] and found.final_value is None
    # Spectral radius 1.40 per period: the insertion loop test's figure (test_insertion_loop).
    radius = float(found.problems[0].split("spectral radius ")[1].split()[0])
    assert radius == pytest.approx(1.40, abs=0.005)


def test_oscillations_count_crossings_beyond_the_band():
    # zeta = 0.2: the extremes after the peak are 52.7 %, -27.9 %, 14.7 %, -7.8 %, 4.1 %,
    # -2.2 %, 1.2 % of the final value (each exp(-pi zeta / sqrt(1 - zeta^2)) of the last):
    # beyond the 2 % band from the 52.7 % peak to -2.2 %, 5 crossings; beyond 5 %, 3.
    wn, zeta = 10.0, 0.2
    imp = Impedance(wn**2, 2 * zeta * wn, 1.0)
    response, _ = R.response_of(None, imp, "motion", None, 1.0)
    assert R.measure(response, 2.0).oscillations == 5
    assert R.measure(response, 5.0).oscillations == 3


@pytest.mark.parametrize("torque", [False, True])
def test_block_samples_equal_python_controls_step_response(torque):
    # Two methods on one discrete system: the block powers and python-control's
    # step_response (scipy's dlsim, a sample at a time), to 1e-12 of the peak.
    if torque:
        loop = ContactLoop(ArmDynamics(3.0, 2.0, 0.0, 1e-3), Environment(stiffness=5000.0),
                           controller=Controller("torque-based", 1e-3))
        imp = Impedance(400.0, 40.0)
    else:
        loop = ContactLoop(ArmDynamics(10.0, 600.0, 8000.0, 0.1), Environment(stiffness=8756.35),
                           controller=Controller("position-based", 0.03))
        imp = Impedance(525.4, 525.4)
    system = R.closed_loop(loop, imp, "contact", horizon=2.0)
    ours = R.step_response(system, "contact", 1.0)
    theirs = R.step_response(system, "contact", 1.0, method="python-control")
    scale = float(np.max(np.abs(theirs.value)))
    np.testing.assert_allclose(ours.value, theirs.value, rtol=0, atol=1e-12 * scale)
    assert ours.final_value == theirs.final_value
