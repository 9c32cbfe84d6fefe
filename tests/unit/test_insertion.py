"""Planar insertion simulation against the quasi-static analysis and the report's experiments.

References: the jamming condition of report eq. 4-13 at point D (`derive`, independently
derived); the outcomes of the report's four planar experiments (section 4.1.2); energy and
determinism properties of the integrator.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from impedtool.analysis.insertion import PegTask, simulate
from impedtool.analysis.requirements import min_stiffness_ratio
from impedtool.commands.simulate import SimulateRequest, run
from impedtool.core.records import ArmDynamics, Impedance
from tests.support import SPECS

STIFF_ROTATION = Impedance(1000.0, 10.0)


def quasi_static_task(angle_deg: float, friction: float, y_mis: float = 0.0325,
                      z_d: float = 0.0325, z_e: float = 0.05, z_r: float = 0.08) -> PegTask:
    # Light peg, small damping against stiff springs and a fast but quasi-static reference:
    # damping and inertia forces are under 2 % of the spring forces.
    return PegTask.of(chamfer_angle=math.radians(angle_deg), friction=friction,
                   lateral_misalignment=y_mis, chamfer_end_depth=z_d, slot_end_depth=z_e,
                   reference_final_depth=z_r, insertion_speed=0.02, hold_time=1.0,
                   peg_mass=0.1, chamfer_width=z_d * math.tan(math.radians(angle_deg)))


@pytest.mark.parametrize(("angle", "friction", "y_mis", "z_d"), [
    (45.0, 0.3, 0.0325, 0.0325), (30.0, 0.2, 0.0173, 0.03), (60.0, 0.2, 0.0346, 0.02),
    (45.0, 0.5, 0.02, 0.02),
])
def test_simulated_jamming_boundary_matches_quasi_static_analysis(angle, friction, y_mis, z_d):
    # Geometry with chamfer width Z_D tan(theta) = Y_mis, so the corner travels the whole chamfer.
    task = quasi_static_task(angle, friction, y_mis=z_d * math.tan(math.radians(angle)), z_d=z_d)
    ratio = min_stiffness_ratio(task.geometry)
    assert ratio is not None
    k_lat = 100.0
    # Stated tolerance: the simulated boundary lies within 8 % of the analytic ratio.
    below, _ = simulate(task, Impedance(k_lat, 2.0), Impedance(0.92 * ratio * k_lat, 2.0),
                        STIFF_ROTATION)
    above, _ = simulate(task, Impedance(k_lat, 2.0), Impedance(1.08 * ratio * k_lat, 2.0),
                        STIFF_ROTATION)
    assert not below.success
    assert below.jam_location == "chamfer"
    assert above.success


@pytest.mark.slow
@pytest.mark.parametrize(("name", "inserts"), [
    ("planar_insertion.yaml", True), ("planar_insertion_exp2.yaml", True),
    ("planar_insertion_exp3.yaml", True), ("planar_insertion_exp4.yaml", False),
])
def test_reports_planar_experiments(name, inserts):
    # Report section 4.1.2 at friction 0.3: experiments 1 to 3 insert, experiment 4 sticks on
    # the chamfer "after travelling almost 1 inch".
    outcome = run(SimulateRequest(SPECS / name)).results.outcome
    assert outcome.success is inserts
    if not inserts:
        assert outcome.jam_location == "chamfer"
        assert 0.02 < outcome.final_depth < 0.0325


def test_contact_creates_no_energy():
    # A free peg (no impedance) thrown onto the chamfer: whatever the contacts do, the kinetic
    # energy after the bounce cannot exceed the energy it came with.
    task = PegTask.of(chamfer_angle=math.radians(45), friction=0.3, lateral_misalignment=0.0325,
                   chamfer_end_depth=0.0325, slot_end_depth=0.05, reference_final_depth=0.08,
                   start_height=0.001, hold_time=0.0)
    free = Impedance(0.0, 0.0)
    v0 = (0.0, 0.3, 0.0)
    _, traj = simulate(task, free, free, free, duration=0.3, initial_velocity=v0)
    m, inertia = task.peg_mass, task.peg_rotational_inertia
    vl, vd, om = traj.final_velocity
    before = 0.5 * m * v0[1] ** 2
    after = 0.5 * m * (vl * vl + vd * vd) + 0.5 * inertia * om * om
    assert traj.contacts.max() >= 1
    assert after <= before
    assert traj.energy_dissipated >= 0


def test_deterministic():
    task = quasi_static_task(45.0, 0.3)
    a = simulate(task, Impedance(100.0, 2.0), Impedance(150.0, 2.0), STIFF_ROTATION)[1]
    b = simulate(task, Impedance(100.0, 2.0), Impedance(150.0, 2.0), STIFF_ROTATION)[1]
    assert np.array_equal(a.depth, b.depth)
    assert np.array_equal(a.contact_lateral, b.contact_lateral)


def test_angular_misalignment_gives_two_point_contact():
    task = PegTask.of(chamfer_angle=math.radians(45), friction=0.3, lateral_misalignment=0.0,
                   chamfer_end_depth=0.002, slot_end_depth=0.05, reference_final_depth=0.06,
                   insertion_speed=0.01, hold_time=1.0, angular_misalignment=math.radians(2))
    outcome, traj = simulate(task, Impedance(200.0, 20.0), Impedance(2000.0, 50.0),
                             Impedance(2.0, 0.1))
    assert traj.contacts.max() >= 2
    assert outcome.success


def tilted_task(tilt_deg: float, offset: float) -> PegTask:
    # 20 mm peg, 0.5 mm clearance, stiff contact (1e6 N/m) so that penetration stays far below
    # the clearance; soft impedance; the peg held at its top (offset = its length) or its tip.
    return PegTask.of(chamfer_angle=math.radians(45), friction=0.3, lateral_misalignment=0.0,
                   chamfer_end_depth=0.001, slot_end_depth=0.04, reference_final_depth=0.045,
                   insertion_speed=0.01, hold_time=1.0, angular_misalignment=math.radians(tilt_deg),
                   compliance_offset=offset, contact_stiffness=1e6, contact_damping=50.0)


SOFT = Impedance(300.0, 10.0)
SOFT_ROTATION = Impedance(5.0, 0.2)


@pytest.mark.parametrize("tilt_deg", [2.0, 4.0, 8.0])
def test_two_point_contact_depth_is_clearance_over_tilt(tilt_deg):
    # Whitney (1982): a peg tilted by theta in a hole with clearance c first touches both sides
    # when its inserted depth is l = c / sin(theta) (small-angle geometry). Tolerance 10 %.
    outcome, _ = simulate(tilted_task(tilt_deg, 0.08), SOFT, SOFT, SOFT_ROTATION)
    expected = 0.0005 / math.sin(math.radians(tilt_deg))
    assert outcome.two_point_depth == pytest.approx(expected, rel=0.1)


@pytest.mark.parametrize(("tilt_deg", "wedged"), [(3.0, False), (4.0, False), (6.0, True),
                                                   (8.0, True)])
def test_wedging_where_two_point_contact_is_shallower_than_mu_d(tilt_deg, wedged):
    # Whitney's condition: two-point contact at l < mu D can wedge (here mu D = 6 mm, i.e. tilts
    # above c / mu = 4.8 deg); deeper two-point contact jams instead. Held at its top, the peg
    # gets stuck in the slot in every case; `wedged` tells which.
    outcome, _ = simulate(tilted_task(tilt_deg, 0.08), SOFT, SOFT, SOFT_ROTATION)
    assert not outcome.success
    assert outcome.jam_location == "slot"
    assert outcome.wedged is wedged


def test_compliance_nearer_the_tip_goes_deeper_with_lower_contact_forces():
    # Whitney's remote-centre compliance: the nearer the compliance point is to the tip, the
    # smaller the contact forces of a tilted insertion and the deeper it gets before sticking
    # (with this rotational stiffness holding the 3 deg tilt it sticks in all three cases).
    outcomes = [simulate(tilted_task(3.0, h), SOFT, SOFT, SOFT_ROTATION)[0]
                for h in (0.0, 0.04, 0.08)]
    depths = [o.final_depth for o in outcomes]
    forces = [o.peak_contact_force for o in outcomes]
    assert depths == sorted(depths, reverse=True)
    assert forces == sorted(forces)


def whitney_jam_threshold(depth: float, friction: float, half_width: float) -> float:
    """Whitney's small-angle jamming ratio |F_lateral| / F_axial (M = 0): 1 / (mu (1 + 2 mu r / l)).
    Off the exact one (:func:`exact_two_point`) by 9.1, 2.8 and 1.4 % at 1, 2 and 3 cm."""
    return 1.0 / (friction * (1.0 + 2.0 * friction * half_width / depth))


def exact_two_point(depth: float, width: float, clearance: float, friction: float,
                    entrance: float) -> tuple[tuple[float, float, float], float]:
    """The exact two-point contact pose with the tip's centre ``depth`` below the entrance, and
    the exact jamming ratio there (M = 0), derived here independently of the simulator.

    Pose: tilted by theta, the tip's left corner on the left wall (l = -(w + c)/2) and the
    right side touching the right entrance corner a height y up from the tip:
    y = (c + w (1 - cos theta)) / sin theta, depth = y cos theta - (w/2) sin theta.
    Forces on the peg at the verge of sliding in: wall A at the tip corner (N_A, -mu N_A),
    corner B on the side face N_B (-cos, -sin) + mu N_B (sin, -cos), the loads (F_l, F_a) at the
    tip. Moments about the tip: N_A r (mu cos + sin) - N_B (y + mu r) = 0 (r = w/2), so
    N_A = q N_B, q = (y + mu r) / (r (mu cos + sin)); with the two force balances,
    |F_l| / F_a = (q + mu sin - cos) / (mu q + sin + mu cos)."""
    half = (width + clearance) / 2
    r = width / 2

    def pose(theta: float) -> tuple[float, float]:
        c, s = math.cos(theta), math.sin(theta)
        y = (clearance + width * (1 - c)) / s
        return y, y * c - r * s

    lo, hi = 1e-6, 0.5
    for _ in range(200):  # depth falls as the tilt grows
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if pose(mid)[1] > depth else (lo, mid)
    theta = 0.5 * (lo + hi)
    y, _ = pose(theta)
    c, s = math.cos(theta), math.sin(theta)
    q = (y + friction * r) / (r * (friction * c + s))
    ratio = (q + friction * s - c) / (friction * q + s + friction * c)
    return (-half + c * r, entrance + depth, theta), ratio


@pytest.mark.parametrize("depth", [0.01, 0.03])
@pytest.mark.parametrize(("factor", "slides"), [(0.95, True), (1.05, False)])
def test_two_point_contact_jams_where_the_exact_force_balance_says(depth, factor, slides):
    # Issue 15: from the exact two-point pose (no corner overlap) and against the exact jamming
    # ratio (not the small-angle one), at the simulator's default 1 ms step: no impedance, an
    # axial load of 1 N and a lateral one 5 % below or above the ratio. Measured (0.1 s): below,
    # the peg slides 0.65 to 0.77 mm and is still moving at about 6 mm/s; above, it settles
    # (0.02 mm of elastic give) and stops.
    w, clearance, mu, z_d = 0.02, 0.0005, 0.3, 0.002
    task = PegTask.of(chamfer_angle=math.radians(45), friction=mu, lateral_misalignment=0.0,
                      chamfer_end_depth=z_d, slot_end_depth=0.06, reference_final_depth=0.07,
                      clearance=clearance, contact_stiffness=1e6, contact_damping=50.0,
                      hold_time=0.0)
    pose, ratio = exact_two_point(depth, w, clearance, mu, z_d)
    free = Impedance(0.0, 0.0)
    _, traj = simulate(task, free, free, free, duration=0.1, initial_pose=pose,
                       applied=(-factor * ratio, 1.0, 0.0))
    speed = traj.final_velocity[1]
    if slides:
        assert traj.depth[-1] - pose[1] > 5e-4 and speed > 1e-3
    else:
        assert traj.depth[-1] - pose[1] < 5e-5 and abs(speed) < 1e-4


WEDGE_TASK = PegTask.of(chamfer_angle=math.radians(45), friction=0.3, lateral_misalignment=0.0,
                        chamfer_end_depth=0.002, slot_end_depth=0.06, reference_final_depth=0.07,
                        clearance=0.0005, contact_stiffness=1e6, contact_damping=50.0,
                        hold_time=0.0)


def _cones_hold_each_other(depth: float, mu: float = 0.3, w: float = 0.02,
                           c: float = 0.0005) -> bool:
    """This file's own form of Whitney's wedging condition: at the exact two-point pose, the
    line between the contacts lies inside the friction cone at each (angles by dot products).
    A: the tip's left corner on the left wall (normal (1, 0)); B: the right entrance corner on
    the peg's side (the force on the peg along -(cos, sin))."""
    (lateral, _, theta), _ = exact_two_point(depth, w, c, mu, 0.002)
    a = (lateral - math.cos(theta) * w / 2, depth - math.sin(theta) * w / 2)
    b = ((w + c) / 2, 0.0)
    ab = (b[0] - a[0], b[1] - a[1])
    length = math.hypot(*ab)
    at_a = math.acos(ab[0] / length)
    at_b = math.acos((ab[0] * math.cos(theta) + ab[1] * math.sin(theta)) / length)
    return a[1] > 0 and at_a < math.atan(mu) and at_b < math.atan(mu)


