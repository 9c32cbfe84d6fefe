"""Synthetic measurements from known impedances, made in the tests (no data files shipped)."""

from __future__ import annotations

import numpy as np
from scipy import signal


def band_limited(n: int, fs: float, cutoff: float, rng: np.random.Generator) -> np.ndarray:
    b, a = signal.butter(4, cutoff / (fs / 2))
    return signal.lfilter(b, a, rng.standard_normal(n))


def record(stiffness: float, damping: float, inertia: float = 0.0, delay: float = 0.0,
           fs: float = 1000.0, duration: float = 300.0, snr_position_db: float | None = 40.0,
           snr_force_db: float | None = 40.0, excitation: str = "force", cutoff: float = 5.0,
           seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """t, x, f with f = Z x and Z = (K + B s + J s^2) exp(s T), computed exactly in the frequency
    domain (periodic record); noise of the given SNR added to each channel (None: none)."""
    rng = np.random.default_rng(seed)
    n = int(fs * duration)
    w = 2 * np.pi * np.fft.rfftfreq(n, 1 / fs)
    z = (stiffness + 1j * w * damping - w * w * inertia) * np.exp(1j * w * delay)
    drive = band_limited(n, fs, cutoff, rng)
    if excitation == "force":
        f = drive
        spectrum = np.fft.rfft(f) / np.where(z == 0, np.inf, z)
        x = np.fft.irfft(spectrum, n)
    else:
        x = drive * 1e-3
        f = np.fft.irfft(np.fft.rfft(x) * z, n)
    if snr_position_db is not None:
        x = x + rng.standard_normal(n) * x.std() * 10 ** (-snr_position_db / 20)
    if snr_force_db is not None:
        f = f + rng.standard_normal(n) * f.std() * 10 ** (-snr_force_db / 20)
    return np.arange(n) / fs, x, f


def write_csv(path, columns: dict[str, np.ndarray]) -> None:
    names = list(columns)
    data = np.column_stack([columns[n] for n in names])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.9g")
