"""The robot's own model: Cartesian inertia against a closed form and a second computation,
the workspace's per-pose verdicts against the single-axis analysis, the coupled loop against
the per-axis loops where they must agree."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from impedtool.analysis.robot import Arm, PoseDynamics
from impedtool.core.records import AXES, Axis, ContactLoop, Controller, Environment, Impedance, RobotSetup
from tests.support import SPECS

PLANAR = SPECS / "robots" / "planar2.xml"


@pytest.fixture(scope="module")
def shipped() -> dict:
    """`impedtool stability --json -` on the shipped iiwa example, run once per worker."""
    import json

    from typer.testing import CliRunner

    from impedtool.cli import app

    result = CliRunner().invoke(app, ["stability", str(SPECS / "iiwa_peg_workspace.yaml"),
                                      "--json", "-"], catch_exceptions=False)
    assert result.exit_code == 0
    return json.loads(result.stdout)
IIWA = SPECS / "robots" / "iiwa14.urdf"


def _planar_closed_form(q1: float, q2: float) -> np.ndarray:
    """Lambda = J^-T M J^-1 of the two-link arm of specs/robots/planar2.xml (Spong, Hutchinson
    and Vidyasagar, section 7.4.1: links of 0.5 m and 0.4 m, 2 kg and 1.5 kg, centres of mass
    at mid-length, thin rods)."""
    m1, m2, l1, l2, c1, c2 = 2.0, 1.5, 0.5, 0.4, 0.25, 0.2
    i1, i2 = m1 * l1**2 / 12, m2 * l2**2 / 12
    m11 = i1 + i2 + m1 * c1**2 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * math.cos(q2))
    m12 = i2 + m2 * (c2**2 + l1 * c2 * math.cos(q2))
    mass = np.array([[m11, m12], [m12, i2 + m2 * c2**2]])
    jac = np.array([[-l1 * math.sin(q1) - l2 * math.sin(q1 + q2), -l2 * math.sin(q1 + q2)],
                    [l1 * math.cos(q1) + l2 * math.cos(q1 + q2), l2 * math.cos(q1 + q2)]])
    inverse = np.linalg.inv(jac)
    return inverse.T @ mass @ inverse


def test_planar_arm_cartesian_inertia_equals_its_closed_form():
    arm = Arm(RobotSetup(str(PLANAR), "tip"))
    rng = np.random.default_rng(7)
    for q in rng.uniform(-2.8, 2.8, size=(60, 2)):
        if abs(math.sin(q[1])) < 0.2:
            continue  # near the elbow's singularity the closed form's inverse is ill-conditioned
        lam = arm.pose(q).cartesian_inertia((Axis.X, Axis.Y))
        expected = _planar_closed_form(*q)
        assert np.max(np.abs(lam - expected)) <= 1e-9 * np.max(np.abs(expected))
        # The effective inertia along x is 1 / (Lambda^-1)_xx of the same closed form.
        assert arm.pose(q).effective_inertia(Axis.X) == pytest.approx(
            1.0 / np.linalg.inv(expected)[0, 0], rel=1e-9)


def test_the_friction_seen_along_an_axis_is_the_power_it_dissipates():
    # Independent reference: the joint velocity of least kinetic energy that moves the
    # end-effector at 1 m/s along the axis (the other task directions free), from the KKT
    # system [[M, J_e^T], [J_e, 0]] [q', -lambda] = [0, 1]; its dissipated power q'^T B q' at
    # unit speed is the friction seen along the axis (N*s/m). Not Jbar^T B Jbar's formula.
    import dataclasses

    arm = Arm(RobotSetup(str(IIWA), "tool"))
    rng = np.random.default_rng(3)
    ranges = np.array(list(arm.joint_ranges()))
    friction = rng.uniform(0.05, 2.0, size=arm.dof)
    for q in rng.uniform(0.8 * ranges[:, 0], 0.8 * ranges[:, 1], size=(20, arm.dof)):
        pose = dataclasses.replace(arm.pose(q), friction=friction)
        inertias, frictions = pose.along_axes(AXES)
        for k, axis in enumerate(AXES):
            row = pose.jacobian[k]
            kkt = np.block([[pose.mass_matrix, row[:, None]], [row[None, :], np.zeros((1, 1))]])
            qdot = np.linalg.solve(kkt, np.r_[np.zeros(arm.dof), 1.0])[:arm.dof]
            assert frictions[k] == pytest.approx(qdot @ (friction * qdot), rel=1e-9)
            # ... and twice its kinetic energy at unit speed is the effective inertia.
            assert inertias[k] == pytest.approx(qdot @ pose.mass_matrix @ qdot, rel=1e-9)
            assert pose.effective_damping(axis) == pytest.approx(frictions[k], rel=1e-12)


def test_planar_arm_torque_limits_come_from_the_mjcf():
    assert list(Arm(RobotSetup(str(PLANAR), "tip")).torque_limits) == [40.0, 20.0]


def _finite_difference_inverse_inertia(arm: Arm, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """J M^-1 J^T from the model's own kinematics and dynamics, not from its Jacobian or mass
    matrix: J by central differences of the end-effector's position and orientation, M^-1
    by the forward dynamics' response to unit joint torques at rest (qacc is linear in tau)."""
    import mujoco
    from scipy.spatial.transform import Rotation

    model, data = arm.model, mujoco.MjData(arm.model)
    site = arm.site if arm.site >= 0 else None

    def frame(config: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        data.qpos[:] = config
        mujoco.mj_kinematics(model, data)
        if site is not None:
            return np.array(data.site_xpos[site]), np.array(data.site_xmat[site]).reshape(3, 3)
        return np.array(data.xpos[arm.body]), np.array(data.xmat[arm.body]).reshape(3, 3)

    n = model.nv
    jac = np.zeros((6, n))
    for i in range(n):
        step = np.zeros(n)
        step[i] = h
        p1, r1 = frame(q + step)
        p0, r0 = frame(q - step)
        jac[:3, i] = (p1 - p0) / (2 * h)
        jac[3:, i] = Rotation.from_matrix(r1 @ r0.T).as_rotvec() / (2 * h)

    def acceleration(torque: np.ndarray) -> np.ndarray:
        data.qpos[:] = q
        data.qvel[:] = 0.0
        data.qfrc_applied[:] = torque
        mujoco.mj_forward(model, data)
        return np.array(data.qacc)

    rest = acceleration(np.zeros(n))
    inverse_mass = np.column_stack([acceleration(np.eye(n)[i]) - rest for i in range(n)])
    return jac @ inverse_mass @ jac.T


def test_seven_joint_cartesian_inertia_equals_a_finite_difference_computation():
    arm = Arm(RobotSetup(str(IIWA), "tool"))
    rng = np.random.default_rng(3)
    for _ in range(6):
        q = rng.uniform(-1.8, 1.8, size=7)
        pose = arm.pose(q)
        lam = pose.cartesian_inertia(AXES)
        reference = np.linalg.inv(_finite_difference_inverse_inertia(arm, q))
        assert np.max(np.abs(lam - reference)) <= 1e-6 * np.max(np.abs(reference))


def test_a_urdf_with_package_meshes_loads_for_dynamics_without_them():
    text = IIWA.read_text()
    assert "package://" in text
    arm = Arm(RobotSetup(str(IIWA), "tool"))
    assert arm.dof == 7
    assert list(arm.torque_limits) == [320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0]


def test_force_capacity_is_the_tightest_joint_with_gravity_held():
    arm = Arm(RobotSetup(str(IIWA), "tool"))
    pose = arm.pose([0.0, 0.5, 0.0, -1.55, 0.0, 1.0916, 0.0])
    column = np.abs(pose.jacobian[2])
    headroom = pose.torque_limits - np.abs(pose.gravity)
    used = column > 1e-12
    assert pose.force_capacity(Axis.Z) == pytest.approx(np.min(headroom[used] / column[used]))
    # A unit force along z at that capacity takes the tightest joint exactly to its limit.
    tau = pose.jacobian[2] * pose.force_capacity(Axis.Z)
    assert np.max((np.abs(tau) + np.abs(pose.gravity)) / pose.torque_limits) == pytest.approx(1.0)


# The coupled loop.

def _diagonal_pose(inertias: list[float]) -> PoseDynamics:
    """A pose whose Jacobian is the identity on x y z: Lambda is diag(inertias)."""
    jac = np.zeros((6, 3))
    jac[:3, :3] = np.eye(3)
    return PoseDynamics((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), jac, np.diag(inertias), np.zeros(3),
                        np.full(3, 100.0), np.zeros(3))


def test_the_sampled_coupled_loop_with_a_diagonal_inertia_is_its_axes_loops():
    from impedtool.analysis.coupled_loop import coupled_transition
    from impedtool.analysis.stability import sampled
    from impedtool.core.records import ArmDynamics

    inertias = [1.3, 2.0, 4.5]
    control = Controller("torque-based", 1e-3)
    for delay in (1e-3, 1.5e-3, 2.25e-3):
        loops = {a: ContactLoop(ArmDynamics(j, 0.0, 0.0, delay),
                                Environment(stiffness=20000.0), controller=control)
                 for a, j in zip((Axis.X, Axis.Y, Axis.Z), inertias, strict=True)}
        designs = {Axis.X: Impedance(3000.0, 60.0), Axis.Y: Impedance(800.0, 20.0),
                   Axis.Z: Impedance(1500.0, 90.0)}
        T = coupled_transition(_diagonal_pose(inertias), loops, designs, 1e-3, delay)
        coupled = float(np.max(np.abs(np.linalg.eigvals(T))))
        per_axis = max(float(np.max(np.abs(np.roots(np.trim_zeros(
            sampled.polynomials(loops[a], delay).at(d.b, d.k), "f")))))
            for a, d in designs.items())
        assert coupled == pytest.approx(per_axis, rel=1e-9)


def test_the_continuous_coupled_check_agrees_with_the_per_axis_spectral_count():
    from impedtool.analysis.stability.loops import contact_root_count
    from impedtool.analysis.workspace import coupled_check
    from impedtool.core.records import ArmDynamics

    inertias = [1.3, 2.0, 4.5]
    control = Controller("torque-based", None)
    for k_x in (2000.0, 60000.0):
        loops = {a: ContactLoop(ArmDynamics(j, 0.0, 0.0, 0.004),
                                Environment(stiffness=20000.0), controller=control)
                 for a, j in zip((Axis.X, Axis.Y, Axis.Z), inertias, strict=True)}
        designs = {Axis.X: Impedance(k_x, 60.0), Axis.Y: Impedance(800.0, 20.0),
                   Axis.Z: Impedance(1500.0, 90.0)}
        per_axis = [contact_root_count(loops[a], 0.004, d.b, d.k) for a, d in designs.items()]
        check = coupled_check(0, _diagonal_pose(inertias), loops, designs,
                              all(c.unstable == 0 for c in per_axis))
        assert check.stable is not None and check.agrees
        # The rightmost root of the quasi-polynomials (Newton-polished) against the
        # discretisation's rightmost eigenvalue (unpolished): a spectral method's accuracy.
        rightmost = max(c.rightmost.real for c in per_axis)
        assert check.largest_root == pytest.approx(rightmost, abs=1e-3 * (1 + abs(rightmost)))


def test_batched_schur_test_equals_the_roots():
    from impedtool.analysis.stability.sampled import schur_stable, schur_stable_rows

    rng = np.random.default_rng(11)
    rows = rng.normal(size=(400, 9)) * np.array([1, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2])
    rows[:, 0] = 1.0
    batched = schur_stable_rows(rows)
    by_roots = np.array([np.all(np.abs(np.roots(r)) < 1) for r in rows])
    assert (batched == by_roots).all() and 0 < batched.sum() < len(rows)
    assert all(schur_stable(r) == b for r, b in zip(rows, batched, strict=True))
    # Trailing zeros (roots at z = 0) leave the verdict unchanged.
    padded = np.hstack([rows, np.zeros((400, 3))])
    assert (schur_stable_rows(padded) == batched).all()


def test_sampled_delay_margin_equals_a_bisection_of_the_schur_test():
    from impedtool.analysis.stability import sampled
    from impedtool.core.records import ArmDynamics

    loop = ContactLoop(ArmDynamics(3.0, 2.0, 0.0, 0.001), Environment(stiffness=5000.0),
                       controller=Controller("torque-based", 1e-3))
    for k in (400.0, 5000.0, 20000.0):
        margin = sampled.delay_margin(loop, 40.0, k, 0.2).delay
        # The reference: the first unstable delay on a grid of h/8, then 60 halvings.
        t = 1e-3 / 8
        while sampled.polynomials(loop, t).stable(40.0, k):
            t += 1e-3 / 8
        lo, hi = t - 1e-3 / 8, t
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if not sampled.polynomials(loop, mid).stable(40.0, k) else (mid, hi)
        assert margin == pytest.approx(hi, rel=1e-9)


# The workspace against the single-axis analysis.

def test_each_pose_verdict_is_the_single_axis_analysis_fed_that_poses_values(cli, tmp_path,
                                                                            shipped):
    robot = shipped["results"]["robot"]
    text = (SPECS / "iiwa_peg_workspace.yaml").read_text()
    head = text[:text.index("robot:")]
    for index in (robot["worst"][0]["pose"], 0):
        pose = robot["poses"][index]
        axes = "".join(f"    {a}: {{inertia: {pose['effective_inertia'][a]!r}, damping: "
                       f"{pose['effective_damping'][a]!r}}}\n" for a in ("x", "y", "z"))
        spec = tmp_path / f"pose{index}.yaml"
        spec.write_text(head.replace("manipulator:\n  delay: 1 ms\n",
                                     f"manipulator:\n  delay: 1 ms\n  axes:\n{axes}"))
        single = cli("stability", spec, "--json", "-").json()["results"]["axes"]
        for axis in ("x", "y", "z"):
            design = single[axis]["design"]
            assert pose["stable"][axis] is design["stable"]
            assert pose["stiffness_margin"][axis] == pytest.approx(design["stiffness_margin"],
                                                                 rel=1e-9)
            assert pose["delay_margin"][axis] == pytest.approx(design["delay_margin"], rel=1e-9)


def test_the_shipped_workspace_reports_its_worst_poses_and_agrees_when_coupled(shipped):
    robot = shipped["results"]["robot"]
    assert len(robot["poses"]) == 18
    assert all(c["agrees"] and c["stable"] for c in robot["coupled"])
    # Every worst case is the minimum over the poses (the stiffness margins), the first of
    # the poses that tie with it to 1e-9: poses 5, 11 and 17 are one reach at three base
    # angles, the same along z but for rounding, and pose 5 is named.
    for w in robot["worst"]:
        if w["constraint"] == "stiffness_margin":
            values = [p["stiffness_margin"][w["axis"]] for p in robot["poses"]]
            ties = [i for i, v in enumerate(values) if v <= min(values) * (1 + 1e-9)]
            assert w["pose"] == ties[0] and w["value"] == values[ties[0]]
    z = next(w for w in robot["worst"] if w["constraint"] == "stiffness_margin"
             and w["axis"] == "z")
    assert z["pose"] == 5
    lo, hi = robot["inertia_range"]["z"]
    assert lo == min(p["effective_inertia"]["z"] for p in robot["poses"]) and hi > lo


@pytest.mark.slow
def test_the_arm_simulation_brackets_the_coupled_edge_at_the_worst_pose(cli):
    run = cli("simulate", SPECS / "iiwa_peg_workspace.yaml", "--json", "-")
    assert run.exit_code == 0, (run.stdout + run.stderr)
    arm = run.json()["results"]
    below, above = arm["runs"][2:]
    assert below["stable"] is True and below["predicted_stable"] is True
    assert above["stable"] is False and above["predicted_stable"] is False
    assert all(r["agrees"] for r in arm["runs"])


def _spec(tmp_path: Path, robot: str, controller: str = "torque-based") -> Path:
    text = (SPECS / "iiwa_peg_workspace.yaml").read_text()
    if "end_effector" in robot:
        text = text.replace("  end_effector: tool\n", "")
    if "workspace" in robot:
        text = text[:text.index("  workspace:")]
    text = text.replace("model: robots/iiwa14.urdf", robot).replace(
        "architecture: torque-based", f"architecture: {controller}")
    (tmp_path / "robots").mkdir(exist_ok=True)
    for name in ("iiwa14.urdf", "planar2.xml"):
        (tmp_path / "robots" / name).write_text((SPECS / "robots" / name).read_text())
    spec = tmp_path / "spec.yaml"
    spec.write_text(text)
    return spec


@pytest.mark.parametrize(("robot", "where", "expected"), [
    ("model: robots/none.urdf", "robot.model", "found no file"),
    ("model: ../../etc/passwd.urdf", "robot.model", "leaves the project"),
    ("model: robots/iiwa14.urdf\n  end_effector: flange", "robot.end_effector",
     "no site, body or link named 'flange'"),
    ("model: robots/planar2.xml\n  end_effector: tip", "robot.joints", "no joint named joint1"),
    ("model: robots/iiwa14.urdf\n  workspace:\n    configurations: [[0, 0.5, 0, -1.5, 0, 1]]"
     "\n  end_effector: tool", "robot.workspace.configurations", "expected 7 joint positions"),
])
def test_a_bad_robot_is_refused_at_its_place(cli, tmp_path, robot, where, expected):
    spec = _spec(tmp_path, robot)
    run = cli("stability", spec)
    text = run.stdout + run.stderr
    assert run.exit_code == 2, text
    assert expected in text and "Traceback" not in text
    assert where.split(".")[-1] in text  # the error names the key (with its line and column)


def test_a_position_based_robot_needs_every_joints_servo(cli, tmp_path):
    run = cli("stability", _spec(tmp_path, "model: robots/iiwa14.urdf", "position-based"))
    assert run.exit_code == 2 and "robot.joints" in run.stderr and "servo" in run.stderr


def test_a_failing_pose_fails_every_command_that_judges_stability(cli, tmp_path, shipped):
    # A required stiffness margin between the nominal pose's smallest and the workspace's:
    # the nominal pose's loops pass it, some other pose does not, and every command that
    # judges stability says FAIL (one spec, one verdict).
    robot = shipped["results"]["robot"]
    nominal = robot["nominal"]
    smallest = [min(p["stiffness_margin"].values()) for p in robot["poses"]]
    required = 0.5 * (smallest[nominal] + min(smallest))
    assert min(smallest) < required < smallest[nominal]
    text = (SPECS / "iiwa_peg_workspace.yaml").read_text().replace(
        "required_stiffness_margin: 2", f"required_stiffness_margin: {required!r}")
    spec = tmp_path / "spec.yaml"
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "iiwa14.urdf").write_text(IIWA.read_text())
    spec.write_text(text)
    stability = cli("stability", spec, "--json", "-")
    poses = stability.json()["results"]["robot"]["poses"]
    failing = [p["index"] for p in poses if not p["pass"]]
    assert failing == [i for i, m in enumerate(smallest) if m < required]
    assert nominal not in failing
    assert stability.exit_code == 1
    assert cli("check", spec).exit_code == 1  # derive, export, simulate share its verdict
    assert any(f["where"].startswith("results.robot.poses[") for f in
               stability.json()["findings"])