@pytest.mark.parametrize("depth_mm", [3.0, 4.0, 4.9, 5.0, 6.0, 10.0])
def test_a_wedging_pose_holds_the_released_peg(depth_mm):
    # Whitney's wedging, exact, against the simulator: pushed into a jam and then released with
    # no load at all, the peg stays squeezed in two-point contact exactly where the line
    # between its contacts lies inside both friction cones. Here that is above 4.97 mm.
    # Whitney's small-angle form, depth < mu (w + c) = 6.15 mm, calls 5 and 6 mm wedged too:
    # there the simulated peg springs free (measured: it moves 22 and 155 um back out).
    from impedtool.analysis import jamming
    from impedtool.analysis.insertion import wedges

    depth = depth_mm * 1e-3
    expected = _cones_hold_each_other(depth)
    assert expected is (depth_mm < 4.97)
    pose = jamming.two_point_pose(WEDGE_TASK, depth)
    assert wedges(WEDGE_TASK, pose.depth, pose.tilt) is expected
    assert jamming._held_when_released(WEDGE_TASK, pose, jamming.sliding_line(WEDGE_TASK, pose)) \
        is expected


def test_the_wedging_depth_is_where_the_condition_changes():
    # The library's bisection against this file's condition on a 0.01 mm grid from 2.5 to
    # 8 mm: it changes once, within a grid step of the library's depth.
    from impedtool.analysis.jamming import wedging_depth

    found = wedging_depth(WEDGE_TASK)
    assert found is not None and 4.9e-3 < found < 5.0e-3
    grid = np.arange(250, 800) * 1e-5
    flags = [_cones_hold_each_other(float(d)) for d in grid]
    assert sum(a != b for a, b in itertools.pairwise(flags)) == 1
    assert abs(grid[flags.index(False)] - found) <= 1e-5
    # With no clearance to tilt in (c -> 0) the exact depth tends to Whitney's mu w.
    from dataclasses import replace

    tight = replace(WEDGE_TASK, clearance=1e-7)
    assert wedging_depth(tight) == pytest.approx(0.3 * 0.02, rel=0.01)


