"""Empirical ranking of insertion trials (report section 4.3), pure computation.

The report picks the impedance by three criteria, in order: the task must be completed; the
interface forces should be small; the insertion should be smooth, "with minimal sticking or
bouncing". Here they are measured as:

* completion: the insertion-axis position reaches the target depth (within a tolerance);
* interface force: the peak (and RMS) of the force magnitude over the axes recorded;
* smoothness: stall time (the reference moves, the peg does not: under 10 % of the reference
  speed, before completion), force oscillation (RMS of the force minus its 1-s moving average:
  bouncing and limit cycles), and RMS jerk of the insertion position (smoothed over 0.2 s).

Trials are ordered by completion, then by peak force, treating peak forces within 10 % of each
other as equal so that smoothness (stall time, then oscillation) decides between them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FORCE_TIE = 0.10


@dataclass(frozen=True)
class TrialMetrics:
    name: str
    completed: bool
    completion_time: float | None
    final_depth: float
    peak_force: float
    rms_force: float
    stall_time: float
    force_oscillation: float
    rms_jerk: float


def _moving_average(x: NDArray[Any], n: int) -> NDArray[Any]:
    if n <= 1:
        return x
    kernel = np.ones(n) / n
    padded = np.pad(x, (n // 2, n - 1 - n // 2), mode="edge")
    return np.convolve(padded, kernel, mode="valid")


def trial_metrics(name: str, t: NDArray[Any], depth: NDArray[Any], reference: NDArray[Any] | None,
                  forces: list[NDArray[Any]], target: float, tolerance: float) -> TrialMetrics:
    """Measure one trial. ``depth`` and ``reference`` are the insertion-axis position and its
    reference (m, increasing into the slot); ``forces`` are the per-axis interface forces (N)."""
    dt = float(np.median(np.diff(t)))
    reached = np.nonzero(depth >= target - tolerance)[0]
    completed = bool(reached.size)
    t_done = float(t[reached[0]]) if completed else None
    magnitude = np.sqrt(np.sum([f * f for f in forces], axis=0)) if forces else np.zeros_like(t)
    window = max(1, round(1.0 / dt))
    wiggle = magnitude - _moving_average(magnitude, window)
    stall = 0.0
    if reference is not None:
        v_ref = np.gradient(reference, t)
        v = np.gradient(_moving_average(depth, max(1, round(0.2 / dt))), t)
        moving = np.abs(v_ref) > 0.1 * max(float(np.max(np.abs(v_ref))), 1e-12)
        before = t < (t_done if t_done is not None else math.inf)
        stalled = moving & before & (np.abs(v) < 0.1 * np.abs(v_ref))
        stall = float(np.sum(stalled) * dt)
    smooth = _moving_average(depth, max(1, round(0.2 / dt)))
    jerk = np.gradient(np.gradient(np.gradient(smooth, t), t), t)
    return TrialMetrics(name, completed, t_done, float(depth[-1]), float(magnitude.max()),
                        float(np.sqrt(np.mean(magnitude**2))), stall,
                        float(np.sqrt(np.mean(wiggle**2))), float(np.sqrt(np.mean(jerk**2))))


def rank(trials: list[TrialMetrics]) -> list[TrialMetrics]:
    """Completed first; then lowest peak force, ties (within 10 %) broken by stall time and
    force oscillation."""
    completed = [m for m in trials if m.completed]
    best = min((m.peak_force for m in completed), default=None)

    def key(m: TrialMetrics) -> tuple[Any, ...]:
        if not m.completed:
            return (1, m.final_depth * -1, m.peak_force)
        assert best is not None
        band = math.floor(math.log(m.peak_force / best) / math.log(1 + FORCE_TIE)) if best > 0 \
            else 0
        return (0, band, m.stall_time, m.force_oscillation, m.peak_force)

    return sorted(trials, key=key)


def reasons(ranked: list[TrialMetrics]) -> list[str]:
    """Why the first trial is recommended, criterion by criterion."""
    if not ranked:
        return []
    best = ranked[0]
    if not best.completed:
        return ["no trial completed the insertion; the deepest one is listed first"]
    others = ranked[1:]
    out = [f"completes the insertion (at {best.completion_time:.3g} s)"]
    failed = [m.name for m in others if not m.completed]
    if failed:
        out.append(f"{len(failed)} of {len(ranked)} trials did not complete: {', '.join(failed)}")
    done = [m for m in others if m.completed]
    if done:
        runner = done[0]
        out.append(f"peak interface force {best.peak_force:.3g} N against {runner.peak_force:.3g} N "
                   f"for the next ({runner.name})")
        if runner.peak_force <= best.peak_force * (1 + FORCE_TIE):
            out.append(f"peak forces within {FORCE_TIE:.0%}: the smoother wins (stall "
                       f"{best.stall_time:.3g} s vs {runner.stall_time:.3g} s, oscillation "
                       f"{best.force_oscillation:.3g} N vs {runner.force_oscillation:.3g} N)")
    return out
