"""`impedtool check`: the CI gate over spec files.

Request (paths, rules and format from the options and `[tool.impedtool]`, checked before any
work), run (:func:`impedtool.check.engine.check_paths`), and the rendering in the chosen format.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from impedtool.check.engine import FILE_BUDGET, CheckReport, check_paths
from impedtool.check.formats import (
    format_github,
    format_github_summary,
    format_json,
    format_sarif,
    format_text,
    summary,
)
from impedtool.check.rules import RULES
from impedtool.core.errors import UsageError

FORMATS = ("text", "json", "github", "sarif")


@dataclass(frozen=True)
class CheckRequest:
    paths: tuple[str, ...]
    select: frozenset[str] | None = None
    ignore: frozenset[str] = frozenset()
    strict: bool = False
    jobs: int | None = None
    output_format: str = "text"
    allowed_paths: tuple[Path, ...] = ()
    file_budget: float = FILE_BUDGET
    exclude: tuple[str, ...] = ()
    sarif_root: Path | None = None
    docs_url: str | None = None
    """The manual's address (`[tool.impedtool] docs_url`), for SARIF's ``helpUri``."""
    workspace: str | None = None
    """``$GITHUB_WORKSPACE``: the github format names files relative to it."""

    @property
    def selected(self) -> frozenset[str]:
        return frozenset((self.select or set(RULES)) - self.ignore)

    @classmethod
    def from_options(cls, paths: Sequence[str] | None, output_format: str | None,
                     strict: bool | None, select: str | None, ignore: str | None,
                     jobs: int | None, allow_path: Sequence[Path] = (),
                     file_budget: float | None = None, exclude: Sequence[str] = (),
                     sarif_root: Path | None = None) -> CheckRequest:
        config = load_config()
        fmt = output_format or ("github" if os.environ.get("GITHUB_ACTIONS") == "true" else "text")
        if fmt not in FORMATS:
            raise UsageError("--format", f"expected text, json, github or sarif, got '{fmt}'")
        if file_budget is not None and not (math.isfinite(file_budget) and file_budget > 0):
            raise UsageError("--file-budget", f"expected seconds > 0, got {file_budget}")
        if sarif_root is not None and not sarif_root.is_dir():
            raise UsageError("--sarif-root", f"expected a directory, got '{sarif_root}'")
        configured = config.get("exclude", [])
        if not isinstance(configured, list) or not all(isinstance(e, str) for e in configured):
            raise UsageError("[tool.impedtool] exclude", "expected a list of glob patterns")
        docs_url = config.get("docs_url")
        if docs_url is not None and not (isinstance(docs_url, str)
                                         and docs_url.startswith(("https://", "http://"))):
            raise UsageError("[tool.impedtool] docs_url", f"expected an http(s) address, got "
                                                           f"{docs_url!r}")
        if jobs is not None and jobs < 1:
            raise UsageError("--jobs", f"expected at least 1 worker, got {jobs}")
        return cls(
            paths=tuple(paths or config.get("paths") or ["specs"]),
            select=rule_ids(select if select is not None else config.get("select"), "--select"),
            ignore=rule_ids(ignore if ignore is not None else config.get("ignore"), "--ignore")
            or frozenset(),
            strict=bool(strict if strict is not None else config.get("strict", False)),
            jobs=jobs, output_format=fmt, allowed_paths=tuple(allow_path),
            file_budget=file_budget or FILE_BUDGET, exclude=(*configured, *exclude),
            sarif_root=sarif_root, docs_url=docs_url,
            workspace=os.environ.get("GITHUB_WORKSPACE") or None)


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


def _start_of(paths: Sequence[str]) -> Path:
    """Where the repository is looked for: the first path checked (its directory for a file)."""
    first = Path(paths[0]).resolve() if paths else Path.cwd()
    return first if first.is_dir() else first.parent


def project_root(start: Path | None = None) -> Path:
    """The repository a check runs in: git's top level (the nearest directory at or above
    ``start``, default the current directory, with a .git: in a monorepo not the nearest
    pyproject.toml's), else the nearest with a pyproject.toml, else ``start`` itself."""
    from impedtool.spec.resolve import project_root as nearest

    here = start or Path.cwd()
    for markers in ((".git",), ("pyproject.toml",)):
        found = nearest(here, markers)
        if any((found / m).exists() for m in markers):
            return found
    return here.resolve()


def rule_ids(text: str | Sequence[str] | None, option: str) -> frozenset[str] | None:
    if text is None:
        return None
    items = [t.strip() for t in (text.split(",") if isinstance(text, str) else text) if t.strip()]
    unknown = [i for i in items if i not in RULES]
    if unknown:
        raise UsageError(option, f"unknown rule {', '.join(unknown)}; see --list-rules")
    return frozenset(items)


def run(request: CheckRequest) -> CheckReport:
    return check_paths(request.paths, request.selected, request.jobs, request.allowed_paths,
                       request.file_budget, request.exclude)


def render(report: CheckReport, request: CheckRequest) -> str:
    """The report in the requested format."""
    fmt = request.output_format
    if fmt == "json":
        return format_json(report.problems, report.files,
                           report.exit_code(request.strict) == 0, bool(request.strict))
    if fmt == "github":
        return (format_github(report.problems, request.workspace)
                + summary(report.problems, len(report.files)) + "\n")
    if fmt == "sarif":
        return format_sarif(report.problems, {r.id: (r.severity, r.doc) for r in RULES.values()},
                            (request.sarif_root or project_root(_start_of(request.paths))).resolve(),
                            request.docs_url)
    return format_text(report.problems, len(report.files))


def job_summary(report: CheckReport, request: CheckRequest) -> str | None:
    """The Markdown job summary for ``$GITHUB_STEP_SUMMARY`` (github format only)."""
    if request.output_format != "github":
        return None
    return format_github_summary(report.problems, len(report.files), request.workspace)


def rule_documentation() -> str:
    """Every rule's documentation, for `--list-rules`."""
    out = []
    for rule in RULES.values():
        body = "\n".join(("    " + line) if line else "" for line in rule.doc.splitlines())
        out.append(f"{rule.id} ({rule.severity})\n{body}\n")
    return "\n".join(out)
