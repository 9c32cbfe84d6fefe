"""The exported admittance file judged as ros2_controllers' admittance_controller runs it: in
contact, at the file's rate, with its wrench filter (issue 25), against a replay of the
written law (the update of admittance_rule_impl.hpp at commit 94e74de, written here from the
source, one axis, identity kinematics, an ideal position servo read one update late, a spring
contact), and `--base` merged round-trip."""

from __future__ import annotations

import math

import pytest
import yaml

from impedtool.analysis.admittance import AdmittanceGains, spectral_radius, transition
from impedtool.core.records import Environment

LIGHT = """\
name: light-admittance
impedance:
  x: {stiffness: 1000 N/m, damping: DAMPING N*s/m, inertia: 1 kg}
environment:
  axes:
    x: {stiffness: 1e5 N/m}
"""


def _replay(mass: float, ratio: float, stiffness: float, rate: float, alpha: float,
            ke: float, updates: int) -> list[float]:
    """|contact force| per update of the law, from a 1 mm press into the spring."""
    dt = 1.0 / rate
    damping = ratio * 2 * math.sqrt(mass * stiffness)
    filtered, v, p = 0.0, 0.0, 0.001  # the admittance offset starts 1 mm into the spring
    out = []
    for _ in range(updates):
        x = p  # the servo reached the last desired position
        force = -ke * x  # the spring pushes the tool back
        filtered = alpha * force + (1 - alpha) * filtered
        acc = (filtered - damping * v - stiffness * x) / mass
        v += acc * dt
        p += v * dt
        out.append(abs(force))
        if abs(force) > 1e9:
            break
    return out


def _written(text: str) -> tuple[float, float, float]:
    document = yaml.safe_load(text[text.index("admittance_controller:"):])
    adm = document["admittance_controller"]["ros__parameters"]["admittance"]
    return adm["mass"][0], adm["damping_ratio"][0], adm["stiffness"][0]


@pytest.mark.parametrize(("rate", "alpha", "radius"), [
    (500, 0.05, 1.10), (500, 0.005, 1.04), (250, 0.05, 1.16)])
def test_the_issue_s_radii_of_the_light_design_in_contact(rate, alpha, radius):
    # The figures the issue measured by its replay of upstream's law (two digits).
    gains = AdmittanceGains(1.0, 20.0, 1000.0)
    found = spectral_radius(transition(gains, rate, alpha, Environment(stiffness=1e5)))
    assert found == pytest.approx(radius, abs=0.005)


def test_export_fails_the_light_design_in_contact_and_passes_a_damping_that_holds(cli, tmp_path):
    spec = tmp_path / "light.yaml"
    spec.write_text(LIGHT.replace("DAMPING", "20"))
    run = cli("export", spec, "--to", "ros2-admittance", "--rate", "500")
    assert run.exit_code == 1
    assert "admittance loop in contact: FAIL" in run.stdout and "1.103" in run.stdout
    assert run.stdout.startswith("# WARNING")
    mass, ratio, k = _written(run.stdout)
    forces = _replay(mass, ratio, k, 500.0, 0.05, 1e5, 3000)
    assert forces[-1] > 1e6  # the replay of the written file diverges
    spec.write_text(LIGHT.replace("DAMPING", "300"))
    run = cli("export", spec, "--to", "ros2-admittance", "--rate", "500")
    assert run.exit_code == 0 and "admittance loop in contact: pass" in run.stdout
    mass, ratio, k = _written(run.stdout)
    forces = _replay(mass, ratio, k, 500.0, 0.05, 1e5, 3000)
    assert max(forces[-100:]) < 1e-3 * forces[0]  # and this one settles
    # The analysis's radius is the replay's growth per update (its last 200 updates).
    rho = spectral_radius(transition(AdmittanceGains(mass, ratio * 2 * math.sqrt(mass * k), k),
                                     500.0, 0.05, Environment(stiffness=1e5)))
    tail = forces[-400:-200]
    assert max(forces[-200:]) <= max(tail) * rho ** 150 * 10


