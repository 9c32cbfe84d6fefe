"""Hostile and nearly valid input: each case exits 2 with the file's position and names the
value, or is read as the user meant; none hangs, none crashes, none changes a value silently."""

from __future__ import annotations

import math
import os
import re
import time

import pytest

from tests.support import SPECS

TASK = """\
name: hostile
task:
  force_limit: 10 N
  axes: {{z: {{max_position_error: 1 cm}}}}
impedance:
  z: {{stiffness: {value}}}
"""


@pytest.mark.parametrize(("value", "says"), [
    ("'\u22120.5 N/cm'", "Unicode minus"),
    ("'1,5 N/m'", "comma"),
    ("'10**10**10 N/m'", "powers"),
    ("'1e-400 N/m'", "smallest float"),
    ("'100 N/m/rad'", "angle units"),
    ("1" + "0" * 400, "401 digits"),
    ("017", "leading zero"),
    ("'2 N/m^13'", "powers"),
])
def test_values_that_would_change_silently_are_errors_at_their_position(cli, tmp_path, value,
                                                                        says):
    spec = tmp_path / "s.yaml"
    spec.write_text(TASK.format(value=value))
    started = time.monotonic()
    run = cli("derive", spec)
    assert time.monotonic() - started < 5
    assert run.exit_code == 2
    assert f"{spec}:6:" in run.stderr and "impedance.z.stiffness" in run.stderr
    assert says in run.stderr
    assert "Traceback" not in run.stderr


def test_friction_is_a_plain_number_not_an_angle(cli, tmp_path):
    spec = tmp_path / "s.yaml"
    text = (SPECS / "planar_insertion.yaml").read_text().replace("friction: 0.3",
                                                                 "friction: 30 deg")
    assert "30 deg" in text
    spec.write_text(text)
    run = cli("derive", spec)
    assert run.exit_code == 2 and "task.insertion.friction" in run.stderr
    assert "takes no unit" in run.stderr


