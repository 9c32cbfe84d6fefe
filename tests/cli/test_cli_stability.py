"""`impedtool stability` end to end: default run, shipped specs, exit codes, errors, plots."""

from __future__ import annotations

import itertools

import pytest

from tests.support import SPECS

UNSTABLE = """\
name: unstable
impedance:
  z: {stiffness: 500 N/m, damping: 50 N*s/m}
manipulator:
  delay: 0.09 s
  axes:
    z: {inertia: 10 kg, damping: 600 N*s/m, stiffness: 8000 N/m}
environment:
  axes:
    z: {stiffness: 50 lbf/in}
"""


def test_default_runs_on_a_fresh_install(cli):
    run = cli("stability", "--delay", "0.1", "--json", "-")
    assert run.exit_code == 0
    report = run.json()
    assert report["command"] == "stability"
    assert report["spec"] is None
    boundary = report["results"]["axes"]["z"]["boundaries"][0]
    assert boundary["delay"] == 0.1
    assert len(boundary["damping"]) == len(boundary["stiffness_min"]) > 5
    # Delay only adds instability: K_min with delay >= the zero-delay closed form.
    for with_delay, closed in zip(boundary["stiffness_min"],
                                  boundary["stiffness_min_zero_delay_closed_form"], strict=True):
        assert with_delay >= closed - 1e-9


def test_several_delays_and_damping_range(cli):
    run = cli("stability", "--delay", "0,50 ms,0.1", "--damping-range", "50:500:7", "--json", "-")
    assert run.exit_code == 0
    boundaries = run.json()["results"]["axes"]["z"]["boundaries"]
    assert [b["delay"] for b in boundaries] == pytest.approx([0.0, 0.05, 0.1])
    assert boundaries[0]["stiffness_min"] == pytest.approx(
        boundaries[0]["stiffness_min_zero_delay_closed_form"], rel=1e-6, abs=1e-6)
    for lower, higher in itertools.pairwise(boundaries):
        assert all(h >= lo for lo, h in zip(lower["stiffness_min"], higher["stiffness_min"],
                                            strict=True))


def test_shipped_single_arm_spec_design_passes(cli, tmp_path):
    out = tmp_path / "r.json"
    run = cli("stability", SPECS / "testbed_spring.yaml", "--json", out)
    assert run.exit_code == 0
    import json

    design = json.loads(out.read_text())["results"]["axes"]["x"]["design"]
    assert design["stable"] is True
    assert design["delay_margin"] > design["delay"]
    for key in ("stable", "stiffness_margin", "delay_margin"):
        assert key in design


def test_shipped_dual_arm_spec(cli):
    run = cli("stability", SPECS / "dual_arm_spring.yaml", "--json", "-")
    assert run.exit_code == 0
    dual = run.json()["results"]["dual_arm"]
    assert dual["mode"] == "both arms at (B, K)"
    entry = dual["axes"]["x"]
    assert entry["design"]["stable"] is True
    assert entry["boundaries"][0]["stiffness_min"]


def test_unstable_design_exits_1(cli, tmp_path):
    spec = tmp_path / "u.yaml"
    spec.write_text(UNSTABLE)
    run = cli("stability", spec)
    assert run.exit_code == 1
    assert "unstable" in run.stdout
    assert "FAIL" in run.stdout


def test_required_delay_margin_exits_1(cli, tmp_path):
    spec = tmp_path / "m.yaml"
    spec.write_text(UNSTABLE.replace("500 N/m, damping: 50", "100 N/m, damping: 1000")
                    + "stability: {required_delay_margin: 1 s}\n")
    run = cli("stability", spec, "--json", "-")
    assert run.exit_code == 1
    design = run.json()["results"]["axes"]["z"]["design"]
    assert design["stable"] is True
    assert design["delay_margin_excess"] < 1.0


def test_sweep_delay_and_plot(cli, tmp_path):
    png = tmp_path / "s.png"
    run = cli("stability", "--sweep", "delay=0:0.2:6", "--damping", "100", "--plot", png,
              "--json", "-")
    assert run.exit_code == 0
    sweep = run.json()["results"]["axes"]["z"]["sweep"]
    k = [row[0] for row in sweep["stiffness_min"]]
    assert k == sorted(k)  # figure 2-2: the achievable impedance shrinks as delay grows
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sweep_series_stiffness_runs_in_parallel(cli):
    run = cli("stability", "--sweep", "series_stiffness=1000:50000:20", "--damping", "80",
              "--jobs", "2", "--json", "-")
    assert run.exit_code == 0
    rows = run.json()["results"]["axes"]["z"]["sweep"]["stiffness_min"]
    assert len(rows) == 20
    assert rows[0][0] <= rows[-1][0]  # a softer compliant element helps


