"""Output formats of `impedtool check`: pure functions from problems to text."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from impedtool import __version__

SARIF_SCHEMA = "https://json.schemastore.org/sarif-2.1.0.json"


@dataclass(frozen=True)
class CheckProblem:
    """One problem: where, how bad, which rule, what; ``suppressed`` holds the reason if any."""

    file: str
    line: int
    column: int
    severity: str
    rule: str
    message: str
    suppressed: str | None = None


def format_text(problems: Sequence[CheckProblem], files: int) -> str:
    shown = [p for p in problems if p.suppressed is None]
    lines = [f"{p.file}:{p.line}:{p.column}: {p.severity} {p.rule} {p.message}" for p in shown]
    return "\n".join([*lines, summary(problems, files)]) + "\n"


def summary(problems: Sequence[CheckProblem], files: int) -> str:
    """'N files checked: E errors, W warnings[, S suppressed]', counted from ``problems``."""
    shown = [p for p in problems if p.suppressed is None]
    errors = sum(p.severity == "error" for p in shown)
    warnings = len(shown) - errors
    suppressed = len(problems) - len(shown)
    text = f"{files} file{'s' if files != 1 else ''} checked: {errors} error" \
              f"{'s' if errors != 1 else ''}, {warnings} warning{'s' if warnings != 1 else ''}"
    if suppressed:
        text += f", {suppressed} suppressed"
    return text


def format_json(problems: Sequence[CheckProblem], files: Sequence[str], passed: bool,
                strict: bool = False) -> str:
    """The JSON report: every problem, and as in every command's report, ``pass`` and the
    ``findings`` that decided it (the unsuppressed errors, and warnings under ``strict``)."""
    failing = [p for p in problems if p.suppressed is None
               and (p.severity == "error" or strict)]
    findings = [{"where": f"{p.file}:{p.line}:{p.column}", "message": f"{p.rule}: {p.message}"}
                for p in failing]
    return json.dumps({"tool": "impedtool", "version": __version__, "command": "check",
                       "files": list(files), "problems": [asdict(p) for p in problems],
                       "pass": passed, "findings": findings}, indent=2) + "\n"


def _escape_data(text: str) -> str:
    return text.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")


def _escape_property(text: str) -> str:
    return _escape_data(text).replace(":", "%3A").replace(",", "%2C")


def format_github(problems: Sequence[CheckProblem]) -> str:
    """GitHub Actions workflow commands (annotations on the pull request's files)."""
    out = []
    for p in problems:
        if p.suppressed is not None:
            continue
        level = "error" if p.severity == "error" else "warning"
        out.append(f"::{level} file={_escape_property(p.file)},line={p.line},col={p.column},"
                   f"title={_escape_property('impedtool ' + p.rule)}::{_escape_data(p.message)}")
    return "\n".join(out) + ("\n" if out else "")


def first_sentence(doc: str) -> str:
    """The documentation's first sentence, whole (its lines joined)."""
    paragraph = " ".join(doc.strip().split("\n\n")[0].split())
    end = paragraph.find(". ")
    return paragraph if end < 0 else paragraph[: end + 1]


def _root_relative(file: str, root: Path) -> tuple[str, bool]:
    """``file`` as a URI relative to ``root`` (POSIX separators), and whether it is inside it."""
    path = Path(file).resolve()
    try:
        return path.relative_to(root).as_posix(), True
    except ValueError:
        return path.as_uri(), False


def _fingerprint(p: CheckProblem, uri: str) -> str:
    """Stable across commits that move the line: the rule, the file and the message."""
    return hashlib.sha256(f"{p.rule}\0{uri}\0{p.message}".encode()).hexdigest()[:32]


def format_sarif(problems: Sequence[CheckProblem], rules: dict[str, tuple[str, str]],
                 root: Path | None = None) -> str:
    """SARIF 2.1.0 for code-scanning uploads; ``rules`` maps id -> (severity, documentation).

    Artifact URIs are relative to ``root`` (the repository: the directory of the nearest
    pyproject.toml or .git, default the current directory) under ``uriBaseId`` %SRCROOT%,
    whatever directory the check ran in.
    """
    def level(severity: str) -> str:
        return "error" if severity == "error" else "warning"

    base = (root or Path.cwd()).resolve()
    results = []
    for p in problems:
        uri, inside = _root_relative(p.file, base)
        artifact: dict[str, str] = {"uri": uri}
        if inside:
            artifact["uriBaseId"] = "%SRCROOT%"
        result = {
            "ruleId": p.rule,
            "level": level(p.severity),
            "message": {"text": p.message},
            "locations": [{"physicalLocation": {
                "artifactLocation": artifact,
                "region": {"startLine": p.line, "startColumn": p.column}}}],
            "partialFingerprints": {"impedtoolFinding/v1": _fingerprint(p, uri)},
        }
        if p.suppressed is not None:
            result["suppressions"] = [{"kind": "inSource", "justification": p.suppressed}]
        results.append(result)
    driver = {
        "name": "impedtool",
        "version": __version__,
        "rules": [{"id": rule_id,
                   "shortDescription": {"text": first_sentence(doc) if doc else rule_id},
                   "fullDescription": {"text": doc.strip()},
                   "help": {"text": doc.strip(), "markdown": doc.strip()},
                   "defaultConfiguration": {"level": level(severity)}}
                  for rule_id, (severity, doc) in rules.items()],
    }
    run = {"tool": {"driver": driver}, "results": results,
           "originalUriBaseIds": {"%SRCROOT%": {"uri": base.as_uri() + "/"}}}
    return json.dumps({"version": "2.1.0", "$schema": SARIF_SCHEMA, "runs": [run]},
                      indent=2) + "\n"