BASE = """\
# my robot's controllers
controller_manager:
  ros__parameters:
    update_rate: 100  # Hz
/**/admittance_controller:
  ros__parameters:
    enable_parameter_update_without_reactivation: yes
    admittance:
      selected_axes: [true, true, true, true, true, true]
      mass: [3.0, 3.0, 3.0, 0.05, 0.05, 0.05]  # kg
      damping_ratio: [2.0, 2.0, 2.0, 2.0, 2.0, 2.0]
      stiffness: [50.0, 50.0, 50.0, 1.0, 1.0, 1.0]
      joint_damping: 5.0
"""


def test_base_round_trips_and_sets_the_rate(cli, tmp_path):
    # update_rate 100 (the controller manager's): judged at 100 Hz; `yes` still a bool for a
    # YAML 1.1 reader (ROS 2's), the comments kept, the /**/ key accepted, every change listed,
    # the axes the spec does not design left as the base has them.
    spec = tmp_path / "light.yaml"
    spec.write_text(LIGHT.replace("DAMPING", "300"))
    base = tmp_path / "base.yaml"
    base.write_text(BASE)
    out = tmp_path / "merged.yaml"
    run = cli("export", spec, "--to", "ros2-admittance", "--base", base, "--output", out,
              "--json", "-")
    report = run.json()
    assert report["inputs"]["rate"] == 100.0
    assert "update_rate" in report["inputs"]["rate_source"]
    assert report["results"]["contact"][0]["rate"] == 100.0
    text = out.read_text()
    assert "# my robot's controllers" in text and "update_rate: 100  # Hz" in text
    merged = yaml.safe_load(text)  # PyYAML is YAML 1.1, as ROS 2's loader
    node = merged["/**/admittance_controller"]["ros__parameters"]
    assert node["enable_parameter_update_without_reactivation"] is True
    adm = node["admittance"]
    assert adm["stiffness"][1:] == [50.0, 50.0, 1.0, 1.0, 1.0]  # undesigned axes kept
    assert adm["stiffness"][0] == 1000.0 and adm["joint_damping"] == 0.0
    changes = report["results"]["changes"]
    assert "admittance.stiffness[0] (x): 50.0 -> 1000.0" in changes
    assert "admittance.joint_damping: 5.0 -> 0.0" in changes
    assert all(f"--base: {c}" in report["notes"] for c in changes)
    assert cli("export", spec, "--to", "ros2-admittance", "--base", base,
               "--controller-name", "/**/admittance_controller").exit_code in (0, 1)


# The task parameters of crisp_controllers' cartesian_impedance_controller, transcribed from
# utiasDSL/crisp_controllers at commit 809354897a2997530f10aa2516801180aee43dee,
# src/cartesian_impedance_controller.yaml (generate_parameter_library): name -> bounds.
CRISP_TASK = {f"{kind}_{axis}": ((0.0, 5000.0) if kind == "k" else (-1.0, 5000.0))
              for kind in ("k", "d")
              for axis in ("pos_x", "pos_y", "pos_z", "rot_x", "rot_y", "rot_z")}


def test_crisp_file_for_the_shipped_franka_spec(cli, tmp_path):
    from tests.support import SPECS

    out = tmp_path / "crisp.yaml"
    run = cli("export", SPECS / "franka_torque_spring.yaml", "--to", "crisp", "--output", out,
              "--json", "-")
    assert run.exit_code == 0
    document = yaml.safe_load(out.read_text())
    task = document["cartesian_impedance_controller"]["ros__parameters"]["task"]
    assert set(task) <= set(CRISP_TASK)
    for name, value in task.items():
        low, high = CRISP_TASK[name]
        assert isinstance(value, float) and low <= value <= high, name
    # The design's own K and B (not 2 sqrt(K)), judged on the spec's torque loop at its rate.
    assert task == {"k_pos_x": 400.0, "d_pos_x": 40.0}
    report = run.json()
    (loop,) = report["results"]["torque_loop"]
    assert loop["stable"] is True and loop["rate"] == 1000.0
    # A stiffness beyond the controller's bound is refused, not clipped.
    spec = tmp_path / "stiff.yaml"
    spec.write_text((SPECS / "franka_torque_spring.yaml").read_text().replace(
        "x: {stiffness: 400 N/m, damping: 40 N*s/m}", "x: {stiffness: 6000 N/m, damping: 40 N*s/m}"))
    refused = cli("export", spec, "--to", "crisp")
    said = " ".join((refused.stdout + refused.stderr).split())
    assert refused.exit_code == 1 and "outside crisp_controllers' bounds [0, 5000]" in said