@pytest.mark.parametrize(("args", "message"), [
    (["--sweep", "delay=0:0.2:5", "--delay", "0.1"], "exclude each other"),
    (["--sweep", "delay=0.2:0.1:5"], "HI > LO"),
    (["--sweep", "delay=0:0:5"], "HI > LO"),
    (["--sweep", "mass=1:2:3"], "PARAM=LO:HI:N"),
    (["--sweep", "delay=0:1:1"], "N >= 2"),
    (["--damping", "nan"], "not finite"),
    (["--damping", "0"], "neutral edge"),
    (["--damping", "3 kg"], "expected a damping"),
    (["--delay", "-0.1"], ">= 0"),
    (["--axis", "w"], "expected one of"),
    (["--plot", "out.txt"], ".png"),
])
def test_bad_options_exit_2(cli, tmp_path, args, message):
    args = [str(tmp_path / a) if a == "out.txt" else a for a in args]
    run = cli("stability", *args)
    assert run.exit_code == 2
    assert message in run.stderr
    assert "Traceback" not in run.stderr


@pytest.mark.parametrize(("change", "where", "message"), [
    (("inertia: 10 kg", "inertia: -10 kg"), ":7:", "must not be negative"),
    (("inertia: 10 kg", "inertia: 0 kg"), ":7:", "positive manipulator inertia"),
    (("    z: {stiffness: 50 lbf/in}", "    y: {stiffness: 50 lbf/in}"), ":", "at least one axis"),
])
def test_bad_specs_exit_2(cli, tmp_path, change, where, message):
    spec = tmp_path / "bad.yaml"
    spec.write_text(UNSTABLE.replace(*change))
    run = cli("stability", spec)
    assert run.exit_code == 2
    assert f"{spec}{where}" in run.stderr
    assert message in run.stderr


def test_axis_missing_from_environment(cli):
    run = cli("stability", SPECS / "testbed_spring.yaml", "--axis", "y")
    assert run.exit_code == 2
    assert "testbed_spring.yaml:" in run.stderr
    assert "axis 'y' has no manipulator model" in run.stderr


def test_every_delay_given_is_judged(cli):
    # The testbed design (B = K = 525 SI) is stable at 0.1 s and unstable at 0.2 s (its own
    # table: K_min = 1014 N/m there): the run must fail, and say at which delay.
    run = cli("stability", SPECS / "testbed_spring.yaml", "--delay", "0.1,0.2", "--json", "-")
    assert run.exit_code == 1
    report = run.json()
    entry = report["results"]["axes"]["x"]
    each = entry["design_at_each_delay"]
    assert [d["delay"] for d in each] == [0.1, 0.2]
    assert [d["pass"] for d in each] == [True, False]
    second = entry["boundaries"][1]
    at = second["damping"].index(each[1]["damping"])
    assert each[1]["stiffness_min"] == second["stiffness_min"][at]
    assert report["pass"] is False
    assert any("at T = 0.2 s" in n for n in report["notes"])


def test_a_sweep_runs_at_the_delay_given(cli):
    # At T = 0 K_min is the Routh closed form (eq. 5-11), an independent reference.
    from impedtool.analysis.stability.models import routh_min_stiffness
    from impedtool.core.records import ArmDynamics, Environment

    run = cli("stability", "--delay", "0", "--damping", "20",
              "--sweep", "environment_stiffness=1000:2000:2", "--json", "-")
    sweep = run.json()["results"]["axes"]["z"]["sweep"]
    assert sweep["delay"] == 0.0
    arm = ArmDynamics(10.0, 600.0, 8000.0, 0.0)
    for ke, row in zip(sweep["values"], sweep["stiffness_min"], strict=True):
        assert row[0] == pytest.approx(routh_min_stiffness(arm, Environment(stiffness=ke), 20.0),
                                       rel=1e-6, abs=1e-9)


