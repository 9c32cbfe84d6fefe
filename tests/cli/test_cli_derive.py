"""derive from the command line: shipped specs, the JSON report, exit codes, every error class."""

from __future__ import annotations

import json
import math

import pytest

from tests.support import SPECS, STIFF_LOOP_SPEC, run_process

GOOD = """\
name: t
task:
  force_limit: 10 N
  insertion:
    chamfer_angle: 45 deg
    friction: 0.3
    lateral_misalignment: 3.25 cm
    chamfer_end_depth: 3.25 cm
    slot_end_depth: 5.0 cm
    reference_final_depth: 8.0 cm
impedance:
  z: {stiffness: 0.62 N/cm, damping: 1.5 N*s/cm}
  y: {stiffness: 0.035 N/cm, damping: 1.5 N*s/cm}
"""


@pytest.mark.parametrize(("name", "code", "mu"), [
    ("planar_insertion.yaml", 0, 0.9256), ("planar_insertion_exp2.yaml", 0, 0.716),
    ("planar_insertion_exp3.yaml", 0, 0.443), ("planar_insertion_exp4.yaml", 1, 0.188),
])
def test_shipped_experiments(cli, name, code, mu):
    run = cli("derive", SPECS / name, "--json", "-")
    assert run.exit_code == code
    report = run.json()
    assert report["tool"] == "impedtool"
    assert report["command"] == "derive"
    assert report["pass"] is (code == 0)
    ins = report["results"]["insertion"]
    # Report section 4.1.2: 0.92, 0.72, 0.44, 0.19 (printed rounded; tolerance 0.005 here
    # against this implementation's unrounded values from the printed stiffnesses).
    assert ins["max_friction"] == pytest.approx(mu, abs=5e-4)
    assert ins["friction_limit"] == pytest.approx(1.0)
    for key in ("friction_limit", "min_stiffness_ratio", "max_friction", "chamfer_ok", "slot_ok"):
        assert key in ins
    for name, axis in report["results"]["axes"].items():
        # A rotational axis's force is a torque, and its keys say so.
        quantity = "torque" if name.startswith("r") else "force"
        for key in ("stiffness_max", "damping_max", "inertia_max", f"peak_{quantity}",
                    f"within_{quantity}_limit", f"{quantity}_margin"):
            assert key in axis
        assert not [k for k in axis if ("force" if quantity == "torque" else "torque") in k]
    assert report["results"]["recommended"]


def test_every_shipped_spec_loads_and_derives(cli):
    for path in sorted(SPECS.glob("*.yaml")):
        run = cli("derive", path)
        assert run.exit_code in (0, 1), (path, run.stderr)


def test_issue_example_axes_fail_chamfer(cli, tmp_path):
    # The issue's example puts the insertion on z with z the soft axis: it must jam.
    spec = tmp_path / "s.yaml"
    spec.write_text(GOOD.replace("z: {stiffness: 0.62", "z: {stiffness: 0.035").replace(
        "y: {stiffness: 0.035", "y: {stiffness: 0.62"))
    run = cli("derive", spec, "--json", "-")
    assert run.exit_code == 1
    assert run.json()["results"]["insertion"]["chamfer_ok"] is False


def test_units_do_not_change_results(cli, tmp_path):
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text(GOOD)
    b.write_text(GOOD.replace("3.25 cm", "32.5 mm").replace("8.0 cm", "0.08 m")
                 .replace("0.62 N/cm", "0.35404 lbf/in").replace("10 N", "2.24809 lbf"))
    ra, rb = cli("derive", a, "--json", "-").json(), cli("derive", b, "--json", "-").json()
    assert rb["results"]["insertion"]["max_friction"] == pytest.approx(
        ra["results"]["insertion"]["max_friction"], rel=1e-4)
    assert rb["inputs"]["task"]["z"]["force_limit"] == pytest.approx(10.0, rel=1e-5)


