"""What the stability rules share: the single-arm designs that were judged."""

from __future__ import annotations

import math
from collections.abc import Iterator

from impedtool.analysis.stability.analysis import DesignMargins, StabilityReport
from impedtool.check.context import RuleContext
from impedtool.core.records import Axis


def designs_judged(ctx: RuleContext) -> Iterator[tuple[Axis, DesignMargins]]:
    result = ctx.stability
    if not isinstance(result, StabilityReport):
        return
    for axis, entry in result.axes.items():
        if entry.design is not None:
            yield axis, entry.design


def show(value: float | None) -> str:
    if value is None:
        return "none"
    return "inf" if math.isinf(value) else f"{value:.4g}"
