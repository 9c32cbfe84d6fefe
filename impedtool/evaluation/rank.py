"""Recorded trials ranked (:mod:`impedtool.analysis.ranking`), with the spec's slot for
completion."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from impedtool.analysis.ranking import TrialMetrics
from impedtool.core.jsonfields import flattened
from impedtool.core.records import InsertionGeometry, Span
from impedtool.core.result import CommandResult
from impedtool.data import load_each
from impedtool.data.measurements import Trial, load_trial


@dataclass(frozen=True)
class TrialInputs:
    file: str
    insertion_axis: str
    target: float
    impedance: dict[str, Any]


@dataclass(frozen=True)
class RankInputs:
    trials: tuple[TrialInputs, ...]


@dataclass(frozen=True)
class RankedTrial:
    metrics: TrialMetrics = flattened()
    impedance: dict[str, Any] | None = None


@dataclass(frozen=True)
class Recommendation:
    file: str
    impedance: dict[str, Any] | None
    reasons: tuple[str, ...]


@dataclass(frozen=True)
class RankReport:
    ranking: tuple[RankedTrial, ...]
    recommended: Recommendation | None


RankResult = CommandResult[RankInputs, RankReport]


DEFAULT_TOLERANCE = 0.001
"""Completion tolerance (m) where neither the option nor the trial gives one."""




def load_trials(paths: Sequence[Path]) -> list[Trial]:
    return load_each(paths, load_trial)


def _slot_end(base: InsertionGeometry, spans: dict[str, Span]) -> float:
    """The depth a trial must reach: the slot's end, its deepest where it is a range."""
    span = spans.get("slot_end_depth")
    return span.high if span is not None else base.slot_end_depth


