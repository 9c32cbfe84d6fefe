"""Plots (matplotlib imported here only, with the non-interactive Agg backend)."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from impedtool.commands.result import CommandResult
from impedtool.errors import UsageError
from impedtool.report.json_report import write_atomic
from impedtool.stability.boundary import boundary_curves, damping_slices


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: str) -> None:
    suffix = Path(path).suffix.lower()
    if suffix not in (".png", ".svg", ".pdf"):
        raise UsageError("--plot", f"expected a .png, .svg or .pdf file name, got '{path}'")
    buffer = io.BytesIO()
    fig.savefig(buffer, format=suffix[1:], dpi=130, bbox_inches="tight")
    write_atomic(Path(path), buffer.getvalue(), option="--plot")


def plot_stability(result: CommandResult, path: str) -> None:
    """(B, K) boundaries with the unstable region shaded and the design marked (figs. 5-2 to 5-5),
    and the sweep (figure 2-2 style) beside them where one was run."""
    plt = _pyplot()
    panels: dict[str, Any] = result.extra["plot"]
    sweeps = {a: e["sweep"] for a, e in result.results["axes"].items() if e.get("sweep")}
    ncols = 2 if sweeps else 1
    fig, axes = plt.subplots(len(panels), ncols, figsize=(6.4 * ncols, 4.6 * len(panels)),
                             squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for row, (name, panel) in enumerate(panels.items()):
        ax = axes[row][0]
        model, dampings, design = panel["model"], panel["dampings"], panel["design"]
        lo, hi = min(dampings) / 2.0, max(dampings) * 2.0
        grid = np.geomspace(lo, hi, 160) if hi / lo > 20 else np.linspace(lo, hi, 160)
        top = 0.0
        for i, delay in enumerate(panel["delays"]):
            m = model.with_delays((delay,) * len(model.delays))
            slices = damping_slices(m, grid)
            kmin = np.array([np.nan if s.stiffness_min is None else s.stiffness_min
                             for s in slices])
            unstable_top = np.where(np.isnan(kmin), np.nan, kmin)
            colour = colours[i % len(colours)]
            ax.fill_between(grid, 0, unstable_top, color=colour, alpha=0.18, lw=0)
            ax.plot(grid, kmin, color=colour, lw=2, label=f"K_min, T = {delay:g} s")
            for b_curve, k_curve in boundary_curves(m):
                keep = (b_curve >= lo) & (b_curve <= hi) & (k_curve > 0)
                ax.plot(np.where(keep, b_curve, np.nan), np.where(keep, k_curve, np.nan),
                        color=colour, lw=0.6, ls=":")
            if np.any(np.isfinite(kmin)):
                top = max(top, float(np.nanmax(kmin)))
        if design is not None:
            ax.plot([design[0]], [design[1]], marker="*", ms=14, color="k", ls="none",
                    label="design")
            top = max(top, design[1])
        ax.set_xlim(lo, hi)
        ax.set_ylim(0, top * 1.3 if top > 0 else 1.0)
        if hi / lo > 20:
            ax.set_xscale("log")
        ax.set_xlabel("impedance damping B [N*s/m]")
        ax.set_ylabel("impedance stiffness K [N/m]")
        ax.set_title(f"{name}: unstable below the curves (shaded)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        if sweeps:
            ax2 = axes[row][1]
            sweep = sweeps.get(name)
            if sweep is None:
                ax2.axis("off")
                continue
            values = np.asarray(sweep["values"])
            for j, b in enumerate(sweep["damping"]):
                k = np.array([np.nan if r[j] is None else r[j] for r in sweep["stiffness_min"]])
                ax2.plot(values, k, marker="o", ms=3, label=f"B = {b:.4g} N*s/m")
            ax2.set_xlabel(sweep["description"])
            ax2.set_ylabel("minimum stable stiffness K_min [N/m]")
            ax2.set_title(f"{name}: trade-off sweep")
            ax2.grid(True, alpha=0.3)
            ax2.legend(fontsize=8)
    fig.suptitle(f"impedtool stability: {result.spec or 'built-in default'}", fontsize=10)
    _save(fig, path)
    plt.close(fig)


def plot_verify(result: CommandResult, path: str) -> None:
    """Bode magnitude and phase of measured and specified impedance with the tolerance band and
    the coherence (report figures 2-4, 6-6); a grid of |Z_ij| for the cross-impedances."""
    from impedtool.identification import model_impedance

    plt = _pyplot()
    panels = result.extra["plot"]
    matrix = result.extra.get("matrix")
    n = max(len(panels), 1)
    extra_rows = 1 if matrix else 0
    fig = plt.figure(figsize=(6.2 * n, 7.5 + 3.0 * extra_rows))
    grid = fig.add_gridspec(3 + extra_rows, n, height_ratios=[3, 2, 1.2] + [3] * extra_rows)
    for col, (axis, panel) in enumerate(panels.items()):
        r, band, fit = panel["response"], panel["band"], panel["fit"]
        f = r.frequency
        ax_mag = fig.add_subplot(grid[0, col])
        ax_ph = fig.add_subplot(grid[1, col], sharex=ax_mag)
        ax_coh = fig.add_subplot(grid[2, col], sharex=ax_mag)
        ax_mag.semilogx(f, 20 * np.log10(np.abs(r.impedance)), lw=1, label="measured")
        ax_ph.semilogx(f, np.degrees(np.angle(r.impedance)), lw=1)
        fitted = model_impedance(f, fit.stiffness, fit.damping, fit.inertia, fit.delay)
        ax_mag.semilogx(f, 20 * np.log10(np.abs(fitted)), lw=1, ls="-.", label="fit")
        ax_ph.semilogx(f, np.degrees(np.angle(fitted)), lw=1, ls="-.")
        spec = panel["spec"]
        if spec is not None:
            z = model_impedance(f, spec["stiffness"], spec["damping"], spec["inertia"])
            mag = 20 * np.log10(np.abs(z))
            ax_mag.semilogx(f, mag, "k--", lw=1, label="spec")
            v = panel["verification"]
            tol = v.magnitude_tolerance_db if v is not None else 3.0
            if tol is not None:
                ax_mag.fill_between(f, mag - tol, mag + tol, color="k", alpha=0.1,
                                    label=f"+-{tol:g} dB")
            ax_ph.semilogx(f, np.degrees(np.angle(z)), "k--", lw=1)
        for a in (ax_mag, ax_ph, ax_coh):
            a.axvspan(band[0], band[1], color="g", alpha=0.06)
            a.grid(True, which="both", alpha=0.3)
        ax_coh.semilogx(f, r.coherence, lw=1, color="g")
        ax_coh.set_ylim(0, 1.05)
        ax_mag.set_title(f"axis {axis}: impedance F/X (coherent band shaded)")
        ax_mag.set_ylabel("|Z| [dB re 1 SI]")
        ax_ph.set_ylabel("phase [deg]")
        ax_coh.set_ylabel("coherence")
        ax_coh.set_xlabel("frequency [Hz]")
        ax_mag.legend(fontsize=8)
    if matrix:
        names = matrix["axes"]
        sub = grid[3, :].subgridspec(len(names), len(names))
        for i in range(len(names)):
            for j in range(len(names)):
                a = fig.add_subplot(sub[i, j])
                a.loglog(matrix["frequency"], np.abs(matrix["z"][:, i, j]), lw=0.8)
                a.set_title(f"Z[{names[i]},{names[j]}]", fontsize=7)
                a.tick_params(labelsize=6)
    _save(fig, path)
    plt.close(fig)


def plot_simulation(result: CommandResult, path: str) -> None:
    """Position and force time histories, reference dashed (report figures 4-4 to 4-7)."""
    plt = _pyplot()
    traj = result.extra["trajectory"]
    axes_names = result.inputs["axes"]
    fig, ax = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    ax[0][0].plot(traj.t, traj.depth * 100, label="peg")
    ax[0][0].plot(traj.t, traj.ref_depth * 100, "k--", lw=1, label="reference")
    ax[0][0].set_ylabel(f"{axes_names['insertion']} (insertion) [cm]")
    ax[0][1].plot(traj.t, traj.lateral * 100)
    ax[0][1].plot(traj.t, traj.ref_lateral * 100, "k--", lw=1)
    ax[0][1].set_ylabel(f"{axes_names['lateral']} (lateral) [cm]")
    ax[1][0].plot(traj.t, -traj.interface_depth)
    ax[1][0].set_ylabel(f"F{axes_names['insertion']} [N]")
    ax[1][1].plot(traj.t, -traj.interface_lateral)
    ax[1][1].set_ylabel(f"F{axes_names['lateral']} [N]")
    for a in ax.ravel():
        a.grid(True, alpha=0.3)
    for a in ax[1]:
        a.set_xlabel("time [s]")
    ax[0][0].legend(fontsize=8)
    outcome = "inserts" if result.results["success"] else f"jams ({result.results['jam_location']})"
    fig.suptitle(f"impedtool simulate: {result.spec}: {outcome}", fontsize=10)
    _save(fig, path)
    plt.close(fig)