def test_the_small_angle_jamming_ratio_is_off_the_exact_one():
    # The 3 to 9 %: 9.1 % at 1 cm, 2.8 % at 2 cm, 1.4 % at 3 cm into the slot.
    for depth, off in ((0.01, 0.091), (0.02, 0.028), (0.03, 0.014)):
        _, exact = exact_two_point(depth, 0.02, 0.0005, 0.3, 0.002)
        assert whitney_jam_threshold(depth, 0.3, 0.01) / exact - 1 == pytest.approx(off,
                                                                                  abs=0.001)


def _kernel_calls(case: str) -> list[tuple]:
    """The kernel's arguments for three insertions: an impedance alone, a manipulator loop with
    a 10 ms delay, and a free peg from the exact two-point pose under an applied load near the
    jamming ratio (two contacts, sticking and sliding)."""
    import unittest.mock

    from impedtool.analysis import insertion as ins
    from impedtool.analysis import insertion_kernel as kernel

    calls: list[tuple] = []
    compiled = kernel.integrate

    def record(*args):
        calls.append(args)
        return compiled(*args)

    with unittest.mock.patch.object(kernel, "integrate", record):
        if case == "two-point":
            task = PegTask.of(chamfer_angle=math.radians(45), friction=0.3,
                              lateral_misalignment=0.0, chamfer_end_depth=0.002,
                              slot_end_depth=0.06, reference_final_depth=0.07, clearance=0.0005,
                              contact_stiffness=1e6, contact_damping=50.0, hold_time=0.0)
            pose, ratio = exact_two_point(0.01, 0.02, 0.0005, 0.3, 0.002)
            free = Impedance(0.0, 0.0)
            ins.simulate(task, free, free, free, duration=0.1, initial_pose=pose,
                         applied=(-0.97 * ratio, 1.0, 0.0))
        else:
            task = PegTask.of(chamfer_angle=math.radians(45), friction=0.3,
                              lateral_misalignment=0.002, chamfer_end_depth=0.005,
                              slot_end_depth=0.05, reference_final_depth=0.052, hold_time=1.0)
            loop = ArmDynamics(10.0, 600.0, 8000.0, 0.01) if case == "loop" else None
            ins.simulate(task, Impedance(500.0, 200.0, 0.0), Impedance(400.0, 300.0, 0.0),
                         Impedance(5.0, 0.5, 0.0), loop=loop, duration=8.0)
    return calls


