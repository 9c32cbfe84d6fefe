"""`impedtool design` end to end: the recommendation on the shipped specs, the JSON paths, the
simulation at both ends of the friction range, the remedies applied back to the spec, ranges.

Independent references are in tests/unit/test_design.py (closed forms and a grid search);
here: derive's closed forms at the worst end, `stability`'s K_min, and `simulate`.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest
import yaml

from tests.support import STIFF_LOOP_SPEC

SPECS = Path(__file__).resolve().parents[2] / "specs"
UNCERTAIN = SPECS / "planar_insertion_uncertain.yaml"
# Eq. 4-18 as corrected at the range's worst end, mu = 0.5: (3.25/4.75) (1 + mu)/(1 - mu).
RATIO_AT_HALF = (3.25 / 4.75) * 1.5 / 0.5


def test_uncertain_friction_design_inserts_within_the_limits_at_both_ends(cli):
    run = cli("design", UNCERTAIN, "--simulate", "--json", "-")
    assert run.exit_code == 0, run.stdout
    report = run.json()
    results = report["results"]
    y, z = results["axes"]["y"], results["axes"]["z"]
    ratio = y["recommended"]["stiffness"] / z["recommended"]["stiffness"]
    assert ratio > RATIO_AT_HALF > 1.8  # the report's "greater than 1.8" (section 4.1.2)
    assert results["jamming"]["required_stiffness_ratio"] == pytest.approx(RATIO_AT_HALF)
    assert results["jamming"]["worst_case"] == {"friction": "max"}
    for axis in (y, z):
        assert set(axis["margins"]) >= {"force", "jamming", "stability", "delay"}
        assert axis["margins"]["stability"] is None and axis["margins"]["delay"] is None
        assert all(v > 0 for v in axis["margins"].values() if v is not None)
        assert set(axis["recommended"]) == {"stiffness", "damping", "inertia"}
        assert all(set(s) == {"damping", "stiffness"} for s in axis["feasible"])
    assert results["feasible"] is True and results["remedies"] == []
    assert results["binding"]
    sims = results["simulations"]
    assert [s["friction"] for s in sims] == [0.2, 0.5]
    for s in sims:
        assert s["success"] and s["pass"], s
        assert s["peaks"]["y"] <= 10.0 and s["peaks"]["z"] <= 8.0


def test_derive_shows_the_design_commands_recommendation(cli):
    derived = cli("derive", SPECS / "planar_insertion.yaml", "--json", "-").json()
    designed = cli("design", SPECS / "planar_insertion.yaml", "--json", "-").json()
    for axis in ("y", "z"):
        rec = derived["results"]["recommended"][axis]
        mine = designed["results"]["axes"][axis]["recommended"]
        assert rec["stiffness"] == pytest.approx(mine["stiffness"], rel=1e-12)
        assert rec["damping"] == pytest.approx(mine["damping"], rel=1e-12)
        # No longer the stiffest admissible design with a zero margin (issue 11).
        assert rec["force_margin"] > 0 and rec["smallest_margin"] > 0


def test_every_shipped_spec_gets_a_design_or_a_reason(cli):
    for path in sorted(SPECS.glob("*.yaml")):
        run = cli("design", path, "--json", "-")
        assert run.exit_code in (0, 1), (path, run.stderr)
        report = run.json()
        results = report["results"]
        designed = [a for a in results["axes"].values() if a["recommended"] is not None]
        if not designed:
            # No recommendation: the notes say why (nothing bounds K, say), and nothing passes
            # but the spec's own design, where it has one.
            assert report["pass"] is not True or results["current"]["pass"] is True, path
            assert any("no recommendation" in n or "nothing" in n for n in report["notes"]), path
        if report["pass"] is False:
            assert report["findings"], path


def test_a_spec_the_manipulator_cannot_hold_gets_a_stable_design_or_none(cli, tmp_path):
    # The loop of derive's old test (1e5 N/m environment, 0.09 s delay): the recommendation is
    # now one the loop holds, with K above `stability`'s K_min at its damping.
    spec = tmp_path / "s.yaml"
    spec.write_text(STABILITY_SPEC)
    report = cli("design", spec, "--json", "-").json()
    x = report["results"]["axes"]["x"]
    b, k = x["recommended"]["damping"], x["recommended"]["stiffness"]
    stability = cli("stability", spec, "--damping", repr(b), "--json", "-").json()
    bound = stability["results"]["axes"]["x"]["boundaries"][0]
    k_min = bound["stiffness_min"][bound["damping"].index(b)]
    assert x["stiffness_min"] == pytest.approx(k_min, rel=1e-9)
    assert x["margins"]["stability"] == pytest.approx(k / k_min - 1, rel=1e-6)
    assert report["pass"] is True and k > k_min
    derived = cli("derive", spec, "--json", "-").json()
    assert derived["results"]["recommended"]["x"]["stable"] is True


STABILITY_SPEC = STIFF_LOOP_SPEC.replace("force_limit: 50 N", "force_limit: 200 N")


def _apply(text: str, values: dict[str, float]) -> str:
    """The spec with each remedy value written at its key path (SI numbers)."""
    doc = yaml.safe_load(text)
    for path, value in values.items():
        node = doc
        keys = path.split(".")
        for key in keys[:-1]:
            node = node.setdefault(key, {})
        node[keys[-1]] = value
    return yaml.safe_dump(doc)


def _remedies_make_it_feasible(cli, tmp_path: Path, text: str, expected: set[str]) -> None:
    spec = tmp_path / "infeasible.yaml"
    spec.write_text(text)
    run = cli("design", spec, "--json", "-")
    assert run.exit_code == 1
    report = run.json()
    assert report["results"]["feasible"] is False and report["findings"]
    remedies = report["results"]["remedies"]
    assert expected <= {r["option"] for r in remedies}, remedies
    for r in remedies:
        assert r["smallest_margin"] >= 0
        fixed = tmp_path / f"fixed_{r['option']}.yaml"
        fixed.write_text(_apply(text, r["values"]))
        again = cli("design", fixed, "--json", "-")
        # The recommendation is feasible; the verdict (the spec's design's) may still fail.
        assert again.json()["results"]["feasible"] is True, (r, again.json()["notes"])


def test_remedies_of_a_jamming_conflict_each_make_it_feasible(cli, tmp_path):
    # Friction up to 0.95 needs K_y/K_z > 0.684 * 1.95 / 0.05 = 26.7: with the tracking bound
    # on z (K_z >= B dv / dx) that puts K_y beyond the force limit.
    text = UNCERTAIN.read_text().replace("friction: 0.2..0.5", "friction: 0.2..0.95")
    _remedies_make_it_feasible(cli, tmp_path, text, {"force_limit", "friction"})


README_WITH_LOOP = """\
name: planar-chamfer-insertion-against-a-spring
task:
  force_limit: 10 N
  axes:
    z: {max_position_error: 3.25 cm, max_velocity_error: 0.5 cm/s, force_limit: 8 N}
  insertion: {insertion_axis: y, lateral_axis: z, chamfer_angle: 45 deg, friction: 0.3,
              lateral_misalignment: 3.25 cm, chamfer_end_depth: 3.25 cm, slot_end_depth: 5 cm,
              reference_final_depth: 8 cm}
