"""Output formats of `impedtool check`: pure functions from problems to text."""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping, Sequence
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


def github_path(file: str, workspace: str | None) -> str:
    """A path the Actions runner attaches an annotation to: relative to ``$GITHUB_WORKSPACE``
    where the file is inside it, else absolute (the runner converts only absolute paths; a
    ``../specs/x.yaml`` from a subdirectory would not attach); off a runner (no workspace), the
    path as given."""
    if not workspace:
        return file  # not on a runner: as the user named it
    path = Path(file).resolve()
    try:
        return path.relative_to(Path(workspace).resolve()).as_posix()
    except ValueError:
        return path.as_posix()


def format_github(problems: Sequence[CheckProblem], workspace: str | None = None) -> str:
    """GitHub Actions workflow commands (annotations on the pull request's files), each file
    named as :func:`github_path` says."""
    out = []
    for p in problems:
        if p.suppressed is not None:
            continue
        level = "error" if p.severity == "error" else "warning"
        file = github_path(p.file, workspace)
        out.append(f"::{level} file={_escape_property(file)},line={p.line},col={p.column},"
                   f"title={_escape_property('impedtool ' + p.rule)}::{_escape_data(p.message)}")
    return "\n".join(out) + ("\n" if out else "")


def format_github_summary(problems: Sequence[CheckProblem], files: int,
                          workspace: str | None = None) -> str:
    """The job summary (Markdown, for ``$GITHUB_STEP_SUMMARY``): the counts, then a table of
    the problems, each file as the annotations name it."""
    shown = [p for p in problems if p.suppressed is None]
    lines = ["## impedtool check", "", summary(problems, files), ""]
    if shown:
        lines += ["| file | line | severity | rule | message |", "| --- | --- | --- | --- | --- |"]
        lines += [f"| `{github_path(p.file, workspace)}` | {p.line} | {p.severity} | "
                  f"`{p.rule}` | {_markdown_cell(p.message)} |" for p in shown]
    return "\n".join(lines) + "\n"


def _markdown_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


# A sentence ends at a full stop and a space, but not after the abbreviations the rules'
# documentation uses ("(eq. 4-16)", "e.g. the").
_SENTENCE_END = re.compile(r"(?<!\beq)(?<!\beqs)(?<!\be\.g)(?<!\bi\.e)(?<!\bfig)\.\s")


def first_sentence(doc: str) -> str:
    """The documentation's first sentence, whole (its lines joined)."""
    paragraph = " ".join(doc.strip().split("\n\n")[0].split())
    end = _SENTENCE_END.search(paragraph)
    return paragraph if end is None else paragraph[: end.start() + 1]


def _root_relative(file: str, root: Path) -> tuple[str, bool]:
    """``file`` as a URI reference relative to ``root`` (POSIX separators, percent-encoded:
    'my spec #2.yaml' is 'my%20spec%20%232.yaml'), and whether it is inside it."""
    from urllib.parse import quote

    path = Path(file).resolve()
    try:
        return quote(path.relative_to(root).as_posix(), safe="/"), True
    except ValueError:
        return path.as_uri(), False


_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def _fingerprint(p: CheckProblem, uri: str) -> str:
    """Stable across commits that move the line or change a value: the rule, the file and the
    message with its numbers taken out (a stiffness edited from 600 to 650 N/m is the same
    finding)."""
    message = _NUMBER.sub("#", p.message)
    return hashlib.sha256(f"{p.rule}\0{uri}\0{message}".encode()).hexdigest()[:32]


PSEUDO_RULES: dict[str, tuple[str, str]] = {
    "unreadable": ("error", "The file could not be read (missing, a directory, not UTF-8, "
                            "too large). Exit 2."),
    "yaml-syntax": ("error", "The file is not valid YAML; the problem is at its line and "
                             "column. Exit 2."),
    "internal-error": ("error", "impedtool failed on this file (its own bug): the other files "
                                "are still reported. Exit 3."),
    "time-budget": ("error", "The file's analyses ran past the `--file-budget` given on the "
                             "command line: not checked."),
}
"""The problems the loader and the engine report that are not rules of their own."""


def rules_page(rule_id: str, docs: str | None) -> str | None:
    """The rule's section of the manual (the docs site's rules page), as ``helpUri``."""
    if not docs:
        return None
    return f"{docs.rstrip('/')}/rules/#{rule_id}"


def format_sarif(problems: Sequence[CheckProblem], rules: Mapping[str, tuple[str, str]],
                 root: Path | None = None, docs: str | None = None) -> str:
    """SARIF 2.1.0 for code-scanning uploads; ``rules`` maps id -> (severity, documentation),
    the pseudo-rules (:data:`PSEUDO_RULES`) added, so that every result's rule is described.

    Artifact URIs are relative to ``root`` (the repository: git's top level, or
    ``--sarif-root``; default the current directory) under ``uriBaseId`` %SRCROOT%, whatever
    directory the check ran in; ``docs`` the manual's address, for each rule's ``helpUri``.
    """
    rules = {**rules, **{k: v for k, v in PSEUDO_RULES.items() if k not in rules}}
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
    def rule(rule_id: str, severity: str, doc: str) -> dict[str, object]:
        entry: dict[str, object] = {
            "id": rule_id,
            "shortDescription": {"text": first_sentence(doc) if doc else rule_id},
            "fullDescription": {"text": doc.strip()},
            "help": {"text": doc.strip(), "markdown": doc.strip()},
            "defaultConfiguration": {"level": level(severity)}}
        page = rules_page(rule_id, docs)
        if page is not None:
            entry["helpUri"] = page
        return entry

    driver = {
        "name": "impedtool",
        "version": __version__,
        "rules": [rule(rule_id, severity, doc) for rule_id, (severity, doc) in rules.items()],
    }
    run = {"tool": {"driver": driver}, "results": results,
           "originalUriBaseIds": {"%SRCROOT%": {"uri": base.as_uri() + "/"}}}
    return json.dumps({"version": "2.1.0", "$schema": SARIF_SCHEMA, "runs": [run]},
                      indent=2) + "\n"
