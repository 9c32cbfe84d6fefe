"""Monte-Carlo over the spec's ranges: samples, and what their trials say.

Pure computation: the samples of the insertion's ranged fields (uniform and independent within
each range, from one seeded generator, so that the same seed gives the same samples wherever
the trials run), and the summary of the outcomes: the probability of insertion within the force
limits with its Wilson score interval, and the worst trials.

References
----------
.. [W] E. B. Wilson, "Probable inference, the law of succession, and statistical inference",
   J. Am. Stat. Assoc. 22 (1927) 209-212: the score interval used for the probability.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from impedtool.core.records import InsertionGeometry, Span

Z_95 = 1.959963984540054
"""The standard normal quantile of a two-sided 95 % interval."""
WORST = 5
"""How many of the worst trials the summary lists."""


@dataclass(frozen=True)
class MonteCarloTrial:
    """One sampled trial: its parameters (SI) and what happened."""

    parameters: dict[str, float]
    outcome: str
    """inserted, jammed (chamfer or slot), wedged or undecided."""
    final_depth: float
    peak_force_ratio: float | None
    """The largest peak interface force over its task limit, over the limited axes."""
    passed: bool
    """Inserted, and every peak within its limit."""


@dataclass(frozen=True)
class MonteCarloSummary:
    trials: int
    seed: int
    ranges: dict[str, Span]
    inserted: int
    within_limits: int
    undecided: int
    probability: float
    """Of insertion with every peak within its limit (an undecided trial counts as not)."""
    interval: tuple[float, float]
    """Wilson's 95 % score interval for ``probability``."""
    worst: tuple[MonteCarloTrial, ...]
    """The failed trials first (up to WORST), else the highest peak force ratios."""
    results: tuple[MonteCarloTrial, ...]


def samples(base: InsertionGeometry, spans: dict[str, Span], count: int, seed: int
            ) -> list[tuple[InsertionGeometry, dict[str, float]]]:
    """``count`` geometries with each ranged field drawn uniformly in its range (fields in
    name order, one generator: the same seed gives the same samples)."""
    generator = np.random.default_rng(seed)
    names = sorted(spans)
    drawn = {n: generator.uniform(spans[n].low, spans[n].high, count) for n in names}
    out = []
    for i in range(count):
        values = {n: float(drawn[n][i]) for n in names}
        out.append((replace(base, **values), values))
    return out


def wilson(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson's score interval for a binomial proportion [W]."""
    if trials == 0:
        return (0.0, 1.0)
    p = successes / trials
    denominator = 1 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    return (max(0.0, centre - half), min(1.0, centre + half))


def summarise(trials: Sequence[MonteCarloTrial], seed: int, spans: dict[str, Span]
              ) -> MonteCarloSummary:
    n = len(trials)
    passed = sum(t.passed for t in trials)
    failed = [t for t in trials if not t.passed]
    ranked = sorted(trials, key=lambda t: -(t.peak_force_ratio or 0.0))
    worst = tuple(failed[:WORST]) if failed else tuple(ranked[:WORST])
    return MonteCarloSummary(
        trials=n, seed=seed, ranges=dict(spans),
        inserted=sum(t.outcome == "inserted" for t in trials), within_limits=passed,
        undecided=sum(t.outcome == "undecided" for t in trials),
        probability=passed / n if n else 0.0, interval=wilson(passed, n), worst=worst,
        results=tuple(trials))