def test_json_file_written_atomically_and_kept_on_error(cli, tmp_path):
    spec, out = tmp_path / "s.yaml", tmp_path / "r.json"
    spec.write_text(GOOD)
    assert cli("derive", spec, "--json", out).exit_code == 0
    before = out.read_text()
    assert json.loads(before)["pass"] is True
    spec.write_text(GOOD.replace("0.3\n", "nope\n"))
    assert cli("derive", spec, "--json", out).exit_code == 2
    assert out.read_text() == before
    assert not list(tmp_path.glob(".r.json.*"))


BAD = {
    "wrong dimension": ("name: t\nimpedance:\n  z: {stiffness: 3 kg}\n", 3, 18,
                        "impedance.z.stiffness: expected a stiffness (force/length), got '3 kg'"),
    "unknown key": ("name: t\nimpedance:\n  z: {stifness: 3}\n", 3, 7, "unknown key 'stifness'"),
    "missing name": ("impedance: {}\n", 1, 1, "missing required key 'name'"),
    "nan": ("name: t\nimpedance:\n  z: {stiffness: .nan}\n", 3, 18, "not finite"),
    "inf string": ("name: t\nimpedance:\n  z: {stiffness: inf N/m}\n", 3, 18, "not finite"),
    "negative": ("name: t\nmanipulator:\n  axes:\n    z: {inertia: -1 kg}\n", 4, 18,
                 "must not be negative"),
    "not a mapping": ("- 1\n- 2\n", 1, 1, "expected a mapping"),
    "empty": ("", 1, 1, "file is empty"),
    "only a comment": ("# nothing\n", 1, 1, "file is empty"),
    "syntax": ("name: t\nimpedance: {z: [1\n", 3, 1, "YAML syntax error"),
    "duplicate": ("name: t\nname: u\n", 2, 1, "duplicate key 'name'"),
    "chamfer angle": (GOOD.replace("45 deg", "90 deg"), 5, 20, "strictly between 0 and 90"),
    "chamfer angle zero": (GOOD.replace("45 deg", "0 deg"), 5, 20, "must be positive"),
    "depths": (GOOD.replace("8.0 cm", "3 cm"), 10, 28, "beyond the chamfer end"),
    "rotational units": ("name: t\nimpedance:\n  rx: {stiffness: 3 N/m}\n", 3, 19,
                         "expected a rotational stiffness"),
    "unknown unit": ("name: t\nimpedance:\n  z: {stiffness: 3 furlongs/fortnight/N}\n", 3, 18,
                     "expected a stiffness"),
    "python tag": ("name: !!python/object:os.system x\n", 1, 7, "YAML syntax error"),
    "two documents": ("name: t\n---\nname: u\n", 3, 1, "more than one YAML document"),
    "same axes": (GOOD.replace("    chamfer_angle", "    lateral_axis: z\n    chamfer_angle"),
                  5, 19, "other than the insertion axis"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_spec_reports_file_line_column(cli, tmp_path, case):
    text, line, column, message = BAD[case]
    spec = tmp_path / "bad.yaml"
    spec.write_text(text)
    run = cli("derive", spec)
    assert run.exit_code == 2
    assert "Traceback" not in run.stderr + run.stdout
    assert f"{spec}:{line}:{column}:" in run.stderr
    assert message in run.stderr


def test_missing_file(cli, tmp_path):
    run = cli("derive", tmp_path / "nope.yaml")
    assert run.exit_code == 2
    assert "nope.yaml:1:1: file not found" in run.stderr


def test_alias_bomb_refused_quickly(cli, tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, 12):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
    spec = tmp_path / "bomb.yaml"
    spec.write_text("name: t\n" + "\n".join(lines) + "\n")
    run = cli("derive", spec)
    assert run.exit_code == 2
    assert "refused" in run.stderr


def test_huge_file_refused(cli, tmp_path):
    spec = tmp_path / "huge.yaml"
    spec.write_text("name: t\n" + "# padding\n" * 200_000)
    run = cli("derive", spec)
    assert run.exit_code == 2
    assert "refused" in run.stderr


def test_all_files_problems_collected(cli, tmp_path):
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text("name: t\nimpedance:\n  z: {stiffness: 3 kg, damping: 2 m}\n")
    b.write_text("nam: t\n")
    run = cli("derive", a, b)
    assert run.exit_code == 2
    assert f"{a}:3:18:" in run.stderr
    assert f"{a}:3:33:" in run.stderr
    assert f"{b}:1:1:" in run.stderr


def test_json_to_missing_directory_is_usage_error(cli, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text(GOOD)
    run = cli("derive", spec, "--json", tmp_path / "no" / "r.json")
    assert run.exit_code == 2
    assert "--json" in run.stderr


def test_infinite_bounds_are_json_strings(cli, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("name: t\ntask:\n  force_limit: 5 N\n  axes:\n"
                    "    x: {max_position_error: 0 m, max_velocity_error: 1 cm/s}\n")
    report = cli("derive", spec, "--json", "-").json()
    assert report["results"]["axes"]["x"]["stiffness_max"] == "inf"
    assert report["results"]["axes"]["x"]["damping_max"] == pytest.approx(500.0)
    assert not math.isnan(report["results"]["axes"]["x"]["damping_max"])


def test_version_help_and_module_entry_point():
    assert run_process("--version").stdout.startswith("impedtool ")
    proc = run_process("--help")
    assert proc.returncode == 0
    assert "derive" in proc.stdout
    proc = run_process("derive", str(SPECS / "planar_insertion.yaml"))
    assert proc.returncode == 0
    assert "PASS" in proc.stdout


def test_help_imports_no_heavy_module():
    import subprocess
    import sys

    code = ("import sys; from impedtool import cli; "
            "sys.argv=['impedtool','--help']\ntry:\n    cli.main()\nexcept SystemExit:\n    pass\n"
            "heavy=[m for m in ('numpy','scipy','control','matplotlib','pint','pydantic') "
            "if m in sys.modules]\nprint('HEAVY', heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout
    assert "HEAVY []" in out


def test_schema_lists_sections(cli):
    run = cli("schema")
    assert run.exit_code == 0
    schema = json.loads(run.stdout)
    assert {"name", "task", "impedance", "manipulator", "environment"} <= set(schema["properties"])




def test_a_recommendation_the_manipulator_cannot_hold_is_named(cli, tmp_path):
    # Issue 11: the stiffest design within the force limit, K = (50 - 20 * 0.01) / 0.01 =
    # 4980 N/m, is below the loop's K_min = 13163 N/m at B = 20 N*s/m. derive now shows
    # `design`'s recommendation: the largest smallest margin, here stable (just above K_min at
    # its damping, `stability`'s K_min there to 1e-9) but over the force limit: no design meets
    # both, and derive says it is not usable rather than recommending an unstable one.
    spec = tmp_path / "s.yaml"
    spec.write_text(STIFF_LOOP_SPEC)
    report = cli("derive", spec, "--json", "-").json()
    rec = report["results"]["recommended"]["x"]
    assert rec["stable"] is True
    stability = cli("stability", spec, "--damping", repr(rec["damping"]), "--json", "-").json()
    bound = stability["results"]["axes"]["x"]["boundaries"][0]
    k_min = bound["stiffness_min"][bound["damping"].index(rec["damping"])]
    assert rec["stiffness_min"] == pytest.approx(k_min, rel=1e-9)
    assert rec["stiffness"] > k_min
    assert rec["force_margin"] < 0 and rec["smallest_margin"] < 0
    assert any("not a usable recommendation" in n for n in report["notes"])


@pytest.mark.parametrize("command", ["derive", "design", "stability", "verify", "simulate",
                                     "rank", "check", "export"])
def test_help_shows_placeholders_not_types(cli, command):
    # typer shows an argument's type beside its metavar ("SPEC.yaml <path>") and wraps an
    # optional one twice ("[[SPEC.yaml]]"); the help shows the placeholder alone.
    run = cli(command, "--help")
    assert run.exit_code == 0
    text = run.stdout
    assert "<path>" not in text and "[[" not in text and "...]..." not in text
    assert not any(f"<{t}" in text for t in ("list[", "str>", "int>", "float>"))
