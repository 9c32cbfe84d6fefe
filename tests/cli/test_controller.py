"""The controller as it runs, end to end: sampled-data and torque-based stability from the
spec and the command line, exports judged at their rate with the design's verdicts, the
`--base` merge, and `check`'s rules for both."""

from __future__ import annotations

import math

import pytest
import yaml

from impedtool.analysis.export_targets import ROS2_REQUIRED
from tests.support import SPECS

# The testbed against the spring fixture at B = 20 N*s/m: the continuous K_min at 0.09 s is
# 3855 N/m, Tustin's sampled one at 30 ms 3889 N/m, backward Euler's 3759 N/m. K = 3870 is
# stable in continuous time and with backward Euler, unstable with Tustin.
BETWEEN = """\
name: between-boundaries
impedance:
  z: {{stiffness: 3870 N/m, damping: 20 N*s/m}}
manipulator:
  delay: 0.09 s
  axes:
    z: {{inertia: 10 kg, damping: 600 N*s/m, stiffness: 8000 N/m}}
environment:
  axes:
    z: {{stiffness: 8756.35 N/m}}
{controller}
"""


def _spec(tmp_path, text: str, name: str = "s.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_sampled_boundary_in_the_table_and_json(cli):
    run = cli("stability", "--sample-period", "30ms", "--damping", "20,150", "--json", "-")
    assert run.exit_code == 0
    boundary = run.json()["results"]["axes"]["z"]["boundaries"][0]
    assert boundary["sample_period"] == pytest.approx(0.03)
    assert boundary["filter"] == "backward-euler"
    sampled, continuous = boundary["stiffness_min"], boundary["continuous_stiffness_min"]
    # Issue 10's figures: 2 % and 14 % below the continuous boundary (test_sampled has the
    # independent reference).
    assert 1 - sampled[0] / continuous[0] == pytest.approx(0.025, abs=0.005)
    assert 1 - sampled[1] / continuous[1] == pytest.approx(0.141, abs=0.005)


def test_a_design_between_the_boundaries_is_judged_by_the_sampled_loop(cli, tmp_path):
    continuous = _spec(tmp_path, BETWEEN.format(controller=""), "c.yaml")
    euler = _spec(tmp_path, BETWEEN.format(
        controller="controller: {sample_period: 30 ms, filter: backward-euler}"), "e.yaml")
    tustin = _spec(tmp_path, BETWEEN.format(
        controller="controller: {sample_period: 30 ms, filter: tustin}"), "t.yaml")
    assert cli("stability", continuous).exit_code == 0
    assert cli("stability", euler).exit_code == 0
    run = cli("stability", tustin, "--json", "-")
    assert run.exit_code == 1
    design = run.json()["results"]["axes"]["z"]["design"]
    assert design["stable"] is False and design["pass"] is False
    # The command line's filter overrides the spec's.
    assert cli("stability", euler, "--filter", "tustin").exit_code == 1
    # check judges the sampled loop too, at the design's damping.
    checked = cli("check", tustin, "--format", "json")
    assert checked.exit_code == 1
    finding = next(f for f in checked.json()["problems"] if f["rule"] == "stability")
    assert "sampled every 0.03 s" in finding["message"]
    assert finding["line"] == 3


@pytest.mark.parametrize(("args", "expected"), [
    (("--sample-period", "0"), "--sample-period"),
    (("--sample-period", "-1ms"), "--sample-period"),
    (("--sample-period", "30 kg"), "--sample-period"),
    (("--sample-period", "30ms", "--filter", "zoh"), "--filter"),
    (("--filter", "tustin"), "--filter"),
])
def test_bad_controller_options_are_usage_errors(cli, args, expected):
    run = cli("stability", *args)
    assert run.exit_code == 2
    assert expected in run.stderr and "Traceback" not in run.stderr


@pytest.mark.parametrize(("controller", "key", "line"), [
    ("controller: {sample_period: 0 ms}", "sample_period", 11),
    ("controller: {sample_period: 30 ms, filter: zoh}", "filter", 11),
    ("controller: {architecture: torque-based, filter: tustin}", "filter", 11),
    ("controller: {architecture: joint-based}", "architecture", 11),
])
def test_bad_controller_sections_name_their_position(cli, tmp_path, controller, key, line):
    path = _spec(tmp_path, BETWEEN.format(controller=controller))
    run = cli("stability", path)
    assert run.exit_code == 2
    assert f"{path}:{line}:" in run.stderr and key in run.stderr
    assert "Traceback" not in run.stderr


@pytest.mark.parametrize(("args", "expected"), [
    (("--rate", "0"), "--rate"),
    (("--rate", "-500"), "--rate"),
    (("--controller-name", "9bad"), "--controller-name"),
    (("--to", "kuka"), "--to"),
])
def test_bad_export_options_are_usage_errors(cli, tmp_path, args, expected):
    run = cli("export", SPECS / "truss_connector_y.yaml", "--output", tmp_path / "a.yaml", *args)
    assert run.exit_code == 2 and expected in run.stderr and "Traceback" not in run.stderr


def test_an_export_rate_of_zero_in_the_spec_names_its_position(cli, tmp_path):
    text = (SPECS / "truss_connector_y.yaml").read_text().replace("rate: 500 Hz", "rate: 0 Hz")
    path = _spec(tmp_path, text)
    run = cli("export", path, "--output", tmp_path / "a.yaml")
    line = text.splitlines().index("export: {target: ros2-admittance, rate: 0 Hz}") + 1
    assert run.exit_code == 2 and f"{path}:{line}:" in run.stderr and "export.rate" in run.stderr


def test_torque_based_spec_needs_no_servo_stiffness(cli, tmp_path):
    path = _spec(tmp_path, BETWEEN.format(controller="controller: {architecture: torque-based}"))
    run = cli("stability", path)
    assert run.exit_code == 2
    assert "torque-based" in run.stderr and f"{path}:7:" in run.stderr


def test_shipped_torque_spec_reports_its_upper_edge(cli):
    run = cli("stability", SPECS / "franka_torque_spring.yaml", "--json", "-")
    assert run.exit_code == 0
    design = run.json()["results"]["axes"]["x"]["design"]
    lo, hi = design["stable_interval"]
    assert lo == 0 and math.isfinite(hi)
    assert design["stiffness_margin"] == pytest.approx(hi / 400.0)


def test_export_takes_the_rate_from_the_spec_and_states_the_design_verdicts(cli, tmp_path):
    out = tmp_path / "a.yaml"
    run = cli("export", SPECS / "truss_connector_y.yaml", "--output", out, "--json", "-")
    assert run.exit_code == 0
    report = run.json()
    assert report["inputs"]["rate"] == 500.0 and report["inputs"]["rate_source"] == "export.rate"
    verdicts = {v["analysis"]: v["pass"] for v in report["results"]["design"]}
    # The truss spec states no environment: the written law is judged in free space only, and
    # the contact verdict says it is not judged.
    assert verdicts == {"derive": True, "stability": None, "admittance loop in contact": None}
    header = out.read_text().splitlines()[:2]
    assert header[0].startswith("# impedtool derive: pass")
    assert "not judged" in header[1]


def test_export_of_a_failing_design_writes_the_file_and_exits_1(cli, tmp_path):
    out = tmp_path / "a.yaml"
    run = cli("export", SPECS / "planar_insertion_exp4.yaml", "--to", "ros2-admittance",
              "--rate", "500", "--output", out)
    assert run.exit_code == 1
    text = out.read_text()
    assert text.startswith("# WARNING: the spec's design FAILS")
    assert "# impedtool derive: FAIL" in text
    assert "admittance_controller:" in text


def test_franka_export_judges_the_torque_loop_at_1_khz(cli, tmp_path):
    run = cli("export", SPECS / "franka_torque_spring.yaml", "--output", tmp_path / "f.yaml",
              "--json", "-")
    assert run.exit_code == 0
    report = run.json()
    assert report["inputs"]["target"] == "franka"
    (check,) = report["results"]["torque_loop"]
    assert check["rate"] == 1000.0 and check["stable"] is True
    assert check["stiffness"] == 400.0 and check["damping"] == pytest.approx(40.0)
    assert any("franka_ros2" in n for n in report["notes"])


def test_franka_export_of_an_unstable_torque_loop_fails(cli, tmp_path):
    # The same arm with a 20 ms delay: K = 400, D = 40 is beyond the upper edge there.
    text = (SPECS / "franka_torque_spring.yaml").read_text().replace("delay: 1 ms",
                                                                    "delay: 60 ms")
    path = _spec(tmp_path, text)
    run = cli("export", path, "--output", tmp_path / "f.yaml", "--json", "-")
    assert run.exit_code == 1
    (check,) = run.json()["results"]["torque_loop"]
    assert check["stable"] is False


BASE = """\
controller_manager:
  ros__parameters:
    update_rate: 500
my_admittance:
  ros__parameters:
    joints: [j1, j2, j3, j4, j5, j6]
    command_interfaces: [position]
    state_interfaces: [position, velocity]
    kinematics: {plugin_name: kdl_plugin/KDLKinematics, plugin_package: kinematics_interface,
                 base: base_link, tip: tool0}
    ft_sensor: {name: ft, frame: {id: ft_frame}}
    control: {frame: {id: tool0}}
    fixed_world_frame: {frame: {id: world}}
    admittance: {mass: [9, 9, 9, 9, 9, 9], joint_damping: 5.0}
"""


def test_base_merge_keeps_the_users_parameters_and_names_what_is_missing(cli, tmp_path):
    base = _spec(tmp_path, BASE, "base.yaml")
    out = tmp_path / "merged.yaml"
    run = cli("export", SPECS / "truss_connector_y.yaml", "--base", base,
              "--controller-name", "my_admittance", "--output", out, "--json", "-")
    report = run.json()
    merged = yaml.safe_load(out.read_text())
    assert merged["controller_manager"]["ros__parameters"]["update_rate"] == 500
    params = merged["my_admittance"]["ros__parameters"]
    assert params["joints"] == ["j1", "j2", "j3", "j4", "j5", "j6"]
    assert params["admittance"]["joint_damping"] == 0.0
    assert params["admittance"]["stiffness"][:3] == [180.0, 180.0, 180.0]
    # Two required parameters are absent from the base: named, and not a pass.
    assert set(report["results"]["missing_parameters"]) == {
        "gravity_compensation.frame.id", "gravity_compensation.CoG.pos"}
    assert set(report["results"]["missing_parameters"]) <= set(ROS2_REQUIRED)
    assert run.exit_code == 1
    # Without --controller-name the base's one controller node is taken: the controller
    # manager's node is not a controller.
    alone = cli("export", SPECS / "truss_connector_y.yaml", "--base", base, "--output", out,
                "--json", "-")
    assert alone.json()["results"]["controller_name"] == "my_admittance"
    # Two controller nodes are ambiguous.
    two = _spec(tmp_path, BASE + "other_admittance:\n  ros__parameters: {joints: [a]}\n",
                "two.yaml")
    ambiguous = cli("export", SPECS / "truss_connector_y.yaml", "--base", two, "--output", out)
    assert ambiguous.exit_code == 2 and "--controller-name" in ambiguous.stderr


def test_check_judges_the_export_target_at_its_rate(cli, tmp_path):
    text = (SPECS / "truss_connector_y.yaml").read_text().replace(
        "export: {target: ros2-admittance, rate: 500 Hz}", "export: {target: ros2-admittance}")
    path = _spec(tmp_path, text)
    run = cli("check", path, "--format", "json")
    assert run.exit_code == 1
    finding = next(f for f in run.json()["problems"] if f["rule"] == "export-target")
    assert "rate" in finding["message"]
    assert finding["line"] == text.splitlines().index("export: {target: ros2-admittance}") + 1
