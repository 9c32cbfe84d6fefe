"""Frequency-domain identification of end-effector impedance (report chapter 6, section 2.2.3).

Pure computation on numpy arrays in SI units.

Estimators. With Welch-averaged spectra S_ff, S_xx and cross-spectrum S_xf (of x into f):

* force excitation (a force source drives the end-effector; identifies the manipulator,
  report section 6.2): the force is the clean input, so the estimate that noise on the
  position does not bias is Z = S_ff / S_fx (the inverse of the H1 admittance);
* position excitation (a position source; identifies the environment): the position is the
  clean input and Z = S_xf / S_xx (H1 of the impedance).

The other estimate (H2) is computed too; their ratio is the coherence
gamma^2 = |S_xf|^2 / (S_xx S_ff), which marks the band where the data are trustworthy.

Fit. Z(j w) = (K + j w B - w^2 J) exp(j w T): for a fixed delay T the parameters enter
linearly (real part K - w^2 J, imaginary part w B), so they are solved by weighted linear
least squares; T is found by a scan over the phase and refined by a scalar minimisation.
Weights are the inverse variances of the estimate, var|Z|/|Z|^2 = (1 - gamma^2) /
(2 n_d gamma^2) (Bendat & Piersol, *Random Data*, 4th ed., eq. 9.90) with n_d the number
of independent averages; the parameter covariance is the inverse of the weighted normal
matrix, scaled by HANN_BIN_CORRELATION because adjacent Welch bins are correlated.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from impedtool.core.arrays import FloatArray

ComplexArray = NDArray[Any]

Z95 = 1.959963984540054
HANN_BIN_CORRELATION = 35.0 / 18.0
"""How much more a smooth sum over Welch bins varies than if the bins were independent: the
errors of adjacent Hann-windowed estimates correlate as the product of the window's DFT-bin
correlations of signal and noise, rho_1^2 = (2/3)^2 and rho_2^2 = (1/6)^2, so the variance of a
sum is 1 + 2 (4/9 + 1/36) = 35/18 times the independent one (measured on synthetic records:
adjacent-bin error correlation 0.43 to 0.45, next 0.05)."""


@dataclass(frozen=True)
class FrequencyResponse:
    """Impedance estimates on Welch frequencies (Hz), with coherence."""

    frequency: FloatArray
    impedance: ComplexArray
    """The estimate chosen for the excitation (unbiased by noise on the response)."""
    impedance_h1: ComplexArray
    """S_xf / S_xx: unbiased by noise on the force."""
    impedance_h2: ComplexArray
    """S_ff / S_fx: unbiased by noise on the position."""
    coherence: FloatArray
    averages: float
    """Effective number of independent averages n_d."""
    band_coherence: FloatArray | None = None
    """What the coherent band is chosen on, where not ``coherence``: with a reference, gamma^2
    of reference to position (where the reference drives the motion)."""


def segment_length(samples: int, sample_rate: float) -> int:
    """A power of two with at least 8 segments in the record, at most 64 s long."""
    longest = min(samples // 8, int(64 * sample_rate))
    return max(16, 2 ** math.floor(math.log2(max(longest, 16))))


def _segment_spectra(signals: FloatArray, sample_rate: float, nperseg: int
                     ) -> tuple[FloatArray, ComplexArray]:
    """Hann-windowed, linearly detrended, 50 %-overlapping segment spectra of each row:
    (frequencies, array [channel, frequency, segment]); each channel is transformed once.

    The segments and window are scipy.signal.stft's (periodic Hann, no padding, no boundary
    extension), its scale left out (every quantity derived is a ratio); numpy's FFT directly,
    because importing scipy.signal costs about 0.9 s of every `verify` run."""
    hop = nperseg // 2
    count = 1 + (signals.shape[-1] - nperseg) // hop
    starts = hop * np.arange(count)
    segments = signals[..., starts[:, None] + np.arange(nperseg)]  # [channel, segment, sample]
    window = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(nperseg) / nperseg)
    spectra = np.fft.rfft(_detrend_linear(segments) * window, axis=-1)
    frequency = np.fft.rfftfreq(nperseg, 1.0 / sample_rate)
    return frequency, np.swapaxes(spectra, -1, -2)


def _detrend_linear(segments: FloatArray) -> FloatArray:
    """Remove each segment's least-squares line (closed form; scipy's general detrend is slow)."""
    n = segments.shape[-1]
    t = np.arange(n) - (n - 1) / 2.0
    mean = segments.mean(axis=-1, keepdims=True)
    slope = (segments @ t) / float(t @ t)
    return segments - mean - slope[..., None] * t


def spectral_matrices(positions: Sequence[Channels], forces: Sequence[Channels],
                      sample_rate: float, nperseg: int | None = None
                      ) -> tuple[FloatArray, ComplexArray, ComplexArray, ComplexArray, int]:
    """Welch spectral matrices pooled over runs: S_ab[f, i, j] = mean over segments of
    conj(A_i) B_j, for runs given as (n_axes, samples) arrays or lists of 1-D channels; and the
    segment count.

    A common scale factor is left out: every quantity derived here (impedances, coherence)
    is a ratio of these matrices. Memory beyond the record: a few segments of every channel
    at a time, and the matrices themselves.
    """
    runs = [(_channels(x), _channels(fo)) for x, fo in zip(positions, forces, strict=True)]
    n = nperseg or segment_length(min(x[0].size for x, _ in runs), sample_rate)
    s_xx = s_ff = s_xf = None
    segments = 0
    freq = np.zeros(0)
    hop = n // 2
    for x, fo in runs:
        total = 1 + (x[0].size - n) // hop
        for first in range(0, total, SEGMENT_BATCH):
            count = min(SEGMENT_BATCH, total - first)
            span = slice(first * hop, (first + count - 1) * hop + n)
            freq, spectra = _segment_spectra(np.stack([c[span] for c in (*x, *fo)]),
                                             sample_rate, n)
            # One Gram matrix per frequency over positions and forces together (a batched
            # matmul: a third less time than three einsums).
            by_frequency = np.transpose(spectra, (1, 0, 2))
            gram = np.matmul(np.conj(by_frequency), np.transpose(by_frequency, (0, 2, 1)))
            k = len(x)
            if s_xx is None or s_ff is None or s_xf is None:
                s_xx, s_ff, s_xf = (np.array(gram[:, :k, :k]), np.array(gram[:, k:, k:]),
                                    np.array(gram[:, :k, k:]))
            else:
                s_xx += gram[:, :k, :k]
                s_ff += gram[:, k:, k:]
                s_xf += gram[:, :k, k:]
            del gram, by_frequency, spectra
            segments += count
    if s_xx is None or s_ff is None or s_xf is None:
        raise ValueError("no runs given")
    return freq, s_xx / segments, s_ff / segments, s_xf / segments, segments


SEGMENT_BATCH = 4
"""Segments transformed at once: an hour at 1 kHz would otherwise hold every segment's
spectrum of every channel at once; four keep numpy's per-call cost negligible."""

