"""Files and streams: permissions of what the tool writes, links, inputs never overwritten,
`--json -` alone on stdout, the GitHub summary counting what it found, units in headers."""

from __future__ import annotations

import json
import os
import stat

import pytest

from tests.support import CORPUS, SPECS, run_process


@pytest.fixture
def umask_022():
    old = os.umask(0o022)
    yield
    os.umask(old)


def test_reports_get_the_permissions_an_ordinary_file_gets(cli, tmp_path, umask_022):
    target = tmp_path / "report.json"
    assert cli("derive", SPECS / "planar_insertion.yaml", "--json", target).exit_code == 0
    assert stat.S_IMODE(target.stat().st_mode) == 0o644  # 0666 less the umask, not mkstemp's 0600
    target.chmod(0o640)
    cli("derive", SPECS / "planar_insertion.yaml", "--json", target)
    assert stat.S_IMODE(target.stat().st_mode) == 0o640  # an existing file keeps its mode


def test_a_linked_report_is_written_through_the_link(cli, tmp_path):
    real, link = tmp_path / "real.json", tmp_path / "link.json"
    real.write_text("{}")
    link.symlink_to(real)
    assert cli("derive", SPECS / "planar_insertion.yaml", "--json", link).exit_code == 0
    assert link.is_symlink()
    assert json.loads(real.read_text())["command"] == "derive"


def test_no_output_replaces_an_input(cli, tmp_path):
    spec = tmp_path / "spec.yaml"
    text = (SPECS / "truss_connector_y.yaml").read_text()
    spec.write_text(text)
    run = cli("derive", spec, "--json", spec)
    assert run.exit_code == 2 and "refusing to write over it" in run.stderr
    run = cli("export", spec, "--to", "franka", "--output", spec)
    assert run.exit_code == 2
    assert spec.read_text() == text


def test_json_to_stdout_is_only_json(tmp_path):
    # The iiwa export writes Java to stdout without --output: with --json - that is refused.
    mixed = run_process("export", str(SPECS / "testbed_spring.yaml"), "--to", "iiwa",
                        "--json", "-")
    assert mixed.returncode == 2 and "--output" in mixed.stderr and mixed.stdout == ""
    clean = run_process("export", str(SPECS / "testbed_spring.yaml"), "--to", "iiwa",
                        "--output", str(tmp_path / "Mode.java"), "--json", "-")
    assert json.loads(clean.stdout)["command"] == "export"


def test_github_summary_counts_what_it_found(cli):
    run = cli("check", CORPUS / "force_limit.yaml", "--format", "github")
    lines = run.stdout.splitlines()
    assert lines[0].startswith("::error ")
    assert lines[-1] == "1 file checked: 1 error, 0 warnings"


def test_units_in_brackets_are_shown(cli):
    run = cli("stability", SPECS / "testbed_spring.yaml")
    assert "rightmost root [rad/s]" in run.stdout
    assert "delay margin [s]" in run.stdout
    derive = cli("derive", SPECS / "planar_insertion.yaml")
    assert "dx [m]" in derive.stdout and "K [N/m]" in derive.stdout


def test_nothing_judged_is_not_a_pass(cli, tmp_path):
    bare = tmp_path / "bare.yaml"
    bare.write_text("name: only-a-name\n")
    # (A spec with a loop and a design, as testbed_spring.yaml, is judged by derive: its
    # stability; test_derive_judges_the_specs_own_design_on_its_loop.)
    for args in (["derive", bare], ["stability"],
                 ["verify", SPECS / "measurements" / "testbed_x_force.csv"]):
        run = cli(*args, "--json", "-")
        assert run.exit_code == 0, args
        assert run.json()["pass"] is None, args
        assert any(n.startswith("nothing judged") for n in run.json()["notes"]), args
        assert "NOTHING JUDGED" in cli(*args).stdout
    several = cli("derive", bare, SPECS / "planar_insertion.yaml", "--json", "-").json()
    assert several["pass"] is True
    assert [r["pass"] for r in several["reports"]] == [None, True]


def test_rotational_axes_speak_of_torque_and_rotational_units(cli, tmp_path):
    spec = tmp_path / "rot.yaml"
    spec.write_text(
        "name: rot\ntask:\n  torque_limit: 1.5 N*m\n  axes: {rz: {max_position_error: 0.1 rad}}\n"
        "impedance: {rz: {stiffness: 20 N*m/rad, damping: 2 N*m*s/rad}}\n"
        "manipulator:\n  delay: 0.01 s\n"
        "  axes: {rz: {inertia: 0.05 kg*m^2, damping: 2 N*m*s/rad, stiffness: 300 N*m/rad}}\n"
        "environment: {axes: {rz: {stiffness: 50 N*m/rad}}}\n")
    derive = cli("derive", spec, "--json", "-")
    assert any("peak torque 2 N*m exceeds the limit 1.5 N*m" in n for n in derive.json()["notes"])
    check = cli("check", spec, "--select", "force-limit")
    assert "peak torque 2 N*m exceeds the torque limit 1.5 N*m on axis rz" in check.stdout
    stability = cli("stability", spec).stdout
    assert "Km=300 N*m/rad" in stability and "Jm=0.05 kg*m^2" in stability
    assert "B [N*m*s/rad]" in stability and "N*s/m" not in stability


def test_a_killed_writers_temporary_is_cleaned_up_and_a_live_ones_is_not(cli, tmp_path):
    target = tmp_path / "report.json"
    stale, live = tmp_path / ".report.json.abc123.tmp", tmp_path / ".report.json.def456.tmp"
    stale.write_text("{")
    live.write_text("{")
    old = 1_000_000_000
    os.utime(stale, (old, old))
    assert cli("derive", SPECS / "planar_insertion.yaml", "--json", target).exit_code == 0
    assert not stale.exists() and live.exists()
    assert json.loads(target.read_text())["command"] == "derive"