ADMITTANCE_SPEC = """\
name: admittance-testbed
impedance:
  x: {stiffness: 1000 N/m, damping: DAMPING N*s/m, inertia: 1 kg}
manipulator:
  delay: 3 ms
  axes:
    x: {inertia: 10 kg, damping: 600 N*s/m, stiffness: 8000 N/m}
controller:
  architecture: admittance
  sample_period: 2 ms
  filter_coefficient: 0.05
environment:
  axes:
    x: {stiffness: 1e5 N/m}
"""


def test_the_characteristic_polynomial_is_affine_in_damping_and_stiffness():
    # The rank-one structure (impedtool.analysis.stability.sampled._admittance_polynomials):
    # P0 + D P_D + K P_K equals the characteristic polynomial of the transition matrix built
    # at (D, K) directly, at points other than the three it was built from.
    from dataclasses import replace

    import numpy as np

    from impedtool.analysis.stability import sampled
    from impedtool.core.records import ArmDynamics, ContactLoop, Controller

    loop = ContactLoop(ArmDynamics(10.0, 600.0, 8000.0, 0.003), Environment(stiffness=1e5),
                       controller=Controller("admittance", 0.002, filter_coefficient=0.05),
                       admittance_mass=1.0)
    poly = sampled.polynomials(loop, 0.003)
    servo = replace(loop, controller=replace(loop.controller, architecture="position-based"))
    for d, k in ((300.0, 1000.0), (20.0, 1000.0), (1234.5, 5e4)):
        direct = np.poly(transition(AdmittanceGains(1.0, d, k), 500.0, 0.05,
                                    loop.environment, servo))
        scale = np.max(np.abs(direct))
        np.testing.assert_allclose(poly.at(d, k), direct, rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize(("damping", "stable"), [(300, True), (20, False)])
def test_stability_export_and_check_judge_one_admittance_loop(cli, tmp_path, damping, stable):
    # `stability` (the characteristic polynomial's roots), `export` (the written file's law,
    # eigenvalues of its transition matrix) and `check` give one verdict on one loop, with one
    # spectral radius.
    spec = tmp_path / "adm.yaml"
    spec.write_text(ADMITTANCE_SPEC.replace("DAMPING", str(damping)))
    st = cli("stability", spec, "--json", "-")
    design = st.json()["results"]["axes"]["x"]["design"]
    assert design["stable"] is stable and st.exit_code == (0 if stable else 1)
    rightmost = complex(*design["rightmost_root"]) if isinstance(
        design.get("rightmost_root"), list) else None
    out = tmp_path / "adm_out.yaml"
    ex = cli("export", spec, "--to", "ros2-admittance", "--output", out, "--json", "-")
    (contact,) = ex.json()["results"]["contact"]
    assert contact["stable"] is stable and ex.exit_code == (0 if stable else 1)
    assert contact["servo"].startswith("the spec's manipulator")
    if rightmost is not None:
        assert contact["contact_radius"] == pytest.approx(math.exp(rightmost.real * 0.002),
                                                          rel=1e-6)
    found = {p["rule"] for p in cli("check", spec, "--format", "json").json()["problems"]}
    assert ("stability" in found) == (not stable)


@pytest.mark.parametrize(("change", "where"), [
    (("  sample_period: 2 ms\n", ""), "controller.architecture"),
    (("  architecture: admittance\n", ""), "controller.filter_coefficient"),
    ((", inertia: 1 kg}", "}"), "impedance.x"),
])
def test_admittance_controller_needs_its_rate_and_mass(cli, tmp_path, change, where):
    spec = tmp_path / "adm.yaml"
    spec.write_text(ADMITTANCE_SPEC.replace("DAMPING", "300").replace(*change))
    run = cli("stability", spec)
    assert run.exit_code == 2 and where in run.stderr
