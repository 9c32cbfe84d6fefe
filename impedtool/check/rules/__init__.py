"""The rules of `impedtool check`, one module each; a module's docstring is its documentation
(`impedtool check --list-rules`): what it checks, then a passing and a failing example.

A rule module has ``ID``, ``SEVERITY`` and ``check(ctx) -> Iterator[RuleFinding]`` (None for the
rules the spec loader and the suppression parser apply themselves).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from types import ModuleType

from impedtool.check.context import RuleContext, RuleFinding
from impedtool.check.rules import (
    chamfer_capture,
    chamfer_geometry,
    chamfer_jam,
    delay_margin,
    export_target,
    force_limit,
    insertion_axis_impedance,
    measured_evidence,
    plausible_units,
    response_contact,
    response_disturbance,
    response_motion,
    schema,
    simulation,
    slot_jam,
    stability,
    stiffness_margin,
    suppression_reason,
    workspace_stability,
)

ERROR, WARNING = "error", "warning"


@dataclass(frozen=True)
class Rule:
    id: str
    severity: str
    check: Callable[[RuleContext], Iterator[RuleFinding]] | None
    """None for the rules the spec loader itself applies (schema, chamfer-geometry)."""
    doc: str


def _rule(module: ModuleType) -> Rule:
    return Rule(module.ID, module.SEVERITY, module.check, inspect.cleandoc(module.__doc__ or ""))


RULES: dict[str, Rule] = {r.id: r for r in map(_rule, (
    schema, chamfer_geometry, force_limit, chamfer_capture, chamfer_jam, slot_jam, insertion_axis_impedance,
    plausible_units, stability, stiffness_margin, delay_margin, workspace_stability,
    export_target,
    response_motion, response_disturbance, response_contact, measured_evidence, simulation,
    suppression_reason))}