impedance:
  translational: {damping: 1.5 N*s/cm}
  y: {stiffness: 0.62 N/cm}
  z: {stiffness: 0.035 N/cm}
manipulator:
  delay: 0.25 s
  axes:
    translational: {inertia: 10 kg, damping: 600 N*s/m, stiffness: 8000 N/m}
environment:
  axes:
    z: {stiffness: 50 lbf/in}
"""


@pytest.mark.slow
def test_remedies_of_a_stability_conflict_each_make_it_feasible(cli, tmp_path):
    # The README's insertion with its loop, at a 0.25 s delay: the damping that stabilises z
    # uses up its force limit. A shorter delay or a series compliance opens a region.
    _remedies_make_it_feasible(cli, tmp_path, README_WITH_LOOP, {"delay", "series_stiffness"})


def test_environment_ranges_are_judged_at_every_end(cli, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text(STABILITY_SPEC.replace("stiffness: 1e5 N/m", "stiffness: 2e4..1e5 N/m"))
    report = cli("design", spec, "--json", "-").json()
    x = report["results"]["axes"]["x"]
    b = x["recommended"]["damping"]
    # The stable interval that holds at both ends: each end's K_min from `stability`.
    k_mins = []
    for ke in ("2e4 N/m", "1e5 N/m"):
        one = tmp_path / "one.yaml"
        one.write_text(STABILITY_SPEC.replace("1e5 N/m", ke))
        bound = cli("stability", one, "--damping", repr(b), "--json", "-").json()[
            "results"]["axes"]["x"]["boundaries"][0]
        k_mins.append(bound["stiffness_min"][bound["damping"].index(b)])
    assert x["stiffness_min"] == pytest.approx(max(k_mins), rel=1e-9)
    stiffest = ["min", "max"][k_mins.index(max(k_mins))]
    assert x["worst_case"]["stability"] == {"environment.stiffness": stiffest}
    # `stability` analyses one environment and says so, with the position.
    run = cli("stability", spec)
    assert run.exit_code == 2
    assert re.search(r"s\.yaml:\d+:\d+: environment\.axes\.x\.stiffness: a range", run.stderr)


@pytest.mark.parametrize(("value", "expected"), [
    ("0.5..0.2", "LO <= HI"), ("0.2..0.5..0.7", "one '..'"), ("{min: 0.2}", "keys min"),
    ("1,5..2", "comma"),
])
def test_bad_ranges_are_refused_with_their_position(cli, tmp_path, value, expected):
    spec = tmp_path / "s.yaml"
    spec.write_text(UNCERTAIN.read_text().replace("friction: 0.2..0.5", f"friction: {value}"))
    run = cli("design", spec)
    assert run.exit_code == 2
    assert re.search(r"s\.yaml:\d+:\d+: task\.insertion\.friction", run.stderr), run.stderr
    assert expected in run.stderr
    assert "Traceback" not in run.stderr


def test_unit_written_once_applies_to_both_ends(cli, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text(UNCERTAIN.read_text().replace("chamfer_angle: 45 deg",
                                                  "chamfer_angle: 43..47 deg"))
    report = cli("design", spec, "--json", "-").json()
    angle = report["inputs"]["insertion_ranges"]["chamfer_angle"]
    assert angle["low"] == pytest.approx(math.radians(43))
    assert angle["high"] == pytest.approx(math.radians(47))
    # A steeper chamfer needs a larger ratio: tan(47 deg + atan 0.5) times the geometry factor.
    expected = (3.25 / 4.75) * math.tan(math.radians(47) + math.atan(0.5))
    assert report["results"]["jamming"]["required_stiffness_ratio"] == pytest.approx(expected)
    assert report["results"]["jamming"]["worst_case"] == {"chamfer_angle": "max",
                                                          "friction": "max"}


def test_derive_judges_jamming_at_the_worst_end_and_says_so(cli):
    report = cli("derive", UNCERTAIN, "--json", "-").json()
    assert report["results"]["insertion"]["min_stiffness_ratio"] == pytest.approx(RATIO_AT_HALF)
    assert any("friction at its max" in n for n in report["notes"])


def test_bad_axis_is_a_usage_error(cli):
    run = cli("design", UNCERTAIN, "--axis", "q")
    assert run.exit_code == 2 and "--axis" in run.stderr


def test_design_json_is_only_json(cli):
    run = cli("design", UNCERTAIN, "--json", "-")
    json.loads(run.stdout)


@pytest.mark.slow
def test_an_infeasible_design_is_bounded_by_counts(cli, tmp_path):
    """Issue 40: a z force limit of 0.05 N with a 0.09 s delay, a 10 kg arm against 50 lbf/in,
    friction 0.2..0.5: `design` ran past 15 minutes. Every remedy's search is bounded by a count
    of solves and of spectral work (the same on any machine): the series compliance is found,
    the added inertia's search ends at its work bound and says so."""
    text = (SPECS / "planar_insertion_uncertain.yaml").read_text().replace(
        "z: {max_velocity_error: 0.2 cm/s, force_limit: 8 N}",
        "z: {max_velocity_error: 0.2 cm/s, force_limit: 0.05 N}")
    text += ("manipulator:\n  delay: 0.09 s\n  axes:\n"
             "    z: {inertia: 10 kg, damping: 600 N*s/m, stiffness: 8 kN/m}\n"
             "environment:\n  axes:\n    z: {stiffness: 50 lbf/in}\n")
    spec = tmp_path / "infeasible.yaml"
    spec.write_text(text)
    run = cli("design", spec, "--json", "-")
    assert run.exit_code == 1
    report = run.json()
    assert [r["option"] for r in report["results"]["remedies"]] == ["series_stiffness"]
    assert any("remedy added_inertia: not searched to the end" in n and "spectral work" in n
               for n in report["notes"])


