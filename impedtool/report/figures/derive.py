"""`derive`'s figure: each step response of the spec's design with the bounds it is held to
(the settling band, the overshoot line, the settling and rise times, the force limit)."""

from __future__ import annotations

from pathlib import Path

from impedtool.core.errors import UsageError
from impedtool.evaluation.derive import DeriveResult


def draw(result: DeriveResult, path: Path) -> None:
    """One panel per axis and case, as computed (the figure recomputes nothing)."""
    from impedtool.report.figures import pyplot, save

    panels = [(axis, case, r) for axis, b in result.results.axes.items()
              for case, r in (b.response or {}).items() if r.time is not None]
    if not panels:
        raise UsageError("--plot", "the spec states no step response to draw (expected "
                         "task.axes.<axis>.response)")
    plt = pyplot()
    cols = min(len(panels), 3)
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 3.6 * rows), squeeze=False,
                             layout="constrained")
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    for ax, (axis, case, r) in zip(axes.flat, panels, strict=False):
        u = axis.units
        unit = u.force if r.output == "force" else u.position
        ax.plot(r.time, r.value, lw=1.2, label=f"{case} response")
        req = r.requirement
        final = r.final_value
        if final is not None:
            band = req.band / 100.0 * abs(final)
            ax.axhline(final, color="k", lw=0.8, ls=":", label="final value")
            ax.axhspan(final - band, final + band, color="g", alpha=0.12,
                       label=f"+-{req.band:g} % band")
            if req.overshoot is not None:
                ax.axhline(final + (req.overshoot / 100.0) * final, color="r", lw=1, ls="--",
                           label=f"overshoot {req.overshoot:g} %")
        if req.settling_time is not None:
            ax.axvline(req.settling_time, color="r", lw=1, ls="-.",
                       label=f"settling {req.settling_time:g} s")
        if req.rise_time is not None:
            ax.axvline(req.rise_time, color="m", lw=1, ls=":", label=f"rise {req.rise_time:g} s")
        if r.force_limit is not None:
            ax.axhline(r.force_limit, color="r", lw=1.4, label=f"{u.force_name} limit")
        if r.settling_time is not None and final is not None:
            ax.plot([r.settling_time], [final], "o",
                    color="g", ms=4, label=f"settled {r.settling_time:.3g} s")
        verdict = {True: "met", False: "NOT met", None: "undecided"}[r.passed]
        ax.set_title(f"{axis} {case}: {verdict}", fontsize=9)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"{'contact ' + u.force_name if r.output == 'force' else 'position'} "
                      f"[{unit}]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6.5, loc="best")
    fig.suptitle(f"{result.spec}: step responses of the spec's design", fontsize=10)
    save(fig, path)
    plt.close(fig)
