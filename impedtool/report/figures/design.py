"""`design`'s figure: the feasible (B, K) region of each axis."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def draw(result: Any, path: Path) -> None:
    """One (B, K) panel per axis, like the report's figure 2-2: the force-limit bound, the
    tracking bound, the worst-case stability boundary with its required margin, the jamming
    bound against the other axis's recommended stiffness, an export cap, the feasible region
    shaded and the recommended design marked. Draws the curves the design computed."""
    import numpy as np

    from impedtool.report.figures import pyplot, save

    plt = pyplot()
    solution = result.results.solution
    panels = [(axis, d) for axis, d in solution.axes.items() if d.figure is not None]
    fig, axes = plt.subplots(len(panels) or 1, 1, figsize=(9.6, 4.6 * max(len(panels), 1)),
                             squeeze=False, layout="constrained")
    for (axis, d), ax in zip(panels, axes[:, 0], strict=False):
        f = d.figure
        u = axis.units
        b = np.asarray(f.dampings)
        positive = b > 0
        if not positive.any():
            ax.text(0.5, 0.5, f"{axis}: damping 0, no (B, K) plane to draw", ha="center",
                    transform=ax.transAxes)
            ax.axis("off")
            continue
        b = b[positive]

        def series(values: Any, keep: Any = positive) -> Any:
            return np.asarray(values, dtype=float)[keep]

        low, high = series(f.feasible_low), series(f.feasible_high)
        finite_high = np.where(np.isfinite(high), high, np.nan)
        ax.fill_between(b, low, finite_high, where=np.isfinite(low), color="tab:green",
                        alpha=0.25, lw=0, label="feasible (every constraint)")
        if f.force_bound is not None:
            ax.plot(b, series(f.force_bound), color="tab:red", lw=2,
                    label="force limit (eq. 4-6): K below")
        if f.tracking_bound is not None:
            ax.plot(b, series(f.tracking_bound), color="tab:purple", lw=1.5, ls="--",
                    label="tracking lag B dv / K = dx: K above\n(the recommendation's "
                          "preference; not judged on the spec's design)")
        if f.stability_min is not None:
            ax.plot(b, series(f.stability_min), color="tab:blue", lw=2,
                    label="stability, worst end, with the required margin: K above")
            top = series(f.stability_max)
            if np.any(np.isfinite(top)):
                ax.plot(b, np.where(np.isfinite(top), top, np.nan), color="tab:blue", lw=1,
                        ls=":", label="stable interval's upper end: K below")
        if f.jamming_min is not None:
            ax.axhline(f.jamming_min, color="tab:orange", lw=1.5, ls="-.",
                       label="jamming: K_ins above r_min K_lat")
        if f.jamming_max is not None:
            ax.axhline(f.jamming_max, color="tab:orange", lw=1.5, ls="-.",
                       label="jamming: K_lat below K_ins / r_min")
        if f.export_cap is not None:
            ax.axhline(f.export_cap, color="black", lw=1, ls="--", label="export target's cap")
        if d.recommended is not None and d.recommended.damping:
            ax.plot([d.recommended.damping], [d.recommended.stiffness], marker="*",
                    markersize=14, color="black", ls="none",
                    label=f"recommended (smallest margin {d.smallest_margin:.3g})")
        current = result.results.current
        mine = current.axes.get(axis) if current is not None else None
        if mine is not None and mine.design.b > 0 and mine.design.k > 0:
            verdict = {True: "meets every constraint", False: "fails",
                       None: "not judged"}[mine.passed]
            ax.plot([mine.design.b], [mine.design.k], marker="o", markersize=9,
                    markerfacecolor="none", markeredgecolor="tab:red" if mine.passed is False
                    else "tab:green", markeredgewidth=2, ls="none",
                    label=f"the spec's design ({verdict})")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"damping B [{u.damping}]")
        ax.set_ylabel(f"stiffness K [{u.stiffness}]")
        ax.set_title(f"axis {axis}" + (" (damping held at the design's)" if d.damping_held
                                       else ""), fontsize=10)
        # Outside the data: inside, it covered the spec's design marker.
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.suptitle(f"impedtool design: {result.spec}", fontsize=10)
    save(fig, path)
    plt.close(fig)