Channels = FloatArray | Sequence[FloatArray]
"""One run's channels: a (channels, samples) array or a list of 1-D arrays (not copied)."""


def _channels(signals: Channels) -> list[FloatArray]:
    if isinstance(signals, np.ndarray):
        return list(np.atleast_2d(signals))
    return list(signals)


def impedance_response(positions: list[FloatArray], forces: list[FloatArray], sample_rate: float,
                       excitation: str = "force", nperseg: int | None = None,
                       references: list[FloatArray] | None = None) -> FrequencyResponse:
    """Z(j w) = F/X of one axis from one or more runs (spectra pooled over runs).

    Parameters
    ----------
    positions, forces : list of ndarray
        Per run: displacement (m or rad) and force (N or N*m), same length, uniform sampling.
    sample_rate : float
        Samples per second (Hz), the same for every run.
    excitation : {'force', 'position'}
        Which signal was the excitation (the clean input).
    nperseg : int, optional
        Welch segment length; default :func:`segment_length` of the shortest run.
    references : list of ndarray, optional
        Per run, an exogenous signal (a reference position, arm 2's command) uncorrelated with
        the noise inside the loop: the estimate is then the instrument-variable one,
        Z = S_rf / S_rx, unbiased by that noise (the direct H1 and H2 are not); the band is
        chosen on gamma^2_rx and the fit weighted with the IV estimate's own first-order
        variance (see ``_reference_response``).
        Its scale and units cancel.
    """
    if references is not None:
        return _reference_response(positions, forces, references, sample_rate, nperseg)
    f, s_xx, s_ff, s_xf, segments = spectral_matrices(positions, forces, sample_rate, nperseg)
    s_xx, s_ff, s_xf = s_xx[:, 0, 0].real, s_ff[:, 0, 0].real, s_xf[:, 0, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        z_h1 = s_xf / s_xx
        z_h2 = s_ff / np.conj(s_xf)
        coherence = np.abs(s_xf) ** 2 / (s_xx * s_ff)
    # Hann with 50 % overlap: the averages are correlated; n_d ~ segments / 1.11 (Welch 1967).
    averages = max(1.0, segments / 1.11)
    chosen = z_h2 if excitation == "force" else z_h1
    keep = f > 0
    return FrequencyResponse(f[keep], chosen[keep], z_h1[keep], z_h2[keep],
                             np.clip(coherence[keep], 0.0, 1.0), averages)


def _reference_response(positions: list[FloatArray], forces: list[FloatArray],
                        references: list[FloatArray], sample_rate: float,
                        nperseg: int | None) -> FrequencyResponse:
    stacked: list[Channels] = [[x, r] for x, r in zip(positions, references, strict=True)]
    f, s_pp, s_ff, s_pf, segments = spectral_matrices(stacked, forces, sample_rate, nperseg)
    s_xx, s_rr = s_pp[:, 0, 0].real, s_pp[:, 1, 1].real
    s_rx = s_pp[:, 1, 0]  # mean conj(R) X
    s_xf, s_rf = s_pf[:, 0, 0], s_pf[:, 1, 0]
    ff = s_ff[:, 0, 0].real
    with np.errstate(divide="ignore", invalid="ignore"):
        z_iv = s_rf / s_rx
        z_h1 = s_xf / s_xx
        z_h2 = ff / np.conj(s_xf)
        g_rx = np.clip(np.abs(s_rx) ** 2 / (s_rr * s_xx), 1e-12, 1.0)
        # Z_iv - Z = S_re / S_rx with e = f - Z x what the loop adds to the force (Z times
        # the disturbance): var Z_iv = S_ee / (n gamma^2_rx S_xx) to first order, the same
        # form as the open-loop (1 - g) / (n g) |Z|^2 with g = 1 / (1 + q) below.
        s_ee = np.maximum(ff - 2 * np.real(np.conj(z_iv) * s_xf) + np.abs(z_iv) ** 2 * s_xx,
                          0.0)
        q = s_ee / (g_rx * s_xx * np.abs(z_iv) ** 2)
        effective = 1.0 / (1.0 + q)
    averages = max(1.0, segments / 1.11)
    keep = f > 0
    return FrequencyResponse(f[keep], z_iv[keep], z_h1[keep], z_h2[keep],
                             np.clip(effective[keep], 0.0, 1.0), averages, g_rx[keep])


def coherent_band(response: FrequencyResponse, threshold: float = 0.9) -> tuple[float, float] | None:
    """The band [lo, hi] (Hz) of good coherence: the longest run of bins with gamma^2 >= threshold
    (the report marks its edge by hand, at 1.3 Hz in figure 6-6). None if no bin qualifies."""
    chosen = response.band_coherence if response.band_coherence is not None else (
        response.coherence)
    good = chosen >= threshold
    best, start, best_len = None, None, 0
    for i, ok in enumerate([*good, False]):
        if ok and start is None:
            start = i
        elif not ok and start is not None:
            if i - start > best_len:
                best, best_len = (start, i - 1), i - start
            start = None
    if best is None or best_len < 3:
        return None
    return float(response.frequency[best[0]]), float(response.frequency[best[1]])


@dataclass(frozen=True)
class ImpedanceFit:
    stiffness: float
    damping: float
    inertia: float
    delay: float
    """T in Z_measured = Z exp(j w T): positive when the force acts on the motion T seconds late
    (a delay in the force path, as the report's 0.097 s)."""
    ci: dict[str, tuple[float, float]]
    """95 % confidence intervals."""
    points: int
    residual_rms: float
    """RMS of the weighted residual (about 1 when the model and noise estimate fit)."""
    delay_limit: float = math.inf
    """The delay search's bound (s): a delay at it was not found, only capped."""
    correlations: dict[str, float] = field(default_factory=dict)
    """Correlation coefficients of the estimates ("damping,delay", ...): near +-1 the band
    cannot tell the two parameters apart."""
    residual: float = 0.0
    """The weighted sum of squared residuals (for comparing nested models)."""
    dof: int = 1
    """Its degrees of freedom: twice the bins less the parameters fitted."""
    at_bound: tuple[str, ...] = ()
    """Parameters held at their physical bound 0 ('inertia': J >= 0, 'delay': T >= 0) because
    the unbounded fit would put them below it; the fit is then the model without them."""


FREE = ("stiffness", "damping", "inertia")


def _free(fit_inertia: bool, fit_damping: bool) -> tuple[str, ...]:
    return tuple(n for n in FREE if (n != "inertia" or fit_inertia)
                 and (n != "damping" or fit_damping))


def _design_matrix(w: FloatArray, weight: FloatArray, free: tuple[str, ...]
                   ) -> tuple[FloatArray, FloatArray]:
    """Real and imaginary rows of K + j w B - w^2 J for the free parameters, weighted."""
    zeros, ones = np.zeros_like(w), np.ones_like(w)
    real = {"stiffness": ones, "damping": zeros, "inertia": -w * w}
    imag = {"stiffness": zeros, "damping": w, "inertia": zeros}
    rows = np.concatenate([np.column_stack([real[n] for n in free]),
                           np.column_stack([imag[n] for n in free])])
    sw = np.sqrt(np.concatenate([weight, weight]))
    return rows * sw[:, None], sw


def _scan_costs(w: FloatArray, z: ComplexArray, weight: FloatArray, delays: FloatArray,
                free: tuple[str, ...]) -> FloatArray:
    """The weighted residual of the linear fit at every delay at once (the design matrix does
    not depend on the delay, only the target does)."""
    a, sw = _design_matrix(w, weight, free)
    q, _ = np.linalg.qr(a)
    zc = z[:, None] * np.exp(-1j * np.outer(w, delays))
    target = np.concatenate([zc.real, zc.imag]) * sw[:, None]
    projected = q @ (q.T @ target)
    return np.sum((target - projected) ** 2, axis=0)


def _linear_fit(w: FloatArray, z: ComplexArray, weight: FloatArray, delay: float,
                free: tuple[str, ...]) -> tuple[FloatArray, float]:
    """(K, B, J) minimising the weighted residual for a fixed delay (0 for a parameter that is
    not free), and that residual."""
    zc = z * np.exp(-1j * w * delay)
    a, sw = _design_matrix(w, weight, free)
    target = np.concatenate([zc.real, zc.imag])
    solved, *_ = np.linalg.lstsq(a, target * sw, rcond=None)
    residual = float(np.sum((a @ solved - target * sw) ** 2))
    params = np.zeros(3)
    for value, name in zip(solved, free, strict=True):
        params[FREE.index(name)] = value
    return params, residual


def fit_impedance(response: FrequencyResponse, band: tuple[float, float],
                  fit_inertia: bool = True, max_delay: float | None = None,
                  fit_damping: bool = True, fit_delay: bool = True,
                  weighting: ImpedanceFit | None = None) -> ImpedanceFit:
    """Weighted least-squares fit of K, B, J and a pure delay T to Z over ``band`` (Hz);
    ``fit_inertia`` / ``fit_damping`` / ``fit_delay`` False hold J / B / T at 0.

    ``weighting``: a fit whose model magnitude weighs the bins (the same weights for nested
    models compared by F-tests); by default the measured magnitude averaged over neighbouring
    bins."""
    sel = (response.frequency >= band[0]) & (response.frequency <= band[1])
    f = response.frequency[sel]
    z = response.impedance[sel]
    g = np.clip(response.coherence[sel], 1e-6, 1.0 - 1e-9)
    if f.size < 3:
        raise ValueError("fewer than 3 frequencies in the band: nothing to fit")
    w = 2 * math.pi * f
    # Weights from the data's own per-bin coherence and magnitude would favour the bins whose
    # random error happened to make |Z| small (and gamma^2 large): a bias of several interval
    # widths at 10 dB. So both are averaged over neighbouring bins (the same weights for every
    # candidate model, which the F-tests between them need).
    g = _smoothed(g, COHERENCE_SMOOTHING_BINS)
    # The random error of the estimate (Bendat & Piersol, eq. 9.90). Noise on the excitation
    # channel biases it instead (by up to 1/gamma^2), the same way in every bin: no interval
    # built from the bins' scatter covers that, and the reference estimator removes it.
    rel_var = (1.0 - g) / (2.0 * response.averages * g)
    free = _free(fit_inertia, fit_damping)
    limit = max_delay if max_delay is not None else delay_search_limit(f)
    if weighting is None:
        magnitude = _smoothed(np.abs(z), COHERENCE_SMOOTHING_BINS)
    else:
        magnitude = np.abs(model_impedance(f, weighting.stiffness, weighting.damping,
                                           weighting.inertia, weighting.delay))
        # A model through zero (an undamped resonance) must not weigh one bin infinitely.
        magnitude = np.maximum(magnitude, 0.1 * _smoothed(np.abs(z), COHERENCE_SMOOTHING_BINS))
    weight = 1.0 / (magnitude ** 2 * rel_var)
    # A causal arm has T >= 0 and a physical one J >= 0: the fit is bounded there, and a
    # parameter at its bound is said (the fit is then the model without it).
    params, delay, residual = _fit_at_weights(w, z, weight, free, limit, fit_delay)
    at_bound: list[str] = []
    if fit_delay and delay == 0.0:
        at_bound.append("delay")
    if "inertia" in free and params[2] < 0:
        held = tuple(n for n in free if n != "inertia")
        params, delay, residual = _fit_at_weights(w, z, weight, held, limit, fit_delay)
        at_bound.append("inertia")
        if fit_delay and delay == 0.0 and "delay" not in at_bound:
            at_bound.append("delay")
    dof = max(2 * f.size - (len(free) + int(fit_delay)), 1)
    residual_rms = math.sqrt(residual / dof)
    # A residual larger than the noise model predicts widens the intervals accordingly.
    cov = _covariance(w, z, weight, params, delay, free, fit_delay) * max(1.0, residual_rms**2)
    names = [*free, *(("delay",) if fit_delay else ())]
    values = {"stiffness": params[0], "damping": params[1], "inertia": params[2], "delay": delay}
    ci = {}
    for i, name in enumerate(names):
        half = Z95 * math.sqrt(max(cov[i, i], 0.0))
        # J and T live at or above 0: their intervals too (one-sided at an active bound).
        low = max(values[name] - half, 0.0) if name in ("inertia", "delay") else \
            values[name] - half
        ci[name] = (low, values[name] + half)
    correlations = {}
    for a, b in (("stiffness", "damping"), ("damping", "delay"), ("inertia", "delay"),
                 ("stiffness", "inertia"), ("stiffness", "delay")):
        if a in names and b in names:
            i, j = names.index(a), names.index(b)
            scale = math.sqrt(max(cov[i, i], 0.0) * max(cov[j, j], 0.0))
            if scale > 0:
                correlations[f"{a},{b}"] = float(cov[i, j] / scale)
    return ImpedanceFit(float(params[0]), float(params[1]), float(params[2]), delay, ci,
                        int(f.size), residual_rms, limit if fit_delay else math.inf,
                        correlations, residual, dof, tuple(at_bound))


COHERENCE_SMOOTHING_BINS = 25
"""Bins averaged (centred) for the weights' coherence and magnitude: wider than the Hann
window's correlation of adjacent bins, narrow against the band."""


def _smoothed(values: FloatArray, bins: int) -> FloatArray:
    """Centred moving average over ``bins`` (fewer at the ends)."""
    if values.size < 2 or bins < 2:
        return values
    half = bins // 2
    padded = np.concatenate([[0.0], np.cumsum(values)])
    index = np.arange(values.size)
    lo, hi = np.maximum(index - half, 0), np.minimum(index + half + 1, values.size)
    return (padded[hi] - padded[lo]) / (hi - lo)


DELAY_SCAN_POINTS = 4001
"""The most delays the scan tries: at 1/16 of 1 / f_hi apart, a band to f_hi searches delays
to about 125 / f_hi (and never beyond 1 s or half the period of the lowest frequency)."""


def delay_search_limit(frequency: FloatArray) -> float:
    """The largest |T| (s) the delay scan searches over a band of these frequencies (Hz):
    1 s, half the period of the lowest frequency (beyond, the phase there wraps), and what
    DELAY_SCAN_POINTS steps of 1/(16 f_hi) reach."""
    f_lo, f_hi = float(frequency[0]), float(frequency[-1])
    return min(1.0, 0.5 / max(f_lo, 1e-9), (DELAY_SCAN_POINTS - 1) / 2 / (16 * f_hi))


def _fit_at_weights(w: FloatArray, z: ComplexArray, weight: FloatArray, free: tuple[str, ...],
                    limit: float, fit_delay: bool) -> tuple[FloatArray, float, float]:
    """(K, B, J), T and the weighted residual: the delay by a scan over 0 .. limit (a causal
    arm's T >= 0) refined by golden section, exactly 0 where no positive delay fits better (0
    when not fitted), the rest linear at that delay."""
    delay = 0.0
    if fit_delay:
        # The cost oscillates in T with a period of about 1 / f_hi: a sixteenth of it per step
        # lands in the right basin.
        steps = max(2, min(DELAY_SCAN_POINTS - 1, math.ceil(limit * 16 * w[-1] / (2 * math.pi))))
        grid = np.linspace(0.0, limit, steps + 1)
        costs = np.concatenate([_scan_costs(w, z, weight, grid[i:i + 512], free)
                                for i in range(0, grid.size, 512)])
        best = int(np.argmin(costs))
        lo = grid[max(best - 1, 0)]
        hi = grid[min(best + 1, grid.size - 1)]
        delay = _golden_minimum(lambda t: _linear_fit(w, z, weight, t, free)[1], float(lo),
                                float(hi), 1e-9)
        if best == 0 and _linear_fit(w, z, weight, 0.0, free)[1] <= \
                _linear_fit(w, z, weight, delay, free)[1]:
            delay = 0.0
    params, residual = _linear_fit(w, z, weight, delay, free)
    return params, delay, residual


GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


def _golden_minimum(cost: Callable[[float], float], lo: float, hi: float, tol: float) -> float:
    """The minimum of a unimodal ``cost`` on [lo, hi] by golden-section search (to ``tol``):
    the bracket is one step of the delay scan, where the cost is smooth and unimodal."""
    a, b = lo, hi
    c, d = b - GOLDEN * (b - a), a + GOLDEN * (b - a)
    fc, fd = cost(c), cost(d)
    while b - a > tol:
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - GOLDEN * (b - a)
            fc = cost(c)
        else:
            a, c, fc = c, d, fd
            d = a + GOLDEN * (b - a)
            fd = cost(d)
    return 0.5 * (a + b)


def _covariance(w: FloatArray, z: ComplexArray, weight: FloatArray, params: FloatArray,
                delay: float, free: tuple[str, ...], fit_delay: bool = True) -> FloatArray:
    """(J^T W J)^-1 of the model in the free parameters and T, times the window's bins per
    independent estimate."""
    k, b, j = params
    model = (k + 1j * w * b - w * w * j) * np.exp(1j * w * delay)
    rot = np.exp(1j * w * delay)
    by_name = {"stiffness": rot, "damping": 1j * w * rot, "inertia": -w * w * rot}
    columns = [by_name[n] for n in free]
    if fit_delay:
        columns.append(1j * w * model)
    jac_c = np.column_stack(columns)
    jac = np.concatenate([jac_c.real, jac_c.imag])
    wt = np.concatenate([weight, weight])
    normal = jac.T @ (jac * wt[:, None])
    return np.linalg.pinv(normal) * HANN_BIN_CORRELATION


def model_impedance(frequency: FloatArray, stiffness: float, damping: float, inertia: float,
                    delay: float = 0.0) -> ComplexArray:
    w = 2 * math.pi * np.asarray(frequency)
    return (stiffness + 1j * w * damping - w * w * inertia) * np.exp(1j * w * delay)


@dataclass(frozen=True)
class ItemVerdict:
    """One judged quantity against its tolerance: ``pass`` where the 95 % interval (or, for a
    quantity with none, the value) lies within the tolerance, ``fail`` where it lies wholly
    outside, ``inconclusive`` where it straddles an end of it."""

    name: str
    verdict: str
    value: float
    interval: tuple[float, float] | None
    tolerance: tuple[float, float]
    """The allowed range, in the quantity's own unit (SI, dB or deg)."""
    json_properties: ClassVar[tuple[str, ...]] = ("passed",)

    @property
    def passed(self) -> bool:
        return self.verdict == "pass"


def item_verdict(name: str, value: float, interval: tuple[float, float] | None,
                 allowed: tuple[float, float]) -> ItemVerdict:
    """:class:`ItemVerdict` of ``value`` (with its 95 % ``interval``, if any) in ``allowed``."""
    lo, hi = interval if interval is not None else (value, value)
    if allowed[0] <= lo and hi <= allowed[1]:
        verdict = "pass"
    elif hi < allowed[0] or lo > allowed[1]:
        verdict = "fail"
    else:
        verdict = "inconclusive"
    return ItemVerdict(name, verdict, value, interval, allowed)


@dataclass(frozen=True)
class SpecComparison:
    worst_magnitude_db: float
    worst_magnitude_frequency: float
    worst_phase_deg: float
    worst_phase_frequency: float
    parameter_errors: dict[str, float | None]
    """Fitted minus specified, relative to the specified value (None where it is 0)."""
    failures: list[str]
    """What fails or cannot be decided, in words."""
    items: tuple[ItemVerdict, ...] = ()
    """Each judged quantity's verdict (magnitude and phase at their worst frequency, each
    parameter with its 95 % interval)."""

    @property
    def verdict(self) -> str:
        """fail if any item fails, else inconclusive if any straddles, else pass."""
        kinds = {i.verdict for i in self.items}
        return "fail" if "fail" in kinds else "inconclusive" if "inconclusive" in kinds else "pass"

    @property
    def passed(self) -> bool:
        return self.verdict == "pass"

    json_properties: ClassVar[tuple[str, ...]] = ("passed", "verdict")


GROSS_DB = 20.0
"""A measured |Z| this far from the spec's over most of the band (dB, the median) is no design
error but a record read wrong: its likely cause is said."""


def gross_mismatch(magnitude_db: FloatArray, phase_deg: FloatArray) -> str | None:
    """The likely cause of a measured impedance grossly unlike the spec's: the median
    departure over the band beyond GROSS_DB (a factor of 10, 100 or 1000 within 2 dB names a
    column's units: a length in mm read as m is 60 dB), or a phase near 180 deg (a sign)."""
    median = float(np.median(magnitude_db))
    turned = float(np.median(np.abs(phase_deg)))
    causes = []
    if abs(median) > GROSS_DB:
        decades = median / 20.0
        nearest = round(decades)
        if nearest != 0 and abs(decades - nearest) * 20.0 <= 2.0:
            factor = 10.0 ** abs(nearest)
            units = {1: "10 (mm and cm, N and daN)", 2: "100 (cm and m)",
                     3: "1000 (mm and m, g and kg, N and kN)"}.get(abs(nearest), f"{factor:g}")
            causes.append(f"|Z| is {median:+.1f} dB from the spec's over the band, a factor of "
                          f"{units}: likely the units of a column (a position in metres under "
                          "a mm header, or the reverse), or a force's")
        else:
            causes.append(f"|Z| is {median:+.1f} dB from the spec's over the band: likely a "
                          "column's units, a swapped force and position column, or another "
                          "axis's record")
    if turned > 150.0:
        causes.append(f"the phase is {turned:.0f} deg from the spec's: likely a sign (a force "
                      "or position recorded with the opposite direction)")
    return "; ".join(causes) if causes else None


def compare_with_spec(response: FrequencyResponse, band: tuple[float, float], fit: ImpedanceFit,
                      stiffness: float, damping: float, inertia: float,
                      magnitude_db: float | None, phase_deg: float | None,
                      parameter_percent: float | None) -> SpecComparison:
    """Measured Z against the specified K + B s + J s^2 over the coherent band: magnitude and
    phase at their worst frequency against their tolerances, each parameter's 95 % interval
    (``fit.ci``) against the spec's value +- ``parameter_percent``."""
    sel = (response.frequency >= band[0]) & (response.frequency <= band[1])
    f = response.frequency[sel]
    measured = response.impedance[sel]
    spec = model_impedance(f, stiffness, damping, inertia)
    mag = 20 * np.log10(np.abs(measured) / np.abs(spec))
    phase = np.degrees(np.angle(measured / spec))
    i_mag, i_phase = int(np.argmax(np.abs(mag))), int(np.argmax(np.abs(phase)))
    failures = []
    items = []
    # Each bin's 95 % interval from the estimate's own random error (Bendat & Piersol, eq.
    # 9.90: relative standard error sqrt((1 - g) / (2 n_d g)) of |Z|, the same in radians of
    # phase): a bin that lies outside the tolerance only by its noise does not fail the design.
    g = np.clip(response.coherence[sel], 1e-12, 1.0)
    spread = 1.96 * np.sqrt((1.0 - g) / (2.0 * response.averages * g))
    mag_lo = mag + 20 * np.log10(np.clip(1.0 - spread, 1e-6, None))
    mag_hi = mag + 20 * np.log10(1.0 + spread)
    phase_half = np.degrees(np.minimum(spread, np.pi))
    for name, values, lows, highs, tol, unit, digits in (
            ("magnitude", mag, mag_lo, mag_hi, magnitude_db, "dB", ".2f"),
            ("phase", phase, phase - phase_half, phase + phase_half, phase_deg, "deg", ".1f")):
        if tol is None:
            continue
        verdicts = [item_verdict(name, float(v), (float(lo), float(hi)), (-tol, tol))
                    for v, lo, hi in zip(values, lows, highs, strict=True)]
        kinds = [v.verdict for v in verdicts]
        kind = "fail" if "fail" in kinds else "inconclusive" if "inconclusive" in kinds else "pass"
        # The bin shown: the largest departure among those with the verdict.
        worst = max((i for i, k in enumerate(kinds) if k == kind),
                    key=lambda i: abs(float(values[i])))
        w = verdicts[worst]
        items.append(replace(w, verdict=kind))
        assert w.interval is not None
        if kind == "fail":
            failures.append(f"{name} off by {w.value:+{digits}} {unit} at {f[worst]:.3g} Hz "
                            f"(95 % interval {w.interval[0]:+{digits}} to "
                            f"{w.interval[1]:+{digits}}; tolerance {tol:g} {unit})")
        elif kind == "inconclusive":
            failures.append(f"{name}: inconclusive: off by {w.value:+{digits}} {unit} at "
                            f"{f[worst]:.3g} Hz, its 95 % interval {w.interval[0]:+{digits}} to "
                            f"{w.interval[1]:+{digits}} straddling the tolerance {tol:g} {unit}; "
                            "a longer record (more averages) would decide it")
    cause = gross_mismatch(mag, phase)
    if cause is not None:
        failures.append(cause)
    errors: dict[str, float | None] = {}
    for name, specified, fitted in (("stiffness", stiffness, fit.stiffness),
                                    ("damping", damping, fit.damping),
                                    ("inertia", inertia, fit.inertia)):
        error = None if specified == 0 else (fitted - specified) / specified
        errors[name] = error
        if parameter_percent is None or error is None:
            continue
        share = parameter_percent / 100.0
        allowed = (specified * (1 - share), specified * (1 + share))
        item = item_verdict(name, fitted, fit.ci.get(name), (min(allowed), max(allowed)))
        items.append(item)
        where = (f" (95 % interval {item.interval[0]:.4g} to {item.interval[1]:.4g})"
                 if item.interval is not None else "")
        if item.verdict == "fail":
            failures.append(f"{name} {fitted:.4g}{where} differs from the spec {specified:.4g} "
                            f"by {error * 100:+.1f} % (tolerance {parameter_percent:g} %)")
        elif item.verdict == "inconclusive":
            failures.append(f"{name}: inconclusive: {fitted:.4g}{where} straddles the spec's "
                            f"{specified:.4g} +- {parameter_percent:g} % ({item.tolerance[0]:.4g}"
                            f" to {item.tolerance[1]:.4g}); a longer record (a narrower "
                            "interval) or a band where the estimate is better would decide it")
    return SpecComparison(float(mag[i_mag]), float(f[i_mag]), float(phase[i_phase]),
                          float(f[i_phase]), errors, failures, tuple(items))


def mean_magnitude_db(response: FrequencyResponse, band: tuple[float, float]) -> float:
    """Average of 20 log10 |Z| over the band, as read off an analyser (report section 6.3)."""
    sel = (response.frequency >= band[0]) & (response.frequency <= band[1])
    return float(np.mean(20 * np.log10(np.abs(response.impedance[sel]))))


@dataclass(frozen=True)
class MatrixResponse:
    """The impedance matrix Z(j w) (f = Z x) on Welch frequencies, with each entry's variance."""

    frequency: FloatArray
    impedance: ComplexArray
    """(n_f, n, n)."""
    variance: FloatArray
    """E|dZ_ab|^2 per frequency and entry (first order; random error only)."""
    averages: float
    """The independent averages the variance is for."""
    siso_h1: ComplexArray
    """(n_f, n): each axis's own S_xf / S_xx, for comparison with the diagonal."""
    siso_h2: ComplexArray
    """(n_f, n): each axis's own S_ff / S_fx."""

    def diagonal(self, index: int) -> FrequencyResponse:
        """Axis ``index``'s Z_ii as a response to fit, its coherence the one that gives the
        entry's variance in the open-loop formula, 1 / (1 + n_d var / |Z_ii|^2)."""
        z = self.impedance[:, index, index]
        with np.errstate(divide="ignore", invalid="ignore"):
            relative = self.variance[:, index, index] / np.abs(z) ** 2
            coherence = np.where(np.isfinite(relative), 1.0 / (1.0 + self.averages * relative),
                                 0.0)
        return FrequencyResponse(self.frequency, z, self.siso_h1[:, index],
                                 self.siso_h2[:, index], np.clip(coherence, 0.0, 1.0),
                                 self.averages)


def impedance_matrix(positions: Sequence[Channels], forces: Sequence[Channels],
                     sample_rate: float, excitation: str = "force",
                     nperseg: int | None = None) -> MatrixResponse:
    """Full impedance matrix Z(j w) (n x n, f = Z x) from several axes, over one or more runs.

    ``positions`` and ``forces`` hold one run each: an (n_axes, samples) array or a list of
    the axes' 1-D arrays. Spectral
    matrices are summed over runs, so runs that each excite one direction fill the matrix
    together. With S_ab[i, j] = E[conj(a_i) b_j]: position excitation gives
    Z^T = S_xx^-1 S_xf; force excitation gives the admittance Y^T = S_ff^-1 S_fx and Z = Y^-1
    (the MIMO H1 estimate of the clean input in each case).

    Variance (Bendat & Piersol, *Random Data*, 4th ed., ch. 7, the multiple-input estimate as a
    regression per frequency): the residual spectral matrix S_nn of the response not explained
    by the excitation u gives Cov(row a of the estimate) = S_nn[a, a] S_uu^-1 / n_d. For
    position excitation that is Z's row directly, E|dZ_ab|^2 = S_nn[a, a] [S_xx^-1]_bb / n_d.
    For force excitation dZ = -Z dY Z, and E|dZ_ab|^2 = (conj(c_b)^H S_ff^-1 conj(c_b))
    (r_a^H S_nn r_a) / n_d with r_a Z's row a and c_b its column b. With one axis both reduce
    to the open-loop (1 - gamma^2) / (n_d gamma^2) |Z|^2.

    Raises
    ------
    numpy.linalg.LinAlgError
        When the excitation spectral matrix is singular: the runs do not excite every axis.
    """
    freq, s_xx, s_ff, s_xf, segments = spectral_matrices(positions, forces, sample_rate, nperseg)
    keep = freq > 0
    freq, s_xx, s_ff, s_xf = freq[keep], s_xx[keep], s_ff[keep], s_xf[keep]
    axes = s_xx.shape[-1]
    # Regression on `axes` inputs leaves n_d - (axes - 1) degrees of freedom per frequency.
    averages = max(1.0, segments / 1.11 - (axes - 1))
    s_fx = np.conj(np.transpose(s_xf, (0, 2, 1)))
    # f = Z x  =>  E[conj(x_i) f_j] = sum_k Z_jk E[conj(x_i) x_k]: S_xf = S_xx Z^T.
    # Force-clean:  E[conj(f_i) x_j] = sum_k Y_jk S_ff[i, k] with Y = Z^-1.
    if excitation == "position":
        zt = np.linalg.solve(s_xx, s_xf)
        z = np.transpose(zt, (0, 2, 1))
        residual = s_ff - np.einsum("fki,fkj->fij", np.conj(s_xf), zt)
        inverse = np.linalg.inv(s_xx)
        variance = (np.real(np.einsum("faa->fa", residual))[:, :, None]
                    * np.real(np.einsum("fbb->fb", inverse))[:, None, :])
    else:
        yt = np.linalg.solve(s_ff, s_fx)
        z = np.linalg.inv(np.transpose(yt, (0, 2, 1)))
        residual = s_xx - np.einsum("fki,fkj->fij", np.conj(s_fx), yt)
        inverse = np.linalg.inv(s_ff)
        columns = np.conj(z)  # conj(c_b) as column b
        column_form = np.real(np.einsum("fkb,fkl,flb->fb", np.conj(columns), inverse, columns))
        row_form = np.real(np.einsum("fak,fkl,fal->fa", np.conj(z), residual, z))
        variance = row_form[:, :, None] * column_form[:, None, :]
    variance = np.maximum(variance, 0.0) / averages
    diag = np.arange(axes)
    with np.errstate(divide="ignore", invalid="ignore"):
        siso_h1 = s_xf[:, diag, diag] / np.real(s_xx[:, diag, diag])
        siso_h2 = np.real(s_ff[:, diag, diag]) / np.conj(s_xf[:, diag, diag])
    return MatrixResponse(freq, z, variance, averages, siso_h1, siso_h2)


@dataclass(frozen=True)
class EntryFit:
    """K_ab + j w B_ab fitted to one entry of the matrix over the band (no inertia, no delay:
    what a cross-coupling stiffness and damping read as), with 95 % intervals."""

    stiffness: float
    stiffness_ci: tuple[float, float]
    damping: float
    damping_ci: tuple[float, float]
    residual_rms: float


def fit_entry(frequency: FloatArray, z: ComplexArray, variance: FloatArray,
              band: tuple[float, float]) -> EntryFit:
    """Weighted least squares of K + j w B to one matrix entry (weights its smoothed inverse
    variance; covariance scaled by HANN_BIN_CORRELATION)."""
    sel = (frequency >= band[0]) & (frequency <= band[1])
    w = 2 * math.pi * frequency[sel]
    target = z[sel]
    per_component = np.maximum(_smoothed(variance[sel], COHERENCE_SMOOTHING_BINS) / 2, 1e-300)
    weight = 1.0 / per_component
    a, sw = _design_matrix(w, weight, ("stiffness", "damping"))
    rhs = np.concatenate([target.real, target.imag]) * sw
    solved, *_ = np.linalg.lstsq(a, rhs, rcond=None)
    residual = float(np.sum((a @ solved - rhs) ** 2))
    dof = max(2 * int(w.size) - 2, 1)
    rms = math.sqrt(residual / dof)
    cov = np.linalg.pinv(a.T @ a) * HANN_BIN_CORRELATION * max(1.0, rms ** 2)
    k, b = (float(v) for v in solved)
    hk, hb = (Z95 * math.sqrt(max(float(cov[i, i]), 0.0)) for i in range(2))
    return EntryFit(k, (k - hk, k + hk), b, (b - hb, b + hb), rms)


def cross_coupling(frequency: FloatArray, z: ComplexArray, band: tuple[float, float],
                   threshold: float = 0.1) -> tuple[dict[str, float], float | None]:
    """Largest |Z_ij| / |Z_jj| in the band per off-diagonal pair, and the decoupled bandwidth:
    the highest frequency up to which every ratio stays below ``threshold`` (None if even the
    lowest bin exceeds it)."""
    sel = (frequency >= band[0]) & (frequency <= band[1])
    n = z.shape[1]
    ratios = {}
    worst = np.zeros(frequency.size)
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            r = np.abs(z[:, i, j]) / np.abs(z[:, j, j])
            ratios[(i, j)] = float(np.max(r[sel])) if np.any(sel) else math.nan
            worst = np.maximum(worst, r)
    above = np.flatnonzero(worst >= threshold)
    if above.size == 0:
        bandwidth: float | None = float(frequency[-1])
    elif above[0] == 0:
        bandwidth = None
    else:
        bandwidth = float(frequency[above[0] - 1])
    return {f"{i},{j}": v for (i, j), v in ratios.items()}, bandwidth
