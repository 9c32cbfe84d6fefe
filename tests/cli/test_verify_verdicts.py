"""`verify`'s order of verdicts on records users have, and fits a physical arm can have
(issue 39): a gross mismatch fails with its likely cause, a fit that does not fit never fails
on its own parameters, and J and T stay at or above 0."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from tests.synthetic import band_limited, record, write_csv

SPEC = """\
name: verify-me
impedance:
  x: {stiffness: 1500 N/m, damping: 600 N*s/m, inertia: 0.5 kg}
verification:
  magnitude_tolerance_db: 3
  parameter_tolerance_percent: 10
"""


def _spec(tmp_path: Path) -> Path:
    path = tmp_path / "spec.yaml"
    path.write_text(SPEC)
    return path


def _held_record(tmp_path: Path, fs: float, duration: float, cutoff: float,
                 noise: float | None, name: str) -> Path:
    """The arm K 1500, B 600, J 0.5 driven by a force that is linear between its samples (what
    a simulation with a first-order hold, or an analogue drive, records), integrated exactly
    by scipy.signal.lsim; noise as a fraction of each channel's spread."""
    rng = np.random.default_rng(7)
    n = int(fs * duration)
    f = band_limited(n, fs, cutoff, rng)
    t = np.arange(n) / fs
    _, x, _ = signal.lsim(signal.lti([1.0], [0.5, 600.0, 1500.0]), f, t)
    if noise is not None:
        x = x + rng.standard_normal(n) * x.std() * noise
        f = f + rng.standard_normal(n) * f.std() * noise
    path = tmp_path / name
    write_csv(path, {"t": t, "x": x, "fx": f})
    return path


def test_metres_under_a_mm_header_fail_with_the_units_named(cli, tmp_path):
    """The issue's gross failure: positions in metres under `x[mm]` read 1000 times too small,
    so |Z| is 60 dB high. FAIL (never INCONCLUSIVE), the likely cause said."""
    t, x, f = record(1500.0, 600.0, inertia=0.5, fs=1000.0, duration=120.0, seed=3,
                     cutoff=20.0)
    path = tmp_path / "mm.csv"
    write_csv(path, {"t": t, "x[mm]": x, "fx": f})
    run = cli("verify", path, "--spec", _spec(tmp_path), "--json", "-")
    assert run.exit_code == 1
    axis = run.json()["results"]["axes"]["x"]
    assert axis["verdict"] == "fail"
    cause = next(c for c in axis["comparison"]["failures"] if "likely" in c)
    assert "factor of 1000" in cause and "units of a column" in cause
    assert "+60.0 dB" in cause


def test_a_fit_that_does_not_fit_cannot_fail_on_its_own_parameters(cli, tmp_path):
    """A clean record whose band runs to where the hold's artefact is large: the fitted model
    does not fit (its residual far above the estimator's noise), its stiffness lands 86 % off,
    but the measured |Z| itself only straddles its tolerance. The evidence cannot decide:
    INCONCLUSIVE, not FAIL (the true arm is the spec's)."""
    path = _held_record(tmp_path, 2500.0, 60.0, 20.0, None, "held.csv")
    run = cli("verify", path, "--spec", _spec(tmp_path), "--json", "-")
    axis = run.json()["results"]["axes"]["x"]
    kinds = {i["name"]: i["verdict"] for i in axis["comparison"]["items"]}
    assert kinds["stiffness"] == "fail" and kinds["magnitude"] != "fail"
    assert any("does not fit" in d for d in axis["fit_findings"])
    assert axis["verdict"] == "inconclusive" and run.exit_code == 1
    assert "INCONCLUSIVE" in cli("verify", path, "--spec", _spec(tmp_path)).stdout


def test_a_heavily_damped_record_fits_no_delay_and_the_true_inertia(cli, tmp_path):
    """The issue's clean heavily damped open-loop record (K 1500, B 600, J 0.5, no delay, the
    force linear between samples): no negative delay traded against inertia; every candidate's
    T >= 0 and J >= 0, a bound said where active, the chosen model's T = 0 and J's 95 %
    interval holding 0.5."""
    path = _held_record(tmp_path, 1000.0, 200.0, 5.0, 1e-3, "damped.csv")
    run = cli("verify", path, "--spec", _spec(tmp_path), "--json", "-")
    assert run.exit_code == 0, run.stdout
    axis = run.json()["results"]["axes"]["x"]
    assert axis["fit"]["delay"] == 0.0
    lo, hi = axis["fit_ci"]["inertia"]
    assert lo <= 0.5 <= hi
    assert all(c["delay"] >= 0 and c["inertia"] >= 0 for c in axis["model_selection"])
    bounded = [c for c in axis["model_selection"] if c["at_bound"]]
    assert bounded and all("bound" in n for n in run.json()["notes"] if "is active" in n)