def test_per_axis_values_are_refused_beside_a_robot(cli, tmp_path):
    spec = _spec(tmp_path, "model: robots/iiwa14.urdf")
    spec.write_text(spec.read_text().replace(
        "manipulator:\n  delay: 1 ms\n", "manipulator:\n  delay: 1 ms\n  axes:\n"
        "    x: {inertia: 3 kg}\n"))
    run = cli("stability", spec)
    assert run.exit_code == 2 and "with a robot model" in (run.stdout + run.stderr)



PLANAR_REGION_SPEC = """\
name: planar-region
impedance: {x: {stiffness: 500 N/m, damping: 30 N*s/m}, y: {stiffness: 500 N/m, damping: 30 N*s/m}}
controller: {architecture: torque-based, sample_period: 1 ms}
manipulator: {delay: 1 ms}
environment: {axes: {x: {stiffness: 5000 N/m}, y: {stiffness: 5000 N/m}}}
robot:
  model: robots/planar2.xml
  end_effector: tip
  workspace:
    region: {low: [0.3, 0.2, 0], high: [0.6, 0.5, 0], points: [3, 2, 1], seed: [0.3, 1.0]}
"""


def test_a_region_is_solved_by_inverse_kinematics_and_each_pose_is_its_closed_form(cli, tmp_path):
    shutil.copytree(SPECS / "robots", tmp_path / "robots")
    spec = tmp_path / "planar.yaml"
    spec.write_text(PLANAR_REGION_SPEC)
    run = cli("stability", spec, "--json", "-")
    assert run.exit_code == 0, run.stderr
    poses = run.json()["results"]["robot"]["poses"]
    grid = [(x, y) for y in (0.2, 0.5) for x in (0.3, 0.45, 0.6)]
    assert len(poses) == len(grid)
    for pose, (x, y) in zip(poses, grid, strict=True):
        assert pose["position"][0] == pytest.approx(x, abs=1e-7)
        assert pose["position"][1] == pytest.approx(y, abs=1e-7)
        lam = _planar_closed_form(*pose["configuration"])
        assert pose["effective_inertia"]["x"] == pytest.approx(1 / np.linalg.inv(lam)[0, 0],
                                                               rel=1e-9)


