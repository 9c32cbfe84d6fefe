"""Verification of an achieved impedance from measurements (report chapter 6), as one analysis.

Pure: measured records and the spec's design (records) in, a frozen report out. Per axis the
frequency response, the coherent band, the fit of K, B (J) and the delay, the comparison with
the design; over axes the cross-impedance matrix. :mod:`impedtool.analysis.identification` holds the
estimators this combines.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from impedtool.analysis.identification import (
    HANN_BIN_CORRELATION,
    EntryFit,
    FrequencyResponse,
    ImpedanceFit,
    MatrixResponse,
    SpecComparison,
    coherent_band,
    compare_with_spec,
    cross_coupling,
    fit_entry,
    fit_impedance,
    impedance_matrix,
    impedance_response,
    mean_magnitude_db,
    segment_length,
)
from impedtool.core.errors import UsageError
from impedtool.core.jsonfields import figure_data, omitted_when_none
from impedtool.core.records import Axis, Impedance, Tolerances
from impedtool.data.measurements import FORCE_OF, POSITION_COLUMNS, REFERENCE, Measurement

DECOUPLING_THRESHOLD = 0.1
"""Cross terms below a tenth of the diagonal (-20 dB) count as decoupled."""


@dataclass(frozen=True)
class VerifyOptions:
    axis: Axis | None = None
    excitation: str = "force"
    band: tuple[float, float] | None = None
    fit_inertia: bool | None = None
    """None: the model selection decides (the design's J a prior); True / False: only the
    candidate models with / without J."""
    reference: str | None = None
    """The exogenous reference column (`--reference`): Z = S_rf / S_rx, an instrument."""
    model: tuple[bool, bool] | None = None
    """(inertia, delay) fitted: the one model `--model` or verification.model fixes (None: the
    model selection chooses among K B, K B T, K B J, K B J T)."""


@dataclass(frozen=True)
class MeasurementSummary:
    file: str
    sample_rate: float
    samples: int
    columns: tuple[str, ...]


@dataclass(frozen=True)
class VerifyInputs:
    measurements: tuple[MeasurementSummary, ...]
    excitation: str
    band: tuple[float, float] | None


@dataclass(frozen=True)
class FittedParameters:
    stiffness: float
    damping: float
    inertia: float
    delay: float


@dataclass(frozen=True)
class FitIntervals:
    """95 % intervals; None where the parameter was not fitted."""

    stiffness: tuple[float, float] | None
    damping: tuple[float, float] | None
    inertia: tuple[float, float] | None
    delay: tuple[float, float] | None


@dataclass(frozen=True)
class FitQuality:
    points: int
    weighted_residual_rms: float


@dataclass(frozen=True)
class AxisVerification:
    runs: tuple[str, ...]
    coherent_band: tuple[float, float] | None
    coherence_threshold: float
    passed: bool | None
    """True where the verdict is pass, False where it is fail or inconclusive, None: identified
    only, with no design to compare with."""
    verdict: str = "not-judged"
    """pass, fail, inconclusive (the evidence cannot decide: an interval straddles its
    tolerance, a doubtful fit, no coherent band) or not-judged."""
    fit: FittedParameters | None = omitted_when_none()
    fit_ci: FitIntervals | None = omitted_when_none()
    inertia_fitted: bool | None = omitted_when_none()
    fit_quality: FitQuality | None = omitted_when_none()
    chosen_model: str | None = omitted_when_none()
    """The model fitted: 'K B', 'K B T', 'K B J' or 'K B J T' (see ``model_selection``)."""
    model_selection: tuple[CandidateModel, ...] | None = omitted_when_none()
    """Every candidate model's fit and its F-test against the full model."""
    mean_magnitude_db: float | None = omitted_when_none()
    mean_magnitude: float | None = omitted_when_none()
    spec: Impedance | None = omitted_when_none()
    comparison: SpecComparison | None = omitted_when_none()
    fit_findings: tuple[str, ...] = ()
    """What makes the fit doubtful (a negative parameter, a capped delay, a thin band, a model
    that does not fit, parameters the band cannot tell apart): a verdict needs none of them."""
    correlations: dict[str, float] | None = omitted_when_none()
    response: FrequencyResponse | None = figure_data()
    model: ImpedanceFit | None = figure_data()
    magnitude_tolerance_db: float | None = figure_data()


@dataclass(frozen=True)
class MatrixEntry:
    """One entry Z_ab of the identified impedance matrix over the band (SI units, ``unit``)."""

    stiffness_unit: str
    """Of |Z_ab| and K_ab: force (or torque) of axis a per position (or angle) of axis b."""
    damping_unit: str
    magnitude: tuple[float, ...]
    """|Z_ab| at each of the matrix's ``band_frequency``."""
    phase_deg: tuple[float, ...]
    fit: EntryFit | None = omitted_when_none()
    """Off the diagonal: K_ab + j w B_ab fitted over the band (the diagonal's fit is the
    axis's, with its inertia and delay, under ``axes``)."""
    ratio: float | None = omitted_when_none()
    """Off the diagonal: max |Z_ab| / |Z_bb| over the band."""
    noise_floor: float | None = omitted_when_none()
    """Off the diagonal: the ratio that estimation noise alone stays below over the whole band
    with 95 % probability (a true zero reads up to this)."""
    verdict: str | None = omitted_when_none()
    """Off the diagonal: 'decoupled' (below the threshold by more than the noise at every
    frequency), 'coupled' (above it by more than the noise somewhere) or 'unresolved' (the
    noise floor does not let the record tell)."""


@dataclass(frozen=True)
class ImpedanceMatrix:
    axes: tuple[Axis, ...]
    band: tuple[float, float]
    estimator: str
    band_frequency: tuple[float, ...]
    """Hz: the frequencies of the band at which ``entries`` give magnitude and phase."""
    entries: dict[str, MatrixEntry]
    """"a,b" -> Z_ab."""
    max_cross_ratio: dict[str, float]
    """"i,j" -> max |Z_ij| / |Z_jj| over the band."""
    decoupling_threshold: float
    decoupling: str
    """Over every off-diagonal pair: 'decoupled', 'coupled' or 'unresolved' (see entries)."""
    decoupled_bandwidth: float | None
    frequency: np.ndarray | None = figure_data()
    impedance: np.ndarray | None = figure_data()
    """Z(f) as an (n_f, n, n) array."""


@dataclass(frozen=True)
class VerifyReport:
    axes: dict[Axis, AxisVerification]
    matrix: ImpedanceMatrix | None

    @property
    def passed(self) -> bool | None:
        """False when an axis failed (or could not be identified against a design); None when
        nothing was compared with a design."""
        verdicts = [e.passed for e in self.axes.values()]
        if any(v is False for v in verdicts):
            return False
        return True if any(v is True for v in verdicts) else None

    @property
    def inconclusive(self) -> bool:
        """No axis failed, but one's evidence cannot decide."""
        kinds = {e.verdict for e in self.axes.values()}
        return "fail" not in kinds and "inconclusive" in kinds


def summarise(measurements: Sequence[Measurement], excitation: str,
              band: tuple[float, float] | None) -> VerifyInputs:
    return VerifyInputs(tuple(MeasurementSummary(m.file, m.sample_rate, int(m.columns["t"].size),
                                                 tuple(sorted(m.columns)))
                              for m in measurements), excitation, band)


class _Responses:
    """Where each axis's response comes from, computed once per segment length: with two or
    more axes in every run (and no reference), the diagonal of the identified impedance matrix,
    which the coupling to the other axes does not bias; otherwise the axis's own F/X."""

    def __init__(self, measurements: Sequence[Measurement], axes: Sequence[Axis], fs: float,
                 options: VerifyOptions) -> None:
        self.measurements, self.fs, self.options = measurements, fs, options
        common = [a for a in axes if all(a in m.axes() for m in measurements)]
        self.common: tuple[Axis, ...] = tuple(common) if len(common) >= 2 else ()
        self.singular = False
        self._matrices: dict[int | None, MatrixResponse | None] = {}

    def runs(self, axis: Axis) -> list[Measurement]:
        return [m for m in self.measurements if axis in m.axes()]

    def matrix(self, nperseg: int | None = None) -> MatrixResponse | None:
        """The matrix over ``common`` (None where there is none, or the excitation does not
        reach every axis independently: ``singular``)."""
        if not self.common or self.options.reference:
            return None
        if nperseg not in self._matrices:
            positions = [[m.columns[a] for a in self.common] for m in self.measurements]
            forces = [[m.columns[FORCE_OF[a]] for a in self.common] for m in self.measurements]
            try:
                found: MatrixResponse | None = impedance_matrix(
                    positions, forces, self.fs, self.options.excitation, nperseg=nperseg)
            except np.linalg.LinAlgError:
                found, self.singular = None, True
            self._matrices[nperseg] = found
        return self._matrices[nperseg]

    def axis(self, axis: Axis, nperseg: int | None = None) -> FrequencyResponse:
        matrix = self.matrix(nperseg) if axis in self.common else None
        if matrix is not None:
            return matrix.diagonal(self.common.index(axis))
        runs = self.runs(axis)
        references = ([m.columns[REFERENCE] for m in runs] if self.options.reference
                      else None)
        return impedance_response([m.columns[axis] for m in runs],
                                  [m.columns[FORCE_OF[axis]] for m in runs], self.fs,
                                  self.options.excitation, nperseg=nperseg,
                                  references=references)

    def from_matrix(self, axis: Axis) -> bool:
        return axis in self.common and self.matrix() is not None


CORNER_BINS = 4
"""Frequencies wanted in the band below the K/B corner, where K is read: with fewer, longer
segments are taken (the record permitting), so that K is not read off B's slope."""
MIN_SEGMENTS = 4
"""The fewest segments a longer segment length may leave for averaging."""


def _resolve_corner(source: _Responses, axis: Axis, threshold: float,
                    response: FrequencyResponse, band: tuple[float, float], fit: ImpedanceFit,
                    fit_inertia: bool
                    ) -> tuple[FrequencyResponse, tuple[float, float], ImpedanceFit, str] | None:
    """Longer segments where the band holds fewer than CORNER_BINS frequencies below the
    corner K / (2 pi B): each doubling halves the frequency step, down to MIN_SEGMENTS
    segments of 50 % overlap. None when the first choice stands (enough frequencies, no
    corner, or a record too short to do better)."""
    if not (fit.stiffness > 0 and fit.damping > 0):
        return None
    corner = fit.stiffness / (2 * math.pi * fit.damping)
    fs = source.fs
    runs = source.measurements if source.from_matrix(axis) else source.runs(axis)
    shortest = min(m.columns[axis].size for m in runs)

    def below(r: FrequencyResponse, b: tuple[float, float]) -> int:
        return int(np.sum((r.frequency >= b[0]) & (r.frequency <= corner)))

    nperseg = segment_length(shortest, fs)
    chosen = None
    count = below(response, band)
    # 1 + (n - L) / (L / 2) segments of length L with 50 % overlap.
    while count < CORNER_BINS and 2 * nperseg <= 2 * shortest / (MIN_SEGMENTS + 1):
        nperseg *= 2
        response = source.axis(axis, nperseg)
        found = coherent_band(response, threshold)
        if found is None:
            break
        band = found
        count = below(response, band)
        chosen = (response, band, fit_impedance(response, band, fit_inertia=fit_inertia),
                  f"segments of {nperseg / fs:.4g} s: {count} frequencies of the band below "
                  f"the K/B corner at {corner:.3g} Hz (at least {CORNER_BINS} wanted)")
    return chosen


MODEL_FREE_ITEMS = ("magnitude", "phase")
"""The judged items read off the measured Z itself, without a fitted model: their failure is
evidence whatever the fit's doubts."""
SELECTION_SIGNIFICANCE = 0.01
"""A candidate model with fewer parameters is chosen when the full model does not fit
significantly better than it at this level (an F-test on the weighted residuals).

The residual that extra parameters remove is a smooth fit across bins, so the correlation of
adjacent bins inflates it by HANN_BIN_CORRELATION against the residual per degree of freedom
(which that correlation leaves alone): the statistic is divided by it. Without this, 3 in 30
closed-loop K-B records chose K B J T at the 1 % level."""
MODELS = ((False, False), (False, True), (True, False), (True, True))
"""(inertia fitted, delay fitted) of the candidate models K B, K B T, K B J, K B J T."""


@dataclass(frozen=True)
class CandidateModel:
    """One candidate's fit, and the F-test of the full model against it."""

    model: str
    """Its free parameters: 'K B', 'K B T', 'K B J' or 'K B J T'."""
    stiffness: float
    damping: float
    inertia: float
    delay: float
    weighted_residual: float
    dof: int
    weighted_residual_rms: float
    f_statistic: float | None
    """Of the full model against this one (None for the full model itself)."""
    p_value: float | None
    chosen: bool
    at_bound: tuple[str, ...] = ()
    """Its parameters held at their bound 0 (J >= 0, T >= 0)."""


def f_survival(statistic: float, dfn: int, dfd: int) -> float:
    """P(F > statistic) for Fisher's F with (dfn, dfd) degrees of freedom (scipy.special's
    fdtrc: scipy.stats would add about 0.6 s to every run's start)."""
    from scipy.special import fdtrc

    if math.isinf(statistic):
        return 0.0
    return float(fdtrc(dfn, dfd, statistic))


def _model_name(inertia: bool, delay: bool) -> str:
    return "K B" + (" J" if inertia else "") + (" T" if delay else "")


MODEL_NAMES = {"K,B": (False, False), "K,B,T": (False, True), "K,B,J": (True, False),
               "K,B,J,T": (True, True)}
"""The models `--model` names, as (inertia, delay) fitted."""


def parse_model(text: str) -> tuple[bool, bool] | None:
    """A model's parameters, 'K,B,J' (any order, spaces allowed); None where not one of
    MODEL_NAMES."""
    names = {n.strip().upper() for n in text.replace(" ", ",").split(",") if n.strip()}
    for key, shape in MODEL_NAMES.items():
        if names == set(key.split(",")):
            return shape
    return None


def select_model(response: FrequencyResponse, band: tuple[float, float],
                 inertia: bool | None, prior_inertia: bool,
                 fixed: tuple[bool, bool] | None = None
                 ) -> tuple[ImpedanceFit, bool, tuple[CandidateModel, ...]]:
    """The candidate models (K B, K B T, K B J, K B J T; only those with or without J where
    ``inertia`` says so) fitted over the band, and the one chosen: the fewest parameters whose
    fit the full model does not beat at SELECTION_SIGNIFICANCE (F-test on the weighted
    residuals); between two of as many parameters the design's (``prior_inertia``) is tried
    first. Returns the chosen fit, whether it has J, and every candidate."""
    shapes = ([fixed] if fixed is not None else
              [m for m in MODELS if inertia is None or m[0] == inertia])
    shapes.sort(key=lambda m: (m[0] + m[1], m[0] != prior_inertia))
    full_shape = max(shapes, key=lambda m: m[0] + m[1])
    # Every candidate is weighted by the full model's magnitude: weights that do not depend on
    # each bin's own random error (no bias), and the same for the nested models compared.
    first = fit_impedance(response, band, fit_inertia=full_shape[0], fit_delay=full_shape[1])
    fits = {m: fit_impedance(response, band, fit_inertia=m[0], fit_delay=m[1], weighting=first)
            for m in shapes}
    full = fits[full_shape]
    full_count = 2 + sum(full_shape)
    chosen = full_shape
    tests: dict[tuple[bool, bool], tuple[float, float]] = {}
    for shape in shapes:
        if shape == full_shape:
            continue
        fit = fits[shape]
        extra = full_count - (2 + sum(shape))
        scale = full.residual / full.dof
        statistic = (max(fit.residual - full.residual, 0.0) / extra / scale
                     / HANN_BIN_CORRELATION if scale > 0 else math.inf)
        p_value = f_survival(statistic, extra, full.dof)
        tests[shape] = (statistic, p_value)
    for shape in shapes:
        if shape == full_shape or tests[shape][1] >= SELECTION_SIGNIFICANCE:
            chosen = shape
            break
    candidates = tuple(
        CandidateModel(_model_name(*m), f.stiffness, f.damping, f.inertia, f.delay, f.residual,
                       f.dof, f.residual_rms, tests.get(m, (None, None))[0],
                       tests.get(m, (None, None))[1], m == chosen, f.at_bound)
        for m, f in fits.items())
    return fits[chosen], chosen[0], candidates


PASSIVE_SIGNIFICANCE = 0.01
"""A passive environment's damping is held at 0 unless a negative one fits better than this
significance level (an F-test on the weighted residuals)."""


def _passive(response: FrequencyResponse, band: tuple[float, float], fit: ImpedanceFit,
             fit_inertia: bool, fit_delay: bool = True) -> tuple[ImpedanceFit, str | None]:
    """A passive environment (position excitation) fitted with B >= 0 unless the data demand a
    negative B: the fit with B held at 0 against the free one by an F-test (one parameter)."""
    held = fit_impedance(response, band, fit_inertia=fit_inertia, fit_damping=False,
                         fit_delay=fit_delay)
    extra = max(held.residual - fit.residual, 0.0)
    statistic = (extra / (fit.residual / fit.dof) / HANN_BIN_CORRELATION if fit.residual > 0
                 else math.inf)
    p_value = f_survival(statistic, 1, fit.dof)
    if p_value < PASSIVE_SIGNIFICANCE:
        return fit, None
    return held, (f"damping held at 0, as for a passive environment: the free fit's "
                  f"B = {fit.damping:.4g} does not fit significantly better (F = "
                  f"{statistic:.3g}, p = {p_value:.3g} >= {PASSIVE_SIGNIFICANCE:g})")


INPUT_NOISE_NOTE = 0.01
"""A mean coherence deficit over the band above this is named: noise on the channel taken as
the clean excitation would bias the estimate by about as much (Bendat & Piersol, 9.2)."""
MIN_BAND_BINS = 8
"""Fewer frequencies than this in the band cannot pin three or four parameters."""
MIN_BAND_RATIO = 3.0
"""A band narrower than f_hi / f_lo = 3 cannot separate K (flat) from B (rising as f)."""
MAX_RESIDUAL_RMS = 3.0
"""The weighted residual's RMS is about 1 when the model and the estimator's variance agree;
above 3 the model does not fit the data (a missing inertia, a resonance, drift)."""
MAX_CORRELATION = 0.95
"""Estimates more correlated than this are not separately identifiable over the band (B and T
trade as B ~ -K T; J and T likewise)."""


def fit_findings(fit: ImpedanceFit, band: tuple[float, float], fit_inertia: bool) -> list[str]:
    """Every reason the fit is doubtful, each stated with its number and threshold."""
    out = []
    for name, value in (("stiffness", fit.stiffness), ("damping", fit.damping)) + (
            (("inertia", fit.inertia),) if fit_inertia else ()):
        if value < 0:
            out.append(f"negative {name} {value:.4g} (not a passive impedance; the model or "
                       "the band is wrong)")
    if math.isfinite(fit.delay_limit) and abs(fit.delay) >= 0.98 * fit.delay_limit:
        out.append(f"the delay {fit.delay:.4g} s is at the end of its search range "
                   f"(0 to {fit.delay_limit:.4g} s): capped, not found")
    if fit.points < MIN_BAND_BINS:
        out.append(f"only {fit.points} frequencies in the band (at least {MIN_BAND_BINS} needed)")
    if band[0] > 0 and band[1] / band[0] < MIN_BAND_RATIO:
        out.append(f"the band {band[0]:.4g}-{band[1]:.4g} Hz spans a ratio of "
                   f"{band[1] / band[0]:.3g} (at least {MIN_BAND_RATIO:g} needed)")
    if fit.residual_rms > MAX_RESIDUAL_RMS:
        out.append(f"weighted residual RMS {fit.residual_rms:.3g} against the estimator's "
                   f"variance (about 1 for a model that fits; above {MAX_RESIDUAL_RMS:g}: the "
                   "model does not fit)")
    for pair, r in fit.correlations.items():
        if abs(r) > MAX_CORRELATION and "delay" in pair:
            a, b = pair.split(",")
            out.append(f"{a} and {b} are not separately identifiable over the band "
                       f"(correlation {r:+.3f}, above {MAX_CORRELATION:g})")
    return out


def verify(measurements: Sequence[Measurement], designs: dict[Axis, Impedance],
           tolerances: Tolerances, options: VerifyOptions,
           compare: bool = True) -> tuple[VerifyReport, list[str]]:
    """Identify each measured axis and the cross-impedance matrix, and compare with the designs.

    ``compare``: whether there is a spec to compare with (without one, an axis is identified
    only and says nothing about a design). Returns the report and the notes explaining it.
    """
    rates = {round(m.sample_rate, 6) for m in measurements}
    if len(rates) > 1:
        raise UsageError("MEASUREMENT", "the records have different sample rates "
                         f"({', '.join(f'{r:g} Hz' for r in sorted(rates))}); resample them alike")
    fs = measurements[0].sample_rate
    measured = [Axis(a) for a in POSITION_COLUMNS if any(a in m.axes() for m in measurements)]
    # The matrix (and so each diagonal) takes every measured axis, whichever one is reported.
    source = _Responses(measurements, measured, fs, options)
    if options.axis is not None:
        if options.axis not in measured:
            raise UsageError("--axis", f"axis '{options.axis}' has no position and force columns "
                             f"in the records; measured: {', '.join(measured) or 'none'}")
        measured = [options.axis]
    notes = [n for m in measurements for n in m.notes]
    if source.common and options.reference:
        notes.append(f"cross-impedances: not identified with --reference (the matrix needs one "
                     f"reference per axis; {', '.join(source.common)} fitted each on its own)")
    axes: dict[Axis, AxisVerification] = {}
    for axis in measured:
        entry, axis_notes = _verify_axis(axis, source, designs.get(axis), tolerances, compare)
        axes[axis] = entry
        notes.extend(axis_notes)
    if compare and options.axis is None:
        # An axis the spec designs that no record measures is not verified: a renamed or
        # missing column fails, it does not pass by default.
        for axis, design in designs.items():
            if axis not in axes and design.stiffness is not None:
                axes[axis] = AxisVerification((), None, tolerances.coherence_threshold,
                                              passed=False, verdict="fail")
                notes.append(f"{axis}: not verified: no {axis} column (position and force) in "
                             f"the records; measured: {', '.join(measured) or 'none'} (--axis "
                             "narrows the verification to one axis)")
    if source.singular:
        notes.append("cross-impedances: the runs do not excite every axis independently "
                     "(singular excitation spectrum); each axis fitted on its own F/X, which "
                     "coupling biases: record one run per direction")
    matrix, matrix_note = _matrix(source, axes)
    if matrix_note:
        notes.append(matrix_note)
    return VerifyReport(axes, matrix), notes


def _verify_axis(axis: Axis, source: _Responses, design: Impedance | None,
                 tolerances: Tolerances, compare: bool) -> tuple[AxisVerification, list[str]]:
    options, fs = source.options, source.fs
    from_matrix = source.from_matrix(axis)
    runs = source.measurements if from_matrix else source.runs(axis)
    response = source.axis(axis)
    threshold = tolerances.coherence_threshold
    band = options.band or coherent_band(response, threshold)
    files = tuple(m.file for m in runs)
    if band is None:
        # Nothing identified cannot pass a design to verify, nor show it wrong.
        judged = compare and design is not None and design.stiffness is not None
        return (AxisVerification(files, None, threshold, passed=False if judged else None,
                                 verdict="inconclusive" if judged else "not-judged"),
                [f"{axis}: no band with coherence >= {threshold:g}; nothing identified"
                 + ("; inconclusive: a record with more excitation, or a lower "
                    "verification.coherence_threshold, would decide it" if judged else "")])
    # J and the delay trade over a low band (exp(j w T) ~ 1 + j w T - w^2 T^2/2 against B and
    # J), and a missing J biases K and B: the model is chosen by an F-test among K B, K B T,
    # K B J and K B J T, the design's J (or --fit-inertia) a prior, not a constraint.
    prior = bool(design and design.inertia)
    try:
        fit, fit_j, candidates = select_model(response, band, options.fit_inertia, prior,
                                                   options.model)
    except ValueError as exc:
        if options.band is None:
            raise
        raise UsageError("--band", f"{band[0]:g}:{band[1]:g} Hz: {exc} (the record's "
                         f"frequencies run to {fs / 2:g} Hz, in steps of "
                         f"{float(response.frequency[1] - response.frequency[0]):.3g} Hz)") from None
    notes: list[str] = []
    if options.band is None:
        refined = _resolve_corner(source, axis, threshold, response, band, fit, fit_j)
        if refined is not None:
            response, band, _, said = refined
            fit, fit_j, candidates = select_model(response, band, options.fit_inertia, prior,
                                                   options.model)
            notes.append(f"{axis}: {said}")
    chosen_model = next(c.model for c in candidates if c.chosen)
    bounded = [c for c in candidates if c.at_bound]
    for c in bounded:
        names = " and ".join(f"{n} ({'J' if n == 'inertia' else 'T'} >= 0)" for n in c.at_bound)
        notes.append(f"{axis}: model {c.model}: the bound of {names} is active (the unbounded "
                     "fit would put it below 0, which no causal, physical arm has): it fits as "
                     f"the model without it{'; chosen' if c.chosen else ''}")
    if options.model is not None:
        notes.append(f"{axis}: model {chosen_model} as given (--model or verification.model), "
                     "no selection")
    if from_matrix:
        notes.append(f"{axis}: Z_{axis}{axis} from the diagonal of the impedance matrix over "
                     f"{', '.join(source.common)} (multi-axis excitation), not {axis}'s own F/X, "
                     "which the coupling biases; its coherence is the one the entry's variance "
                     "implies")
    if options.reference:
        notes.append(f"{axis}: estimator Z = S_rf / S_rx with the reference column "
                     f"'{options.reference}' as instrument (unbiased by noise inside the loop; "
                     "the band chosen on the reference-to-position coherence)")
    if len(candidates) > 1:
        notes.append(f"{axis}: model {chosen_model} chosen of "
                     f"{', '.join(c.model for c in candidates)}: the fewest parameters the "
                     f"full model does not fit better (F-test, p >= {SELECTION_SIGNIFICANCE:g})")
    mean_db = mean_magnitude_db(response, band)
    if not options.reference:
        in_band = (response.frequency >= band[0]) & (response.frequency <= band[1])
        deficit = float(np.mean(1.0 - response.coherence[in_band]))
        if deficit > INPUT_NOISE_NOTE:
            clean = "force" if options.excitation == "force" else "position"
            notes.append(f"{axis}: the coherence over the band averages {1 - deficit:.3g}: "
                         f"noise on the {clean} (the excitation, taken as clean) would bias Z "
                         f"by up to {deficit * 100:.2g} %, which the intervals do not include; "
                         "--reference with the drive signal removes that bias")
    if options.excitation == "position" and fit.damping < 0:
        fit, held = _passive(response, band, fit, fit_j, chosen_model.endswith("T"))
        if held is not None:
            notes.append(f"{axis}: {held}")
    comparison = spec = None
    passed: bool | None = None
    verdict = "not-judged"
    doubts = fit_findings(fit, band, fit_j)
    if design is not None and design.stiffness is not None:
        comparison = compare_with_spec(response, band, fit, design.k, design.b, design.j,
                                       tolerances.magnitude_db, tolerances.phase_deg,
                                       tolerances.parameter_percent)
        spec = design.filled()
        # One order of verdicts: the measured Z's magnitude or phase wholly outside its
        # tolerance fails the axis whatever else is doubtful (they need no model); a
        # parameter's failure counts where its fit can be trusted. A fit that cannot be
        # trusted earns no pass, however close its numbers: inconclusive where nothing fails.
        model_free = any(i.verdict == "fail" and i.name in MODEL_FREE_ITEMS
                         for i in comparison.items)
        verdict = ("fail" if model_free or (comparison.verdict == "fail" and not doubts) else
                   "inconclusive" if doubts else comparison.verdict)
        passed = verdict == "pass"
        notes.extend(f"{axis}: {f}" for f in comparison.failures)
    elif compare:
        notes.append(f"{axis}: the spec has no impedance stiffness for this axis; identified "
                     "only")
    if doubts:
        notes.extend(f"{axis}: inconclusive fit: {d}" for d in doubts)

    def interval(name: str) -> tuple[float, float] | None:
        return fit.ci.get(name)

    return AxisVerification(
        runs=files, coherent_band=band, coherence_threshold=threshold, passed=passed,
        verdict=verdict, fit=FittedParameters(fit.stiffness, fit.damping, fit.inertia, fit.delay),
        fit_ci=FitIntervals(interval("stiffness"), interval("damping"), interval("inertia"),
                            interval("delay")),
        inertia_fitted=fit_j, fit_quality=FitQuality(fit.points, fit.residual_rms),
        chosen_model=chosen_model, model_selection=candidates,
        fit_findings=tuple(doubts), correlations=fit.correlations or None,
        mean_magnitude_db=mean_db, mean_magnitude=10 ** (mean_db / 20), spec=spec,
        comparison=comparison, response=response, model=fit,
        magnitude_tolerance_db=tolerances.magnitude_db), notes


def _entry_units(row: Axis, column: Axis) -> tuple[str, str]:
    """Stiffness and damping units of Z[row, column]."""
    if row == column:
        return row.units.stiffness, row.units.damping
    force, position = row.units.force, column.units.position
    return f"{force}/{position}", f"{force}*s/{position}"


ESTIMATORS = {
    "force": "MIMO H1 with the forces as the clean input: Y^T = S_ff^-1 S_fx, Z = Y^-1",
    "position": "MIMO H1 with the positions as the clean input: Z^T = S_xx^-1 S_xf",
}


def _matrix(source: _Responses, per_axis: dict[Axis, AxisVerification]
            ) -> tuple[ImpedanceMatrix | None, str | None]:
    response = source.matrix()
    if response is None:
        return None, None
    common = source.common
    # With --axis only one axis has an entry: the matrix's band is then that axis's.
    bands = [b for a in common if a in per_axis and (b := per_axis[a].coherent_band) is not None]
    if not bands:
        return None, "cross-impedances: no coherent band on any axis"
    band = (max(b[0] for b in bands), min(b[1] for b in bands))
    if band[0] >= band[1]:
        band = (min(b[0] for b in bands), max(b[1] for b in bands))
    freq, z, variance = response.frequency, response.impedance, response.variance
    sel = (freq >= band[0]) & (freq <= band[1])
    if np.count_nonzero(sel) < 3:
        return None, "cross-impedances: fewer than 3 frequencies in the common band"
    if not np.all(np.isfinite(z[sel])):
        return None, "cross-impedances: ill-conditioned estimate"
    ratios, bandwidth = cross_coupling(freq, z, band, DECOUPLING_THRESHOLD)
    # A true zero's estimate is complex normal: |dZ|^2 / E|dZ|^2 is exponential, so over N
    # frequencies all stay below sqrt(E|dZ|^2 ln(20 N)) with 95 % probability (Bonferroni).
    spread = np.sqrt(variance[sel] * math.log(20 * np.count_nonzero(sel)))
    entries: dict[str, MatrixEntry] = {}
    verdicts: list[str] = []
    misfits: list[str] = []
    for i, row in enumerate(common):
        for j, column in enumerate(common):
            values = z[sel, i, j]
            ratio = floor = verdict = None
            if i != j:
                diagonal = np.abs(z[sel, j, j])
                ratio = float(np.max(np.abs(values) / diagonal))
                floor = float(np.max(spread[:, i, j] / diagonal))
                upper = (np.abs(values) + spread[:, i, j]) / diagonal
                lower = (np.abs(values) - spread[:, i, j]) / diagonal
                verdict = ("coupled" if np.any(lower > DECOUPLING_THRESHOLD) else
                           "decoupled" if np.all(upper < DECOUPLING_THRESHOLD) else
                           "unresolved")
                verdicts.append(verdict)
            fit = None if i == j else fit_entry(freq, z[:, i, j], variance[:, i, j], band)
            if fit is not None and fit.residual_rms > MAX_RESIDUAL_RMS:
                misfits.append(f"Z[{row},{column}] (weighted residual RMS "
                               f"{fit.residual_rms:.3g})")
            entries[f"{row},{column}"] = MatrixEntry(
                *_entry_units(row, column), tuple(float(v) for v in np.abs(values)),
                tuple(float(v) for v in np.degrees(np.angle(values))), fit, ratio, floor,
                verdict)
    named = {}
    for pair, value in ratios.items():
        first, second = (int(v) for v in pair.split(","))
        named[f"{common[first]},{common[second]}"] = value
    decoupling = ("coupled" if "coupled" in verdicts else
                  "decoupled" if all(v == "decoupled" for v in verdicts) else "unresolved")
    note = None
    if misfits:
        note = (f"cross-impedances: K + B s does not fit {', '.join(misfits)} (above "
                f"{MAX_RESIDUAL_RMS:g}: a delayed or frequency-dependent coupling); read their "
                "magnitude and phase, not K_ab and B_ab")
    return ImpedanceMatrix(common, band, ESTIMATORS[source.options.excitation],
                           tuple(float(f) for f in freq[sel]), entries, named,
                           DECOUPLING_THRESHOLD, decoupling, bandwidth, freq, z), note
