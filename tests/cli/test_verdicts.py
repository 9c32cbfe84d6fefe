"""One verdict vocabulary in every command's JSON: `pass` (true, false or null) at the top and
on each judged item, and `findings` naming what failed and where; torques named as torques."""

from __future__ import annotations

import re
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
