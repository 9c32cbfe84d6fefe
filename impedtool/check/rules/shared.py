"""What the stability rules share: the single-arm designs that were judged."""

from __future__ import annotations

import math
from collections.abc import Iterator

from impedtool.analysis.stability.analysis import DesignMargins, StabilityReport
from impedtool.check.context import RuleContext
from impedtool.core.records import Axis


def designs_judged(ctx: RuleContext) -> Iterator[tuple[Axis, DesignMargins]]:
    """The single-arm designs that are a verdict (not where a robot's whole-arm loop is judged
    at every pose: `workspace-stability` judges those)."""
    result = ctx.stability
    if not isinstance(result, StabilityReport) or not result.per_axis_judged:
        return
    for axis, entry in result.axes.items():
        if entry.design is not None:
            yield axis, entry.design


def show(value: float | None) -> str:
    if value is None:
        return "none"
    return "inf" if math.isinf(value) else f"{value:.4g}"
