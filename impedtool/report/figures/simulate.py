"""`simulate`'s figures: the trial's time histories and the jamming diagrams."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from impedtool.analysis.jamming import JammingMap
from impedtool.evaluation.simulate import (
    SimulateResult,
)


def draw(result: SimulateResult, path: Path) -> None:
    """Position, force, tilt and moment time histories, reference dashed (report figures 4-4 to
    4-7), at every simulation step; forces and moment as a wrist sensor reads them (the peg's
    push on the arm)."""
    from impedtool.evaluation.simulate import Case, SimulationReport
    from impedtool.report.figures import pyplot, save

    report, case = result.results, result.inputs
    assert isinstance(report, SimulationReport) and isinstance(case, Case)
    plt = pyplot()
    traj = report.trajectory
    assert traj is not None
    names = case.names
    fig, ax = plt.subplots(3, 2, figsize=(11, 8.5), sharex=True, layout="constrained")
    ax[0][0].plot(traj.t, traj.depth * 100, label="peg")
    ax[0][0].plot(traj.t, traj.ref_depth * 100, "k--", lw=1, label="reference")
    ax[0][0].set_ylabel(f"{names['insertion']} (insertion) [cm]")
    ax[0][1].plot(traj.t, traj.lateral * 100)
    ax[0][1].plot(traj.t, traj.ref_lateral * 100, "k--", lw=1)
    ax[0][1].set_ylabel(f"{names['lateral']} (lateral) [cm]")
    # The sign convention, stated on the axes: the force the peg exerts on the manipulator's
    # impedance, the negative of the impedance force on the peg (what the trial CSV writes).
    ax[1][0].plot(traj.t, -traj.interface_depth)
    ax[1][0].set_ylabel(f"F{names['insertion']} at the wrist, peg on arm [N]")
    ax[1][1].plot(traj.t, -traj.interface_lateral)
    ax[1][1].set_ylabel(f"F{names['lateral']} at the wrist, peg on arm [N]")
    # Tilt and interface moment: what a wedged peg shows.
    ax[2][0].plot(traj.t, np.degrees(traj.tilt))
    ax[2][0].set_ylabel(f"tilt {names['rotation']} [deg]")
    ax[2][1].plot(traj.t, -traj.interface_moment)
    ax[2][1].set_ylabel(f"M{names['rotation']} at the wrist, peg on arm [N*m]")
    for a in ax.ravel():
        a.grid(True, alpha=0.3)
    for a in ax[2]:
        a.set_xlabel("time [s]")
    ax[0][0].legend(fontsize=8)
    o = report.outcome
    outcome = "inserts" if o.success else f"jams ({o.jam_location})"
    fig.suptitle(f"impedtool simulate: {result.spec}: {outcome}", fontsize=10)
    save(fig, path)
    plt.close(fig)
    diagrams = report.jamming_diagrams
    if diagrams:
        _draw_jamming(diagrams, path.with_name(f"{path.stem}-jamming{path.suffix}"))


JAMMING_STYLE = {"slide": ("o", "tab:green", "slides in"), "jam": ("s", "tab:red", "jams"),
                 "wedge": ("D", "tab:purple", "wedges (held with no load)"),
                 "one-point": ("^", "tab:blue", "one-point contact"),
                 "undecided": ("x", "0.5", "undecided")}


def _draw_jamming(diagrams: Sequence[JammingMap], path: Path) -> None:
    """Each map's simulated outcomes over (F_l/F_a, M/(r F_a)) with Whitney's exact sliding
    line and the one-point limit (the figure a jamming diagram is read from)."""
    from impedtool.report.figures import pyplot, save

    plt = pyplot()
    fig, axes = plt.subplots(1, len(diagrams), figsize=(5.5 * len(diagrams), 4.8),
                             layout="constrained", squeeze=False)
    for a, d in zip(axes[0], diagrams, strict=True):
        lam = np.array(d.force_ratios)
        for kind, (marker, colour, label) in JAMMING_STYLE.items():
            points = [(d.force_ratios[j], d.moment_ratios[i])
                      for i, row in enumerate(d.outcomes) for j, o in enumerate(row)
                      if o == kind]
            if points:
                x, y = zip(*points, strict=True)
                a.scatter(x, y, marker=marker, s=14, color=colour, label=label)
        a.plot(lam, [d.line.moment_ratio(v) for v in lam], "k-", lw=1.5,
               label="Whitney's exact sliding line")
        if d.line.one_point_ratio >= lam[0]:
            a.axvline(d.line.one_point_ratio, color="k", ls=":", lw=1,
                      label="one-point limit -1/mu")
        a.set_xlabel("F_l / F_a (negative: toward the wall the tip touches) [-]")
        a.set_ylabel("M / (r F_a) [-]")
        a.set_title(f"{d.pose.depth * 1e3:.4g} mm into the slot, tilt "
                    f"{math.degrees(d.pose.tilt):.3g} deg", fontsize=10)
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, loc="upper left")
    save(fig, path)
    plt.close(fig)




def draw_arm(result: SimulateResult, path: Path) -> None:
    """The arm's runs (the design at the nominal and the worst pose, the bracket's two each
    side of the coupled edge): the contact force along the press axis against the task's limit,
    and the end-effector's displacement along it, at every physics step."""
    from impedtool.evaluation.arm import ArmSimulation
    from impedtool.report.figures import pyplot, save

    report = result.results
    assert isinstance(report, ArmSimulation)
    plt = pyplot()
    axis = report.press_axis
    u = axis.units
    fig, ax = plt.subplots(2, 1, figsize=(10, 7.5), sharex=True, layout="constrained")
    for run in report.runs:
        o = run.outcome
        if o.press_force is None or o.deviation is None:
            continue
        t = np.arange(o.press_force.size) * o.step
        state = {True: "stable", False: "unstable", None: "undecided"}[o.stable]
        line = ax[0].plot(t, np.abs(o.press_force), lw=1, label=f"{run.label} ({state})")[0]
        ax[1].plot(t, o.deviation * (1e3 if not axis.rotational else 1.0), lw=1,
                   color=line.get_color())
    limit = next((c.limit for c in report.limits if c.axis == axis), None)
    if limit is not None:
        ax[0].axhline(limit, color="k", ls="--", lw=1, label=f"the task's limit {limit:g} {u.force}")
    ax[0].set_ylabel(f"contact {u.force_name} along {axis} [{u.force}]")
    ax[1].set_ylabel(f"end-effector along {axis} from the start "
                     f"[{'mm' if not axis.rotational else 'rad'}]")
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    ax[0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.suptitle(f"impedtool simulate: {result.spec}: the arm pressing along {axis} in "
                 f"{report.engine} (physics every {report.step:g} s, the law every "
                 f"{report.period:g} s, {report.delay:g} s delay)", fontsize=9)
    save(fig, path)
    plt.close(fig)