def test_a_region_out_of_reach_is_refused_at_its_place(cli, tmp_path):
    shutil.copytree(SPECS / "robots", tmp_path / "robots")
    spec = tmp_path / "planar.yaml"
    spec.write_text(PLANAR_REGION_SPEC.replace("high: [0.6, 0.5, 0]", "high: [1.2, 0.5, 0]"))
    run = cli("stability", spec)
    assert run.exit_code == 2
    assert "robot.workspace.region" in run.stderr and "no solution" in run.stderr


def test_export_judges_the_exported_gains_at_every_pose(cli, tmp_path):
    # franka caps the design at K 400 N/m with D 2 sqrt(K): its torque-loop check names, per
    # axis, the tightest pose, which is the pose `stability` finds for a design of those gains.
    shutil.copytree(SPECS / "robots", tmp_path / "robots")
    exported = cli("export", SPECS / "iiwa_peg_workspace.yaml", "--to", "franka", "--output",
                   tmp_path / "franka.yaml", "--json", "-").json()["results"]["torque_loop"]
    spec = tmp_path / "capped.yaml"
    spec.write_text((SPECS / "iiwa_peg_workspace.yaml").read_text().replace(
        "{stiffness: 1500 N/m, damping: 60 N*s/m}", "{stiffness: 400 N/m, damping: 40 N*s/m}"))
    robot = cli("stability", spec, "--json", "-").json()["results"]["robot"]
    for check in exported:
        margins = [p["stiffness_margin"][check["axis"]] for p in robot["poses"]]
        # Poses of equal reach tie to rounding (joint 1 alone differs): the margin is the test.
        assert margins[check["pose"]] == pytest.approx(min(margins), rel=1e-9)
        assert check["stiffness_margin"] == pytest.approx(min(margins), rel=1e-9)


