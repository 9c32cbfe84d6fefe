"""The insertion's interface force as a wrist sensor reads it, at every simulation step, and
completion judged on the geometry (issue 38's user case: a 12 mm, 10 g peg on a 20 kg
position-based arm at 250 Hz with an 8 ms delay, inserted at 50 mm/s from 30 mm above)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from impedtool.analysis.insertion import (
    PegTask,
    Trajectory,
    _outcome,
    completion_tolerance,
    simulate,
)
from impedtool.core.records import ArmDynamics, Controller, Impedance

ARM = ArmDynamics(inertia=20.0, damping=2640.0, stiffness=177e3, delay=0.008)
CONTROL = Controller("position-based", sample_period=0.004)
LATERAL, INSERTION = Impedance(500.0, 3000.0), Impedance(2000.0, 3000.0)
ROTATION = Impedance(50.0, 1.0)


def _task(speed: float = 0.05, mass: float = 0.01) -> PegTask:
    return PegTask.of(chamfer_angle=np.pi / 4, friction=0.2, lateral_misalignment=0.001,
                      chamfer_end_depth=0.0015, slot_end_depth=0.02,
                      reference_final_depth=0.025, peg_width=0.012, peg_length=0.04,
                      peg_mass=mass, peg_rotational_inertia=2e-6, clearance=6e-5,
                      insertion_speed=speed, start_height=0.03, hold_time=2.0,
                      contact_stiffness=1e5)


def _run(task: PegTask, duration: float | None = None):
    return simulate(task, LATERAL, INSERTION, ROTATION, ARM, duration=duration,
                    controller=CONTROL)


def _free(traj: Trajectory) -> np.ndarray:
    """The steps with no contact, away from the run's first and last (second differences)."""
    free = traj.contacts == 0
    free[:1] = free[-1:] = False
    return np.nonzero(free)[0]


@pytest.mark.parametrize("mass", [0.01, 0.0])
def test_the_free_motion_wrist_force_is_the_pegs_m_a(mass):
    """Reference: the peg's acceleration from its recorded depths, (d[k+1] - 2 d[k] + d[k-1]) /
    dt^2 (semi-implicit Euler's), times its mass, to 1e-6 N; 0 for a massless peg."""
    outcome, traj = _run(_task(mass=mass))
    dt = float(traj.t[1] - traj.t[0])
    assert dt == pytest.approx(1e-3)  # the records are every step
    k = _free(traj)
    assert k.size > 500  # 30 mm at 50 mm/s in free motion
    acceleration = (traj.depth[k + 1] - 2 * traj.depth[k] + traj.depth[k - 1]) / dt**2
    assert np.max(np.abs(traj.interface_depth[k] - mass * acceleration)) <= 1e-6
    lateral = (traj.lateral[k + 1] - 2 * traj.lateral[k] + traj.lateral[k - 1]) / dt**2
    assert np.max(np.abs(traj.interface_lateral[k] - mass * lateral)) <= 1e-6
    # The verdict's peak comes from the contact, not from the arm moving in free air: the
    # servo's own effort there is tens of newtons (the 20 kg arm, 2640 N*s/m, at 50 mm/s).
    in_contact = traj.contacts > 0
    assert outcome.peak_force["insertion"] == pytest.approx(
        float(np.max(np.abs(traj.interface_depth[in_contact]))), rel=1e-12)
    assert float(np.max(np.abs(traj.interface_depth[k]))) < 0.05


def test_the_slide_chatter_is_the_controllers_hold():
    """At 5 mm/s the free-motion reading oscillates at the controller's rate 1/T = 250 Hz (the
    zero-order hold steps the command once a period, and the peg's acceleration with it) with
    the peg's share of it: below a millinewton for a 10 g peg."""
    _, traj = _run(_task(speed=0.005), duration=3.0)
    k = _free(traj)
    k = k[k > 500]  # past the start's transient
    swing = traj.interface_depth[k] - np.mean(traj.interface_depth[k])
    dt = float(traj.t[1] - traj.t[0])
    frequencies = np.fft.rfftfreq(swing.size, dt)
    dominant = frequencies[1 + np.argmax(np.abs(np.fft.rfft(swing))[1:])]
    assert dominant == pytest.approx(1 / CONTROL.sample_period, abs=2 / (swing.size * dt))
    assert 0 < np.max(np.abs(swing)) < 1e-3


def _stopped_at(task: PegTask, depth: float) -> Trajectory:
    """A peg that came to rest at ``depth`` (m) with the reference still pushing."""
    t = np.linspace(0.0, 20.0, 2001)
    final = np.full_like(t, depth)
    zero = np.zeros_like(t)
    return Trajectory(t, zero, final, zero, zero, np.full_like(t, task.geometry.reference_final_depth),
                      zero, zero, zero, zero, zero, np.zeros(t.size, dtype=int))


def test_completion_is_judged_on_the_remaining_depth():
    """Issue 38: with the reference only 0.05 mm past the slot's end, a peg stopped 0.02 mm short
    of it is not inserted; with the shipped 30 mm past it, the same 0.02 mm short is."""
    close = _task()
    close = replace(close, geometry=replace(close.geometry, reference_final_depth=0.02005))
    assert completion_tolerance(close) == pytest.approx(0.1 * 0.05e-3)
    assert not _outcome(close, _stopped_at(close, 0.02 - 0.02e-3), False).success
    assert _outcome(close, _stopped_at(close, 0.02 - 0.004e-3), False).success
    far = replace(close, geometry=replace(close.geometry, reference_final_depth=0.05))
    assert completion_tolerance(far) == pytest.approx(0.25 * 6e-5 + 1e-4)
    outcome = _outcome(far, _stopped_at(far, 0.02 - 0.02e-3), False)
    assert outcome.success
    assert "Z_E = 20 mm within 0.115 mm" in outcome.decided_by


def test_the_csv_holds_every_step(cli, tmp_path):
    """`simulate --csv` on the shipped planar spec: one row per 1 ms step, its peak the run's."""
    from tests.support import SPECS

    out = tmp_path / "trial.csv"
    run = cli("simulate", SPECS / "planar_insertion.yaml", "--csv", out, "--json", "-")
    assert run.exit_code in (0, 1), run.stderr
    rows = [line for line in out.read_text().splitlines() if not line.startswith("#")]
    data = np.loadtxt(rows[1:], delimiter=",")
    assert np.allclose(np.diff(data[:, 0]), 1e-3, rtol=0, atol=1e-9)
    peak = run.json()["results"]["peak_force"]
    assert float(np.max(np.abs(data[:, rows[0].split(",").index("fz")]))) == pytest.approx(
        peak["z"], rel=1e-8)
