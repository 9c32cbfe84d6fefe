"""JSON reports, written atomically."""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import Any

from impedtool import __version__
from impedtool.commands.result import CommandResult
from impedtool.errors import UsageError


def jsonable(value: Any) -> Any:
    """Plain JSON data: dataclasses to dicts, numpy to lists, non-finite floats to strings.

    JSON has no infinity; ``"inf"``, ``"-inf"`` and ``"nan"`` stand for them.
    """
    if is_dataclass(value) and not isinstance(value, type):
        return jsonable(asdict(value))
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if hasattr(value, "tolist"):
        return jsonable(value.tolist())
    if isinstance(value, bool) or value is None or isinstance(value, (int, str)):
        return value
    if isinstance(value, float):
        if math.isfinite(value):
            return value
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return str(value)


def envelope(results: list[CommandResult]) -> dict[str, Any]:
    """The report for one or more results: a single spec gives the flat envelope."""
    def one(r: CommandResult) -> dict[str, Any]:
        return {
            "tool": "impedtool",
            "version": __version__,
            "command": r.command,
            "spec": r.spec,
            "inputs": jsonable(r.inputs),
            "results": jsonable(r.results),
            "notes": list(r.notes),
            "pass": r.passed,
        }
    if len(results) == 1:
        return one(results[0])
    return {
        "tool": "impedtool",
        "version": __version__,
        "command": results[0].command if results else None,
        "reports": [one(r) for r in results],
        "pass": all(r.passed for r in results),
    }


def write_json(document: dict[str, Any], target: str) -> None:
    """Write ``document`` to ``target`` ('-' for stdout) atomically: a reader sees the old
    file or the whole new one, never half of it."""
    text = json.dumps(document, indent=2, allow_nan=False) + "\n"
    if target == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    write_atomic(Path(target), text, option="--json")


def write_atomic(path: Path, text: str | bytes, option: str) -> None:
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise UsageError(option, f"directory '{directory}' does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(text.encode("utf-8") if isinstance(text, str) else text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise UsageError(option, f"cannot write '{path}': {exc.strerror}") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
