"""`impedtool simulate` and `impedtool rank` from the command line."""

from __future__ import annotations

import numpy as np
import pytest

from tests.support import SPECS

QUASI_STATIC = """\
name: quasi-static
task:
  insertion:
    insertion_axis: y
    lateral_axis: z
    chamfer_angle: 45 deg
    friction: 0.3
    lateral_misalignment: 3.25 cm
    chamfer_end_depth: 3.25 cm
    slot_end_depth: 5 cm
    reference_final_depth: 8 cm
impedance:
  y: {stiffness: 200 N/m, damping: 2 N*s/m}
  z: {stiffness: 100 N/m, damping: 2 N*s/m}
simulation:
  peg: {mass: 0.1 kg}
  insertion_speed: 2 cm/s
  hold_time: 1 s
"""


@pytest.mark.slow
def test_simulate_report_json_csv_plot(cli, tmp_path):
    csv, png = tmp_path / "trial.csv", tmp_path / "run.png"
    run = cli("simulate", SPECS / "planar_insertion.yaml", "--csv", csv, "--plot", png,
              "--json", "-")
    assert run.exit_code == 0
    r = run.json()["results"]
    for key in ("success", "jammed", "jam_location", "final_depth", "peak_force"):
        assert key in r
    assert r["success"] is True
    assert set(r["peak_force"]) == {"y", "z"} and set(r["peak_torque"]) == {"rx"}
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert "# impedance:" in csv.read_text().splitlines()[1]


@pytest.mark.slow
def test_jammed_experiment_exits_1(cli):
    run = cli("simulate", SPECS / "planar_insertion_exp4.yaml", "--json", "-")
    assert run.exit_code == 1
    assert run.json()["results"]["jam_location"] == "chamfer"


def test_stiffness_ratio_sweep_finds_the_analytic_boundary(cli, tmp_path):
    spec = tmp_path / "q.yaml"
    spec.write_text(QUASI_STATIC)
    run = cli("simulate", spec, "--sweep", "stiffness_ratio=0.9:1.7:9", "--jobs", "2",
              "--json", "-")
    sweep = run.json()["results"]["sweep"]
    analytic = sweep["analytic_min_stiffness_ratio"]
    assert analytic == pytest.approx(1.2707, rel=1e-3)
    # Sweep step 0.1: the empirical boundary is the first sampled ratio above the analytic one.
    assert analytic <= sweep["empirical_min_stiffness_ratio"] <= analytic + 0.1


@pytest.mark.slow
def test_rank_orders_trials_by_the_reports_criteria(cli, tmp_path):
    paths = []
    for name in ("planar_insertion.yaml", "planar_insertion_exp3.yaml",
                 "planar_insertion_exp4.yaml"):
        out = tmp_path / name.replace(".yaml", ".csv")
        cli("simulate", SPECS / name, "--csv", out)
        paths.append(out)
    run = cli("rank", *paths, "--json", "-")
    assert run.exit_code == 0
    ranking = run.json()["results"]["ranking"]
    names = [r["name"] for r in ranking]
    # Experiment 4 jams: last. Of the two that insert, experiment 1 has the lower peak force.
    assert names[-1].endswith("planar_insertion_exp4.csv")
    assert names[0].endswith("planar_insertion.csv")
    assert ranking[0]["peak_force"] < ranking[1]["peak_force"]
    assert run.json()["results"]["recommended"]["impedance"]["y"]["stiffness"] == 62.0


def test_rank_ties_are_broken_by_smoothness(tmp_path):
    from impedtool.analysis.ranking import rank, trial_metrics

    t = np.linspace(0, 10, 1001)
    ref = np.minimum(t * 0.01, 0.06)
    smooth = np.minimum(t * 0.01, 0.05)
    stuck = np.where(t < 3, 0.0, np.minimum((t - 3) * 0.02, 0.05))
    f = [np.full_like(t, 1.0)]
    a = trial_metrics("smooth", t, smooth, ref, f, 0.05, 1e-3)
    b = trial_metrics("sticky", t, stuck, ref, [np.full_like(t, 1.05)], 0.05, 1e-3)
    c = trial_metrics("forceful", t, smooth, ref, [np.full_like(t, 3.0)], 0.05, 1e-3)
    assert b.stall_time == pytest.approx(3.0, abs=0.15)  # the 0.2-s position smoothing blurs the edges
    assert [m.name for m in rank([c, b, a])] == ["smooth", "sticky", "forceful"]


