"""Suppression comments in spec files.

``# impedtool: ignore[rule-id,...] reason`` at the end of a line, or alone on the line just
above it, suppresses those rules' problems on that line; ``# impedtool: ignore-file[rule-id,...]
reason`` anywhere suppresses them in the whole file. The reason is required.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

_DIRECTIVE = re.compile(r"#\s*impedtool:\s*(ignore|ignore-file)\[([^\]]*)\]\s*(.*)$")


@dataclass(frozen=True)
class Suppression:
    line: int
    column: int
    rules: frozenset[str]
    reason: str
    whole_file: bool


@dataclass
class Suppressions:
    by_line: dict[int, list[Suppression]] = field(default_factory=dict)
    whole_file: list[Suppression] = field(default_factory=list)
    missing_reason: list[Suppression] = field(default_factory=list)

    def reason_for(self, rule: str, line: int) -> str | None:
        """The reason that suppresses ``rule`` at ``line``, or None."""
        for s in [*self.whole_file, *self.by_line.get(line, [])]:
            if rule in s.rules:
                return s.reason
        return None


def parse_suppressions(text: str) -> Suppressions:
    out = Suppressions()
    for number, raw in enumerate(text.splitlines(), start=1):
        m = _DIRECTIVE.search(raw)
        if m is None:
            continue
        kind, ids, reason = m.groups()
        rules = frozenset(r.strip() for r in ids.split(",") if r.strip())
        s = Suppression(number, m.start() + 1, rules, reason.strip(), kind == "ignore-file")
        if not s.reason:
            out.missing_reason.append(s)
            continue
        if s.whole_file:
            out.whole_file.append(s)
            continue
        standalone = raw[: m.start()].strip() == ""
        target = number + 1 if standalone else number
        out.by_line.setdefault(target, []).append(s)
    return out