ERRORS = {"dx": "max_position_error: 2 cm", "dv": "max_velocity_error: 5 cm/s",
          "da": "max_acceleration_error: 2 m/s^2"}
VALUES = {"dx": 0.02, "dv": 0.05, "da": 2.0}


@pytest.mark.parametrize("given", [("dx",), ("dv",), ("da",), ("dx", "dv"), ("dx", "da"),
                                   ("dv", "da"), ("dx", "dv", "da")])
def test_derive_and_design_give_the_same_peak_force(cli, tmp_path, given):
    """Eq. 4-6, J da + B dv + K dx, from one function: derive's peak force of the spec's design
    equals design's (`results.current`), for each combination of errors the task gives; and the
    recommendation's peak is the formula at its K, B, J (computed here). design reported
    `peak_force: null` for an axis with only da before."""
    errors = ", ".join(ERRORS[g] for g in given)
    spec = tmp_path / "peak.yaml"
    spec.write_text(f"""\
name: peak
task:
  axes:
    z: {{force_limit: 10 N, {errors}}}
impedance:
  z: {{stiffness: 100 N/m, damping: 20 N*s/m, inertia: 0.5 kg}}
""")
    derived = cli("derive", spec, "--json", "-").json()["results"]["axes"]["z"]["peak_force"]
    expected = sum({"dx": 100.0, "dv": 20.0, "da": 0.5}[g] * VALUES[g] for g in given)
    assert derived == pytest.approx(expected, rel=1e-12)
    designed = cli("design", spec, "--json", "-").json()["results"]
    assert designed["current"]["axes"]["z"]["peak_force"] == pytest.approx(derived, rel=1e-12)
    axis = designed["axes"]["z"]
    if axis["recommended"] is not None:
        r = axis["recommended"]
        own = {"dx": r["stiffness"], "dv": r["damping"], "da": r["inertia"]}
        assert axis["peak_force"] == pytest.approx(
            sum(own[g] * VALUES[g] for g in given), rel=1e-12)


def test_a_recommendation_with_only_an_acceleration_error_has_its_peak_force(cli, tmp_path):
    """With a loop to bound K, an axis whose task gives only da has a recommendation: its peak
    force is J da (it read null)."""
    spec = tmp_path / "da.yaml"
    spec.write_text("""\
name: da-only
task:
  axes:
    x: {force_limit: 10 N, max_acceleration_error: 2 m/s^2}
impedance:
  x: {stiffness: 1500 N/m, damping: 60 N*s/m, inertia: 0.5 kg}
controller: {architecture: torque-based, sample_period: 1 ms}
manipulator:
  delay: 1 ms
  axes:
    x: {inertia: 5 kg, damping: 1 N*s/m}
environment:
  axes:
    x: {stiffness: 20000 N/m}
""")
    axis = cli("design", spec, "--json", "-").json()["results"]["axes"]["x"]
    assert axis["recommended"] is not None
    assert axis["peak_force"] == pytest.approx(axis["recommended"]["inertia"] * 2.0, rel=1e-12)
