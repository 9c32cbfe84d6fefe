"""Transient requirements end to end: `derive`, `check` and `design` on the spec's responses,
each judged against an independent number (the steady force of the series chain, the
second-order closed form)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from tests.support import SPECS

TESTBED = yaml.safe_load((SPECS / "testbed_spring.yaml").read_text())


def _testbed_with(tmp_path, response: dict, force_limit: str) -> str:
    spec = dict(TESTBED)
    spec.pop("verification")
    spec["task"] = {"axes": {"x": {"force_limit": force_limit, "response": response}}}
    path = tmp_path / "testbed_response.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return str(path)


def test_contact_peak_fails_a_limit_the_steady_force_meets(cli, tmp_path):
    # The testbed (report section 5.1.1: 10 kg, 600 N*s/m, 8000 N/m servo, 0.09 s delay, 30 ms
    # controller) stepping 1 cm into its 50 lbf/in spring. The steady force is the series chain
    # r / (1/K + 1/Km + 1/Ke) (closed form); the servo pushes into the spring before the
    # delayed force loop answers, so the transient peak is several times it. A 12 N limit is
    # met by the steady force (9.3 N at 2 cm; 4.67 N at 1 cm) and not by the peak.
    spec = _testbed_with(tmp_path, {"contact": {"step": "1 cm"}}, "12 N")
    run = cli("derive", spec, "--json", "-")
    assert run.exit_code == 1
    contact = run.json()["results"]["axes"]["x"]["response"]["contact"]
    k = 3 * 4.4482216152605 / 0.0254
    ke = 50 * 4.4482216152605 / 0.0254
    steady = 0.01 / (1 / k + 1 / 8000 + 1 / ke)
    assert contact["final_value"] == pytest.approx(steady, rel=1e-9)
    assert contact["final_value"] < 12.0 < contact["peak"]
    assert contact["pass"] is False
    assert any("transient peak force" in p for p in contact["problems"])
    # The same design, judged against a limit above the peak: the case passes (exit 0: the
    # testbed's own stability requirements hold).
    spec = _testbed_with(tmp_path, {"contact": {"step": "1 cm"}}, f"{contact['peak'] * 1.01} N")
    assert cli("derive", spec).exit_code == 0
    # check fails the first spec by the contact rule, at the case's key.
    spec = _testbed_with(tmp_path, {"contact": {"step": "1 cm"}}, "12 N")
    found = cli("check", spec, "--format", "json").json()["problems"]
    assert [p["rule"] for p in found if p["rule"].startswith("response")] == ["response-contact"]
    assert next(p for p in found if p["rule"] == "response-contact")["line"] > 1


def test_contact_case_without_a_step_is_refused_at_its_position(cli, tmp_path):
    spec = _testbed_with(tmp_path, {"contact": {"settling_time": "5 s"}}, "12 N")
    run = cli("derive", spec)
    assert run.exit_code == 2
    assert "task.axes.x.response.contact" in run.stderr and "expected a 'step'" in run.stderr
    line = next(i for i, text in enumerate(Path(spec).read_text().splitlines(), 1)
                if "contact:" in text)
    # The case's mapping, on the line after its key (block style): where YAML puts its value.
    assert f":{line + 1}:" in run.stderr


def test_bad_percentages_are_refused(cli, tmp_path):
    for bad in ("'ten %'", "-5", "true"):
        path = tmp_path / "bad.yaml"
        path.write_text("name: bad\nimpedance: {x: {stiffness: 1 N/m, damping: 1 N*s/m}}\n"
                        f"task: {{axes: {{x: {{response: {{motion: {{overshoot: {bad}}}}}}}}}}}\n")
        run = cli("derive", path)
        assert run.exit_code == 2, bad
        assert "overshoot" in run.stderr and ":3:" in run.stderr


OVERSHOOT_SPEC = """\
name: overshoot-design
impedance:
  x: {stiffness: 100 N/m, damping: 4 N*s/m, inertia: 1 kg}
task:
  axes:
    x:
      force_limit: 10 N
      max_position_error: 5 cm
      max_velocity_error: 1 cm/s
"""


def _overshoot(k: float, b: float, j: float) -> float:
    zeta = b / (2 * math.sqrt(k * j))
    return 0.0 if zeta >= 1 else 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))


def test_design_bounds_the_damping_from_below_to_meet_an_overshoot(cli, tmp_path):
    # No loop on the axis: without a transient bound, `design` holds the spec's damping (4).
    path = tmp_path / "os.yaml"
    path.write_text(OVERSHOOT_SPEC)
    held = cli("design", path, "--json", "-").json()["results"]["axes"]["x"]
    assert held["recommended"]["damping"] == 4.0 and held["damping_held"] is True
    # With motion.overshoot <= 5 %, it recommends a damping that meets it: the ideal
    # impedance's overshoot at the recommendation, by the second-order closed form, is within
    # the bound, where the spec's design (zeta = 0.2) overshoots by 52.7 %.
    path.write_text(OVERSHOOT_SPEC + "      response:\n        motion: {overshoot: 5}\n")
    run = cli("design", path, "--json", "-")
    assert run.exit_code == 1  # the spec's own design fails
    data = run.json()["results"]
    rec = data["axes"]["x"]["recommended"]
    assert rec["damping"] > 4.0 and data["axes"]["x"]["damping_held"] is False
    assert _overshoot(rec["stiffness"], rec["damping"], rec["inertia"]) <= 5.0
    assert data["axes"]["x"]["margins"]["overshoot"] >= 0
    current = data["current"]["axes"]["x"]["margins"]["overshoot"]
    assert current == pytest.approx(1 - (1 + _overshoot(100, 4, 1)) / 6, rel=1e-3)
    # Written back, the recommendation meets its own requirement in derive and check.
    path.write_text(OVERSHOOT_SPEC.replace(
        "{stiffness: 100 N/m, damping: 4 N*s/m, inertia: 1 kg}",
        f"{{stiffness: {rec['stiffness']} N/m, damping: {rec['damping']} N*s/m, inertia: 1 kg}}")
        + "      response:\n        motion: {overshoot: 5}\n")
    assert cli("derive", path).exit_code == 0
    assert cli("check", path).exit_code == 0


def test_shipped_franka_spec_reports_every_case_and_the_figure(cli, tmp_path):
    plot = tmp_path / "responses.png"
    run = cli("derive", SPECS / "franka_torque_spring.yaml", "--json", "-", "--plot", plot)
    assert run.exit_code == 0
    cases = run.json()["results"]["axes"]["x"]["response"]
    assert set(cases) == {"motion", "disturbance", "contact"}
    for case in cases.values():
        for key in ("rise_time", "settling_time", "overshoot", "peak", "peak_time",
                    "final_value", "oscillations", "pass"):
            assert key in case
    # Free space: Lambda s^2 + (D + Bm) s + K, 3 kg, 42 N*s/m, 400 N/m: zeta = 0.606; the 1 ms
    # sample and delay add about 1.5 ms of lag, a slightly larger overshoot (within 3 %).
    assert cases["motion"]["overshoot"] == pytest.approx(
        _overshoot(400, 42, 3), rel=0.03)
    assert plot.stat().st_size > 10_000
    assert cli("derive", SPECS / "franka_torque_spring.yaml", SPECS / "testbed_spring.yaml",
               "--plot", plot).exit_code == 2
