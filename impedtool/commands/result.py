"""The result every command returns: what the JSON report holds, and the verdict."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from impedtool.errors import EXIT_OK, EXIT_REQUIREMENT_FAILED


@dataclass
class CommandResult:
    """One command's outcome on one spec (or on the built-in default, ``spec=None``).

    ``inputs`` and ``results`` hold JSON-ready values in SI units; ``passed`` is the
    verdict the exit code follows; ``notes`` are remarks for the reader (what was
    inferred, what could not be evaluated).
    """

    command: str
    spec: str | None
    inputs: dict[str, Any]
    results: dict[str, Any]
    passed: bool
    notes: list[str] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)
    """Data for renderers (e.g. plot arrays) that does not go into the JSON report."""

    @property
    def exit_code(self) -> int:
        return EXIT_OK if self.passed else EXIT_REQUIREMENT_FAILED
