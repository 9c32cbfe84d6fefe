"""What a rule sees: one loaded spec and its analyses, each computed at most once and shared
by every rule that needs it."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from impedtool.analysis.requirements import RequirementsReport, analyse
from impedtool.analysis.stability.analysis import StabilityReport
from impedtool.core.errors import BoundError, SpecError
from impedtool.core.records import TaskDesign
from impedtool.evaluation.response import SpecResponses
from impedtool.spec import LoadedSpec, resolve
from impedtool.spec.models import Spec
from impedtool.spec.yamlpos import KeyPath


@dataclass(frozen=True)
class RuleFinding:
    """A rule's finding, located at a key path of the spec."""

    path: KeyPath
    message: str


@dataclass
class RuleContext:
    loaded: LoadedSpec
    allowed_paths: tuple[Path, ...] = ()
    """Directories outside the project that specs may name files in (`--allow-path`)."""

    @property
    def spec(self) -> Spec:
        return self.loaded.spec

    @cached_property
    def task_design(self) -> TaskDesign:
        return resolve.task_design(self.loaded)

    @cached_property
    def requirements(self) -> RequirementsReport:
        """The `derive` analyses of the spec."""
        return analyse(self.task_design)

    @cached_property
    def stability(self) -> StabilityReport | SpecError | BoundError | None:
        """:func:`impedtool.evaluation.stability.design_stability` of the spec, or the
        BoundError of a delay beyond the analysable bound."""
        from impedtool.evaluation.stability import design_stability

        try:
            return design_stability(self.loaded)
        except BoundError as exc:
            return exc

    @cached_property
    def responses(self) -> SpecResponses | SpecError:
        """:func:`impedtool.evaluation.response.spec_responses` of the spec's design, or why
        its models cannot give them."""
        from impedtool.evaluation.response import spec_responses

        try:
            return spec_responses(self.loaded)
        except SpecError as exc:
            return exc

    def impedance_path(self, axis: str, name: str) -> KeyPath:
        """Where the design's ``name`` on ``axis`` was set (the axis or its group key)."""
        from impedtool.core.records import Axis

        assert self.spec.impedance is not None
        return ("impedance", *self.spec.impedance.source(Axis(axis), name))
