"""The engine of `impedtool check`: find the spec files, run every selected rule on each,
place each finding at its YAML position, apply suppressions, and collect every file's problems.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from impedtool.check.context import RuleContext
from impedtool.check.formats import CheckProblem
from impedtool.check.rules import ERROR, RULES
from impedtool.check.suppress import parse_suppressions
from impedtool.core.errors import SpecError, UsageError
from impedtool.core.parallel import parallel_map

UNREADABLE = {"read": "unreadable", "parse": "yaml-syntax"}
"""Problem kinds that mean a file could not be read or parsed (exit 2), by rule id."""
PARALLEL_THRESHOLD = 32
CHUNK = 16
"""Files per worker task: small consecutive chunks balance the load (stability specs cost ten
times more than derive-only ones) while keeping the pickling overhead low."""


@dataclass(frozen=True)
class CheckReport:
    files: tuple[str, ...]
    problems: tuple[CheckProblem, ...]
    unreadable: bool

    def active(self) -> list[CheckProblem]:
        return [p for p in self.problems if p.suppressed is None]

    def exit_code(self, strict: bool) -> int:
        if any(p.rule == INTERNAL for p in self.problems):
            return 3
        if self.unreadable:
            return 2
        failing = [p for p in self.active() if p.severity == ERROR or strict]
        return 1 if failing else 0


TRIAL_DATA = (".csv", ".npz")


def is_trial_sidecar(path: Path) -> bool:
    """A YAML beside a recorded trial or measurement of the same name (``trial_07.yaml`` by
    ``trial_07.csv``): the metadata `rank` reads, not a spec."""
    return any(path.with_suffix(ext).is_file() for ext in TRIAL_DATA)


def _excluded(path: Path, patterns: Sequence[str]) -> bool:
    """Whether ``path`` (as written, or any of its parents' names) matches a glob pattern of
    ``exclude`` (``specs/trials/*``, ``*_draft.yaml``)."""
    from fnmatch import fnmatch

    text = path.as_posix()
    return any(fnmatch(text, pat) or fnmatch(path.name, pat) or any(
        fnmatch(part, pat) for part in path.parts[:-1]) for pat in patterns)


def discover(paths: Sequence[str], exclude: Sequence[str] = ()
             ) -> tuple[list[Path], list[CheckProblem]]:
    """Every *.yaml / *.yml under the given files and directories, sorted, but the trial
    side-cars under a directory (:func:`is_trial_sidecar`) and what ``exclude`` matches; a file
    named itself is always checked; missing paths are unreadable problems."""
    files: list[Path] = []
    missing = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            files.extend(sorted(q for q in p.rglob("*") if q.suffix in (".yaml", ".yml")
                                and q.is_file() and not is_trial_sidecar(q)
                                and not _excluded(q, exclude)))
        elif p.is_file():
            files.append(p)
        else:
            missing.append(CheckProblem(raw, 1, 1, ERROR, "unreadable", "no such file or directory"))
    return list(dict.fromkeys(files)), missing


INTERNAL = "internal-error"
"""A bug of impedtool's own while checking a file: reported at the file, and exit 3."""
BUDGET = "time-budget"
FILE_BUDGET = 0.0
"""Seconds one file may take (every analysis of it) when `--file-budget` gives them; 0, the
default, is no wall-clock limit: every analysis is bounded by counts (samples, dampings,
delays, solves), so that no verdict depends on the machine's speed. With a budget, a file over
it is an error at the file, 'not checked'."""


class _OverBudgetError(Exception):
    pass


@contextmanager
def _budget(seconds: float) -> Iterator[None]:
    """Raise _OverBudgetError in this thread after ``seconds`` (POSIX main thread; else no limit)."""
    usable = (seconds > 0 and hasattr(signal, "setitimer")
              and threading.current_thread() is threading.main_thread())
    if not usable:
        yield
        return

    def expire(signum: int, frame: object) -> None:
        raise _OverBudgetError

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def check_file(path: Path, selected: frozenset[str],
               allowed: tuple[Path, ...] = (), budget: float = FILE_BUDGET) -> list[CheckProblem]:
    """All problems of one file, suppressions applied; a bug of the tool's own on this file is
    an internal-error problem at the file, so that the other files are still reported."""
    try:
        with _budget(budget):
            return _check_file(path, selected, allowed)
    except _OverBudgetError:
        return [CheckProblem(str(path), 1, 1, ERROR, BUDGET,
                             f"not checked: its analyses took more than {budget:g} s "
                             "(--file-budget); nothing about this file is judged")]
    except Exception as exc:  # noqa: BLE001 - one file's bug must not lose the whole report
        return [CheckProblem(str(path), 1, 1, ERROR, INTERNAL,
                             f"impedtool failed on this file ({type(exc).__name__}: "
                             f"{str(exc)[:200]}); please report it, with --debug for a traceback")]


def _check_file(path: Path, selected: frozenset[str],
                allowed: tuple[Path, ...] = ()) -> list[CheckProblem]:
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
    ctx = RuleContext(loaded, allowed)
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


def _check_chunk(args: tuple[list[Path], frozenset[str], tuple[Path, ...], float]
                 ) -> list[list[CheckProblem]]:
    files, selected, allowed, budget = args
    return [check_file(f, selected, allowed, budget) for f in files]


def check_paths(paths: Sequence[str], selected: frozenset[str], jobs: int | None = None,
                allowed: tuple[Path, ...] = (), budget: float = FILE_BUDGET,
                exclude: Sequence[str] = ()) -> CheckReport:
    """Check every spec under ``paths``; problems of all files are collected."""
    files, missing = discover(paths, exclude)
    if not files and not missing:
        raise UsageError("PATH", f"no spec files (*.yaml, *.yml) under {', '.join(paths)}: "
                                 "nothing was checked")
    if len(files) >= PARALLEL_THRESHOLD:
        # Warm the shared state (pint registry, pydantic models, numpy/scipy) before forking,
        # so that every worker starts with it.
        from impedtool.core.units import registry
        from impedtool.evaluation.stability import spec_analysis  # noqa: F401

        registry()
    chunks = [(files[i: i + CHUNK], selected, allowed, budget)
              for i in range(0, len(files), CHUNK)]
    parts = parallel_map(_check_chunk, chunks, jobs if len(files) >= PARALLEL_THRESHOLD else 1,
                         threshold=1, chunksize=1)
    problems = [*missing, *(p for part in parts for r in part for p in r)]
    unreadable = any(p.rule in UNREADABLE.values() for p in problems)
    return CheckReport(tuple(str(f) for f in files), tuple(problems), unreadable)
