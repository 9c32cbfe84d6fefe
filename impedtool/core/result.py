"""The result every command returns: typed inputs and results, the verdict and the notes."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Generic, TypeVar

from impedtool.core.errors import EXIT_OK, EXIT_REQUIREMENT_FAILED

InputsT = TypeVar("InputsT")
ResultsT = TypeVar("ResultsT")


@dataclass(frozen=True)
class Finding:
    """What failed, and where: ``where`` is the JSON path of the judged item in the report
    (``results.axes.z.design``), or a spec position (``file:line:column``) for `check`."""

    where: str
    message: str


@dataclass(frozen=True)
class CommandResult(Generic[InputsT, ResultsT]):
    """One command's outcome on one spec (or on the built-in default, ``spec=None``).

    ``inputs`` and ``results`` are frozen records in SI units; the JSON report is generated
    from them (:func:`impedtool.report.json_report.envelope`). ``passed`` is the verdict the
    exit code follows; ``notes`` are remarks for the reader (what was inferred, what failed,
    what could not be evaluated).
    """

    command: str
    spec: str | None
    inputs: InputsT
    results: ResultsT
    passed: bool | None
    """True: every requirement judged is met; False: one is not; None: nothing was judged."""
    notes: tuple[str, ...] = ()
    findings: tuple[Finding, ...] = ()
    """Every requirement judged and not met (empty when nothing failed)."""
    inconclusive: bool = False
    """With ``passed`` False: nothing was shown to fail, but the evidence cannot show that
    every requirement holds (an interval straddles its tolerance)."""

    @property
    def verdict(self) -> str:
        """pass, fail, inconclusive or not-judged."""
        if self.passed is None:
            return "not-judged"
        if self.passed:
            return "pass"
        return "inconclusive" if self.inconclusive else "fail"

    @property
    def exit_code(self) -> int:
        return EXIT_REQUIREMENT_FAILED if self.passed is False else EXIT_OK


def overall(verdicts: list[bool | None]) -> bool | None:
    """The verdict over several: False if any failed, None if nothing was judged, else True."""
    if any(v is False for v in verdicts):
        return False
    return True if any(v is True for v in verdicts) else None