def _with_first_configuration(tmp_path: Path, configuration: str, nominal: int) -> Path:
    shutil.copytree(SPECS / "robots", tmp_path / "robots", dirs_exist_ok=True)
    lines = (SPECS / "iiwa_peg_workspace.yaml").read_text().splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("      - ["))
    lines[first] = f"      - {configuration}"
    text = "\n".join(lines[:first + 3]) + "\n"
    spec = tmp_path / "singular.yaml"
    spec.write_text(text.replace("nominal: 7", f"nominal: {nominal}"))
    return spec


def test_a_singular_pose_fails_the_workspace_and_is_not_analysed(cli, tmp_path):
    # All joints at zero: the iiwa stands straight up, singular along y and z (its effective
    # inertia there is rounding, about 1e17 kg): not met, and no loop numbers are made up.
    spec = _with_first_configuration(tmp_path, "[0, 0, 0, 0, 0, 0, 0]", 1)
    run = cli("stability", spec, "--json", "-")
    assert run.exit_code == 1
    robot = run.json()["results"]["robot"]
    pose = robot["poses"][0]
    assert pose["pass"] is False and pose["stable"]["z"] is False
    assert pose["stiffness_margin"]["z"] is None
    assert any("singular along z" in f["message"] for f in run.json()["findings"])
    assert robot["coupled"][0]["stable"] is None