def test_rank_errors(cli, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,y,fy\n0,0,1\n0.1,nan,1\n0.2,0,1\n")
    run = cli("rank", bad, "--target", "0.05", "--insertion-axis", "y")
    assert run.exit_code == 2
    assert "column 'y', row 3" in run.stderr
    good = tmp_path / "g.csv"
    good.write_text("t,y,fy\n" + "".join(f"{i / 10},{i / 100},1\n" for i in range(12)))
    run = cli("rank", good)
    assert run.exit_code == 2
    assert "insertion axis" in run.stderr


def test_simulate_errors(cli, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("name: no-insertion\nimpedance: {z: {stiffness: 1 N/m}}\n")
    run = cli("simulate", spec)
    assert run.exit_code == 2
    assert "task.insertion" in run.stderr
    spec.write_text(QUASI_STATIC)
    run = cli("simulate", spec, "--sweep", "mass=1:2:3")
    assert run.exit_code == 2
    assert "--sweep" in run.stderr


@pytest.mark.slow
def test_rank_and_simulate_report_the_same_completion_time(cli, tmp_path):
    trial = tmp_path / "t.csv"
    sim = cli("simulate", SPECS / "planar_insertion_exp2.yaml", "--csv", trial, "--json", "-")
    ranked = cli("rank", trial, "--json", "-")
    assert ranked.json()["results"]["ranking"][0]["completion_time"] == \
        sim.json()["results"]["time_to_insert"]
    table = cli("rank", trial).stdout
    assert "y: K 62 N/m, B 150 N*s/m" in table and "3.5000000000000004" not in table


def test_a_ratio_sweep_reports_the_bracket(cli):
    run = cli("simulate", SPECS / "planar_insertion.yaml", "--duration", "15",
              "--sweep", "stiffness_ratio=1:20:3", "--jobs", "1", "--json", "-")
    sweep = run.json()["results"]["sweep"]
    lo, hi = sweep["empirical_min_stiffness_ratio_bracket"]
    assert hi == sweep["empirical_min_stiffness_ratio"]
    values, success = sweep["values"], sweep["success"]
    if hi is not None and lo is not None:
        assert success[values.index(hi)] and not success[values.index(lo)]
        assert values.index(lo) == values.index(hi) - 1


def test_simulate_judges_the_task_force_limits(cli, tmp_path):
    # Issue 11's case: derive's stiffest design for specs/planar_insertion.yaml (K_y = 204.2,
    # K_z = 160.7 N/m) inserts, but its lateral interface force peaks at 8.71 N against the
    # task's 8 N limit on z: not a pass.
    text = (SPECS / "planar_insertion.yaml").read_text()
    text = text.replace("y: {stiffness: 0.62 N/cm,", "y: {stiffness: 204.2 N/m,").replace(
        "z: {stiffness: 0.035 N/cm,", "z: {stiffness: 160.7 N/m,")
    spec = tmp_path / "s.yaml"
    spec.write_text(text)
    run = cli("simulate", spec, "--json", "-")
    assert run.exit_code == 1
    report = run.json()
    assert report["results"]["success"] is True
    z = next(c for c in report["results"]["limits"] if c["axis"] == "z")
    # 8.71 N as recorded every 10 ms; 9.32 N is the peak at the simulation's 1 ms step (issue
    # 38: the verdict judges the force at the step). Both from the wrist's reading.
    assert z["limit"] == 8.0 and z["peak"] == pytest.approx(9.32, abs=0.01) and not z["pass"]
    assert report["findings"][0]["where"] == "results.limits[0]"
    assert any(n.startswith("rx: no force or torque limit") for n in report["notes"])
    # The shipped design stays within both limits.
    shipped = cli("simulate", SPECS / "planar_insertion.yaml", "--json", "-").json()
    assert shipped["pass"] is True and all(c["pass"] for c in shipped["results"]["limits"])


def test_a_peg_still_moving_is_undecided_never_jammed(cli, tmp_path):
    # Issue 15's case: friction 0.2, K_y/K_z = 1.25 on the planar task. At the end of the
    # 55 s reference and hold the peg is at 46.3 mm and still moving in at 0.86 mm/s; it used
    # to be reported "jammed, slot".
    text = (SPECS / "planar_insertion.yaml").read_text().replace(
        "friction: 0.3", "friction: 0.2").replace("y: {stiffness: 0.62 N/cm,",
                                                  "y: {stiffness: 4.375 N/m,")
    spec = tmp_path / "s.yaml"
    spec.write_text(text)
    short = cli("simulate", spec, "--duration", "40", "--json", "-")
    assert short.exit_code == 1
    r = short.json()["results"]
    assert r["undecided"] is True and r["jammed"] is False and r["jam_location"] is None
    assert "still moving" in r["decided_by"]
    assert short.json()["findings"][0]["message"].startswith("undecided")
    # Without --duration the run goes on until decided: it inserts, at the time a 300 s run
    # gives (59.51 s).
    decided = cli("simulate", spec, "--json", "-")
    assert decided.exit_code == 0
    r = decided.json()["results"]
    assert r["success"] is True and r["time_to_insert"] == pytest.approx(59.51, abs=0.01)


def _with_friction(tmp_path, friction):
    spec = tmp_path / f"friction_{friction}.yaml"
    text = (SPECS / "planar_insertion.yaml").read_text()
    spec.write_text(text.replace("friction: 0.3", f"friction: {friction}"))
    return spec


@pytest.mark.parametrize(("friction", "values"), [(0.2, "0.8:1.3:11"), (0.3, "1.0:1.5:11"),
                                                  (0.45, "1.5:2.1:13"), (0.6, "2.4:3.1:15")])
def test_the_empirical_boundary_brackets_the_analytic_one(cli, tmp_path, friction, values):
    # Issue 15: with outcomes decided (no hold-time budget deciding them), the swept ratio at
    # which the report's experiment 1 starts to insert brackets derive's analytic minimum
    # stiffness ratio (eqs. 4-16 and 4-17) at every friction: measured [1.0, 1.05] around
    # 1.026, [1.2, 1.3] around 1.271, [1.8, 1.85] around 1.804, [2.7, 2.75] around 2.737.
    run = cli("simulate", _with_friction(tmp_path, friction), "--sweep",
              f"stiffness_ratio={values}", "--json", "-")
    sweep = run.json()["results"]["sweep"]
    lo, hi = sweep["empirical_min_stiffness_ratio_bracket"]
    analytic = sweep["analytic_min_stiffness_ratio"]
    assert lo is not None and hi is not None
    assert lo < analytic <= hi
    assert not any(o["undecided"] for o in sweep["outcomes"])


@pytest.mark.parametrize(("friction", "ratio"), [(0.2, 1.25), (0.2, 1.0), (0.3, 1.5),
                                                 (0.3, 1.25), (0.45, 2.0)])
def test_outcomes_are_decided_without_a_duration_and_agree_with_long_runs(cli, tmp_path,
                                                                          friction, ratio):
    # Issue 15's cases: 5 of 19 "jammed" points used to insert when run for 300 s.
    spec = _with_friction(tmp_path, friction)
    sweep = f"stiffness_ratio={ratio}:{ratio + 1}:2"  # the ratio, and one well above it
    decided = cli("simulate", spec, "--sweep", sweep, "--json", "-").json()
    long = cli("simulate", spec, "--sweep", sweep, "--duration", "300", "--json", "-").json()
    outcome = decided["results"]["sweep"]["outcomes"][0]
    reference = long["results"]["sweep"]["outcomes"][0]
    assert not outcome["undecided"] and not reference["undecided"]
    assert outcome["success"] == reference["success"]
    assert outcome["jammed"] == reference["jammed"]


WHITNEY = """\
name: whitney-two-point
task:
  insertion:
    insertion_axis: y
    lateral_axis: z
    chamfer_angle: 45 deg
    friction: 0.3
    lateral_misalignment: 0 m
    chamfer_end_depth: 2 mm
    slot_end_depth: 6 cm
    reference_final_depth: 7 cm
impedance:
  y: {stiffness: 0 N/m, damping: 0 N*s/m}
  z: {stiffness: 0 N/m, damping: 0 N*s/m}
  rotational: {stiffness: 0 N*m/rad, damping: 0 N*m*s/rad}
simulation:
  clearance: 0.5 mm
  hold_time: 0 s
  contact: {stiffness: 1e6 N/m, damping: 50 N*s/m}
"""


@pytest.mark.parametrize(("factor", "slides"), [(0.8, True), (1.25, False)])
def test_applied_loads_and_initial_pose_from_the_spec_and_the_command_line(cli, tmp_path,
                                                                           factor, slides):
    # Issue 15: Whitney's setting (no impedance, a peg pushed by given loads from the exact
    # two-point contact pose 3 cm into the slot) from the spec's simulation.applied and
    # initial_pose, and the same from --applied and --initial-pose: the peg slides at 0.8 of
    # the exact jamming ratio and stays at 1.25 (tests/unit/test_insertion.py derives both).
    import math

    from tests.unit.test_insertion import exact_two_point

    pose, ratio = exact_two_point(0.03, 0.02, 0.0005, 0.3, 0.002)
    tilt = pose[2]
    lateral = -factor * ratio
    spec = tmp_path / "w.yaml"
    spec.write_text(WHITNEY + f"  applied: {{lateral: {lateral} N, insertion: 1 N, moment: 0 N*m}}\n"
                    f"  initial_pose: {{lateral: {pose[0]} m, depth: {pose[1]} m, "
                    f"tilt: {tilt} rad}}\n")
    from_spec = cli("simulate", spec, "--duration", "0.3", "--json", "-").json()["results"]
    plain = tmp_path / "plain.yaml"
    plain.write_text(WHITNEY)
    from_options = cli("simulate", plain, "--duration", "0.3", "--applied", f"{lateral},1 N,0",
                       "--initial-pose", f"{pose[0]},{pose[1]} m,{math.degrees(tilt)} deg",
                       "--json", "-").json()["results"]
    assert from_spec["final_depth"] == pytest.approx(from_options["final_depth"], abs=1e-12)
    moved = from_spec["final_depth"] - pose[1]
    if slides:  # 27.8 mm in 0.3 s, to the slot end
        assert moved > 2e-3
    else:  # stopped within 0.12 mm (the contacts' give under the larger load)
        assert from_spec["jammed"] and abs(moved) < 5e-4


def test_the_jamming_diagram_from_the_command_line(cli, tmp_path):
    spec = tmp_path / "plain.yaml"
    spec.write_text(WHITNEY)
    run = cli("simulate", spec, "--duration", "0.1", "--jamming-diagram", "1 cm,30 mm",
              "--json", "-")
    diagrams = run.json()["results"]["jamming_diagrams"]
    assert [d["pose"]["depth"] for d in diagrams] == pytest.approx([0.01, 0.03])
    assert all(d["agrees"] for d in diagrams)
    assert any("jamming diagram 10 mm" in n for n in run.json()["notes"])
    text = cli("simulate", spec, "--duration", "0.1", "--jamming-diagram", "2 cm").stdout
    assert "Jamming diagram 20 mm into the slot" in text and "* the line" in text
    bad = cli("simulate", spec, "--jamming-diagram", "-1 cm")
    assert bad.exit_code == 2 and "--jamming-diagram" in bad.stderr


def test_the_jamming_diagram_marks_wedges_at_a_wedging_depth(cli, tmp_path):
    # 3 mm into the slot the two-point pose wedges (test_insertion derives the exact condition
    # and holds the simulation to it): the map's stops are W, the JSON and a note say why,
    # and the line's disagreement is put down to wedging, not to the contact model.
    spec = tmp_path / "plain.yaml"
    spec.write_text(WHITNEY)
    run = cli("simulate", spec, "--duration", "0.1", "--jamming-diagram", "3 mm", "--json", "-")
    (diagram,) = run.json()["results"]["jamming_diagrams"]
    assert diagram["wedging"] and diagram["held_when_released"]
    assert 4.9e-3 < diagram["wedging_depth"] < 5.0e-3
    assert diagram["small_angle_wedging_depth"] == pytest.approx(0.3 * 0.0205)
    cells = [c for row in diagram["outcomes"] for c in row]
    assert "wedge" in cells and "jam" not in cells
    notes = run.json()["notes"]
    assert any("the pose wedges" in n for n in notes)
    assert diagram["agrees"] or any("wedges in" in n and "cells" in n for n in notes)
    text = cli("simulate", spec, "--duration", "0.1", "--jamming-diagram", "3 mm").stdout
    assert "W wedges" in text and " W " in text


def test_a_step_loop_run_as_python_is_said(cli, tmp_path, monkeypatch):
    # Where the step loop was not compiled at install, the run is slow: the note says why and
    # how to fix it (the results are the same: test_insertion's compiled-loop tests).
    from impedtool.analysis import insertion_kernel as kernel

    spec = tmp_path / "q.yaml"
    spec.write_text(QUASI_STATIC)
    monkeypatch.setattr(kernel, "COMPILED", False)
    notes = cli("simulate", spec, "--duration", "0.2", "--json", "-").json()["notes"]
    assert any("runs as Python" in n and "install a C compiler" in n for n in notes)
    run = cli("--version")
    assert "insertion step loop: run as Python" in run.stdout
    monkeypatch.setattr(kernel, "COMPILED", True)
    assert "insertion step loop: compiled" in cli("--version").stdout
    notes = cli("simulate", spec, "--duration", "0.2", "--json", "-").json()["notes"]
    assert not any("step loop" in n for n in notes)


def test_a_trial_target_too_large_for_a_float_is_refused_at_its_line(cli, tmp_path):
    """Issue 40's corpus: `# target: {y: 1e400}` written as a YAML integer of 401 digits was an
    internal error (exit 3); it is bad input, at the header's line."""
    trial = tmp_path / "trial.csv"
    assert cli("simulate", SPECS / "planar_insertion.yaml", "--csv", trial).exit_code in (0, 1)
    lines = trial.read_text().splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("# target:"))
    lines[at] = "# target: {y: 1" + "0" * 400 + "}"
    trial.write_text("\n".join(lines) + "\n")
    run = cli("rank", trial)
    assert run.exit_code == 2
    assert f"row {at + 1}" in run.stderr and "not a finite number" in run.stderr
