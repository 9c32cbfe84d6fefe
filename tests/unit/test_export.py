"""`impedtool export`: exported parameters reproduce the spec's K and B within rounding, load
as the targets expect, and departures are reported."""

from __future__ import annotations

import math

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from impedtool.analysis.export_targets import AxisDesign, franka, iiwa, ros2_admittance, ros_float
from tests.support import SPECS

SPEC = """\
name: export-me
impedance:
  x: {stiffness: 1.8 N/cm, damping: 1.26 N*s/cm}
  y: {stiffness: 2.7 N/cm, damping: 1.26 N*s/cm, inertia: 2 kg}
  z: {stiffness: 0.9 N/cm, damping: 1.26 N*s/cm}
  rz: {stiffness: 20 N*m/rad, damping: 2 N*m*s/rad, inertia: 0.05 kg*m^2}
manipulator:
  axes:
    translational: {inertia: 10 kg, damping: 600 N*s/m, stiffness: 8000 N/m}
"""


@given(st.floats(min_value=-1e12, max_value=1e12, allow_nan=False, allow_infinity=False))
def test_ros_floats_are_doubles_for_the_parameter_loader(value):
    text = ros_float(value)
    assert "." in text.split("e")[0]
    loaded = yaml.safe_load(f"v: {text}")["v"]
    assert isinstance(loaded, float)
    assert loaded == pytest.approx(value, rel=1e-11, abs=1e-300)


def test_ros2_admittance_round_trip(cli, tmp_path):
    spec, out = tmp_path / "s.yaml", tmp_path / "admittance.yaml"
    spec.write_text(SPEC)
    run = cli("export", spec, "--to", "ros2-admittance", "--rate", "1000", "--output", out)
    assert run.exit_code == 0
    params = yaml.safe_load(out.read_text())["admittance_controller"]["ros__parameters"]
    adm = params["admittance"]
    assert adm["selected_axes"] == [True, True, True, False, False, True]
    for key in ("mass", "damping_ratio", "stiffness"):
        assert len(adm[key]) == 6
        assert all(isinstance(v, float) for v in adm[key])
    specified = {0: (180.0, 126.0), 1: (270.0, 126.0), 2: (90.0, 126.0), 5: (20.0, 2.0)}
    for i, (k, b) in specified.items():
        m, zeta, k_out = adm["mass"][i], adm["damping_ratio"][i], adm["stiffness"][i]
        # The controller's own formula: D = 2 * damping_ratio * sqrt(mass * stiffness).
        assert k_out == pytest.approx(k, rel=1e-11)
        assert 2 * zeta * math.sqrt(m * k_out) == pytest.approx(b, rel=1e-10)
    assert adm["mass"][1] == 2.0  # the spec's own inertia
    # J = 0 on x: the smallest mass whose update is stable at half of 1 kHz (Jury, dt = 2 ms:
    # M > dt (dt K + 2 B)/4, 1 % above), with a warning; y keeps its own 2 kg.
    assert adm["mass"][0] == pytest.approx(2e-3 * (2e-3 * 180 + 2 * 126) / 4 * 1.01, rel=1e-9)
    assert "keeps the update stable" in run.stdout
    assert adm["joint_damping"] == 0.0


