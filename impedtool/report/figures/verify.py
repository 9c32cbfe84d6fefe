"""`verify`'s figures: Bode plots of the measured and specified impedance with its tolerance
and coherence, and the cross-impedance grid."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from impedtool.evaluation.verify import (
    VerifyResult,
)


def draw(result: VerifyResult, path: Path) -> None:
    """Bode magnitude and phase of measured and specified impedance with the tolerance band and
    the coherence (report figures 2-4, 6-6); a grid of |Z_ij| for the cross-impedances."""
    from impedtool.analysis.identification import model_impedance
    from impedtool.report.figures import pyplot, save

    plt = pyplot()
    panels = {a: e for a, e in result.results.axes.items()
              if e.response is not None and e.model is not None and e.coherent_band is not None}
    matrix = result.results.matrix
    n = max(len(panels), 1)
    extra_rows = 1 if matrix else 0
    fig = plt.figure(figsize=(6.2 * n, 7.5 + 3.0 * extra_rows), layout="constrained")
    grid = fig.add_gridspec(3 + extra_rows, n, height_ratios=[3, 2, 1.2] + [3] * extra_rows)
    for col, (axis, entry) in enumerate(panels.items()):
        r, band, fit = entry.response, entry.coherent_band, entry.model
        assert r is not None and band is not None and fit is not None
        f = r.frequency
        ax_mag = fig.add_subplot(grid[0, col])
        ax_ph = fig.add_subplot(grid[1, col], sharex=ax_mag)
        ax_coh = fig.add_subplot(grid[2, col], sharex=ax_mag)
        ax_mag.semilogx(f, 20 * np.log10(np.abs(r.impedance)), lw=1, label="measured")
        # Unwrapped, as the report's figures 6-x draw the phase (no jumps at +-180 degrees).
        ax_ph.semilogx(f, np.degrees(np.unwrap(np.angle(r.impedance))), lw=1)
        fitted = model_impedance(f, fit.stiffness, fit.damping, fit.inertia, fit.delay)
        ax_mag.semilogx(f, 20 * np.log10(np.abs(fitted)), lw=1, ls="-.", label="fit")
        ax_ph.semilogx(f, np.degrees(np.unwrap(np.angle(fitted))), lw=1, ls="-.")
        spec = entry.spec
        if spec is not None:
            z = model_impedance(f, spec.k, spec.b, spec.j)
            mag = 20 * np.log10(np.abs(z))
            ax_mag.semilogx(f, mag, "k--", lw=1, label="spec")
            tol = entry.magnitude_tolerance_db
            if tol is not None:
                ax_mag.fill_between(f, mag - tol, mag + tol, color="k", alpha=0.1,
                                    label=f"+-{tol:g} dB")
            ax_ph.semilogx(f, np.degrees(np.unwrap(np.angle(z))), "k--", lw=1)
        for a in (ax_mag, ax_ph, ax_coh):
            a.axvspan(band[0], band[1], color="g", alpha=0.15,
                      label="coherent band" if a is ax_coh else None)
            a.grid(True, which="both", alpha=0.3)
        ax_coh.semilogx(f, r.coherence, lw=1, color="g")
        ax_coh.axhline(entry.coherence_threshold, color="k", ls=":", lw=1,
                       label=f"threshold {entry.coherence_threshold:g}")
        ax_coh.set_ylim(0, 1.05)
        ax_coh.legend(fontsize=7, loc="lower left")
        # Out of the coherent band the unwrapped noise wanders by thousands of degrees: the
        # phase axis is scaled to what the band shows.
        inside = (f >= band[0]) & (f <= band[1])
        shown = [np.degrees(np.unwrap(np.angle(v)))[inside]
                 for v in (r.impedance, fitted) if np.any(inside)]
        if shown:
            lo_ph = min(float(np.min(v)) for v in shown)
            hi_ph = max(float(np.max(v)) for v in shown)
            ax_ph.set_ylim(lo_ph - 45.0, hi_ph + 45.0)
        ax_mag.set_title(f"axis {axis}: impedance F/X (coherent band shaded)", fontsize=10)
        ax_mag.set_ylabel(f"|Z| [dB re 1 {axis.units.stiffness}]")
        ax_ph.set_ylabel("phase, unwrapped [deg]")
        ax_coh.set_ylabel("coherence")
        ax_coh.set_xlabel("frequency [Hz]")
        ax_mag.legend(fontsize=8)
    if matrix and matrix.frequency is not None and matrix.impedance is not None:
        names = matrix.axes
        sub = grid[3, :].subgridspec(len(names), len(names))
        for i in range(len(names)):
            for j in range(len(names)):
                a = fig.add_subplot(sub[i, j])
                a.loglog(matrix.frequency, np.abs(matrix.impedance[:, i, j]), lw=0.8)
                # The entry's name inside the panel, so that it cannot collide with the labels
                # of the panel above.
                a.text(0.03, 0.9, f"Z[{names[i]},{names[j]}]", transform=a.transAxes,
                       fontsize=7, va="top")
                a.tick_params(labelsize=6)
                unit = names[i].units.force + "/" + names[j].units.position
                a.set_ylabel(f"|Z| [{unit}]", fontsize=6)
                a.set_xlabel("frequency [Hz]", fontsize=6)
    save(fig, path)
    plt.close(fig)