def test_a_singular_nominal_pose_is_refused(cli, tmp_path):
    run = cli("stability", _with_first_configuration(tmp_path, "[0, 0, 0, 0, 0, 0, 0]", 0))
    assert run.exit_code == 2 and "robot.workspace.nominal" in run.stderr
    assert "singular along" in run.stderr


@pytest.mark.parametrize(("name", "text", "expected"), [
    ("broken.urdf", '<robot name="x"><link name="a"', "not a readable URDF"),
    ("free.xml", '<mujoco><worldbody><body name="b"><freejoint/><geom size="0.1"/></body>'
                 '</worldbody></mujoco>', "a fixed-base arm of hinge and slide joints"),
    ("robot.yaml", "name: x\n", "expected a .urdf or an MJCF .xml file"),
])
def test_a_model_the_tool_cannot_use_is_refused_at_robot_model(cli, tmp_path, name, text,
                                                               expected):
    spec = _spec(tmp_path, f"model: robots/{name}")
    (tmp_path / "robots" / name).write_text(text)
    run = cli("stability", spec)
    assert run.exit_code == 2 and "robot.model" in run.stderr and expected in run.stderr
    assert "Traceback" not in run.stderr


def _diagonal_servo_pose(inertias: list[float], kp: list[float], kd: list[float]
                         ) -> PoseDynamics:
    """Three joints along x y z (J the identity): the joint servos are the axes' own."""
    jac = np.zeros((6, 3))
    jac[:3, :3] = np.eye(3)
    return PoseDynamics((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), jac, np.diag(inertias), np.zeros(3),
                        np.full(3, 1e4), np.zeros(3), np.array(kp), np.array(kd))


