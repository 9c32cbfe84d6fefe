"""The simulated peg run by the spec's controller loop (position-based, sampled, delayed)
against the sampled-data stability analysis and an explicit one-axis simulation.

References: the closed loop's one-period state matrix of tests/unit/test_sampled.py (written
from the controller's update as it runs, independently of impedtool's polynomials); a
one-axis arm pushing a unilateral spring, integrated explicitly at 0.1 ms in plain Python.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from impedtool.analysis.insertion import (
    InsertionOutcome,
    PegTask,
    Trajectory,
    loop_step,
    simulate,
)
from impedtool.core.records import ArmDynamics, ContactLoop, Controller, Environment, Impedance
from tests.unit.test_sampled import spectral_radius

ARM = ArmDynamics(8.0, 400.0, 20000.0, 0.03)
"""The new user's arm of issue 24: 8 kg, 400 N*s/m, 20 kN/m, 30 ms delay."""
PERIOD = 0.03
SEAT = 1e4
"""The environment's stiffness (N/m): the seated peg's two tip corners are half of it each."""
PRELOAD = 10.0
"""N: the impedance's push on the slot's bottom once the reference has stopped."""


def seated(damping: float, stiffness: float, duration: float | None = None
           ) -> tuple[InsertionOutcome, Trajectory]:
    """A light peg lowered at 2 mm/s onto the bottom of a wide frictionless slot (no wall and
    no chamfer touched), by the sampled position-based loop, pushing PRELOAD at the end."""
    final = 0.03 + PRELOAD / stiffness + PRELOAD / ARM.stiffness + PRELOAD / SEAT
    task = PegTask.of(chamfer_angle=math.radians(45), friction=0.0,
                      lateral_misalignment=-0.0025, chamfer_end_depth=0.002,
                      slot_end_depth=0.03, reference_final_depth=final, clearance=0.005,
                      insertion_speed=0.002, hold_time=5.0, contact_stiffness=SEAT / 2,
                      contact_damping=0.0, peg_mass=1e-6, start_height=-0.0299)
    return simulate(task, Impedance(200.0, damping), Impedance(stiffness, damping),
                    Impedance(1000.0, 50.0), ARM, duration, record_every=1,
                    controller=Controller(sample_period=PERIOD))


@pytest.mark.parametrize("damping", [100.0, 150.0, 250.0, 300.0, 500.0])
def test_the_seated_loop_is_unstable_where_the_sampled_analysis_says(damping: float) -> None:
    # K = 500 N/m: at 30 ms the state matrix's spectral radius crosses 1 between B = 150 and
    # 250 N*s/m (K_min 2177 N/m at B = 187 in `impedtool stability` on the spec).
    radius = spectral_radius(ContactLoop(ARM, Environment(0.0, 0.0, SEAT),
                                         controller=Controller(sample_period=PERIOD)),
                             ARM.delay, damping, 500.0)
    assert abs(radius - 1.0) > 0.02, "too near the boundary to compare"
    outcome, _ = seated(damping, 500.0)
    assert outcome.unstable == (radius >= 1.0), (damping, radius, outcome.decided_by)


