"""Bugs the seam between analyses and their rendering removed: a figure drawn for other delays
than its table, `check` reading an internal error as a failed rule, a sweep refused only after
the work."""

from __future__ import annotations

import numpy as np
import pytest

from impedtool.analysis.stability.boundary import damping_slices
from impedtool.analysis.stability.models import dual_arm_model

DUAL_UNEQUAL = """\
name: dual-unequal
manipulator:
  delay: 0.05 s
  axes: {x: {inertia: 10 kg, damping: 600 N*s/m, stiffness: 8000 N/m}}
environment: {axes: {x: {stiffness: 3222 N/m}}}
dual_arm:
  coupling: {stiffness: 3222 N/m}
  second_arm:
    manipulator: {delay: 0.10 s, axes: {x: {inertia: 10 kg, damping: 600 N*s/m, stiffness: 8000 N/m}}}
"""


def test_dual_arm_figure_is_drawn_for_the_tables_delays(tmp_path):
    from impedtool.commands.stability import StabilityRequest, run
    from impedtool.spec import load_spec, resolve

    spec = tmp_path / "dual.yaml"
    spec.write_text(DUAL_UNEQUAL)
    request = StabilityRequest.from_options(spec, damping="100", plot=str(tmp_path / "f.png"))
    result = run(request)
    entry = result.results.dual_arm.axes["x"]
    figure = entry.figure
    assert figure.delays == (0.05,)
    # Independent reference: the coupled loop with arm 2 at its own 0.10 s, at three grid points.
    model = dual_arm_model(resolve.dual_arm_loops(load_spec(spec), None)["x"])
    grid = np.asarray(figure.grid)
    picks = [40, 80, 120]
    unequal = [s.stiffness_min for s in damping_slices(model.with_delays((0.05, 0.10)), grid[picks])]
    equal = [s.stiffness_min for s in damping_slices(model.with_delays((0.05, 0.05)), grid[picks])]
    drawn = [figure.stiffness_min[0][i] for i in picks]
    assert drawn == pytest.approx(unequal, rel=1e-9)
    assert not np.allclose(drawn, equal, rtol=1e-2)  # the old figure took both delays equal
    # The table at B = 100 uses the same delays as the figure.
    table = entry.boundaries[0].stiffness_min[entry.boundaries[0].damping.index(100.0)]
    reference = damping_slices(model.with_delays((0.05, 0.10)), [100.0])[0].stiffness_min
    assert table == pytest.approx(reference, rel=1e-12)


def test_check_internal_error_exits_3_not_1(cli, monkeypatch):
    from dataclasses import replace

    import impedtool.check.engine as engine
    from tests.support import SPECS

    def broken(ctx):
        raise RuntimeError("a bug in a rule")

    rules = dict(engine.RULES)
    rules["force-limit"] = replace(rules["force-limit"], check=broken)
    monkeypatch.setattr(engine, "RULES", rules)
    run = cli("check", str(SPECS / "truss_connector_y.yaml"), str(SPECS / "testbed_spring.yaml"),
              "--format", "json")
    assert run.exit_code == 3
    report = run.json()  # every file still reported, the broken one as an internal error
    assert report["files"] == [str(SPECS / "truss_connector_y.yaml"),
                               str(SPECS / "testbed_spring.yaml")]
    internal = [p for p in report["problems"] if p["rule"] == "internal-error"]
    assert len(internal) == 2 and "RuntimeError: a bug in a rule" in internal[0]["message"]
    assert "Traceback" not in run.stderr + run.stdout


def test_simulate_refuses_an_unknown_sweep_before_simulating(cli, monkeypatch):
    import impedtool.evaluation.simulate as evaluation
    from tests.support import SPECS

    def never(*args, **kwargs):
        raise AssertionError("simulated before checking the options")

    monkeypatch.setattr(evaluation, "simulate", never)
    run = cli("simulate", str(SPECS / "planar_insertion.yaml"), "--sweep", "mass=1:2:3")
    assert run.exit_code == 2
    assert "--sweep" in run.stderr and "stiffness_ratio" in run.stderr


DUAL_DESIGN = DUAL_UNEQUAL.replace(
    "name: dual-unequal\n",
    "name: dual-unequal\nimpedance: {x: {stiffness: 1500 N/m, damping: 200 N*s/m}}\n"
    "stability: {required_delay_margin: 0.05 s}\n")