@pytest.mark.parametrize("filter_name", ["backward-euler", "tustin"])
@pytest.mark.parametrize(("period", "delay"), [(0.03, 0.09), (0.03, 0.1), (0.01, 0.0)])
def test_the_sampled_position_based_coupled_loop_with_diagonal_servos_is_its_axes_loops(
        filter_name, period, delay):
    # The report's testbed arm on three axes (Jm, Bm, Km as the joints' own inertia, Kd, Kp),
    # the spring fixture of section 5.1.1: the joint-space transition matrix's spectral radius
    # equals the largest root of the three single-axis p(z) (sampled.polynomials), to 1e-9.
    from impedtool.analysis.coupled_loop import coupled_position_transition
    from impedtool.analysis.stability import sampled
    from impedtool.core.records import ArmDynamics

    inertias, kp, kd = [10.0, 8.0, 12.0], [8000.0, 6000.0, 9000.0], [600.0, 500.0, 700.0]
    control = Controller("position-based", period, filter_name)
    loops = {a: ContactLoop(ArmDynamics(j, d, k, delay), Environment(stiffness=8756.35),
                            controller=control)
             for a, j, k, d in zip((Axis.X, Axis.Y, Axis.Z), inertias, kp, kd, strict=True)}
    designs = {Axis.X: Impedance(525.4, 525.4), Axis.Y: Impedance(300.0, 200.0),
               Axis.Z: Impedance(1000.0, 800.0)}
    T = coupled_position_transition(_diagonal_servo_pose(inertias, kp, kd), loops, designs,
                                    period, delay, filter_name)
    coupled = float(np.max(np.abs(np.linalg.eigvals(T))))
    per_axis = max(float(np.max(np.abs(np.roots(np.trim_zeros(
        sampled.polynomials(loops[a], delay).at(d.b, d.k), "f"))))) for a, d in designs.items())
    assert coupled == pytest.approx(per_axis, rel=1e-9)


