"""One verdict vocabulary in every command's JSON: `pass` (true, false or null) at the top and
on each judged item, and `findings` naming what failed and where; torques named as torques."""

from __future__ import annotations

import re
import time
from typing import Any

import pytest

from tests.support import SPECS


def _at(document: dict[str, Any], where: str) -> Any:
    """The item at a finding's JSON path ("results.axes.z.design_at_each_delay[1]")."""
    here: Any = document
    for part in where.split("."):
        name, *index = re.findall(r"[^\[\]]+", part)
        here = here[name]
        for i in index:
            here = here[int(i)]
    return here


FAILING = [
    ("derive", SPECS / "planar_insertion_exp4.yaml"),
    ("simulate", SPECS / "planar_insertion_exp4.yaml"),
]


@pytest.mark.parametrize(("command", "spec"), FAILING)
def test_a_failing_run_names_each_failure_at_a_judged_item(cli, command, spec):
    run = cli(command, spec, "--json", "-")
    assert run.exit_code == 1
    report = run.json()
    assert report["pass"] is False
    assert report["findings"]
    for finding in report["findings"]:
        assert finding["message"]
        item = _at(report, finding["where"])
        assert item["pass"] is False


def test_stability_findings_point_at_the_failing_delay(cli):
    # specs/testbed_spring.yaml's design is unstable at T = 0.2 s (K_min 1014 N/m > 525 N/m).
    run = cli("stability", SPECS / "testbed_spring.yaml", "--delay", "0.1,0.2", "--json", "-")
    assert run.exit_code == 1
    report = run.json()
    (finding,) = report["findings"]
    assert finding["where"] == "results.axes.x.design_at_each_delay[1]"
    item = _at(report, finding["where"])
    assert item["pass"] is False and item["delay"] == 0.2
    assert "T = 0.2 s" in finding["message"]


@pytest.fixture(scope="module")
def simulated() -> tuple[dict[str, Any], str]:
    """One simulation of the report's experiment 2 (it takes seconds), as JSON and as text."""
    import json
    import tempfile
    from pathlib import Path

    from typer.testing import CliRunner

    from impedtool.cli import app

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "r.json"
        run = CliRunner().invoke(app, ["simulate", str(SPECS / "planar_insertion_exp2.yaml"),
                                       "--json", str(out)])
        assert run.exit_code == 0
        return json.loads(out.read_text()), run.stdout


@pytest.mark.parametrize("args", [
    ("derive", SPECS / "planar_insertion_exp2.yaml"),
    ("stability", SPECS / "testbed_spring.yaml"),
    ("verify", "--spec", SPECS / "testbed_spring.yaml"),
])
def test_a_passing_run_has_no_findings_and_passes_each_item(cli, args):
    run = cli(*args, "--json", "-")
    assert run.exit_code == 0
    report = run.json()
    assert report["pass"] is True and report["findings"] == []


def test_a_passing_simulation_has_no_findings(simulated):
    report, _ = simulated
    assert report["pass"] is True and report["findings"] == [] and report["results"]["pass"]


def test_nothing_judged_is_null_with_no_findings(cli):
    run = cli("stability", "--json", "-")
    report = run.json()
    assert run.exit_code == 0 and report["pass"] is None and report["findings"] == []