def explicit_seat(damping: float, stiffness: float, duration: float, dt: float = 1e-4
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The same loop on one axis in plain Python: the arm J x'' + B_a x' + K_a (x - u) = -F,
    F = Ke max(x - 0.03, 0), u = reference - y held over each period, the filter
    B (y[k] - y[k-1]) / h + K y[k] = F read ARM.delay earlier; explicit Euler at 0.1 ms."""
    final = 0.03 + PRELOAD / stiffness + PRELOAD / ARM.stiffness + PRELOAD / SEAT
    per_sample, late = round(PERIOD / dt), round(ARM.delay / dt)
    x, v, y, command = 0.0299, 0.0, 0.0, 0.0299
    readings = [0.0] * (late + 1)
    head = 0
    times, forces = [], []
    for step in range(round(duration / dt)):
        t = step * dt
        reference = min(0.0299 + 0.002 * t, final)
        if step % per_sample == 0:
            y = (damping * y + PERIOD * readings[head]) / (damping + PERIOD * stiffness)
            command = reference - y
        force = SEAT * (x - 0.03) if x > 0.03 else 0.0
        v += dt * (ARM.stiffness * (command - x) - ARM.damping * v - force) / ARM.inertia
        x += dt * v
        readings[head] = SEAT * (x - 0.03) if x > 0.03 else 0.0
        head = (head + 1) % (late + 1)
        times.append(t)
        forces.append(force)
    return np.array(times), np.array(forces)


def test_the_seated_loop_force_follows_the_explicit_one_axis_reference() -> None:
    # B = 300, K = 500 (stable): the contact force while the reference pushes and after,
    # within 2 % of the larger one plus 0.05 N at each second (the implicit 1 ms step
    # against the explicit 0.1 ms one).
    _, trajectory = seated(300.0, 500.0, duration=14.0)
    times, forces = explicit_seat(300.0, 500.0, 14.0)
    for t in range(1, 15):
        simulated = -float(np.interp(t - 0.005, trajectory.t, trajectory.contact_depth))
        expected = float(np.interp(t - 0.005, times, forces))
        assert simulated == pytest.approx(expected, rel=0.02, abs=0.05), t
    assert forces[-1] == pytest.approx(PRELOAD, rel=1e-3)


def test_the_step_divides_the_controller_period() -> None:
    # 30 ms at 1 ms: 30 steps; 2.5 ms: 3 steps of 0.8333 ms; none: the step as asked.
    assert loop_step(1e-3, Controller(sample_period=0.03)) == pytest.approx((1e-3, 30))
    step, count = loop_step(1e-3, Controller(sample_period=0.0025))
    assert count == 3 and step == pytest.approx(0.0025 / 3, rel=1e-12)
    assert loop_step(1e-3, None) == (1e-3, 1)


TORQUE_ARM = ArmDynamics(3.0, 5.0, 0.0, 0.004)
"""A torque-controlled arm (3 kg, 5 N*s/m of its own, no servo spring), 4 ms late."""
TORQUE = Controller("torque-based", 0.002)


@pytest.mark.parametrize(("damping", "stiffness"), [(50.0, 3000.0), (50.0, 40000.0),
                                                     (300.0, 2000.0), (1000.0, 2000.0)])
def test_the_seated_torque_loop_is_unstable_where_the_sampled_analysis_says(
        damping: float, stiffness: float) -> None:
    # u = -(K (x - x_ref) + D v) from the position and velocity read 4 ms late, every 2 ms, on
    # a 20 kN/m seat: the state matrix's spectral radius 0.987, 1.044, 0.818 and 1.040.
    seat = 2e4
    radius = spectral_radius(ContactLoop(TORQUE_ARM, Environment(0.0, 0.0, seat),
                                         controller=TORQUE), TORQUE_ARM.delay, damping, stiffness)
    assert abs(radius - 1.0) > 0.01, "too near the boundary to compare"
    final = 0.03 + PRELOAD / stiffness + PRELOAD / seat
    task = PegTask.of(chamfer_angle=math.radians(45), friction=0.0,
                      lateral_misalignment=-0.0025, chamfer_end_depth=0.002,
                      slot_end_depth=0.03, reference_final_depth=final, clearance=0.005,
                      insertion_speed=0.002, hold_time=3.0, contact_stiffness=seat / 2,
                      contact_damping=0.0, peg_mass=1e-6, start_height=-0.0299)
    outcome, trajectory = simulate(task, Impedance(200.0, damping),
                                   Impedance(stiffness, damping), Impedance(1000.0, 50.0),
                                   TORQUE_ARM, controller=TORQUE)
    assert outcome.unstable == (radius >= 1.0), (radius, outcome.decided_by)
    if not outcome.unstable:  # at rest on the seat, pushing what the impedance asks
        assert -trajectory.contact_depth[-1] == pytest.approx(PRELOAD, rel=1e-6)