def test_dual_arm_unequal_delays_get_an_exact_margin_and_each_arms_excess(cli, tmp_path):
    from impedtool.analysis.stability.boundary import root_count
    from impedtool.core.records import ArmDynamics, DualArmLoop, Environment

    spec = tmp_path / "dual.yaml"
    spec.write_text(DUAL_DESIGN)
    run = cli("stability", spec, "--json", "-")
    design = run.json()["results"]["dual_arm"]["axes"]["x"]["design"]
    t1, t2 = design["delay_margin_by_arm"]
    assert design["delay_margin_exact"] is True
    assert t2 == pytest.approx(2 * t1, rel=1e-12)  # the delays grow in their 1:2 ratio
    # Independent reference: spectral root counts of the coupled delay equation just below and
    # just above the margin.
    model = dual_arm_model(DualArmLoop(ArmDynamics(10, 600, 8000, 0.05),
                                       ArmDynamics(10, 600, 8000, 0.10),
                                       Environment(0, 0, 3222), None))
    assert root_count(model, 200, 1500, delays=(0.995 * t1, 0.995 * t2)).unstable == 0
    assert root_count(model, 200, 1500, delays=(1.005 * t1, 1.005 * t2)).unstable > 0
    # Arm 1 tolerates t1 - 0.05 more, arm 2 t2 - 0.10: the requirement is checked on the smaller,
    # not on arm 2's margin less arm 1's delay (t2 - 0.05, which overstated it).
    assert design["delay_margin_excess_by_arm"] == pytest.approx([t1 - 0.05, t2 - 0.10])
    assert design["delay_margin_excess"] == pytest.approx(t1 - 0.05)
    assert t1 - 0.05 < 0.05 < t2 - 0.05
    assert run.exit_code == 1 and design["pass"] is False


def test_a_dual_arm_spec_needs_no_separate_environment(cli, tmp_path):
    # The coupling is the single arm's environment unless the spec names one: the shipped spec
    # without its repeated `environment` section gives the same single-arm boundary.
    from tests.support import SPECS

    text = (SPECS / "dual_arm_spring.yaml").read_text()
    start = text.index("environment:")
    end = text.index("dual_arm:")
    spec = tmp_path / "dual.yaml"
    spec.write_text(text[:start] + text[end:])
    without = cli("stability", spec, "--json", "-")
    shipped = cli("stability", SPECS / "dual_arm_spring.yaml", "--json", "-")
    assert without.exit_code == shipped.exit_code == 0
    assert without.json()["results"] == shipped.json()["results"]


@pytest.mark.slow
def test_incommensurate_dual_arm_delays_finish_and_never_claim_an_infinite_margin(
        cli, tmp_path, monkeypatch):
    from impedtool.analysis.stability import boundary
    from tests.support import SPECS

    # The scan is bounded by a count of root counts (never a time limit); fewer steps here keep
    # the test short, and the answer is the same on any machine.
    monkeypatch.setattr(boundary, "SCAN_STEPS", 10)

    text = (SPECS / "dual_arm_spring.yaml").read_text().replace(
        "  coupling: {stiffness: 18.4 lbf/in, damping: 0 N*s/m}\n",
        "  coupling: {stiffness: 18.4 lbf/in, damping: 0 N*s/m}\n  second_arm:\n"
        "    manipulator: {delay: 0.5 s, axes: {x: {inertia: 10 kg, damping: 600 N*s/m, "
        "stiffness: 8000 N/m}}}\n") + "  required_delay_margin: 2 s\n"
    spec = tmp_path / "dual.yaml"
    spec.write_text(text)
    run = cli("stability", spec, "--json", "-")
    design = run.json()["results"]["dual_arm"]["axes"]["x"]["design"]
    assert design["delay_margin"] != "inf" and design["delay_margin_exact"] is False
    searched = design["delay_margin_searched_to"]
    # The scan's reach: SCAN_PHASE over the loop's frequency scale, in SCAN_STEPS steps.
    assert searched > 0.5
    # What it did search is stable: a spectral count at the delays it reached (independent).
    from impedtool.analysis.stability.boundary import root_count
    from impedtool.core.records import ArmDynamics, DualArmLoop, Environment

    model = dual_arm_model(DualArmLoop(ArmDynamics(10, 600, 8000, 0.09),
                                       ArmDynamics(10, 600, 8000, 0.5),
                                       Environment(0, 0, 18.4 * 175.126835), None))
    scale = searched / 0.5
    assert root_count(model, 1000.0, 4000.0, delays=(0.09 * scale, 0.5 * scale)).unstable == 0
    # A required margin beyond what was searched is not judged as met.
    assert design["pass"] is False and run.exit_code == 1
    assert any("not determined" in n for n in run.json()["notes"])
