"""`check` fails whatever `export` fails on the spec's own export target, by construction: the
rule maps export's findings (issue 40)."""

from __future__ import annotations

import shutil
from pathlib import Path

from tests.support import SPECS


def _testbed(tmp_path: Path, extra: str, stiffness: str | None = None) -> Path:
    text = (SPECS / "testbed_spring.yaml").read_text()
    if stiffness is not None:
        text = text.replace("x: {stiffness: 50 lbf/in}", f"x: {{stiffness: {stiffness}}}")
    shutil.copytree(SPECS / "measurements", tmp_path / "measurements", dirs_exist_ok=True)
    spec = tmp_path / "spec.yaml"
    spec.write_text(text + extra)
    return spec


def test_an_admittance_file_that_diverges_in_contact_fails_check_too(cli, tmp_path):
    """The written ros2-admittance law at 250 Hz against a 1 MN/m environment: its one-update
    spectral radius in contact is above 1. `export` fails, and `check` reports it at the rate."""
    spec = _testbed(tmp_path, "export: {target: ros2-admittance, rate: 250 Hz}\n", "1e6 N/m")
    exported = cli("export", spec, "--to", "ros2-admittance", "--output", tmp_path / "a.yaml",
                   "--json", "-")
    assert exported.exit_code == 1
    contact = exported.json()["results"]["contact"]
    assert contact and contact[0]["stable"] is False and contact[0]["contact_radius"] > 1.0
    checked = cli("check", spec)
    assert checked.exit_code == 1
    line = next(x for x in checked.stdout.splitlines() if "export-target" in x)
    assert "admittance loop in contact" in line and "diverges" in line
    assert ":29:" in line  # the export section's rate, the line that sets it


def test_a_torque_target_whose_loop_cannot_be_judged_does_not_pass(cli, tmp_path):
    """crisp (a torque-based Cartesian impedance) from the testbed's position-based spec: the
    exported gains' loop cannot be judged from it, so the export is not a pass (it was exit 0)."""
    spec = _testbed(tmp_path, "")
    run = cli("export", spec, "--to", "crisp", "--output", tmp_path / "c.yaml", "--json", "-")
    assert run.exit_code == 1
    assert any("crisp torque loop not judged" in f["message"] for f in run.json()["findings"])