def test_ros2_refuses_damping_without_stiffness(cli, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("name: damper\nimpedance:\n  x: {stiffness: 0 N/m, damping: 100 N*s/m}\n")
    run = cli("export", spec, "--to", "ros2-admittance", "--rate", "500", "--json", "-",
              "--output", tmp_path / "a.yaml")
    assert run.exit_code == 1
    assert "no damping at all" in run.json()["results"]["refused"]


def test_iiwa_clips_and_maps_axes():
    designs = {"x": AxisDesign.of(6000.0, 100.0, 0.0, 10.0), "rz": AxisDesign.of(50.0, 3.0, 0.1)}
    export = iiwa(designs, "s.yaml")
    assert "CartDOF.X).setStiffness(5000.0)" in export.text
    assert "CartDOF.A)" in export.text  # Sunrise's A is the rotation about Z
    x = next(d for d in export.departures if d.axis == "x")
    assert x.stiffness_exported == 5000.0
    assert any("clipped to 5000" in w for w in export.warnings)
    rz = next(d for d in export.departures if d.axis == "rz")
    # Within Sunrise's range, K and B come back within the written rounding (4 decimals).
    assert rz.stiffness_exported == pytest.approx(50.0)
    assert rz.damping_exported == pytest.approx(3.0, rel=1e-3)


def test_franka_shares_one_stiffness_and_reports_departure(cli, tmp_path):
    export = franka({"x": AxisDesign.of(100.0, 20.0), "y": AxisDesign.of(400.0, 40.0)}, "s.yaml")
    assert export.parameters["translational_stiffness"] == pytest.approx(200.0)
    loaded = yaml.safe_load(export.text)
    assert isinstance(loaded["translational_stiffness"], float)
    y = next(d for d in export.departures if d.axis == "y")
    assert y.damping_exported == pytest.approx(2 * math.sqrt(200.0))
    assert y.worst_relative == pytest.approx(0.5)
    run = cli("export", SPECS / "truss_connector_x.yaml", "--to", "franka")
    assert run.exit_code == 1
    assert "translational_stiffness:" in run.stdout


def test_exact_franka_design_passes():
    export = franka({a: AxisDesign.of(100.0, 20.0) for a in "xyz"}, "s.yaml")
    assert all(d.worst_relative == 0 for d in export.departures)


def test_bad_target_and_missing_impedance(cli, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("name: nothing\n")
    assert cli("export", spec, "--to", "ros2-admittance", "--rate", "500").exit_code == 2
    spec.write_text(SPEC)
    run = cli("export", spec, "--to", "abb")
    assert run.exit_code == 2
    assert "--to" in run.stderr


def test_ros2_departure_exact_for_shipped_truss_spec():
    designs = {"x": AxisDesign.of(180.0, 126.0)}
    export, update = ros2_admittance(designs, "s.yaml", 500.0)
    assert export.departures[0].worst_relative < 1e-10
    assert update[0].stable


def _replay(params: dict, axis: int, rate: float, force: float, steps: int,
            x0: float = 0.0) -> tuple[float, float]:
    """admittance_controller's update for one axis exactly as admittance_rule_impl.hpp does it
    (ros2_controllers 94e74de): a = (F - D v - K x)/M - joint_damping v; v += a dt; x += v dt.
    Returns the final position and the largest |x| seen."""
    adm = params["admittance"]
    m, zeta, k = adm["mass"][axis], adm["damping_ratio"][axis], adm["stiffness"][axis]
    d = zeta * 2 * math.sqrt(m * k)
    jd = adm.get("joint_damping", 5.0)
    dt = 1.0 / rate
    x, v, peak = x0, 0.0, abs(x0)
    for _ in range(steps):
        a = (force - d * v - k * x) / m - jd * v
        v += a * dt
        x += v * dt
        peak = max(peak, abs(x))
    return x, peak


@pytest.mark.parametrize("rate", [1000.0, 500.0, 100.0])
@pytest.mark.parametrize("spec", sorted(p.name for p in SPECS.glob("*.yaml")))
def test_every_shipped_export_is_stable_at_its_rate_with_the_specs_stiffness(cli, tmp_path,
                                                                           spec, rate):
    out = tmp_path / "a.yaml"
    run = cli("export", SPECS / spec, "--to", "ros2-admittance", "--rate", str(rate),
              "--output", out, "--json", str(tmp_path / "r.json"))
    if run.exit_code != 0:  # refused or failing: it must say why, and never pass
        assert run.exit_code in (1, 2) and ("error" in run.stderr or "note" in run.stderr + run.stdout)
        return
    params = yaml.safe_load(out.read_text())["admittance_controller"]["ros__parameters"]
    adm = params["admittance"]
    for axis, selected in enumerate(adm["selected_axes"]):
        if not selected:
            continue
        k = adm["stiffness"][axis]
        # Free response from a 1 cm offset decays; at half the rate (an overrun) it stays bounded.
        final, peak = _replay(params, axis, rate, 0.0, int(60 * rate), x0=0.01)
        assert abs(final) < 0.01 and peak < 0.02
        _, peak_slow = _replay(params, axis, rate / 2.0, 0.0, int(60 * rate), x0=0.01)
        assert peak_slow < 0.05
        # Static stiffness under a constant force: the spec's K within 1 % (closed form F/K).
        slow_pole = k / (2 * adm["damping_ratio"][axis] * math.sqrt(adm["mass"][axis] * k))
        steps = int(min(20.0 / slow_pole, 2000.0) * rate)
        x_ss, _ = _replay(params, axis, rate, 1.0, steps)
        assert 1.0 / x_ss == pytest.approx(k, rel=0.01)


def test_the_old_minimum_mass_diverges_at_500_hz():
    # M = 0.1 kg, B = 150 N*s/m, K = 62 N/m at 500 Hz (the planar-insertion y axis): the step
    # matrix's eigenvalues by numpy, as an independent check of the closed form.
    import numpy as np

    from impedtool.analysis.export_targets import admittance_step, min_stable_mass, spectral_radius

    step = admittance_step(62.0, 150.0, 0.1, 1 / 500)
    assert spectral_radius(step) == pytest.approx(max(abs(np.linalg.eigvals(step))), rel=1e-12)
    assert spectral_radius(step) > 2.0
    m = min_stable_mass(62.0, 150.0, 1 / 500)
    assert spectral_radius(admittance_step(62.0, 150.0, m * 1.001, 1 / 500)) < 1.0
    assert spectral_radius(admittance_step(62.0, 150.0, m * 0.999, 1 / 500)) > 1.0


def test_ros2_export_needs_the_rate(cli):
    run = cli("export", SPECS / "truss_connector_x.yaml", "--to", "ros2-admittance")
    assert run.exit_code == 2
    assert "--rate" in run.stderr and "diverges" in run.stderr


def test_franka_rotational_stiffness_stays_in_its_upstream_range():
    # franka_ros compliance_param.cfg (commit c11f000): rotational_stiffness 0..30 N*m/rad;
    # the damping the controller runs is 2 sqrt(K).
    export = franka({"rx": AxisDesign.of(100.0, 5.0), "ry": AxisDesign.of(100.0, 5.0)}, "s.yaml")
    assert export.parameters["rotational_stiffness"] == 30.0
    rx = next(d for d in export.departures if d.axis == "rx")
    assert rx.stiffness_exported == 30.0
    assert rx.damping_exported == pytest.approx(2 * math.sqrt(30.0))
    assert any("0..30" in w for w in export.warnings)


def test_franka_is_judged_at_its_1_khz_loop_not_the_specs_period(cli, tmp_path):
    # Issue 24: a spec whose controller samples at 30 ms was judged at 33.3 Hz for franka,
    # whose Control Interface runs at 1 kHz; --rate still overrides.
    spec = tmp_path / "f.yaml"
    spec.write_text("name: f\nimpedance: {x: {stiffness: 200 N/m, damping: 28 N*s/m}}\n"
                    "controller: {sample_period: 30 ms}\n")
    out = tmp_path / "franka.yaml"
    run = cli("export", spec, "--to", "franka", "--output", out, "--json", "-")
    inputs = run.json()["inputs"]
    assert inputs["rate"] == 1000.0 and "1 kHz" in inputs["rate_source"]
    run = cli("export", spec, "--to", "franka", "--rate", "500", "--output", out, "--json", "-")
    assert run.json()["inputs"]["rate"] == 500.0
    assert run.json()["inputs"]["rate_source"] == "--rate"
