"""`stability`'s figures: the (B, K) boundary with its delays, the design and observations,
families and sweeps."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from impedtool.evaluation.stability import StabilityResult


def draw(result: StabilityResult, path: Path) -> None:
    """(B, K) boundaries with the unstable regions shaded and the design marked (figs. 5-2 to
    5-5); with a sweep, beside them the family of boundaries over the swept values and K_min
    against the parameter with the design's place on it. Draws the curves the analysis
    computed for exactly the table's delays."""
    from impedtool.report.figures import pyplot, save

    plt = pyplot()
    report = result.results
    panels = [e.figure for e in report.axes.values() if e.figure is not None]
    if report.dual_arm is not None:
        panels += [e.figure for e in report.dual_arm.axes.values() if e.figure is not None]
    sweeps = {str(a): e.sweep for a, e in report.axes.items() if e.sweep}
    ncols = 3 if sweeps else 1
    robot = report.robot
    rows = len(panels) + (1 if robot is not None else 0)
    fig, axes = plt.subplots(rows, ncols, figsize=(6.0 * ncols + 3.5, 4.8 * rows),
                             squeeze=False, layout="constrained")
    if robot is not None:
        required = next((e.design.required_stiffness_margin for e in report.axes.values()
                         if e.design is not None), None)
        _draw_workspace(axes[-1], robot, required)
    for row, panel in enumerate(panels):
        _draw_boundary(axes[row][0], panel, plt)
        if sweeps:
            sweep = sweeps.get(panel.title)
            if sweep is None:
                axes[row][1].axis("off")
                axes[row][2].axis("off")
                continue
            _draw_family(axes[row][1], panel, plt)
            _draw_sweep(axes[row][2], panel, sweep)
    fig.suptitle(f"impedtool stability: {result.spec or 'built-in default'}", fontsize=10)
    save(fig, path)
    plt.close(fig)


def _draw_workspace(row: Any, robot: Any, required: float | None) -> None:
    """The design's stiffness margin on each axis over the workspace's poses (by index), the
    required margin and the nominal pose marked (0 where a pose is unstable)."""
    ax = row[0]
    index = [p.index for p in robot.poses]
    for axis in robot.axes:
        values = [p.stiffness_margin[axis] if p.stiffness_margin[axis] is not None else 0.0
                  for p in robot.poses]
        ax.plot(index, values, marker="o", markersize=3, label=f"{axis}")
    ax.axvline(robot.nominal, color="0.5", linestyle=":", label="nominal pose")
    if required is not None:
        ax.axhline(required, color="tab:red", linestyle="--", label="required")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("pose (index in robot.workspace.configurations)")
    ax.set_ylabel("stiffness margin (nearer edge)")
    ax.set_title(f"workspace: {len(robot.poses)} poses of {robot.model}", fontsize=9)
    ax.legend(fontsize=8)
    for extra in row[1:]:
        extra.axis("off")


HATCHES = ("", "//", "\\\\", "xx", "..")
LOG_SPAN = 30.0
"""A plot whose top stiffness is more than this many times the design's is drawn on a log
K axis (else the design sits on the floor)."""
"""One hatch per delay, so that overlapping shaded regions stay apart."""


def _units(panel: Any) -> Any:
    from impedtool.core.records import TRANSLATIONAL_UNITS

    return panel.axis.units if panel.axis is not None else TRANSLATIONAL_UNITS