def _same_trajectory(args: tuple) -> np.ndarray:
    """The compiled step loop and this same source run as Python, on one call's arguments:
    held to 1e-12 m on positions, 1e-9 N on forces, the same contact counts; returns the
    record."""
    from impedtool.analysis import insertion_kernel as kernel

    rec, dissipated, final = kernel.reference().integrate(*args)
    rec_c, dissipated_c, final_c = kernel.integrate(*args)
    assert rec.shape == rec_c.shape
    assert np.allclose(rec[:, 1:4], rec_c[:, 1:4], rtol=0, atol=1e-12)
    assert np.allclose(rec[:, 6:11], rec_c[:, 6:11], rtol=0, atol=1e-9)
    assert np.array_equal(rec[:, 11], rec_c[:, 11])
    assert dissipated_c == pytest.approx(dissipated, rel=1e-12, abs=1e-15)
    assert np.allclose(final, final_c, rtol=0, atol=1e-12)
    return rec


@pytest.mark.parametrize("case", ["impedance", "loop", "two-point"])
def test_the_compiled_step_loop_is_its_source_run_as_python(case):
    # One source text: Cython compiles insertion_kernel.py at install, and the same file run as
    # Python is the reference. Measured: bit-identical (difference 0). The compiled module is
    # not optional in the test environment: an install that failed to build it fails here
    # instead of comparing the interpreter with itself.
    from impedtool.analysis import insertion_kernel as kernel

    assert kernel.COMPILED, "the step loop was not compiled at install"
    assert not kernel.reference().COMPILED
    (args,) = _kernel_calls(case)
    rec = _same_trajectory(args)
    if case == "two-point":
        assert rec[:, 11].max() == 2  # the case reaches two contacts