def test_long_tables_at_a_terminal_show_their_ends_and_where_the_rest_is():
    import io

    from rich.console import Console

    from impedtool.commands.stability import LONG_TABLE, StabilityRequest, render, run

    result = run(StabilityRequest.from_options(None, damping_range="10:1000:100", delay="0"))
    assert len(result.results.axes["z"].boundaries[0].damping) == 100  # every point kept

    def shown(full: bool) -> str:
        buffer = io.StringIO()
        render([result], Console(file=buffer, force_terminal=True, width=200), full=full)
        return buffer.getvalue()

    short, everything = shown(False), shown(True)
    assert "60 rows: --full, or the JSON report" in short
    assert len(everything.splitlines()) - len(short.splitlines()) >= 100 - LONG_TABLE - 1


def test_the_b_to_0_note_never_contradicts_the_table(cli, tmp_path):
    spec = tmp_path / "neutral.yaml"
    spec.write_text("name: neutral\nmanipulator:\n  delay: 0 s\n"
                    "  axes: {z: {inertia: 3 kg, damping: 20 N*s/m, stiffness: 2000 N/m}}\n"
                    "environment: {axes: {z: {inertia: 6 kg, stiffness: 5e4 N/m}}}\n")
    run = cli("stability", spec, "--damping", "0.01,0.1", "--json", "-")
    entry = run.json()["results"]["axes"]["z"]
    bound = entry["neutral_stiffness_bound"]
    assert bound == pytest.approx(2000 * 6 / 9, rel=1e-6)  # Km Je / Jeq, the report's form
    k_min = entry["boundaries"][0]["stiffness_min"][0]
    text = cli("stability", spec, "--damping", "0.01,0.1").stdout
    if k_min < bound:
        assert "is unstable for small enough B" not in text
        assert "approached only as B -> 0" in text
    else:
        assert "is unstable for small enough B" in text


OBSERVED = """damping,stiffness,stable
# The built-in testbed at T = 0.09 s: K_min is 3855 N/m at B = 20 and 2910 N/m at B = 150
20,3000,no
20,4500,yes
150,2000,no
150,3500,yes
150,2500,{wrong}
"""


def test_observed_points_are_compared_with_the_model_and_drawn(cli, tmp_path):
    agree = tmp_path / "agree.csv"
    agree.write_text(OBSERVED.format(wrong="no"))
    run = cli("stability", "--damping", "20,150", "--observed", agree, "--json", "-")
    points = run.json()["results"]["axes"]["z"]["observations"]
    assert [p["agrees"] for p in points] == [True] * 5
    assert any("5 of 5 observed points agree" in n for n in run.json()["notes"])
    contradicted = tmp_path / "wrong.csv"
    contradicted.write_text(OBSERVED.format(wrong="yes"))
    run = cli("stability", "--damping", "20,150", "--observed", contradicted, "--json", "-",
              "--plot", tmp_path / "o.png")
    assert [p["agrees"] for p in run.json()["results"]["axes"]["z"]["observations"]] == [
        True, True, True, True, False]
    assert any("contradict" in n and "B = 150, K = 2500" in n for n in run.json()["notes"])
    assert (tmp_path / "o.png").stat().st_size > 0


@pytest.mark.parametrize(("text", "where"), [
    ("damping,stiffness,stable\n20,abc,no\n", "column 'stiffness', row 2"),
    ("damping,stiffness,stable\n20,3000,maybe\n", "column 'stable', row 2"),
    ("damping,stiffness\n20,3000\n", "row 1"),
    ("damping,stiffness,stable,axis\n# note\n20,3000,no,q\n", "column 'axis', row 3"),
    ("damping,stiffness,stable\n-20,3000,no\n", "column 'damping', row 2"),
])
def test_bad_observations_name_column_and_row(cli, tmp_path, text, where):
    path = tmp_path / "o.csv"
    path.write_text(text)
    run = cli("stability", "--observed", path)
    assert run.exit_code == 2 and where in run.stderr and "Traceback" not in run.stderr


WINDOW = """\
name: stable-only-with-its-delay
impedance:
  x: {stiffness: 342.8 N/m, damping: 420.8 N*s/m}
manipulator:
  delay: 0.07 s
  axes:
    x: {inertia: 14.665 kg, damping: 35.67 N*s/m, stiffness: 15280 N/m}
environment:
  axes:
    x: {inertia: 1.3216 kg, damping: 46.455 N*s/m, stiffness: 10303.9 N/m}
stability: {required_delay_margin: %s s}
"""