def test_the_continuous_position_based_coupled_check_agrees_with_the_per_axis_roots():
    from impedtool.analysis.stability.loops import contact_root_count
    from impedtool.analysis.workspace import coupled_check
    from impedtool.core.records import ArmDynamics

    inertias, kp, kd = [10.0, 8.0, 12.0], [8000.0, 6000.0, 9000.0], [600.0, 500.0, 700.0]
    for b_x in (525.4, 2000.0):
        loops = {a: ContactLoop(ArmDynamics(j, d, k, 0.09), Environment(stiffness=8756.35),
                                controller=Controller("position-based"))
                 for a, j, k, d in zip((Axis.X, Axis.Y, Axis.Z), inertias, kp, kd, strict=True)}
        designs = {Axis.X: Impedance(525.4, b_x), Axis.Y: Impedance(3000.0, 2000.0),
                   Axis.Z: Impedance(1000.0, 2500.0)}
        counts = [contact_root_count(loops[a], 0.09, d.b, d.k) for a, d in designs.items()]
        check = coupled_check(0, _diagonal_servo_pose(inertias, kp, kd), loops, designs,
                              all(c.unstable == 0 for c in counts))
        assert check.stable is not None and check.agrees
        rightmost = max(c.rightmost.real for c in counts)
        assert check.largest_root == pytest.approx(rightmost, abs=1e-3 * (1 + abs(rightmost)))


def test_a_joint_servos_stiffness_along_an_axis_is_the_arms_static_compliance():
    # Independent of the formula 1 / (e^T J Kp^-1 J^T e): MuJoCo's own joint springs (the
    # servos' Kp), a force of +-0.2 N at the tip applied by mj_applyFT, damped to rest; the
    # stiffness is the force over the tip's displacement along it (the central difference of
    # the two cancels the geometry's second order).
    import mujoco

    setup = RobotSetup(str(PLANAR), "tip", servos=(("shoulder", 400.0, 5.0),
                                                   ("elbow", 150.0, 3.0)))
    arm = Arm(setup)
    q0 = np.array([0.4, 1.1])
    pose = arm.pose(q0)

    def rest(direction: np.ndarray) -> np.ndarray:
        model, data = arm.model, mujoco.MjData(arm.model)
        model.jnt_stiffness[:] = [400.0, 150.0]
        model.qpos_spring[:] = q0
        model.dof_damping[:] = [20.0, 10.0]
        model.opt.gravity[:] = 0.0
        data.qpos[:] = q0
        for _ in range(40000):
            mujoco.mj_forward(model, data)
            data.qfrc_applied[:] = 0.0
            mujoco.mj_applyFT(model, data, direction, np.zeros(3), data.site_xpos[arm.site],
                              model.site_bodyid[arm.site], data.qfrc_applied)
            mujoco.mj_step(model, data)
        mujoco.mj_forward(model, data)
        return np.array(data.site_xpos[arm.site])

    for axis, direction in ((Axis.X, np.array([0.2, 0.0, 0.0])),
                            (Axis.Y, np.array([0.0, 0.2, 0.0]))):
        moved = float((rest(direction) - rest(-direction)) @ direction) / 2 / 0.2**2
        stiffness, _ = pose.servo_along(axis)
        assert stiffness == pytest.approx(1.0 / moved, rel=1e-4)


PLANAR_POSITION_SPEC = """\
name: planar-position
impedance: {x: {stiffness: 3000 N/m, damping: 60 N*s/m}, y: {stiffness: 3000 N/m, damping: 60 N*s/m}}
controller: {architecture: position-based, sample_period: 10 ms}
manipulator: {delay: 20 ms}
environment: {axes: {x: {stiffness: 5000 N/m}, y: {stiffness: 5000 N/m}}}
task: {axes: {x: {force_limit: 40 N, max_position_error: 5 mm},
              y: {force_limit: 40 N, max_position_error: 5 mm}}}
robot:
  model: robots/planar2.xml
  end_effector: tip
  joints:
    shoulder: {servo: {stiffness: 600 N*m/rad, damping: 15 N*m*s/rad}}
    elbow: {servo: {stiffness: 250 N*m/rad, damping: 6 N*m*s/rad}}
  workspace:
    configurations: [[0.3, 1.2], [0.6, 0.8], [0.0, 1.6]]
"""


