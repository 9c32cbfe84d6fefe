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


def two_axis_runs(directory, zmat: np.ndarray, fs: float, n: int, seed: int = 4) -> list:
    """Two runs of a coupled x-y impedance ``zmat`` (N/m), each excited mostly along one axis
    (band-limited forces to 4 Hz, a 5 % cross excitation), written as CSV files; their paths."""
    y = np.linalg.inv(zmat)
    rng = np.random.default_rng(seed)
    paths = []
    for run_index in range(2):
        f = 0.05 * np.vstack([band_limited(n, fs, 4.0, rng), band_limited(n, fs, 4.0, rng)])
        f[run_index] = band_limited(n, fs, 4.0, rng)
        x = y @ f + 1e-6 * rng.standard_normal((2, n))
        path = directory / f"run{run_index}.csv"
        write_csv(path, {"t": np.arange(n) / fs, "x": x[0], "y": x[1], "fx": f[0], "fy": f[1]})
        paths.append(path)
    return paths


def closed_loop_record(stiffness: float, damping: float, coupling: float,
                       disturbance: float, fs: float = 200.0, duration: float = 300.0,
                       cutoff: float = 5.0, seed: int = 0
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """t, x, f, r of report figure 6-3: arm 2 a position source r driving arm 1 (impedance
    Z = K + B s) through a spring ``coupling``, with a position disturbance d inside the loop
    (``disturbance`` times r's RMS, band-limited alike): f = Kc (r - x), x = f / Z + d, solved
    exactly in the frequency domain (periodic record)."""
    rng = np.random.default_rng(seed)
    n = int(fs * duration)
    w = 2 * np.pi * np.fft.rfftfreq(n, 1 / fs)
    z = stiffness + 1j * w * damping
    r = band_limited(n, fs, cutoff, rng) * 1e-3
    d = band_limited(n, fs, cutoff, rng) * 1e-3
    d *= disturbance * r.std() / d.std()
    big_r, big_d = np.fft.rfft(r), np.fft.rfft(d)
    big_x = (coupling * big_r + z * big_d) / (z + coupling)
    x = np.fft.irfft(big_x, n)
    f = np.fft.irfft(coupling * (big_r - big_x), n)
    return np.arange(n) / fs, x, f, r