@pytest.mark.parametrize(("required", "code"), [(0.015, 0), (0.022, 1)])
def test_a_delay_window_is_judged_on_its_nearer_side(cli, tmp_path, required, code):
    # Issue 14: unstable at T = 0, stable from 0.0496 s to 0.0943 s, nominal 0.07 s: 0.0204 s of
    # room below and 0.0243 s above. Before, the margin read 0 and any requirement failed.
    spec = tmp_path / "w.yaml"
    spec.write_text(WINDOW % required)
    run = cli("stability", spec, "--json", "-")
    design = run.json()["results"]["axes"]["x"]["design"]
    lo, hi = design["delay_window"]
    assert lo == pytest.approx(0.04958, rel=1e-3) and hi == pytest.approx(0.09429, rel=1e-3)
    assert design["delay_margin_excess"] == pytest.approx(hi - 0.07, rel=1e-9)
    assert design["delay_margin_excess_below"] == pytest.approx(0.07 - lo, rel=1e-9)
    assert run.exit_code == code


UNEQUAL_DUAL = """\
name: unequal-delays
impedance:
  x: {stiffness: 1000 N/m, damping: 300 N*s/m}
manipulator:
  delay: 0.05 s
  axes:
    x: {inertia: 10 kg, damping: 600 N*s/m, stiffness: 8000 N/m}
dual_arm:
  coupling: {stiffness: 3222 N/m}
  second_arm:
    manipulator:
      delay: 0.10 s
      axes:
        x: {inertia: 10 kg, damping: 600 N*s/m, stiffness: 8000 N/m}
"""


def test_dual_arm_sweeps_of_delay_and_coupling(cli, tmp_path):
    # Issue 14: sweeps for the dual arm. The coupling is the environment (no `environment`
    # section needed). At each swept delay (arm 2's twice arm 1's) the K_min found is where the
    # spectral count changes.
    from impedtool.analysis.stability.boundary import root_count
    from impedtool.analysis.stability.models import dual_arm
    from impedtool.core.records import ArmDynamics

    spec = tmp_path / "dual.yaml"
    spec.write_text(UNEQUAL_DUAL)
    run = cli("stability", spec, "--sweep", "delay=0.05:0.1:3", "--json", "-")
    assert run.exit_code == 0
    sweep = run.json()["results"]["dual_arm"]["axes"]["x"]["sweep"]
    assert sweep["values"] == pytest.approx([0.05, 0.075, 0.1]) and sweep["damping"] == [300.0]
    arm = ArmDynamics(10.0, 600.0, 8000.0, 0.0)
    model = dual_arm(arm, arm, 3222.0)
    for t, (k_min,) in zip(sweep["values"], sweep["stiffness_min"], strict=True):
        if k_min > 0:
            delays = (t, 2 * t)
            assert root_count(model, 300.0, k_min * (1 - 1e-7), delays).unstable > 0
            assert root_count(model, 300.0, k_min * (1 + 1e-7), delays).unstable == 0
    assert any(k[0] > 0 for k in sweep["stiffness_min"])
    coupled = cli("stability", spec, "--sweep", "coupling_stiffness=1000:6000:3", "--json", "-")
    result = coupled.json()["results"]["dual_arm"]["axes"]["x"]["sweep"]
    assert result["delay"] == 0.05 and result["nominal"] == 3222.0
    assert len(result["stiffness_min"]) == 3


NEUTRAL_SPEC = """\
name: neutral
impedance:
  x: {stiffness: 500 N/m, damping: 200 N*s/m}
manipulator:
  delay: 0.02 s
  axes:
    x: {inertia: 10 kg, damping: 600 N*s/m, stiffness: 8000 N/m}
environment:
  axes:
    x: {stiffness: 20000 N/m%s}
"""


@pytest.mark.parametrize(("inertia", "bound"), [("", 0.0), (", inertia: 2 kg", 8000 * 2 / 12)])
def test_the_neutral_edge_is_km_je_over_jeq_and_none_without_je(cli, tmp_path, inertia, bound):
    """The B -> 0 edge's neutral limit Km Je / (Jm + Je) (issue 40: a residue of |u| at high
    frequency read 1.7e-4 N/m for Je = 0, as if a bound)."""
    spec = tmp_path / "n.yaml"
    spec.write_text(NEUTRAL_SPEC % inertia)
    run = cli("stability", spec, "--json", "-")
    found = run.json()["results"]["axes"]["x"]["neutral_stiffness_bound"]
    assert found == pytest.approx(bound, rel=1e-6, abs=0.0)
