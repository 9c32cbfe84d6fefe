"""JSON reports, generated from the result records and written atomically."""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import os
import sys
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from impedtool import __version__
from impedtool.commands.result import CommandResult, overall
from impedtool.errors import UsageError
from impedtool.jsonfields import FLATTEN, OMIT_NONE, SKIP
from impedtool.records import Axis


def _record(value: Any) -> dict[str, Any]:
    """A record's JSON object with its ``json_properties`` (a class attribute naming computed
    properties; a flattened record's land in the record it is flattened into)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(value):
        how = f.metadata.get("json")
        if how == SKIP:
            continue
        item = getattr(value, f.name)
        if how == FLATTEN:
            if item is not None:
                out.update(_record(item))
            continue
        if how == OMIT_NONE and item is None:
            continue
        out[f.metadata.get("json_name", f.name)] = jsonable(item)
    for name in getattr(value, "json_properties", ()):
        # ("pass", "passed"): a property written under another key.
        key, attr = name if isinstance(name, tuple) else (name, name)
        out[key] = jsonable(getattr(value, attr))
    return out


def jsonable(value: Any) -> Any:
    """Plain JSON data from result records: dataclasses to objects (their fields' JSON rules
    applied), axes to their names, numpy to lists, non-finite floats to strings.

    JSON has no infinity; ``"inf"``, ``"-inf"`` and ``"nan"`` stand for them.
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _record(value)
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, Mapping):
        return {(k.value if isinstance(k, enum.Enum) else str(k)):
                _torque_names(jsonable(v)) if isinstance(k, Axis) and k.rotational
                else jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if hasattr(value, "tolist"):
        return jsonable(value.tolist())
    if isinstance(value, complex):
        return [jsonable(value.real), jsonable(value.imag)]
    if isinstance(value, bool) or value is None or isinstance(value, (int, str)):
        return value
    if isinstance(value, float):
        if math.isfinite(value):
            return value
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return str(value)


def _torque_names(value: Any) -> Any:
    """Below a rotational axis, a force is a torque: ``force_limit`` is written ``torque_limit``,
    ``peak_force`` ``peak_torque``, and so on (the analyses' records name them once)."""
    if isinstance(value, dict):
        return {k.replace("force", "torque"): _torque_names(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_torque_names(v) for v in value]
    return value


def _one(r: CommandResult[Any, Any]) -> dict[str, Any]:
    return {
        "tool": "impedtool",
        "version": __version__,
        "command": r.command,
        "spec": r.spec,
        "inputs": jsonable(r.inputs),
        "results": jsonable(r.results),
        "notes": list(r.notes),
        "pass": r.passed,
        "findings": jsonable(r.findings),
    }


def envelope(results: Sequence[CommandResult[Any, Any]]) -> dict[str, Any]:
    """The report for one or more results: a single spec gives the flat envelope."""
    if len(results) == 1:
        return _one(results[0])
    return {
        "tool": "impedtool",
        "version": __version__,
        "command": results[0].command if results else None,
        "reports": [_one(r) for r in results],
        "pass": overall([r.passed for r in results]),
        "findings": [{"spec": r.spec, **f} for r in results for f in jsonable(r.findings)],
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


def _ordinary_mode(path: Path) -> int:
    """The permissions ``open(path, "w")`` would leave: an existing file's own, else 0666 less
    the umask."""
    try:
        return path.stat().st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


STALE_AFTER = 600.0
"""A temporary of ours older than this (s) was left by a run that was killed: removed. A
younger one may belong to a run writing now, and is left alone."""


def _remove_stale_temporaries(directory: Path, name: str) -> None:
    import time

    now = time.time()
    for candidate in directory.glob(f".{name}.*.tmp"):
        try:
            if candidate.is_file() and not candidate.is_symlink() and \
                    now - candidate.stat().st_mtime > STALE_AFTER:
                candidate.unlink()
        except OSError:
            continue


def write_atomic(path: Path, text: str | bytes, option: str) -> None:
    """Write ``text`` to ``path`` through a temporary file renamed over it: a reader sees the old
    file or the whole new one. A symbolic link is written through (its target is replaced), and
    the file gets the permissions an ordinary write would give it."""
    if path.is_symlink():
        path = path.resolve()
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise UsageError(option, f"directory '{directory}' does not exist")
    mode = _ordinary_mode(path)
    _remove_stale_temporaries(directory, path.name)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(text.encode("utf-8") if isinstance(text, str) else text)
            handle.flush()
            os.fchmod(handle.fileno(), mode)
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise UsageError(option, f"cannot write '{path}': {exc.strerror}") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