def _draw_boundary(ax: Any, panel: Any, plt: Any) -> None:
    u = _units(panel)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    grid = np.asarray(panel.grid)
    lo, hi = float(grid[0]), float(grid[-1])
    top = 0.0
    uppers: list[tuple[np.ndarray, str, str]] = []
    for i, delay in enumerate(panel.delays):
        kmin = np.asarray(panel.stiffness_min[i])
        colour, hatch = colours[i % len(colours)], HATCHES[i % len(HATCHES)]
        ax.fill_between(grid, 0, kmin, facecolor=colour, alpha=0.15, hatch=hatch,
                        edgecolor=colour, lw=0)
        how = (f"sampled at {panel.sample_period:g} s" if panel.sample_period is not None
               else "continuous")
        ax.plot(grid, kmin, color=colour, lw=2, label=f"K_min, T = {delay:g} s, {how}")
        for j, (b_curve, k_curve) in enumerate(panel.crossing_curves[i]):
            keep = (b_curve >= lo) & (b_curve <= hi) & (k_curve > 0)
            ax.plot(np.where(keep, b_curve, np.nan), np.where(keep, k_curve, np.nan),
                    color=colour, lw=0.6, ls=":",
                    label="crossing curves (a root on the stability boundary)"
                    if i == 0 and j == 0 else None)
        if np.any(np.isfinite(kmin)):
            top = max(top, float(np.nanmax(kmin)))
        kmax = np.asarray(panel.stiffness_max[i]) if panel.stiffness_max else None
        if kmax is not None and np.any(np.isfinite(kmax)):
            ax.plot(grid, kmax, color=colour, lw=2, ls="--",
                    label=f"K_max, T = {delay:g} s, {how} (unstable above)")
            uppers.append((kmax, colour, hatch))
            top = max(top, float(np.nanmax(kmax)))
    if panel.zero_delay is not None:
        zero = np.asarray(panel.zero_delay)
        ax.plot(grid, zero, color="k", lw=1, ls="-.", label="K_min, T = 0 (eq. 5-11)")
        if np.any(np.isfinite(zero)):
            top = max(top, float(np.nanmax(zero)))
    if panel.design is not None:
        ax.plot([panel.design.damping], [panel.design.stiffness], marker="*", ms=14,
                color="k", ls="none", label="design")
        top = max(top, panel.design.stiffness)
    for stable, marker, colour, name in ((True, "o", "tab:green", "observed stable"),
                                         (False, "x", "tab:red", "observed unstable")):
        points = [p for p in panel.observed if p.observed_stable == stable]
        if points:
            ax.plot([p.damping for p in points], [p.stiffness for p in points], marker=marker,
                    ls="none", color=colour, ms=6, mfc="none" if stable else colour, label=name)
            top = max(top, max(p.stiffness for p in points))
    ax.set_xlim(lo, hi)
    ax.set_ylim(0, top * 1.3 if top > 0 else 1.0)
    for kmax, colour, hatch in uppers:
        ax.fill_between(grid, kmax, top * 1.3, facecolor=colour, alpha=0.15, hatch=hatch,
                        edgecolor=colour, lw=0)
    # Where the stiffnesses drawn span decades (an upper edge at 30 000 N/m, designs at 400 to
    # 1500), a log axis keeps the design and its distance to the edge readable.
    shown = [float(np.nanmin(k)) for k, _, _ in uppers if np.any(np.isfinite(k))]
    design_k = panel.design.stiffness if panel.design is not None else 0.0
    if design_k > 0:
        shown.append(design_k)
    low = min(shown) if shown else 0.0
    if uppers or (design_k > 0 and top / design_k > LOG_SPAN):
        ax.set_yscale("log")
        ax.set_ylim(low / 10.0, top * 1.3)
    if hi / lo > 20:
        ax.set_xscale("log")
    ax.set_xlabel(f"impedance damping B [{u.damping}]")
    ax.set_ylabel(f"impedance stiffness K [{u.stiffness}]")
    ax.set_title(f"{panel.title}: unstable in the shaded regions", fontsize=10)
    ax.grid(True, alpha=0.3)
    # Outside the data: a legend over the plane would hide the design's marker.
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))


def _draw_family(ax: Any, panel: Any, plt: Any) -> None:
    u = _units(panel)
    grid = np.asarray(panel.grid)
    cmap = plt.get_cmap("viridis")
    for i, (value, kmin) in enumerate(panel.family):
        ax.plot(grid, np.asarray(kmin), color=cmap(i / max(len(panel.family) - 1, 1)), lw=1.5,
                label=f"{value:.4g}")
    if panel.design is not None:
        ax.plot([panel.design.damping], [panel.design.stiffness], marker="*", ms=12,
                color="k", ls="none", label="design")
    if float(grid[-1]) / float(grid[0]) > 20:
        ax.set_xscale("log")
    ax.set_ylim(bottom=0)
    ax.set_xlabel(f"impedance damping B [{u.damping}]")
    ax.set_ylabel(f"K_min [{u.stiffness}]")
    ax.set_title(f"{panel.title}: boundary per value", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, title=panel.family_parameter, title_fontsize=7)


def _draw_sweep(ax: Any, panel: Any, sweep: Any) -> None:
    u = _units(panel)
    values = np.asarray(sweep.values)
    for j, b in enumerate(sweep.damping):
        k = np.array([np.nan if r[j] is None else r[j] for r in sweep.stiffness_min])
        ax.plot(values, k, marker="o", ms=3, label=f"K_min at B = {b:.4g} {u.damping}")
    if sweep.design_stiffness is not None:
        ax.axhline(sweep.design_stiffness, color="k", ls="--", lw=1,
                   label="design K (unstable where K_min is above)")
    if sweep.nominal is not None:
        ax.axvline(sweep.nominal, color="k", ls=":", lw=1, label="the spec's value")
    ax.set_xlabel(sweep.description)
    ax.set_ylabel(f"minimum stable stiffness K_min [{u.stiffness}]")
    ax.set_title(f"{panel.title}: trade-off sweep", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)


