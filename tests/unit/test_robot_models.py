"""Robot model files as the ecosystem publishes them (tests/robots/seven_joint_gripper.xml, in
MuJoCo Menagerie's form): their own actuators, gripper joints and absent mesh files, and the
inverse kinematics of a region, each against a model edited by hand or a second solve."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from impedtool.analysis.arm_simulation import PressSetup, press
from impedtool.analysis.robot import (
    IK_TOLERANCE,
    Arm,
    RobotModelError,
    load_model,
    solve_pose,
)
from impedtool.core.records import Axis, Environment, RobotSetup, WorkspaceRegion
from impedtool.spec.resolve import _rpy_matrix
from tests.support import ROOT

GRIPPER = ROOT / "tests" / "robots" / "seven_joint_gripper.xml"
HOME = (0.0, 0.0, 0.0, -1.57079, 0.0, 1.57079, -0.7853)
FLIPPED = (3.14159, 0.0, 1.5707)
"""The tool frame pointing down (the hand's orientation at HOME), as a user writes it."""


def _edited(tmp_path: Path, text: str, name: str = "edited.xml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _without_gripper(text: str, opening: float) -> str:
    """The model edited by hand as a user would weld the fingers: their joints, the tendon,
    the equality, the gripper's actuator and the keyframe deleted, each finger's body moved
    ``opening`` along its slide axis (local y; the right finger is turned half about z)."""
    text = re.sub(r"\s*<joint name=\"finger_\w+\" class=\"finger\"/>", "", text)
    text = re.sub(r"\s*<tendon>.*?</tendon>", "", text, flags=re.S)
    text = re.sub(r"\s*<equality>.*?</equality>", "", text, flags=re.S)
    text = re.sub(r"\s*<general class=\"arm\" name=\"gripper\".*?/>", "", text, flags=re.S)
    text = re.sub(r"\s*<keyframe>.*?</keyframe>", "", text, flags=re.S)
    text = text.replace('<body name="left_finger" pos="0 0 0.0584">',
                        f'<body name="left_finger" pos="0 {opening!r} 0.0584">')
    return text.replace('<body name="right_finger" pos="0 0 0.0584" quat="0 0 0 1">',
                        f'<body name="right_finger" pos="0 {-opening!r} 0.0584" quat="0 0 0 1">')


def test_the_published_form_loads_without_its_meshes():
    loaded = load_model(GRIPPER, "hand")
    assert loaded.reading.missing_meshes == (
        "base_visual.obj", "finger_visual.obj", "fore_visual.obj", "hand_visual.obj",
        "upper_collision.stl", "upper_visual.obj", "wrist_collision.stl")
    arm = Arm(RobotSetup(str(GRIPPER), "hand"))
    assert arm.joint_names == tuple(f"joint{i}" for i in range(1, 8))
    # The file's forcerange: 87 N*m on the arm class, 12 N*m on the wrist class.
    assert list(arm.torque_limits) == [87.0] * 4 + [12.0] * 3


def test_a_body_whose_inertia_comes_from_a_missing_mesh_is_refused(tmp_path):
    text = GRIPPER.read_text().replace(
        '<inertial mass="3.2" pos="0.03 0.04 -0.07" diaginertia="0.037 0.036 0.011"/>', "")
    with pytest.raises(RobotModelError, match=r"body 'link3' takes its inertia from mesh "
                                              r"file 'fore_visual.obj'"):
        load_model(_edited(tmp_path, text), "hand")


def test_the_model_actuators_are_read_with_their_gains():
    actuators = {a.name: a for a in load_model(GRIPPER, "hand").reading.actuators}
    # gainprm = Kp, biasprm = (0, -Kp, -Kv) in the file.
    assert (actuators["servo1"].kind, actuators["servo1"].stiffness,
            actuators["servo1"].damping) == ("position servo", 4500.0, 450.0)
    assert (actuators["servo7"].stiffness, actuators["servo7"].damping) == (2000.0, 200.0)
    assert actuators["gripper"].kind == "other" and actuators["gripper"].target == "grip"
    arm = Arm(RobotSetup(str(GRIPPER), "hand"))
    assert arm.servo_stiffness is not None and arm.servo_damping is not None
    assert list(arm.servo_stiffness) == [4500, 4500, 3500, 3500, 2000, 2000, 2000]
    assert list(arm.servo_damping) == [450, 450, 350, 350, 200, 200, 200]
    assert arm.reading.servos_from_model == arm.joint_names


def _press(arm: Arm, position_based: bool) -> tuple[float, float]:
    """A 0.3 s press down at HOME: the peak and late mean of the contact force along z (N)."""
    gains = {Axis.X: 1500.0, Axis.Y: 1500.0, Axis.Z: 1500.0}
    outcome = press(arm, PressSetup(
        HOME, gains, dict.fromkeys(gains, 60.0),
        dict.fromkeys(gains, Environment(20000.0, 0.0, 0.0)), Axis.Z, -1.0, 0.01, 1e-3, 1e-3,
        0.3, position_based))
    return outcome.peak_force[Axis.Z], outcome.mean_force


@pytest.mark.parametrize("position_based", [False, True])
def test_the_simulation_runs_the_spec_law_not_the_model_servos(tmp_path, position_based):
    """The reference: the same file with its <actuator> block deleted by hand (what the issue's
    user did to get a run that agreed with the analysis); position-based, given the model's
    servo gains as the spec's. The runs are equal to 1e-12."""
    bare = _edited(tmp_path, re.sub(r"\s*<actuator>.*?</actuator>", "", GRIPPER.read_text(),
                                    flags=re.S))
    servos = tuple((f"joint{i}", float(kp), kp / 10.0) for i, kp in
                   enumerate([4500, 4500, 3500, 3500, 2000, 2000, 2000], start=1))
    limits = tuple((f"joint{i}", 87.0 if i <= 4 else 12.0) for i in range(1, 8))
    reference = Arm(RobotSetup(str(bare), "hand", torque_limits=limits,
                               servos=servos if position_based else ()))
    ours = Arm(RobotSetup(str(GRIPPER), "hand"))
    assert _press(ours, position_based) == pytest.approx(_press(reference, position_based),
                                                         rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("opening", [0.0, 0.02])
def test_locked_fingers_are_the_hand_welded_fingers(tmp_path, opening):
    """M(q) and J(q) of the arm with its fingers locked at ``opening`` equal those of the file
    edited by hand with the fingers welded there, to 1e-12."""
    welded = Arm(RobotSetup(str(_edited(tmp_path, _without_gripper(GRIPPER.read_text(),
                                                                    opening))), "hand"))
    locks = () if opening == 0.0 else (("finger_left", opening, "length"),
                                        ("finger_right", opening, "length"))
    locked = Arm(RobotSetup(str(GRIPPER), "hand", locked=locks))
    assert [lock.source for lock in locked.reading.locked] == (
        ["model qpos0"] * 2 if opening == 0.0 else ["spec"] * 2)
    for q in (HOME, (0.3, -0.4, 0.2, -2.0, 0.5, 1.9, 0.1)):
        a, b = locked.pose(q), welded.pose(q)
        assert np.allclose(a.mass_matrix, b.mass_matrix, rtol=0, atol=1e-12)
        assert np.allclose(a.jacobian, b.jacobian, rtol=0, atol=1e-12)
        assert np.allclose(a.gravity, b.gravity, rtol=0, atol=1e-12)


def test_a_lock_must_be_of_the_joint_kind():
    with pytest.raises(RobotModelError, match="slide joint: expected its locked position as a "
                                              "length, got an angle"):
        Arm(RobotSetup(str(GRIPPER), "hand", locked=(("finger_left", 0.02, "angle"),)))


def _spec(tmp_path: Path, joints: str = "", configurations: str = "", region: str = "",
          architecture: str = "torque-based") -> Path:
    shutil.copy(GRIPPER, tmp_path / "arm.xml")
    spec = tmp_path / "spec.yaml"
    spec.write_text(f"""\
name: gripper-arm
impedance:
  translational: {{stiffness: 1500 N/m, damping: 60 N*s/m}}
controller: {{architecture: {architecture}, sample_period: 1 ms}}
manipulator: {{delay: 1 ms}}
environment:
  axes:
    translational: {{stiffness: 20000 N/m}}
stability: {{required_stiffness_margin: 2}}
task:
  axes:
    translational: {{force_limit: 60 N, max_position_error: 2 cm}}
robot:
  model: arm.xml
  end_effector: hand
  task_frame: {{rpy: {list(FLIPPED)}}}
{joints}  workspace:
    nominal: 0
    configurations:
{configurations or '      - ' + str(list(HOME))}
{region}""")
    return spec


def test_configurations_may_list_every_joint_of_the_file(cli, tmp_path):
    chain = cli("stability", _spec(tmp_path, joints=(
        "  joints:\n    finger_left: {locked: 0.02 m}\n    finger_right: {locked: 0.02 m}\n")),
        "--json", "-")
    every = cli("stability", _spec(tmp_path, configurations=(
        "      - " + str([*HOME, 0.02, 0.02]))), "--json", "-")
    assert chain.exit_code == every.exit_code == 0, chain.stdout + every.stdout
    a, b = (json.loads(r.stdout)["results"]["robot"]["poses"][0] for r in (chain, every))
    assert a["effective_inertia"] == b["effective_inertia"]


def test_off_chain_joints_that_differ_between_configurations_are_refused(cli, tmp_path):
    run = cli("stability", _spec(tmp_path, configurations=(
        "      - " + str([*HOME, 0.02, 0.02]) + "\n      - " + str([*HOME, 0.03, 0.03]))))
    assert run.exit_code == 2
    assert "finger_left is off the chain to 'hand'" in run.stderr
    assert "robot.workspace.configurations" in run.stderr


@pytest.mark.parametrize(("joints", "expected"), [
    ("  joints:\n    finger_left: {force_limit: 100 N}\n",
     "joint finger_left is locked"),
    ("  joints:\n    joint1: {force_limit: 100 N}\n",
     "joint joint1 is a hinge joint: its limit is a torque"),
])
def test_limits_by_joint_kind(cli, tmp_path, joints, expected):
    run = cli("stability", _spec(tmp_path, joints=joints))
    assert run.exit_code == 2, run.stdout
    assert expected in run.stderr and "robot.joints" in run.stderr


def test_a_slide_joint_limit_is_a_force(cli, tmp_path):
    """An arm on a linear rail: its slide joint takes force_limit in N, not torque_limit."""
    rail = tmp_path / "rail.xml"
    rail.write_text("""<mujoco><compiler angle="radian"/><worldbody><body name="carriage">
      <inertial mass="5" pos="0 0 0" diaginertia="0.1 0.1 0.1"/>
      <joint name="rail" type="slide" axis="1 0 0" range="-1 1"/>
      <body name="link" pos="0 0 0.1"><inertial mass="2" pos="0.25 0 0" diaginertia="0.01 0.05 0.05"/>
        <joint name="elbow" type="hinge" axis="0 0 1" range="-3 3"/>
        <body name="tip" pos="0.5 0 0"><inertial mass="0.1" pos="0 0 0" diaginertia="1e-4 1e-4 1e-4"/>
        </body></body></body></worldbody></mujoco>""")
    spec = tmp_path / "rail.yaml"
    body = """\
name: rail
impedance: {x: {stiffness: 1000 N/m, damping: 60 N*s/m}, y: {stiffness: 1000 N/m, damping: 60 N*s/m}}
controller: {architecture: torque-based, sample_period: 1 ms}
manipulator: {delay: 1 ms}
environment: {axes: {x: {stiffness: 20000 N/m}, y: {stiffness: 20000 N/m}}}
robot:
  model: rail.xml
  end_effector: tip
  joints:
    rail: {LIMIT}
    elbow: {torque_limit: 50 N*m}
  workspace: {configurations: [[0, 0.7]]}
"""
    spec.write_text(body.replace("LIMIT", "force_limit: 300 N"))
    good = cli("stability", spec)
    assert good.exit_code == 0, good.stdout + good.stderr
    spec.write_text(body.replace("LIMIT", "torque_limit: 300 N*m"))
    bad = cli("stability", spec)
    assert bad.exit_code == 2
    assert "joint rail is a slide joint: its limit is a force" in bad.stderr


LOWER = [-2.9, -1.7628, -2.9, -3.0718, -2.9, -0.0175, -2.9]
"""The model's lower joint limits: a seed from which no point of the region is reached."""


def test_the_flipped_tool_frame_region_solves_every_point(cli, tmp_path):
    """27 points, the tool frame pointing down, from a seed at the joints' lower limits: each
    solved within the joints' ranges to IK_TOLERANCE (checked here by forward kinematics),
    where a solve from that seed alone misses every one (so the fixed starts are what reach
    them)."""
    region = ("    region:\n      low: [0.45, -0.15, 0.35]\n      high: [0.65, 0.15, 0.6]\n"
              f"      points: [3, 3, 3]\n      rpy: {list(FLIPPED)}\n      seed: {LOWER}\n")
    run = cli("stability", _spec(tmp_path, region=region), "--json", "-")
    assert run.exit_code == 0, run.stdout + run.stderr
    poses = json.loads(run.stdout)["results"]["robot"]["poses"]
    assert len(poses) == 28
    arm = Arm(RobotSetup(str(GRIPPER), "hand"))
    rotation = np.array(_rpy_matrix(*FLIPPED)).reshape(3, 3)
    points = WorkspaceRegion((0.45, -0.15, 0.35), (0.65, 0.15, 0.6), (3, 3, 3), None).positions()
    ranges = arm.joint_ranges()
    for pose, point in zip(poses[1:], points, strict=True):
        arm.forward(pose["configuration"])
        assert np.linalg.norm(arm.end_position() - np.array(point)) <= IK_TOLERANCE
        assert np.allclose(arm.end_rotation(), rotation, atol=1e-6)
        assert all(r is None or r[0] - 1e-9 <= q <= r[1] + 1e-9
                   for q, r in zip(pose["configuration"], ranges, strict=True))
    misses = 0
    for point in points:
        _, dp, dr = solve_pose(arm, point, rotation, np.array(LOWER))
        misses += not (dp <= IK_TOLERANCE and dr <= IK_TOLERANCE)
    assert misses == len(points)


@pytest.mark.slow
@pytest.mark.parametrize("architecture", ["torque-based", "position-based"])
def test_every_command_gives_one_verdict_on_the_published_form(cli, tmp_path, architecture):
    """stability, derive, design, check and simulate agree, and simulate's bracket agrees with
    the coupled edge on both sides at the worst pose (torque-based; the position-based loop's
    edge is unbounded here, so it has no bracket)."""
    spec = _spec(tmp_path, architecture=architecture, configurations=(
        f"      - {list(HOME)}\n      - [0.3, -0.4, 0.2, -2.0, 0.5, 1.9, 0.1]"))
    codes = {c: cli(c, spec).exit_code for c in ("stability", "derive", "design", "check")}
    simulated = cli("simulate", spec, "--json", "-")
    assert codes == dict.fromkeys(codes, 0) and simulated.exit_code == 0, simulated.stdout
    runs = json.loads(simulated.stdout)["results"]["runs"]
    assert all(r["agrees"] for r in runs)
    if architecture == "torque-based":
        assert [r["stable"] for r in runs[2:]] == [True, False]


def test_a_locked_hinge_is_the_free_arm_held_at_that_angle():
    """joint7 locked at 0.3 rad (a chain joint, named): M, J and gravity over the other joints
    equal those of the arm with joint7 free at 0.3 rad, to 1e-12 (the hinge's fold about its
    anchor, as MuJoCo's kinematics turn it)."""
    free = Arm(RobotSetup(str(GRIPPER), "hand"))
    held = Arm(RobotSetup(str(GRIPPER), "hand", locked=(("joint7", 0.3, "angle"),)))
    assert held.joint_names == free.joint_names[:6]
    for q in (HOME[:6], (0.3, -0.4, 0.2, -2.0, 0.5, 1.9)):
        a, b = held.pose(q), free.pose((*q, 0.3))
        assert np.allclose(a.mass_matrix, b.mass_matrix[:6, :6], rtol=0, atol=1e-12)
        assert np.allclose(a.jacobian, b.jacobian[:, :6], rtol=0, atol=1e-12)
        assert np.allclose(a.gravity, b.gravity[:6], rtol=0, atol=1e-12)
        assert np.allclose(a.position, b.position, rtol=0, atol=1e-12)