@pytest.mark.slow
def test_a_position_based_arm_brackets_its_coupled_edge_in_simulation(cli, tmp_path):
    # The report's architecture on a two-link arm: its joint servos commanded through the
    # impedance filter at 10 ms with a 20 ms delay. The multi-body runs agree with the
    # joint-space analysis on both sides of the coupled loop's lower stiffness edge.
    shutil.copytree(SPECS / "robots", tmp_path / "robots")
    spec = tmp_path / "planar.yaml"
    spec.write_text(PLANAR_POSITION_SPEC)
    stability = cli("stability", spec, "--json", "-").json()["results"]["robot"]
    assert all(c["stable"] and "joint space" in c["method"] for c in stability["coupled"])
    run = cli("simulate", spec, "--json", "-")
    assert run.exit_code == 0, run.stdout
    arm = run.json()["results"]
    below, above = arm["runs"][2:]
    assert below["stiffness"]["y"] < arm["edge"] < above["stiffness"]["y"]
    assert below["stable"] is False and below["predicted_stable"] is False
    assert above["stable"] is True and above["predicted_stable"] is True
    assert all(r["agrees"] for r in arm["runs"])


@pytest.mark.parametrize(("poses", "delay", "contact"), [
    (8, None, {}),  # the shipped spec's 1 ms, one whole sample
    (3, 0.0, {}),
    (3, 0.0004, {"damping": 30.0}),  # a fraction of the period, a damped contact
    (3, 0.0025, {"inertia": 0.3, "damping": 5.0}),  # whole samples and a fraction, a mass
])
def test_the_batched_workspace_margins_equal_the_per_loop_analysis(poses, delay, contact):
    # impedtool.analysis.workspace_batch judges many loops at once (the plants and their
    # discretisations as arrays, batched matrix exponentials, Schur-Cohn tests and companion
    # eigenvalues, the Illinois method for the delay margin's edge); pose_margins judges one
    # loop by the single-axis code. Equal to 1e-9 on the shipped arm's loops at random poses,
    # at the design's stiffness and at two with a delay margin to refine.
    from dataclasses import replace

    from impedtool.analysis.stability.analysis import StabilityOptions
    from impedtool.analysis.workspace import pose_loops, pose_margins
    from impedtool.analysis.workspace_batch import batch_margins, batchable
    from impedtool.evaluation import robot as spec_robot
    from impedtool.spec import load_spec, resolve

    loaded = load_spec(SPECS / "iiwa_peg_workspace.yaml")
    arm = spec_robot.robot_arm(loaded)
    assert arm is not None
    base = spec_robot.contact_loops(loaded, None)
    designs = {a: resolve.stability_design(loaded, a) for a in base}
    options = StabilityOptions(required_stiffness_margin=2.0, required_delay_margin=0.001)
    ranges = np.array(arm.joint_ranges())
    rng = np.random.default_rng(4)
    loops, chosen, axes = [], [], []
    for i, q in enumerate(rng.uniform(0.8 * ranges[:, 0], 0.8 * ranges[:, 1],
                                      size=(poses, 7))):
        pose = arm.pose(q)
        for axis, loop in pose_loops(base, spec_robot.robot_axes(loaded, pose, i)).items():
            if delay is not None:
                loop = replace(loop, arm=replace(loop.arm, delay=delay))
            loop = replace(loop, environment=replace(loop.environment, **contact))
            for k in (1500.0, 30000.0, 60000.0):
                loops.append(loop)
                chosen.append(replace(designs[axis], stiffness=k))
                axes.append(axis)
    assert batchable(loops)
    batched = batch_margins(loops, chosen, options)
    for axis, loop, design, fast in zip(axes, loops, chosen, batched, strict=True):
        slow = pose_margins(axis, loop, design, options)
        assert (fast.stable, fast.passed, fast.unstable_roots) == (
            slow.stable, slow.passed, slow.unstable_roots)
        for name in ("stiffness_margin", "stiffness_min", "delay_margin"):
            a, b = getattr(fast, name), getattr(slow, name)
            if b is None or not math.isfinite(b):
                assert a == b or (a is not None and math.isnan(a) and math.isnan(b))
            else:
                assert a == pytest.approx(b, rel=1e-9)
        assert fast.delay_margin_searched_to == slow.delay_margin_searched_to