@given(friction=st.floats(0.05, 0.8), chamfer_deg=st.floats(20.0, 70.0),
       misalignment=st.floats(0.0, 0.01), k=st.floats(0.0, 2000.0), b=st.floats(0.0, 500.0),
       k_rot=st.floats(0.0, 50.0), arm=st.one_of(st.none(), st.tuples(
           st.floats(1.0, 20.0), st.floats(100.0, 1000.0), st.floats(1000.0, 2e4),
           st.floats(0.0, 0.02))),
       start_depth=st.one_of(st.none(), st.floats(0.004, 0.03)),
       load=st.tuples(st.floats(-2.0, 2.0), st.floats(0.0, 5.0), st.floats(-0.02, 0.02)))
@settings(max_examples=25)
def test_the_compiled_step_loop_is_its_source_on_random_tasks(friction, chamfer_deg,
                                                              misalignment, k, b, k_rot, arm,
                                                              start_depth, load):
    # Over the model's branches: chamfer and slot contacts, sticking and sliding, the
    # manipulator loop's filters and delay line, applied loads, and starts in two-point
    # contact. 0.3 s each; held as above.
    import unittest.mock

    from impedtool.analysis import insertion as ins
    from impedtool.analysis import insertion_kernel as kernel
    from impedtool.analysis.jamming import two_point_pose

    task = PegTask.of(chamfer_angle=math.radians(chamfer_deg), friction=friction,
                      lateral_misalignment=misalignment, chamfer_end_depth=0.005,
                      slot_end_depth=0.05, reference_final_depth=0.052, hold_time=0.0,
                      insertion_speed=0.02, start_height=0.001)
    pose = None
    if start_depth is not None:
        found = two_point_pose(task, start_depth)
        pose = (found.lateral, task.geometry.chamfer_end_depth + found.depth, found.tilt)
    calls: list[tuple] = []
    compiled = kernel.integrate
    with unittest.mock.patch.object(kernel, "integrate",
                                    lambda *a: calls.append(a) or compiled(*a)):
        ins.simulate(task, Impedance(k, b), Impedance(k, b), Impedance(k_rot, 0.1 * k_rot),
                     loop=None if arm is None else ArmDynamics(*arm), duration=0.3,
                     initial_pose=pose, applied=load)
    (args,) = calls
    _same_trajectory(args)