def test_check_findings_are_its_errors_with_their_positions(cli, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("name: s\nimpedance:\n  z: {stiffness: 500 N/m, damping: 50 N*s/m}\n"
                    "manipulator:\n  delay: 0.09 s\n  axes:\n    z: {inertia: 10 kg, damping: "
                    "600 N*s/m, stiffness: 8000 N/m}\nenvironment:\n  axes:\n    z: {stiffness: "
                    "50 lbf/in}\n")
    run = cli("check", spec, "--format", "json")
    report = run.json()
    assert run.exit_code == 1 and report["pass"] is False
    errors = [p for p in report["problems"] if p["severity"] == "error"]
    assert [f["where"] for f in report["findings"]] == [
        f"{p['file']}:{p['line']}:{p['column']}" for p in errors]


def test_rotational_axes_name_torques(cli, simulated):
    report = cli("derive", SPECS / "truss_connector_x.yaml", "--json", "-").json()
    assert report["inputs"]["task"]["rx"]["torque_limit"] == 5.0
    assert "force_limit" not in report["inputs"]["task"]["rx"]
    assert {"peak_torque", "within_torque_limit", "torque_margin"} <= set(
        report["results"]["axes"]["rx"])
    assert {"peak_force", "within_force_limit", "force_margin"} <= set(
        report["results"]["axes"]["x"])
    report, _ = simulated
    assert set(report["results"]["peak_force"]) == {"y", "z"}
    assert set(report["results"]["peak_torque"]) == {"rx"}


def test_rotational_tables_carry_torque_units(cli, simulated):
    out = cli("derive", SPECS / "truss_connector_x.yaml").stdout
    rotational = out[out.index("Torque-limit bounds"):out.index("Recommended")]
    assert "T_M [N*m]" in rotational and "[N*m/rad]" in rotational
    assert "[N/m]" not in rotational and "[N]" not in rotational
    assert "peak / RMS interface torque rx [N*m]" in simulated[1]


# The new user's spec of issue 24: a 20 mm peg, a position-based loop sampled at 30 ms with a
# 30 ms delay, against a 10 kN/m environment; the design B = 100 N*s/m, K_z = 500, K_x = 200 N/m.
NEW_USER = """\
name: new-user-peg
task:
  force_limit: 20 N
  axes:
    x: {max_position_error: 1 mm}
    z: {max_position_error: 1 cm}
  insertion:
    insertion_axis: z
    lateral_axis: x
    chamfer_angle: 45 deg
    friction: 0.3
    lateral_misalignment: 1 mm
    chamfer_end_depth: 2 mm
    slot_end_depth: 3 cm
    reference_final_depth: 4 cm
controller:
  sample_period: 30 ms
manipulator:
  delay: 30 ms
  axes:
    translational: {inertia: 8 kg, damping: 400 N*s/m, stiffness: 20 kN/m}
environment:
  axes:
    translational: {stiffness: 10 kN/m}
impedance:
  translational: {damping: 100 N*s/m}
  z: {stiffness: 500 N/m}
  x: {stiffness: 200 N/m}
"""


def test_derive_judges_the_specs_own_design_on_its_loop(cli, tmp_path):
    # derive used to PASS this spec on force limits and jamming while stability and check
    # FAILed it: derive now judges the spec's design on its loop at the controller's rate, the
    # same verdict stability gives (unstable: 2 roots outside the unit circle on x and z).
    spec = tmp_path / "new.yaml"
    spec.write_text(NEW_USER)
    derived = cli("derive", spec, "--json", "-")
    stability = cli("stability", spec, "--json", "-")
    assert derived.exit_code == stability.exit_code == cli("check", spec).exit_code == 1
    report = derived.json()["results"]
    for axis in ("x", "z"):
        mine = report["stability"]["axes"][axis]["design"]
        theirs = stability.json()["results"]["axes"][axis]["design"]
        assert mine["stable"] is theirs["stable"] is False
        assert mine["stiffness_min"] == theirs["stiffness_min"]
    assert any("the spec's design B = 100, K = 200 fails on the loop" in n
               for n in derived.json()["notes"])
    assert any(f["where"].startswith("results.stability") for f in derived.json()["findings"])
    # The same spec with a design that holds on the loop passes derive.
    held = NEW_USER.replace("translational: {damping: 100 N*s/m}",
                            "translational: {damping: 1500 N*s/m}")
    spec.write_text(held)
    assert cli("stability", spec).exit_code == cli("derive", spec).exit_code


@pytest.mark.parametrize("command", ["derive", "design", "stability", "simulate", "export",
                                     "check"])
def test_a_delay_without_its_unit_is_refused_by_every_command_at_once(cli, tmp_path, command):
    # `delay: 30` (a forgotten ms) made derive run for minutes; every command now applies the
    # stability analysis's bound before any work, at the value's position, with the hint.
    spec = tmp_path / "d30.yaml"
    text = NEW_USER.replace("  delay: 30 ms", "  delay: 30")
    spec.write_text(text)
    line = text.splitlines().index("  delay: 30") + 1
    started = time.monotonic()
    extra = ["--to", "franka"] if command == "export" else []
    run = cli(command, spec, *extra)
    assert time.monotonic() - started < 10  # refused before any work (seconds, not minutes)
    assert run.exit_code == (1 if command == "check" else 2)
    said = run.stdout if command == "check" else run.stderr
    assert f"{spec}:{line}:" in said and "a unit missing?" in said, said


def test_an_insertion_without_friction_is_refused_where_it_is_missing(cli, tmp_path):
    spec = tmp_path / "nofriction.yaml"
    spec.write_text(NEW_USER.replace("    friction: 0.3\n", ""))
    run = cli("derive", spec)
    assert run.exit_code == 2
    assert f"{spec}:8:5: task.insertion.friction: missing required key 'friction'" in run.stderr


def test_design_judges_the_specs_own_design_beside_its_recommendation(cli, tmp_path):
    # The new user's design (B = 100 N*s/m) is unstable on x and z at 30 ms (stability: K_min
    # 5279 N/m at this B); design used to PASS the spec on its recommendation alone. Its
    # verdict is now the spec's design's, with the recommendation beside it; the margins of
    # results.current are the recommendation's constraints at the design: stability
    # K/K_lo - 1 = 200/5279 - 1 = -0.962 on x (stability's K_min; 1e-3).
    spec = tmp_path / "new.yaml"
    spec.write_text(NEW_USER)
    run = cli("design", spec, "--json", "-")
    assert run.exit_code == 1
    report = run.json()
    current = report["results"]["current"]
    assert report["pass"] is False and current["pass"] is False
    assert report["results"]["feasible"] is True  # the recommendation meets every constraint
    assert current["axes"]["x"]["margins"]["stability"] == pytest.approx(200 / 5279 - 1,
                                                                         abs=1e-3)
    assert {f["where"] for f in report["findings"]} == {"results.current.axes.x",
                                                        "results.current.axes.z"}
    text = cli("design", spec).stdout
    assert "The spec's design, judged on the same constraints" in text
    assert "the spec's design: smallest margin" in text and "the recommendation:" in text
    # A design the loop holds (B = 300: stable on both axes per stability) passes.
    spec.write_text(NEW_USER.replace("{damping: 100 N*s/m}", "{damping: 300 N*s/m}"))
    assert cli("design", spec).exit_code == cli("stability", spec).exit_code == 0


def test_designs_recommendation_written_back_is_recommended_again(cli, tmp_path):
    # Issue 24: the damping table was centred on the spec's own damping, so writing the
    # recommendation back moved it (K_x 2016 -> 1906 N/m). It is a fixed point now (1e-6).
    spec = tmp_path / "new.yaml"
    spec.write_text(NEW_USER)
    first = cli("design", spec, "--json", "-").json()["results"]["axes"]["x"]["recommended"]
    spec.write_text(NEW_USER.replace(
        "x: {stiffness: 200 N/m}",
        f"x: {{stiffness: {first['stiffness']!r} N/m, damping: {first['damping']!r} N*s/m}}"))
    again = cli("design", spec, "--json", "-").json()
    second = again["results"]["axes"]["x"]["recommended"]
    assert second["stiffness"] == pytest.approx(first["stiffness"], rel=1e-6)
    assert second["damping"] == pytest.approx(first["damping"], rel=1e-6)
    # ... and the spec's design is now the recommendation, judged as it is.
    assert again["results"]["current"]["axes"]["x"]["smallest_margin"] == pytest.approx(
        again["results"]["axes"]["x"]["smallest_margin"], abs=1e-6)


@pytest.mark.parametrize(("angle", "inserts"), [("40 deg", False), ("50 deg", True)])
def test_the_chamfer_must_capture_the_peg_before_jamming_is_judged(cli, tmp_path, angle,
                                                                   inserts):
    # The report's planar task (Y_mis = Z_D = 3.25 cm): at 40 deg the chamfer is
    # Z_D tan(40 deg) = 27.27 mm wide, so the corner lands on the flat face; derive and check
    # used to PASS it while simulate jammed at the chamfer. At 50 deg (38.7 mm) all insert.
    import math

    spec = tmp_path / "p.yaml"
    spec.write_text((SPECS / "planar_insertion.yaml").read_text().replace(
        "chamfer_angle: 45 deg", f"chamfer_angle: {angle}"))
    codes = {c: cli(c, spec).exit_code for c in ("derive", "check", "design", "simulate")}
    assert codes == dict.fromkeys(codes, 0 if inserts else 1)
    capture = cli("derive", spec, "--json", "-").json()["results"]["insertion"]["capture"]
    assert capture["chamfer_width"] == pytest.approx(
        0.0325 * math.tan(math.radians(float(angle.split()[0]))), rel=1e-12)
    assert capture["pass"] is inserts
    if not inserts:
        assert "chamfer-capture" in cli("check", spec).stdout


def test_verify_is_inconclusive_where_an_interval_straddles_its_tolerance(cli, tmp_path):
    # Issue 24: a spec stating the truth (K = B = 525) and a closed-loop record read through
    # its reference: the 95 % interval of K holds the spec but also values beyond its 10 %
    # tolerance, so the evidence cannot decide. It was FAIL; it is INCONCLUSIVE (exit 1).
    from tests.synthetic import closed_loop_record, write_csv

    t, x, f, r = closed_loop_record(525.0, 525.0, 8000.0, 0.5, seed=1)
    record = tmp_path / "loop.csv"
    write_csv(record, {"t": t, "x": x, "fx": f, "x2": r})
    spec = tmp_path / "truth.yaml"
    spec.write_text("name: truth\nimpedance:\n  x: {stiffness: 525 N/m, damping: 525 N*s/m}\n"
                    "verification:\n  parameter_tolerance_percent: 10\n")
    run = cli("verify", record, "--spec", spec, "--reference", "x2", "--json", "-")
    assert run.exit_code == 1
    report = run.json()
    axis = report["results"]["axes"]["x"]
    lo, hi = axis["fit_ci"]["stiffness"]
    # The straddle, from the interval itself: it holds 525 and reaches past 525 -+ 10 %.
    assert lo <= 525.0 <= hi and (lo < 472.5 or hi > 577.5)
    assert report["verdict"] == axis["verdict"] == "inconclusive"
    assert report["pass"] is False and axis["pass"] is False
    item = next(i for i in axis["comparison"]["items"] if i["name"] == "stiffness")
    assert item["verdict"] == "inconclusive" and item["tolerance"] == pytest.approx([472.5, 577.5])
    text = cli("verify", record, "--spec", spec, "--reference", "x2").stdout
    assert "INCONCLUSIVE" in text and "a longer record" in text
    # A band reaching noisier bins (coherence >= 0.8, to 2 Hz): one bin's |Z| is 3.56 dB off
    # against the 3 dB tolerance, but its own 95 % interval (relative error
    # 1.96 sqrt((1 - g) / (2 n_d g)), Bendat & Piersol eq. 9.90) reaches back inside it: the
    # truth is not failed on one noisy bin (it was: FAIL, "magnitude off by +3.56 dB").
    spec.write_text(spec.read_text() + "  coherence_threshold: 0.8\n")
    wide = cli("verify", record, "--spec", spec, "--reference", "x2", "--json", "-").json()
    (magnitude,) = [i for i in wide["results"]["axes"]["x"]["comparison"]["items"]
                    if i["name"] == "magnitude"]
    lo, hi = magnitude["interval"]
    assert abs(magnitude["value"]) > 3.0 and lo < 3.0 < hi
    assert magnitude["verdict"] == wide["verdict"] == "inconclusive"


def test_verify_fails_an_axis_the_records_do_not_measure(cli, tmp_path):
    # A renamed column used to turn the gate green (NOTHING JUDGED, exit 0).
    spec = tmp_path / "y.yaml"
    spec.write_text("name: y-only\nimpedance:\n  y: {stiffness: 3 lbf/in, damping: 3 lbf*s/in}\n")
    run = cli("verify", SPECS / "measurements" / "testbed_x_force.csv", "--spec", spec,
              "--json", "-")
    assert run.exit_code == 1
    report = run.json()
    assert report["results"]["axes"]["y"]["verdict"] == "fail"
    assert any("y: not verified: no y column" in n for n in report["notes"])
    assert [f["where"] for f in report["findings"]] == ["results.axes.y"]


@pytest.mark.parametrize("debug", [False, True])
def test_ctrl_c_exits_130_with_interrupted(debug):
    # A sweep of 2000 simulations (about a minute), interrupted after it has started.
    import signal
    import subprocess
    import sys

    args = [sys.executable, "-m", "impedtool", "simulate", str(SPECS / "planar_insertion.yaml"),
            "--sweep", "friction=0.1:0.5:2000", "--jobs", "1", *(["--debug"] if debug else [])]
    process = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(3.0)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130
    assert stderr.strip().endswith("interrupted")
    assert ("Traceback" in stderr) is debug


def test_design_never_calls_feasible_a_recommendation_its_simulation_fails(cli, tmp_path):
    # The new user's task with velocity errors (so z has a recommendation) simulated against a
    # 2e5 N/m contact the spec sets apart from its 10 kN/m environment: the recommendation
    # meets every margin on the environment, but its own simulation is unstable, so it is not
    # usable and results.feasible is false.
    text = NEW_USER.replace("x: {max_position_error: 1 mm}",
                            "x: {max_position_error: 1 mm, max_velocity_error: 2 mm/s}").replace(
        "z: {max_position_error: 1 cm}", "z: {max_position_error: 1 cm, max_velocity_error: 2 mm/s}")
    spec = tmp_path / "s.yaml"
    spec.write_text(text + "simulation:\n  contact: {stiffness: 2e5 N/m, damping: 0 N*s/m}\n")
    report = cli("design", spec, "--simulate", "--json", "-").json()
    (simulated,) = report["results"]["simulations"]
    assert simulated["pass"] is False and simulated["outcome"] == "unstable"
    assert report["results"]["feasible"] is False and report["pass"] is False
    assert any("the recommendation is not usable" in n for n in report["notes"])
    assert any("--simulate: contact: simulation.contact" in n for n in report["notes"])
    # With the spec's own environment as the contact the same recommendation inserts.
    spec.write_text(text)
    report = cli("design", spec, "--simulate", "--json", "-").json()
    assert report["results"]["feasible"] is True
    assert all(s["pass"] for s in report["results"]["simulations"])
