"""The whole arm's loop as the verdict at every pose: its margins against a joint-space
transition matrix built here from M(q) and J(q), the verdict between the coupled and the
per-axis edges, and the multi-body arm in MuJoCo each side of the coupled edge."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from impedtool.core.records import AXES
from tests.support import ROOT, SPECS

IIWA = SPECS / "iiwa_peg_workspace.yaml"
GRIPPER = ROOT / "tests" / "robots" / "seven_joint_gripper.xml"


def _report(cli, spec: Path) -> tuple[int, dict]:
    run = cli("stability", spec, "--json", "-")
    return run.exit_code, json.loads(run.stdout)["results"]["robot"]


@pytest.fixture(scope="module")
def iiwa() -> dict:
    from typer.testing import CliRunner

    from impedtool.cli import app

    run = CliRunner().invoke(app, ["stability", str(IIWA), "--json", "-"],
                             catch_exceptions=False)
    assert run.exit_code == 0
    return json.loads(run.stdout)["results"]["robot"]


def _reference(mass, rows, friction, ke, k, d, period, delay):
    """The torque-based sampled loop built here: X = [q, q'], M q'' = -B_q q' - J^T Ke J q +
    J^T u(t - delay), u[k] = -(K J q + D J q')[k] held; with delay = m h + tau,
    X[k+1] = Phi X[k] + G_a u[k-m] + G_b u[k-m-1], G_a = int_0^{h-tau} e^{As} ds B and
    G_b = e^{A(h - tau)} int_0^tau e^{As} ds B; the state carries u[k-1] .. u[k-m-1]."""
    n, a = mass.shape[0], rows.shape[0]
    inverse = np.linalg.inv(mass)
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-inverse @ rows.T @ np.diag(ke) @ rows, -inverse @ np.diag(friction)]])
    B = np.vstack([np.zeros((n, a)), inverse @ rows.T])

    def integral(t):
        big = np.zeros((2 * n + a, 2 * n + a))
        big[:2 * n, :2 * n], big[:2 * n, 2 * n:] = A * t, B * t
        e = expm(big)
        return e[:2 * n, :2 * n], e[:2 * n, 2 * n:]

    m = math.floor(delay / period + 1e-12)
    tau = delay - m * period
    if tau < 1e-12 * period:
        tau = 0.0
    phi_a, g_a = integral(period - tau)
    phi_b, g_b = integral(tau)
    phi, g_b = phi_a @ phi_b, phi_a @ g_b
    gain = np.hstack([np.diag(k) @ rows, np.diag(d) @ rows])
    size = 2 * n + a * (m + 1)
    T = np.zeros((size, size))
    T[:2 * n, :2 * n] = phi
    buffer = [slice(2 * n + a * i, 2 * n + a * (i + 1)) for i in range(m + 1)]  # u[k-1-i]
    if m == 0:
        T[:2 * n, :2 * n] -= g_a @ gain
    else:
        T[:2 * n, buffer[m - 1]] += g_a
    T[:2 * n, buffer[m]] += g_b
    T[buffer[0], :2 * n] = -gain
    for i in range(1, m + 1):
        T[buffer[i], buffer[i - 1]] = np.eye(a)
    values = np.linalg.eigvals(T)
    neutral = 2 * (n - np.linalg.matrix_rank(rows))
    order = np.argsort(np.abs(values - 1))[:neutral]
    keep = np.ones(values.size, bool)
    keep[[i for i in order if abs(values[i] - 1) < 1e-6]] = False
    return float(np.max(np.abs(values[keep])))


def _bisect(unstable_at, lo, hi, steps=80):
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if unstable_at(mid) else (mid, hi)
    return hi


@pytest.mark.parametrize("index", [0, 5])
def test_the_coupled_margins_equal_a_transition_matrix_built_here(iiwa, index):
    """At two poses of the shipped iiwa spec (5 is the whole arm's worst), the reported
    stiffness edge (the factor on every stiffness) and delay margin equal the edges of the
    loop above, by 80 bisections, to 1e-9 relative."""
    from impedtool.evaluation import robot as spec_robot
    from impedtool.spec import load_spec

    loaded = load_spec(IIWA)
    arm = spec_robot.robot_arm(loaded)
    assert arm is not None
    pose = arm.pose(arm.setup.configurations[index])
    axes = tuple(a for a in AXES if a.value in ("x", "y", "z"))
    rows = pose.jacobian[[AXES.index(a) for a in axes], :]
    ke, k, d = np.full(3, 20000.0), np.full(3, 1500.0), np.full(3, 60.0)
    period, delay = 1e-3, 1e-3

    def unstable(factor=1.0, at=delay):
        return _reference(pose.mass_matrix, rows, pose.friction, ke, factor * k, d, period,
                          at) >= 1.0

    reported = iiwa["poses"][index]["coupled"]
    assert reported["stable"] is True and not unstable()
    high = 2.0
    while not unstable(high):
        high *= 2.0
    edge = _bisect(unstable, high / 2, high)
    assert reported["stiffness_margin_above"] == pytest.approx(edge, rel=1e-9)
    step = period / 4
    top = delay + step
    while not unstable(at=top):
        top += step
    margin = _bisect(lambda t: unstable(at=t), top - step, top)
    assert reported["delay_margin"] == pytest.approx(margin, rel=1e-9)


def _with(tmp_path: Path, source: Path, **replace: str) -> Path:
    text = source.read_text()
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    shutil.copytree(source.parent / "robots", tmp_path / "robots", dirs_exist_ok=True)
    spec = tmp_path / "spec.yaml"
    spec.write_text(text)
    return spec


def test_where_the_per_axis_loops_are_optimistic_the_whole_arm_fails(cli, tmp_path, iiwa):
    """A required stiffness margin between the whole arm's worst margin and the per-axis
    loops' worst: every per-axis loop meets it, the whole arm does not; `stability` and
    `check` fail at the poses where the whole arm falls short."""
    whole = min(p["coupled"]["stiffness_margin"] for p in iiwa["poses"])
    per_axis = min(min(p["stiffness_margin"].values()) for p in iiwa["poses"])
    assert whole < per_axis  # the per-axis loops are optimistic on this arm
    required = 0.5 * (whole + per_axis)
    spec = _with(tmp_path, IIWA, **{"required_stiffness_margin: 2":
                                    f"required_stiffness_margin: {required!r}"})
    code, robot = _report(cli, spec)
    assert code == 1
    short = [p["index"] for p in robot["poses"] if p["coupled"]["stiffness_margin"] < required]
    assert short and [p["index"] for p in robot["poses"] if not p["pass"]] == short
    assert all(min(p["stiffness_margin"].values()) >= required for p in robot["poses"])
    checked = cli("check", spec, "--format", "json")
    assert checked.exit_code == 1
    found = json.loads(checked.stdout)
    text = json.dumps(found)
    assert "workspace-stability" in text and "the whole arm's stiffness margin" in text


def test_the_whole_arm_decides_at_a_pose_the_per_axis_ranking_does_not_call_worst(
        cli, tmp_path, iiwa):
    """Pose 0's whole-arm delay margin is shorter than any of its per-axis ones (and the
    per-axis ranking calls another pose worst): a required delay margin between the two fails
    pose 0, whose per-axis loops all meet it."""
    pose = iiwa["poses"][0]
    whole = pose["coupled"]["delay_margin"] - pose["coupled"]["nominal_delay"]
    per_axis = min(pose["delay_margin_excess"].values())
    assert whole < per_axis
    worst = {w["pose"] for w in iiwa["worst"] if w["constraint"] == "delay_margin"}
    assert 0 not in worst
    required = 0.5 * (whole + per_axis)
    spec = _with(tmp_path, IIWA, **{"required_delay_margin: 1 ms":
                                    f"required_delay_margin: {required!r}"})
    code, robot = _report(cli, spec)
    assert code == 1
    assert robot["poses"][0]["pass"] is False
    assert min(robot["poses"][0]["delay_margin_excess"].values()) >= required
    assert any(w["constraint"] == "coupled_delay_margin" and w["pose"] == 0
               for w in robot["worst"])


def _gripper_spec(tmp_path: Path, required: float | None) -> Path:
    shutil.copy(GRIPPER, tmp_path / "arm.xml")
    spec = tmp_path / "gripper.yaml"
    spec.write_text(f"""\
name: gripper-arm
impedance: {{translational: {{stiffness: 1500 N/m, damping: 60 N*s/m}}}}
controller: {{architecture: torque-based, sample_period: 1 ms}}
manipulator: {{delay: 1 ms}}
environment: {{axes: {{translational: {{stiffness: 20000 N/m}}}}}}
{f'stability: {{required_stiffness_margin: {required!r}}}' if required else ''}
robot:
  model: arm.xml
  end_effector: hand
  task_frame: {{rpy: [3.14159, 0, 1.5707]}}
  workspace:
    configurations:
      - [0, 0, 0, -1.57079, 0, 1.57079, -0.7853]
      - [0.0, 0.3, 0.0, -1.2, 0.0, 1.5, 0.0]
""")
    return spec


def test_where_the_per_axis_loops_are_pessimistic_the_whole_arm_passes(cli, tmp_path):
    """On the seven-joint arm with its gripper the per-axis margin is the smaller at the home
    pose: a required margin between the two passes there on the whole arm's verdict."""
    code, robot = _report(cli, _gripper_spec(tmp_path, None))
    assert code == 0
    home = robot["poses"][0]
    whole, per_axis = home["coupled"]["stiffness_margin"], min(home["stiffness_margin"].values())
    assert per_axis < whole
    required = 0.5 * (whole + per_axis)
    assert all(p["coupled"]["stiffness_margin"] >= required for p in robot["poses"])
    code, robot = _report(cli, _gripper_spec(tmp_path, required))
    assert code == 0 and all(p["pass"] for p in robot["poses"])
    assert min(robot["poses"][0]["stiffness_margin"].values()) < required
    assert cli("check", _gripper_spec(tmp_path, required)).exit_code == 0


@pytest.mark.slow
@pytest.mark.parametrize(("fraction", "stable"), [(0.95, True), (1.05, False)])
def test_the_multibody_arm_each_side_of_the_coupled_edge(iiwa, fraction, stable):
    """The shipped iiwa's worst pose in MuJoCo, every stiffness at 0.95 and 1.05 of the whole
    arm's edge: the contact force's oscillation decays below it and grows above it."""
    from impedtool.analysis.arm_simulation import PressSetup, press, run_duration
    from impedtool.analysis.coupled_loop import coupled_radius
    from impedtool.evaluation import robot as spec_robot
    from impedtool.spec import load_spec, resolve

    worst = next(w for w in iiwa["worst"] if w["constraint"] == "coupled_stiffness_margin")
    edge = iiwa["poses"][worst["pose"]]["coupled"]["stiffness_margin_above"]
    loaded = load_spec(IIWA)
    arm = spec_robot.robot_arm(loaded)
    assert arm is not None
    axes = tuple(a for a in AXES if a.value in ("x", "y", "z"))
    gains = dict.fromkeys(axes, 1500.0 * fraction * edge)
    from impedtool.analysis.workspace import pose_loops
    from impedtool.core.records import Impedance

    control = resolve.controller(loaded)
    base = spec_robot.contact_loops(loaded, None, control)
    pose = arm.pose(arm.setup.configurations[worst["pose"]])
    loops = pose_loops(base, spec_robot.robot_axes(loaded, pose, worst["pose"]))
    rho = coupled_radius(pose, loops, {a: Impedance(gains[a], 60.0) for a in axes})[0]
    assert (rho < 1.0) is stable
    z = next(a for a in axes if a.value == "z")
    outcome = press(arm, PressSetup(
        arm.setup.configurations[worst["pose"]], gains, dict.fromkeys(axes, 60.0),
        {a: base[a].environment for a in axes}, z, -1.0, 0.02 * 1500.0 / gains[z], 1e-3, 1e-3,
        run_duration(rho, 1e-3)))
    assert outcome.stable is stable, outcome


def test_the_whole_arms_delay_scan_reaches_as_far_as_the_per_axis_one(cli, tmp_path):
    """Joints heavily damped (200 N*m*s/rad, as a UR5e's model has them): the per-axis loops
    find no delay instability up to their scan's end. The whole arm's scan reaches at least as
    far, so a required delay margin inside that reach is judged met, not 'not determined' (it
    stopped at two periods, 4 ms beyond the delay, before)."""
    spec = _gripper_spec(tmp_path, None)
    text = spec.read_text().replace("stiffness: 1500 N/m, damping: 60 N*s/m",
                                    "stiffness: 1000 N/m, damping: 200 N*s/m").replace(
        "sample_period: 1 ms", "sample_period: 2 ms").replace("delay: 1 ms", "delay: 2 ms")
    text = text.replace("  task_frame:", "  joints:\n" + "".join(
        f"    joint{i}: {{friction: 200 N*m*s/rad}}\n" for i in range(1, 8)) + "  task_frame:")
    spec.write_text(text + "stability: {required_delay_margin: 40 ms}\n")
    code, robot = _report(cli, spec)
    for pose in robot["poses"]:
        reach = min(pose["delay_margin_searched_to"].values())
        assert all(v == "nan" for v in pose["delay_margin"].values())
        assert pose["coupled"]["delay_searched_to"] >= reach > 0.042
        assert pose["pass"] is True
    assert code == 0
