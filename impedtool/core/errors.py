"""One error hierarchy for the whole application.

Every error the user can cause derives from :class:`ImpedtoolError`, carries
structured fields and builds its own message, so that the command line can print
it without a traceback and choose the exit code from the class alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

EXIT_OK = 0
"""Every requirement is met."""
EXIT_REQUIREMENT_FAILED = 1
"""The input was read, and a requirement is not met."""
EXIT_BAD_INPUT = 2
"""Bad input or usage: nothing was analysed."""


def excerpt(text: str, limit: int = 24) -> str:
    """At most ``limit`` characters of ``text``: what a message may quote of a value or of a
    file (a spec may name any file, whose first line must not end up whole in a CI log)."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


class ImpedtoolError(Exception):
    """Base class of every error impedtool reports to its user."""

    exit_code: int = EXIT_BAD_INPUT

    def __str__(self) -> str:
        return self.message()

    def message(self) -> str:
        return str(self.args[0]) if self.args else type(self).__name__


class UsageError(ImpedtoolError):
    """A command-line option is malformed or options contradict each other."""

    def __init__(self, option: str, problem: str) -> None:
        super().__init__(option, problem)
        self.option = option
        self.problem = problem

    def message(self) -> str:
        return f"{self.option}: {self.problem}"


@dataclass(frozen=True)
class SpecProblem:
    """One problem in a spec file, located at a YAML line and column (1-based)."""

    file: str
    line: int
    column: int
    path: str
    problem: str
    rule: str = "schema"
    """What kind of problem: 'read' (the file could not be read), 'parse' (not YAML),
    'schema' (not a valid spec), or a consistency rule id such as 'chamfer-geometry'."""

    def format(self) -> str:
        where = f"{self.file}:{self.line}:{self.column}"
        return f"{where}: {self.path}: {self.problem}" if self.path else f"{where}: {self.problem}"


class SpecError(ImpedtoolError):
    """A spec file could not be read, parsed or validated.

    Holds every problem found in the file, not just the first, so a user fixes
    them in one pass.
    """

    def __init__(self, problems: Sequence[SpecProblem]) -> None:
        super().__init__(list(problems))
        self.problems = list(problems)

    def message(self) -> str:
        return "\n".join(p.format() for p in self.problems)


class BoundError(ImpedtoolError):
    """A question the analysis cannot answer in bounded time or memory; says the bound."""

    def __init__(self, what: str, problem: str) -> None:
        super().__init__(what, problem)
        self.what = what
        self.problem = problem

    def message(self) -> str:
        return f"{self.what}: {self.problem}"


class DataError(ImpedtoolError):
    """A data file (CSV) holds something impedtool cannot use; names column and row."""

    def __init__(self, file: str, problem: str, column: str | None = None,
                 row: int | None = None) -> None:
        super().__init__(file, problem, column, row)
        self.file = file
        self.problem = problem
        self.column = column
        self.row = row

    def message(self) -> str:
        where = self.file
        if self.column is not None:
            where += f": column '{excerpt(self.column)}'"
        if self.row is not None:
            where += f", row {self.row}"
        return f"{where}: {self.problem}"


class ManyDataError(ImpedtoolError):
    """Problems in several data files, reported together."""

    def __init__(self, errors: Sequence[DataError]) -> None:
        super().__init__(list(errors))
        self.errors = list(errors)

    def message(self) -> str:
        return "\n".join(e.message() for e in self.errors)