def test_yaml_1_1_sexagesimal_is_not_read_as_90(cli, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("name: t\nmanipulator:\n  delay: 1:30\n")
    run = cli("derive", spec)
    assert run.exit_code == 2 and f"{spec}:3:10: manipulator.delay" in run.stderr
    assert "'1:30'" in run.stderr


def test_report_unit_spellings_are_read_as_meant(cli, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("name: t\nimpedance:\n  z: {stiffness: 3 lbf/in, damping: 1.26 Nt-sec/cm}\n")
    run = cli("derive", spec, "--json", "-")
    assert run.exit_code == 0
    z = run.json()["inputs"]["impedance"]["z"]
    assert z["damping"] == pytest.approx(126.0)
    assert z["stiffness"] == pytest.approx(3 * 4.4482216152605 / 0.0254)


def test_merge_keys_are_supported_with_positions(cli, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("name: t\nx-defaults: &arm {stiffness: 3 kg}\nimpedance:\n"
                    "  z:\n    <<: *arm\n    damping: 1 N*s/m\n")
    run = cli("derive", spec)
    # The merged value is wrong, and is reported where it was written (line 2), under its path.
    assert run.exit_code == 2
    assert "impedance.z.stiffness" in run.stderr and f"{spec}:2:" in run.stderr


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="POSIX FIFOs")
def test_a_fifo_or_device_is_refused_without_reading(cli, tmp_path):
    fifo = tmp_path / "f.yaml"
    os.mkfifo(fifo)
    started = time.monotonic()
    run = cli("derive", fifo)
    assert run.exit_code == 2 and "not a regular file" in run.stderr
    run = cli("derive", "/dev/zero")
    assert run.exit_code == 2 and "not a regular file" in run.stderr
    run = cli("verify", "/dev/zero")
    assert run.exit_code == 2 and "not a regular file" in run.stderr
    assert time.monotonic() - started < 5


def test_deep_nesting_is_refused_not_a_recursion_error(cli, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("name: t\ndescription: " + "[" * 800 + "]" * 800 + "\n")
    run = cli("derive", spec)
    assert run.exit_code == 2 and "nested more than" in run.stderr


def test_check_of_an_empty_directory_checks_nothing_and_says_so(cli, tmp_path):
    run = cli("check", tmp_path)
    assert run.exit_code == 2 and "nothing was checked" in run.stderr


def test_a_csv_with_a_byte_order_mark_reads(cli, tmp_path):
    source = (SPECS / "measurements" / "testbed_x_force.csv").read_text()
    csv = tmp_path / "bom.csv"
    csv.write_text("\ufeff" + source, encoding="utf-8")
    plain = cli("verify", SPECS / "measurements" / "testbed_x_force.csv", "--json", "-").json()
    with_bom = cli("verify", csv, "--json", "-").json()
    assert with_bom["results"]["axes"]["x"]["fit"] == plain["results"]["axes"]["x"]["fit"]


def test_trial_metadata_gets_the_spec_loaders_protections(cli, tmp_path):
    bomb = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
        for p, c in zip("abcdefgh", "bcdefghi", strict=True))
    trial = tmp_path / "t.csv"
    trial.write_text("t,y,fy\n" + "".join(f"{i * 0.01},{i * 0.001},0.1\n" for i in range(300)))
    (tmp_path / "t.yaml").write_text(bomb + "target: {y: 0.1}\n")
    started = time.monotonic()
    run = cli("rank", trial)
    assert time.monotonic() - started < 5
    assert run.exit_code == 2 and "refused" in run.stderr


def test_a_message_quotes_only_an_excerpt_of_a_cell(cli, tmp_path):
    csv = tmp_path / "m.csv"
    secret = "API_TOKEN=" + "s3cr3t" * 20
    csv.write_text("t,x,fx\n0,0,0\n0.1," + secret + ",1\n")
    run = cli("verify", csv)
    assert run.exit_code == 2
    assert secret not in run.stderr and "s3cr3t" * 4 not in run.stderr


PLANAR = (SPECS / "planar_insertion.yaml").read_text()
ARM = ("manipulator:\n  delay: 0.05 s\n  axes: {z: {inertia: 10 kg, stiffness: 8000 N/m}}\n"
       "environment: {axes: {z: {stiffness: 5000 N/m}}}\n")


@pytest.mark.parametrize(("name", "text", "args", "codes", "says"), [
    ("no manipulator damping", "name: bm0\nimpedance: {z: {stiffness: 500 N/m, damping: 100 N*s/m}}\n"
     + ARM, ["stability"], (0, 1), "design"),
    ("K = B = 0", "name: kb0\nimpedance: {z: {stiffness: 0 N/m, damping: 0 N*s/m}}\n" + ARM,
     ["stability"], (2,), "impedance.z.damping: expected a positive damping"),
    ("slot ends where the chamfer does", PLANAR.replace("slot_end_depth: 5.0 cm",
                                                         "slot_end_depth: 3.25 cm"),
     ["simulate", "--duration", "5"], (0, 1), "Insertion outcome"),
    ("no chamfer", PLANAR.replace("chamfer_end_depth: 3.25 cm", "chamfer_end_depth: 0 cm"),
     ["simulate", "--duration", "5"], (0, 1, 2), ""),
    ("speed 0 in a sweep", PLANAR, ["simulate", "--sweep", "insertion_speed=0:0.01:3"], (2,),
     "expected insertion_speed values > 0"),
    ("a duration of 1e12 s", PLANAR, ["simulate", "--duration", "1e12"], (2,), "at most 1e+07"),
    ("a hold of 1e6 s", PLANAR.replace("name:", "simulation: {hold_time: 1e6 s}\nname:"),
     ["simulate"], (2,), "at most 1e+07"),
])
def test_nearly_valid_specs_get_an_answer_or_a_clear_error(cli, tmp_path, name, text, args,
                                                           codes, says):
    spec = tmp_path / "s.yaml"
    spec.write_text(text)
    run = cli(args[0], spec, *args[1:])
    assert run.exit_code in codes, (name, run.stderr)
    assert says in run.stdout + run.stderr, name
    assert "internal error" not in run.stderr and "Traceback" not in run.stderr


def test_bad_data_files_and_options_are_errors_not_crashes(cli, tmp_path):
    import numpy as np

    npz = tmp_path / "r.npz"
    np.savez(npz, t=np.arange(1000) * 1e-3, x=np.ones(1000), fx=np.ones(1000))
    truncated = tmp_path / "cut.npz"
    truncated.write_bytes(npz.read_bytes()[:500])
    one = tmp_path / "one.csv"
    one.write_text("# target: {y: 0.05}\nt,y,fy\n0,0,0\n")
    cases = [
        (["verify", truncated], "truncated or not an NPZ"),
        (["rank", one], "at least 10 samples"),
        (["verify", SPECS / "measurements" / "testbed_x_force.csv", "--band", "100:200"],
         "frequencies run to 16.5 Hz"),
        (["stability", "--sweep", "delay=0:0.3:10000000"], "at most 5000 points"),
        (["stability", "--damping-range", "1:1e12:100001"], "at most 100000 dampings"),
        (["export", SPECS / "truss_connector_y.yaml", "--to", "franka", "--tolerance", "nan"],
         "--tolerance"),
        (["export", SPECS / "truss_connector_y.yaml", "--to", "ros2-admittance", "--rate", "0"],
         "--rate"),
    ]
    for args, says in cases:
        started = time.monotonic()
        run = cli(*args)
        assert run.exit_code == 2, (args, run.stderr)
        assert says in run.stderr, (args, run.stderr)
        assert time.monotonic() - started < 10, args


@pytest.mark.parametrize("target", ["/etc/passwd", "../../outside/.env", "link.csv"])
def test_a_spec_cannot_make_check_read_files_outside_its_project(cli, tmp_path, target):
    project = tmp_path / "project"
    (project / "specs").mkdir(parents=True)
    (project / "pyproject.toml").write_text("[tool.impedtool]\npaths = ['specs']\n")
    outside = tmp_path / "outside"
    outside.mkdir()
    secret = outside / ".env"
    secret.write_text("API_TOKEN=" + "s3cr3t" * 8 + "\n")
    (project / "specs" / "link.csv").symlink_to(secret)
    spec = project / "specs" / "s.yaml"
    spec.write_text(f"name: leak\nimpedance: {{x: {{stiffness: 1 N/m}}}}\n"
                    f"verification: {{measurements: ['{target}']}}\n")
    for fmt in ("text", "sarif"):
        run = cli("check", spec, "--format", fmt)
        assert run.exit_code == 1
        assert "leaves the project" in run.stdout
        assert "s3cr3t" not in run.stdout + run.stderr and "root:x" not in run.stdout
    verify = cli("verify", "--spec", spec)
    assert verify.exit_code == 2 and "leaves the project" in verify.stderr
    # Allowed on the command line, the file is read (and, not being a measurement, refused
    # with at most a short excerpt).
    if target != "/etc/passwd":
        allowed = cli("check", spec, "--allow-path", outside)
        assert "leaves the project" not in allowed.stdout
        assert "s3cr3t" * 4 not in allowed.stdout


@pytest.mark.parametrize(("body", "line", "says"), [
    ("0,0,1\n# a note\n\n0.1,abc,1\n", 6, "got 'abc'"),     # a comment and a blank line before
    ("0,0,1\n0.1,0.2\n0.2,0,1\n", 4, "expected 3 cells"),   # a short row
])
def test_csv_errors_name_the_line_an_editor_shows(cli, tmp_path, body, line, says):
    csv = tmp_path / "m.csv"
    csv.write_text("# recorded 2026-12-13\nt,x,fx\n" + body)
    run = cli("verify", csv)
    assert run.exit_code == 2
    assert f"row {line}" in run.stderr and says in run.stderr


def test_a_delay_beyond_the_bound_is_refused_at_once_not_run_for_minutes(cli, tmp_path):
    started = time.monotonic()
    run = cli("stability", "--delay", "3")
    assert run.exit_code == 2 and "the analysis is bounded to 40" in run.stderr
    spec = tmp_path / "slow.yaml"
    text = (SPECS / "testbed_spring.yaml").read_text().replace("delay: 0.09 s", "delay: 1e6 s")
    spec.write_text(text)
    line = text.splitlines().index("  delay: 1e6 s") + 1
    check = cli("check", spec)
    assert check.exit_code == 1  # a finding at manipulator.delay, not an internal error
    assert "bounded to" in check.stdout and f"{spec}:{line}:" in check.stdout
    assert time.monotonic() - started < 10


def test_a_timestamp_typo_is_refused_before_resampling(cli, tmp_path):
    rows = [f"{i * 1e-3:.6f},{math.sin(i / 10):.6f},{math.cos(i / 10):.6f}" for i in range(400)]
    rows[-1] = "1e12," + rows[-1].split(",", 1)[1]  # the last step: times still increase
    csv = tmp_path / "typo.csv"
    csv.write_text("t,x,fx\n" + "\n".join(rows) + "\n")
    started = time.monotonic()
    run = cli("verify", csv)
    assert run.exit_code == 2, run.stderr
    assert "would resample the record" in run.stderr and "row 401" in run.stderr
    assert time.monotonic() - started < 5


def test_one_quantity_in_two_columns_is_refused(cli, tmp_path):
    trial = tmp_path / "t.csv"
    trial.write_text("# target: {y: 0.05}\nt,y,y[mm],fy\n" + "".join(
        f"{i / 10},{i / 100},{i * 10},1\n" for i in range(12)))
    run = cli("rank", trial)
    assert run.exit_code == 2 and "appears twice" in run.stderr


def test_friction_at_the_chamfer_limit_jams_every_design(cli, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text(PLANAR.replace("friction: 0.3", "friction: 1.0"))
    run = cli("derive", spec, "--json", "-")
    insertion = run.json()["results"]["insertion"]
    assert insertion["min_stiffness_ratio"] is None  # not 8.7e15
    assert any("every design jams" in n for n in run.json()["notes"])


def test_check_has_a_time_budget_per_file(cli, tmp_path):
    run = cli("check", SPECS / "testbed_spring.yaml", SPECS / "truss_connector_y.yaml",
              "--file-budget", "0.000001", "--format", "json")
    report = run.json()
    assert run.exit_code == 1
    assert {p["rule"] for p in report["problems"]} == {"time-budget"}
    assert len(report["problems"]) == 2 and "not checked" in report["problems"][0]["message"]
    assert cli("check", SPECS / "truss_connector_y.yaml", "--file-budget", "nan").exit_code == 2


def test_more_nearly_valid_cases(cli, tmp_path):
    big = tmp_path / "big.yaml"
    big.write_text((SPECS / "testbed_spring.yaml").read_text().replace(
        "inertia: 10 kg, damping: 600 N*s/m", "inertia: 1e300, damping: 600 N*s/m"))
    line = big.read_text().splitlines().index(
        "    x: {inertia: 1e300, damping: 600 N*s/m, stiffness: 8000 N/m}") + 1
    run = cli("stability", big)
    assert run.exit_code == 2 and f"{big}:{line}:" in run.stderr
    assert "manipulator.axes.x.inertia" in run.stderr and "1e+300" in run.stderr
    empty_env = tmp_path / "dual.yaml"
    empty_env.write_text("name: h\nimpedance: {x: {stiffness: 40 N/cm, damping: 10 N*s/cm}}\n"
                         "manipulator:\n  delay: 0.09 s\n  axes: {x: {inertia: 10 kg, "
                         "damping: 600 N*s/m, stiffness: 8000 N/m}}\n"
                         "environment: {axes: {x: {}}}\ndual_arm:\n  coupling: {stiffness: 3222 N/m}\n")
    assert cli("stability", empty_env).exit_code in (0, 1)
    tower = tmp_path / "tower.csv"
    tower.write_text("t,x[10**10**10 m],fx\n0,0,0\n")
    run = cli("verify", tower)
    assert run.exit_code == 2 and "powers of powers" in run.stderr
    null_target = tmp_path / "t.csv"
    null_target.write_text("# target: {y: null}\nt,y,fy\n" + "".join(
        f"{i / 10},{i / 100},1\n" for i in range(12)))
    run = cli("rank", null_target)
    assert run.exit_code == 2 and "as numbers, got y: None" in run.stderr


def test_a_nan_after_comment_lines_is_reported_at_its_file_line(cli, tmp_path):
    # Issue 26: a NaN after '#' comment lines was reported on another line than its own.
    lines = ["# impedtool simulate trial", "# target: {y: 0.05}", "# a note", "t,y,y_ref,fy"]
    lines += [f"{i * 0.1},{i * 0.001},{i * 0.001},0.1" for i in range(20)]
    lines[4 + 8] = "0.8,nan,0.008,0.1"  # the file's 13th line
    trial = tmp_path / "trial.csv"
    trial.write_text("\n".join(lines) + "\n")
    run = cli("rank", trial)
    assert run.exit_code == 2 and "row 13:" in run.stderr, run.stderr
    measured = tmp_path / "m.csv"
    rows = ["# a measurement", "# of x", "t,x,fx"] + [f"{i / 100},{i * 1e-4},{(i % 7) * 0.1}"
                                                     for i in range(400)]
    rows[3 + 10] = "0.1,nan,0.3"  # the 14th line
    measured.write_text("\n".join(rows) + "\n")
    run = cli("verify", measured)
    assert run.exit_code == 2 and "row 14:" in run.stderr, run.stderr


def test_a_simulated_loop_delay_beyond_the_step_bound_is_refused_at_its_position(cli, tmp_path):
    # Issue 26: a manipulator-loop delay of 1e7 s (no environment, so no stability bound)
    # asked for 447 GiB of sensor history: exit 3. It is refused before any work, exit 2.
    from tests.cli.test_verdicts import NEW_USER

    text = NEW_USER.replace("delay: 30 ms", "delay: 1e7 s").replace(
        "environment:\n  axes:\n    translational: {stiffness: 10 kN/m}\n", "")
    spec = tmp_path / "s.yaml"
    spec.write_text(text + "simulation:\n  manipulator_loop: true\n")
    run = cli("simulate", spec)
    assert run.exit_code == 2
    assert re.search(r"s\.yaml:\d+:\d+: manipulator\.delay: a delay of 1e\+07 s", run.stderr)


@pytest.mark.parametrize("command", ["derive", "design", "stability", "check"])
def test_a_dual_arm_whose_manipulator_is_a_group_gets_an_answer(cli, tmp_path, command):
    # Issue 26: manipulator.axes.x renamed translational gave every arm axis the coupling as its
    # environment, and derive and design looked up a y environment the spec never had:
    # KeyError, exit 3.
    spec = tmp_path / "d.yaml"
    spec.write_text((SPECS / "dual_arm_spring.yaml").read_text().replace(
        "    x: {inertia: 10 kg", "    translational: {inertia: 10 kg"))
    run = cli(command, spec)
    assert run.exit_code in (0, 1), run.stderr


def test_kill_9_in_the_write_window_leaves_the_old_file_and_the_next_write_cleans_up(tmp_path):
    # A writer killed between writing its temporary and renaming it over the report: the old
    # report stays whole, and the next write removes the temporary (its writer's process is
    # gone), whatever its age.
    import signal
    import subprocess
    import sys
    import time

    from impedtool.core.files import write_atomic

    report = tmp_path / "report.json"
    report.write_text('{"old": true}')
    script = (
        "import os, time, sys\n"
        "from pathlib import Path\n"
        "import impedtool.core.files as f\n"
        "def stuck(src, dst):\n"
        "    print('in window', flush=True)\n"
        "    time.sleep(60)\n"
        "f.os.replace = stuck\n"
        f"f.write_atomic(Path({str(report)!r}), '{{\"new\": true}}', option='--json')\n")
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert child.stdout is not None and child.stdout.readline().strip() == "in window"
    child.send_signal(signal.SIGKILL)
    child.wait(timeout=10)
    child.stdout.close()
    left = list(tmp_path.glob(".report.json.*.tmp"))
    assert len(left) == 1 and report.read_text() == '{"old": true}'
    time.sleep(0.01)
    write_atomic(report, '{"next": true}', option="--json")
    assert report.read_text() == '{"next": true}'
    assert not list(tmp_path.glob(".report.json.*.tmp"))


def test_a_denormal_error_is_refused_not_an_infinite_bound(cli, tmp_path):
    spec = tmp_path / "den.yaml"
    spec.write_text("name: den\nimpedance: {x: {stiffness: 1 N/m}}\n"
                    "task: {axes: {x: {force_limit: 1 N, max_position_error: 1e-320 m}}}\n")
    run = cli("derive", spec)
    assert run.exit_code == 2
    assert f"{spec}:3:" in run.stderr and "max_position_error" in run.stderr
    assert "below the 1e-15" in run.stderr


def test_an_export_names_its_spec_the_same_from_any_directory(cli, tmp_path):
    # Relative to the repository (git's top level), not by the absolute path of a checkout.
    from tests.support import SPECS, run_process

    # A spec with a design only (the export's own judgement is quick), run from the checkout
    # and from elsewhere.
    here = run_process("export", str(SPECS / "truss_connector_x.yaml"), "--to", "franka")
    there = run_process("export", str(SPECS / "truss_connector_x.yaml"), "--to", "franka",
                        cwd=tmp_path)
    header = [line for line in here.stdout.splitlines() if "generated by impedtool" in line]
    assert header == [line for line in there.stdout.splitlines()
                      if "generated by impedtool" in line]
    assert "from specs/truss_connector_x.yaml;" in header[0]
    refused = tmp_path / "refused.yaml"
    refused.write_text("name: r\nimpedance: {x: {stiffness: 10 N/m, damping: 1 N*s/m}}\n")
    run = cli("export", refused, "--to", "ros2-admittance")
    assert run.exit_code == 2 and str(refused) in run.stderr


def test_a_long_sampled_table_in_pieces_equals_it_in_one(monkeypatch):
    # The boundary's pieces (over the workers) give the slices the whole table gives.
    import numpy as np

    from impedtool.analysis.stability import analysis
    from impedtool.analysis.stability.models import contact_model
    from impedtool.core.records import ArmDynamics, ContactLoop, Controller, Environment

    loop = ContactLoop(ArmDynamics(10.0, 600.0, 8000.0, 0.09), Environment(stiffness=8756.35),
                       controller=Controller(sample_period=0.03))
    dampings = np.geomspace(20.0, 400.0, 37).tolist()
    model = contact_model(loop)
    whole, _ = analysis._boundary(model, (0.09,), 0.09, dampings, None, loop, jobs=1)
    monkeypatch.setattr(analysis, "BOUNDARY_CHUNK", 5)
    done = []
    pieces, _ = analysis._boundary(model, (0.09,), 0.09, dampings, None, loop, jobs=2,
                                   progress=lambda d, t: done.append((d, t)))
    assert pieces == whole
    assert done[-1] == (8, 8)  # 37 dampings in pieces of 5, each reported
