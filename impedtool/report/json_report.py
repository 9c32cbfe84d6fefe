"""JSON reports, generated from the result records and written atomically."""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import re
import secrets
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from impedtool import __version__
from impedtool.core.files import write_atomic
from impedtool.core.jsonfields import FLATTEN, OMIT_NONE, SKIP
from impedtool.core.records import Axis
from impedtool.core.result import CommandResult, overall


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
        out[f.metadata.get("json_name", _key(f.name))] = jsonable(item)
    for name in getattr(value, "json_properties", ()):
        out[_key(name)] = jsonable(getattr(value, name))
    return out


def _key(name: str) -> str:
    """A field's or property's JSON key: its name, except ``passed``, written ``pass`` (a
    Python keyword, so no attribute can have that name)."""
    return "pass" if name == "passed" else name


def jsonable(value: Any) -> Any:
    """Plain JSON data from result records: dataclasses to objects (their fields' JSON rules
    applied), axes to their names, numpy to lists, non-finite floats to strings.

    JSON has no infinity; ``"inf"``, ``"-inf"`` and ``"nan"`` stand for them.
    """
    if type(value) is float:  # the common case first: a report is mostly numbers
        return value if math.isfinite(value) else _non_finite(value)
    if value is None or type(value) is bool or type(value) is int:
        return value
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _record(value)
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, Mapping):
        return {(k.value if isinstance(k, enum.Enum) else str(k)):
                _torque_names(jsonable(v)) if isinstance(k, Axis) and k.rotational
                else jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        # The shapes of a large table first, each recognised by the types it holds: a column
        # of numbers (None where a line has none), lines of float pairs, lines of lists of
        # float pairs (a boundary's stable intervals), at tens of nanoseconds a number.
        # (x - x == 0.0 is false exactly for the non-finite floats.)
        kinds = {type(v) for v in value}
        if kinds <= _NUMBERS:
            return [v if v is None or v - v == 0.0 else _non_finite(v) for v in value]
        if kinds <= _SEQUENCES:
            inner = {type(x) for v in value for x in v}
            if inner <= _FLOAT:
                return [[x if x - x == 0.0 else _non_finite(x) for x in v] for v in value]
            if inner <= _SEQUENCES and {type(y) for v in value for x in v for y in x} <= _FLOAT:
                return [[[y if y - y == 0.0 else _non_finite(y) for y in x] for x in v]
                        for v in value]
        return [jsonable(v) for v in value]
    if hasattr(value, "tolist"):
        return jsonable(value.tolist())
    if isinstance(value, complex):
        return [jsonable(value.real), jsonable(value.imag)]
    if isinstance(value, bool) or value is None or isinstance(value, (int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else _non_finite(value)
    return str(value)


_NUMBERS = frozenset({float, type(None)})
_FLOAT = frozenset({float})
_SEQUENCES = frozenset({list, tuple})


def _non_finite(value: float) -> str:
    return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")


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
        "verdict": r.verdict,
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


LEAF_LIST = 8
"""Lists of this many plain values (or lists of them) or more are written on one line each."""
RECORD_LIST = 100
"""Lists of this many objects or more (a workspace's poses) are written one object a line."""


def encode(document: dict[str, Any]) -> str:
    """The report as indented JSON, with each long list of plain values (numbers, strings,
    booleans, nulls: a boundary's 20 010 stiffnesses) on one line.

    The standard library's indenting encoder is pure Python; its C encoder runs only without
    indentation. So each such list is encoded apart by the C encoder and put in its place in the
    indented structure: the same JSON values, 10 to 20 times faster on a large report, and
    as readable. A long list of objects (a workspace of 1000 poses) is written one object a
    line, each by the C encoder. NaN and infinity are refused as before (``allow_nan=False``)."""
    leaves: list[str] = []
    # A token no input can know, so that no string of the report is taken for a placeholder.
    token = secrets.token_hex(8)

    def leaf(value: Any) -> str:
        leaves.append(json.dumps(value, allow_nan=False, separators=(", ", ": ")))
        return f"\x00{token}:{len(leaves) - 1}\x00"

    def lift(node: Any) -> Any:
        if isinstance(node, dict):
            return {k: lift(v) for k, v in node.items()}
        if isinstance(node, (list, tuple)):
            if len(node) >= LEAF_LIST and _plain(node):
                return leaf(list(node))
            if len(node) >= RECORD_LIST and all(type(v) is dict for v in node):
                return [leaf(v) for v in node]
            return [lift(v) for v in node]
        return node

    text = json.dumps(lift(document), indent=2, allow_nan=False)
    if leaves:
        placeholder = re.compile(r'"\\u0000' + token + r':(\d+)\\u0000"')
        text = placeholder.sub(lambda m: leaves[int(m.group(1))], text)
    return text + "\n"


def _plain(node: list[Any] | tuple[Any, ...]) -> bool:
    """No object among the items (plain values, or lists of them: a boundary's stable
    intervals): one pass over the top level, as a large report's lists are uniform."""
    return dict not in {type(v) for v in node}


def write_json(document: dict[str, Any], target: str) -> None:
    """Write ``document`` to ``target`` ('-' for stdout) atomically: a reader sees the old
    file or the whole new one, never half of it."""
    text = encode(document)
    if target == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    write_atomic(Path(target), text, option="--json")