def test_whitneys_exact_sliding_line_is_the_tests_force_balance():
    # The library's sliding line at M = 0 against this file's own derivation of the exact
    # jamming ratio (exact_two_point), and its pose against the pose found there.
    from impedtool.analysis.jamming import sliding_line, two_point_pose

    task = PegTask.of(chamfer_angle=math.radians(45), friction=0.3, lateral_misalignment=0.0,
                      chamfer_end_depth=0.002, slot_end_depth=0.06, reference_final_depth=0.07,
                      clearance=0.0005)
    for depth in (0.01, 0.03):
        pose, ratio = exact_two_point(depth, 0.02, 0.0005, 0.3, 0.002)
        found = two_point_pose(task, depth)
        assert (found.lateral, found.tilt) == pytest.approx((pose[0], pose[2]), rel=1e-9)
        line = sliding_line(task, found)
        assert line.jamming_ratio == pytest.approx(ratio, rel=1e-9)
        assert line.one_point_ratio == pytest.approx(-1 / 0.3)


@pytest.mark.parametrize("depth", [0.01, 0.03])
def test_the_simulated_jamming_diagram_follows_whitneys_exact_line(depth):
    # Issue 15: from the exact two-point pose, over 15 force ratios x 33 moment ratios, the
    # simulated slide-to-jam edge of every column brackets the exact sliding line (measured:
    # the line inside every bracket, at 1 and 3 cm, with a 1e6 N/m contact at the 1 ms step).
    from impedtool.evaluation.simulate import _jamming_diagram

    task = PegTask.of(chamfer_angle=math.radians(45), friction=0.3, lateral_misalignment=0.0,
                      chamfer_end_depth=0.002, slot_end_depth=0.06, reference_final_depth=0.07,
                      clearance=0.0005, contact_stiffness=1e6, contact_damping=50.0)
    diagram = _jamming_diagram(task, depth)
    compared = [e for e in diagram.edges if e.two_point and e.simulated is not None]
    assert len(compared) == len(diagram.force_ratios)
    assert diagram.agrees and diagram.largest_deviation == 0.0
    # Below the line it slides (far below, at large negative moments, it may turn into
    # one-point contact or creep undecided), above it jams: both are in every column.
    for j in range(len(diagram.force_ratios)):
        column = [row[j] for row in diagram.outcomes]
        assert "slide" in column and column[-1] == "jam"
