"""`impedtool check`: the CI gate over spec files."""

from __future__ import annotations

import multiprocessing
import os
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from impedtool.check.formats import CheckProblem
from impedtool.check.rules import ERROR, RULES, RuleContext
from impedtool.check.suppress import parse_suppressions
from impedtool.errors import SpecError, UsageError

UNREADABLE = {"read": "unreadable", "parse": "yaml-syntax"}
"""Problem kinds that mean a file could not be read or parsed (exit 2), by rule id."""
PARALLEL_THRESHOLD = 32


@dataclass
class CheckOptions:
    paths: list[str] = field(default_factory=list)
    select: set[str] | None = None
    ignore: set[str] = field(default_factory=set)
    strict: bool = False
    jobs: int | None = None


@dataclass
class CheckReport:
    files: list[str]
    problems: list[CheckProblem]
    unreadable: bool

    def active(self) -> list[CheckProblem]:
        return [p for p in self.problems if p.suppressed is None]

    def exit_code(self, strict: bool) -> int:
        if self.unreadable:
            return 2
        failing = [p for p in self.active() if p.severity == ERROR or strict]
        return 1 if failing else 0


def load_config(start: Path | None = None) -> dict[str, Any]:
    """`[tool.impedtool]` of the nearest pyproject.toml at or above ``start`` (default: cwd)."""
    import tomllib

    here = (start or Path.cwd()).resolve()
    for directory in (here, *here.parents):
        candidate = directory / "pyproject.toml"
        if candidate.is_file():
            try:
                data = tomllib.loads(candidate.read_text(encoding="utf-8"))
            except (OSError, tomllib.TOMLDecodeError) as exc:
                raise UsageError(str(candidate), f"cannot read [tool.impedtool]: {exc}") from None
            section = data.get("tool", {}).get("impedtool", {})
            if not isinstance(section, dict):
                raise UsageError(str(candidate), "[tool.impedtool] must be a table")
            return section
    return {}


def rule_ids(text: str | Sequence[str] | None, option: str) -> set[str] | None:
    if text is None:
        return None
    items = [t.strip() for t in (text.split(",") if isinstance(text, str) else text) if t.strip()]
    unknown = [i for i in items if i not in RULES]
    if unknown:
        raise UsageError(option, f"unknown rule {', '.join(unknown)}; see --list-rules")
    return set(items)


def discover(paths: Sequence[str]) -> tuple[list[Path], list[CheckProblem]]:
    """Every *.yaml / *.yml under the given files and directories, sorted; missing paths are
    unreadable problems."""
    files: list[Path] = []
    missing = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            files.extend(sorted(q for q in p.rglob("*") if q.suffix in (".yaml", ".yml")
                                and q.is_file()))
        elif p.is_file():
            files.append(p)
        else:
            missing.append(CheckProblem(raw, 1, 1, ERROR, "unreadable", "no such file or directory"))
    seen: set[Path] = set()
    unique = []
    for f in files:
        if f not in seen:
            seen.add(f)
            unique.append(f)
    return unique, missing


def check_file(path: Path, selected: frozenset[str]) -> list[CheckProblem]:
    """All problems of one file, suppressions applied."""
    from impedtool.spec import load_spec

    file = str(path)
    problems: list[CheckProblem] = []
    try:
        loaded = load_spec(path)
    except SpecError as exc:
        for p in exc.problems:
            rule_id = UNREADABLE.get(p.rule, p.rule)
            message = f"{p.path}: {p.problem}" if p.path else p.problem
            problems.append(CheckProblem(file, p.line, p.column, ERROR, rule_id, message))
        return _suppress(path, problems, selected)
    ctx = RuleContext(loaded)
    for rule in RULES.values():
        if rule.check is None or rule.id not in selected:
            continue
        for finding in rule.check(ctx):
            mark = loaded.positions.of_value(finding.path)
            problems.append(CheckProblem(file, mark.line, mark.column, rule.severity, rule.id,
                                         finding.message))
    return _suppress(path, problems, selected)


def _suppress(path: Path, problems: list[CheckProblem], selected: frozenset[str]
              ) -> list[CheckProblem]:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return problems
    sup = parse_suppressions(text)
    out = []
    for p in problems:
        if p.rule not in selected and p.rule not in UNREADABLE.values():
            continue
        reason = None if p.rule in UNREADABLE.values() else sup.reason_for(p.rule, p.line)
        out.append(CheckProblem(p.file, p.line, p.column, p.severity, p.rule, p.message, reason))
    if "suppression-reason" in selected:
        for s in sup.missing_reason:
            out.append(CheckProblem(str(path), s.line, s.column, RULES["suppression-reason"].severity,
                                    "suppression-reason",
                                    f"suppression of {', '.join(sorted(s.rules))} gives no "
                                    "reason; it does not suppress"))
    return sorted(out, key=lambda p: (p.line, p.column, p.rule))


def _check_many(args: tuple[list[Path], frozenset[str]]) -> list[list[CheckProblem]]:
    files, selected = args
    return [check_file(f, selected) for f in files]


def run_check(options: CheckOptions) -> CheckReport:
    """Check every spec under ``options.paths``; problems of all files are collected."""
    selected = frozenset((options.select or set(RULES)) - options.ignore)
    files, missing = discover(options.paths)
    workers = options.jobs if options.jobs is not None else (os.cpu_count() or 1)
    results: list[list[CheckProblem]]
    if workers > 1 and len(files) >= PARALLEL_THRESHOLD and sys.platform != "win32":
        # Warm the shared state (pint registry, pydantic models, numpy/scipy) before forking,
        # so that every worker starts with it.
        from impedtool.commands.stability import run_stability  # noqa: F401
        from impedtool.units import registry

        registry()
        # Small consecutive chunks balance the load (stability specs cost ten times more than
        # derive-only ones) while keeping the pickling overhead low.
        size = 16
        chunks = [files[i: i + size] for i in range(0, len(files), size)]
        context = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            parts = list(pool.map(_check_many, [(c, selected) for c in chunks]))
        results = [r for part in parts for r in part]
    else:
        results = [check_file(f, selected) for f in files]
    problems = [*missing, *(p for r in results for p in r)]
    unreadable = any(p.rule in UNREADABLE.values() for p in problems)
    return CheckReport([str(f) for f in files], problems, unreadable)
