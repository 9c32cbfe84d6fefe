"""`simulate --monte-carlo`: samples of the spec's ranges, the probability of insertion with its
interval, the same result for the same seed here and on a local Dask cluster.

References: scipy.stats.binomtest's Wilson interval for the probability; eq. 4-13 at point D
(derive's chamfer_max_friction) for which sampled frictions must jam.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from scipy.stats import binomtest

from impedtool.analysis.montecarlo import samples, wilson
from impedtool.analysis.requirements import chamfer_max_friction
from impedtool.core.records import InsertionGeometry, Span

SPECS = Path(__file__).resolve().parents[2] / "specs"
# Experiment 3's design, K_y/K_z = 1.8 (eq. 4-22: it passes the chamfer up to friction 0.44),
# with the friction known only to lie in 0.2..0.6: the trials above about 0.45 must jam.
EXP3_UNCERTAIN = (SPECS / "planar_insertion_exp3.yaml").read_text().replace(
    "friction: 0.3", "friction: 0.2..0.6")
GEOMETRY = InsertionGeometry(math.radians(45), 0.3, 0.0325, 0.0325, 0.05, 0.08)


@pytest.mark.parametrize(("successes", "trials"), [(0, 10), (6, 6), (17, 20), (830, 1000)])
def test_wilson_interval_is_scipys(successes, trials):
    expected = binomtest(successes, trials).proportion_ci(0.95, method="wilson")
    lo, hi = wilson(successes, trials)
    assert lo == pytest.approx(expected.low, abs=1e-12)
    assert hi == pytest.approx(expected.high, abs=1e-12)


def test_samples_are_uniform_in_their_ranges_and_repeat_for_a_seed():
    spans = {"friction": Span(0.2, 0.5), "lateral_misalignment": Span(0.03, 0.035)}
    first = samples(GEOMETRY, spans, 4000, seed=7)
    again = samples(GEOMETRY, spans, 4000, seed=7)
    assert [v for _, v in first] == [v for _, v in again]
    mu = [g.friction for g, _ in first]
    assert min(mu) >= 0.2 and max(mu) <= 0.5
    # Uniform on [0.2, 0.5]: mean 0.35, standard error 0.3 / sqrt(12 * 4000) = 0.0014.
    assert sum(mu) / len(mu) == pytest.approx(0.35, abs=5 * 0.0014)
    assert all(g.chamfer_end_depth == GEOMETRY.chamfer_end_depth for g, _ in first)


@pytest.mark.slow
def test_monte_carlo_outcomes_follow_the_chamfer_condition(cli, tmp_path):
    spec = tmp_path / "exp3.yaml"
    spec.write_text(EXP3_UNCERTAIN)
    run = cli("simulate", spec, "--monte-carlo", "5", "--seed", "5", "--json", "-")
    mc = run.json()["results"]["monte_carlo"]
    assert mc["trials"] == 5 and mc["seed"] == 5
    limit = chamfer_max_friction(GEOMETRY, 62.0, 35.0)  # 0.449 for K_y/K_z = 1.8
    judged = 0
    for trial in mc["results"]:
        mu = trial["parameters"]["friction"]
        if abs(mu - limit) < 0.03:
            continue  # dynamics decide near the quasi-static boundary
        judged += 1
        assert (trial["outcome"] == "inserted") == (mu < limit), trial
    assert judged == 5  # seed 5: 0.52, 0.52, 0.41, 0.31, 0.22, none near 0.449
    passed = sum(t["pass"] for t in mc["results"])
    assert mc["within_limits"] == passed
    assert mc["probability"] == pytest.approx(passed / 5)
    lo, hi = mc["interval"]
    assert lo <= mc["probability"] <= hi
    # Some trial jams, so the run is a FAIL with a finding that says how many.
    assert run.exit_code == 1
    assert any(f["where"] == "results.monte_carlo" for f in run.json()["findings"])


@pytest.mark.slow
def test_the_same_seed_gives_the_same_result_on_a_local_dask_cluster(cli, tmp_path):
    distributed = pytest.importorskip("distributed")
    spec = tmp_path / "exp3.yaml"
    # A short task (1 cm/s, 1 s hold): the test is of where trials run, not of their physics.
    spec.write_text(EXP3_UNCERTAIN + "simulation: {insertion_speed: 1 cm/s, hold_time: 1 s}\n")
    here = cli("simulate", spec, "--monte-carlo", "3", "--seed", "5", "--json", "-").json()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        there = cli("simulate", spec, "--monte-carlo", "3", "--seed", "5", "--scheduler",
                    cluster.scheduler_address, "--json", "-").json()
    assert there["results"]["monte_carlo"] == here["results"]["monte_carlo"]


@pytest.mark.parametrize(("args", "option"), [
    (["--seed", "3"], "--seed"), (["--monte-carlo", "0"], "--monte-carlo"),
    (["--monte-carlo", "3", "--sweep", "friction=0.1:0.2:2"], "--monte-carlo"),
    (["--monte-carlo", "2", "--seed", "-1"], "--seed"),
])
def test_bad_monte_carlo_options_are_usage_errors(cli, args, option):
    run = cli("simulate", SPECS / "planar_insertion_uncertain.yaml", *args)
    assert run.exit_code == 2 and option in run.stderr


def test_monte_carlo_needs_ranges_and_says_where(cli):
    run = cli("simulate", SPECS / "planar_insertion.yaml", "--monte-carlo", "3")
    assert run.exit_code == 2
    assert "planar_insertion.yaml:" in run.stderr and "LO..HI" in run.stderr


def test_an_unreachable_scheduler_is_a_usage_error(cli):
    pytest.importorskip("distributed")
    run = cli("simulate", SPECS / "planar_insertion_uncertain.yaml", "--monte-carlo", "2",
              "--scheduler", "tcp://127.0.0.1:9")
    assert run.exit_code == 2 and "--scheduler" in run.stderr