def test_the_model_can_be_fixed(cli, tmp_path):
    path = _held_record(tmp_path, 1000.0, 60.0, 5.0, 1e-3, "short.csv")
    run = cli("verify", path, "--spec", _spec(tmp_path), "--model", "K,B,J", "--json", "-")
    axis = run.json()["results"]["axes"]["x"]
    assert [c["model"] for c in axis["model_selection"]] == ["K B J"]
    assert axis["chosen_model"] == "K B J"
    spec = _spec(tmp_path)
    spec.write_text(SPEC + "  model: K,B\n")
    axis = cli("verify", path, "--spec", spec, "--json", "-").json()["results"]["axes"]["x"]
    assert axis["chosen_model"] == "K B"
    bad = cli("verify", path, "--model", "K,J")
    assert bad.exit_code == 2 and "--model" in bad.stderr


@pytest.mark.parametrize("seed", range(6))
def test_no_fit_has_a_negative_delay_or_inertia(seed):
    """Whatever the record (here pure springs and dampers with noise, where J and T are free to
    wander), the fitted J and T are never below 0."""
    from impedtool.analysis.identification import fit_impedance, impedance_response

    _t, x, f = record(800.0 + 200 * seed, 100.0 + 50 * seed, fs=500.0, duration=60.0,
                     seed=seed, snr_position_db=20.0, snr_force_db=20.0)
    response = impedance_response([x], [f], 500.0)
    fit = fit_impedance(response, (0.2, 4.0))
    assert fit.delay >= 0.0 and fit.inertia >= 0.0
    assert fit.ci["delay"][0] >= 0.0 and fit.ci["inertia"][0] >= 0.0


@pytest.mark.slow
def test_intervals_through_a_reference_hold_the_truth_95_percent_of_the_time():
    """Issue 39: over 400 seeded closed-loop records (an arm of 1500 N/m, 600 N*s/m against a
    50 kN/m coupling moved by a reference, an in-loop disturbance of half its RMS), the
    instrumental-variable estimate's 95 % intervals hold the truth 93 to 97 % of the time, and
    none has zero width."""
    from impedtool.analysis.identification import coherent_band, impedance_response
    from impedtool.analysis.verification import select_model
    from tests.synthetic import closed_loop_record

    held = {"stiffness": 0, "damping": 0}
    count = 0
    for seed in range(400):
        _, x, f, r = closed_loop_record(1500.0, 600.0, 5e4, 0.5, fs=200.0, duration=120.0,
                                        seed=seed)
        response = impedance_response([x], [f], 200.0, references=[r])
        band = coherent_band(response, 0.9)
        assert band is not None
        fit, _, _ = select_model(response, band, False, False, (False, False))
        count += 1
        for name, truth in (("stiffness", 1500.0), ("damping", 600.0)):
            lo, hi = fit.ci[name]
            assert hi - lo > 1e-3 * truth
            held[name] += lo <= truth <= hi
    for name, hits in held.items():
        assert 0.93 <= hits / count <= 0.97, (name, hits / count)


@pytest.mark.parametrize(("position", "force"), [(1000.0, 1.0), (1e-3, 1.0), (1.0, 1000.0)])
def test_every_interval_scales_with_its_value(position, force):
    """The same evidence in other units (a position column 1000 times too large, as under a
    mm header): every parameter and every interval scales with it, to 1e-9."""
    from impedtool.analysis.identification import coherent_band, impedance_response
    from impedtool.analysis.verification import select_model

    _, x, f = record(1500.0, 600.0, fs=500.0, duration=60.0, seed=2, cutoff=10.0)

    def fitted(sx: float, sf: float):
        response = impedance_response([x * sx], [f * sf], 500.0)
        return select_model(response, coherent_band(response, 0.9), None, False)[0]

    base, scaled = fitted(1.0, 1.0), fitted(position, force)
    factor = force / position
    for name in ("stiffness", "damping"):
        assert getattr(scaled, name) == pytest.approx(getattr(base, name) * factor, rel=1e-9)
        for a, b in zip(scaled.ci[name], base.ci[name], strict=True):
            assert a == pytest.approx(b * factor, rel=1e-9)
