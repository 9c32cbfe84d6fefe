"""Safe YAML loading that keeps the line and column of every key and value.

PyYAML's composer gives nodes with marks; this module turns the node tree into
plain Python data while recording, for each key path, where its key and its
value stand. Aliases are followed with an expansion budget, so that an alias
bomb ("billion laughs") is refused after a bounded amount of work, and files
above a size limit are refused before parsing.
"""

from __future__ import annotations

import math
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from impedtool.core.errors import SpecError, SpecProblem

MAX_FILE_BYTES = 1_000_000
"""Spec files are small; anything larger is refused unread."""
MAX_NODES = 100_000
"""How many nodes a document may expand to, aliases followed."""

KeyPath = tuple[str | int, ...]

MAX_DEPTH = 64
"""How deeply mappings and lists may nest (deeper is refused, not a RecursionError)."""

# libyaml's parser is several times faster and keeps marks just the same.
_Base: type[yaml.SafeLoader] = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _Loader(_Base):  # type: ignore[valid-type,misc]
    """Safe loading with YAML 1.2's core schema for numbers and booleans: ``1e5`` is a number,
    ``017`` and ``1:30`` stay strings (YAML 1.1 reads them as octal 15 and sexagesimal 90; the
    quantity reader then refuses them with their value), ``yes``/``on`` stay strings."""


_CORE = {
    "tag:yaml.org,2002:bool": r"^(?:true|True|TRUE|false|False|FALSE)$",
    "tag:yaml.org,2002:int": r"^(?:[-+]?[1-9][0-9]*|[-+]?0|0o[0-7]+|0x[0-9a-fA-F]+)$",
    "tag:yaml.org,2002:float": (r"^(?:[-+]?(?:\.[0-9]+|(?:0|[1-9][0-9]*)(?:\.[0-9]*)?)"
                                r"(?:[eE][-+]?[0-9]+)?"
                                r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"),
}
_Loader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers
            if tag not in _CORE]
    for first, resolvers in _Base.yaml_implicit_resolvers.items()}
for _tag, _pattern in _CORE.items():
    _Loader.add_implicit_resolver(_tag, re.compile(_pattern), list("-+0123456789.tTfFo"))


def _construct_core_int(loader: Any, node: yaml.ScalarNode) -> int:
    text = str(node.value)
    if text.startswith("0o"):
        return int(text[2:], 8)
    if text.startswith("0x"):
        return int(text[2:], 16)
    return int(text)


def _construct_core_float(loader: Any, node: yaml.ScalarNode) -> float:
    text = str(node.value).lower()
    if text.endswith(".inf"):
        return -math.inf if text.startswith("-") else math.inf
    if text.endswith(".nan"):
        return math.nan
    return float(text)


_Loader.add_constructor("tag:yaml.org,2002:int", _construct_core_int)
_Loader.add_constructor("tag:yaml.org,2002:float", _construct_core_float)


@dataclass(frozen=True)
class Mark:
    """A 1-based line and column in a file."""

    line: int
    column: int


@dataclass
class Positions:
    """Where each key path's value (and, for mapping entries, its key) stands."""

    values: dict[KeyPath, Mark] = field(default_factory=dict)
    keys: dict[KeyPath, Mark] = field(default_factory=dict)

    def of_value(self, path: KeyPath) -> Mark:
        """The value's position, or the nearest enclosing one that is known."""
        for cut in range(len(path), -1, -1):
            mark = self.values.get(path[:cut])
            if mark is not None:
                return mark
        return Mark(1, 1)

    def of_key(self, path: KeyPath) -> Mark:
        return self.keys.get(path) or self.of_value(path)


@dataclass
class LoadedYaml:
    """A parsed YAML document with the positions of its parts."""

    file: str
    data: Any
    positions: Positions


def _problem(file: str, mark: Mark, path: str, text: str, rule: str = "parse") -> SpecError:
    return SpecError([SpecProblem(file, mark.line, mark.column, path, text, rule)])


def _mark(node: yaml.Node) -> Mark:
    return Mark(node.start_mark.line + 1, node.start_mark.column + 1)


def dotted(path: KeyPath) -> str:
    """``('impedance', 'z', 'stiffness')`` -> ``impedance.z.stiffness``; list items as ``[i]``."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + part
    return out


class _Builder:
    def __init__(self, file: str, loader: Any) -> None:
        self.file = file
        self.loader = loader
        self.positions = Positions()
        self.budget = MAX_NODES

    def build(self, node: yaml.Node, path: KeyPath, depth: int = 0) -> Any:
        self.budget -= 1
        if self.budget < 0:
            raise _problem(self.file, _mark(node), "",
                           f"document expands to more than {MAX_NODES} nodes "
                           "(aliases nested too deeply?); refused")
        if depth > MAX_DEPTH:
            raise _problem(self.file, _mark(node), dotted(path),
                           f"nested more than {MAX_DEPTH} levels deep; refused")
        self.positions.values.setdefault(path, _mark(node))
        if isinstance(node, yaml.MappingNode):
            result: dict[str, Any] = {}
            merged: dict[str, Any] = {}
            for key_node, value_node in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    # '<<: *defaults' (or a list of them): keys the mapping does not set itself.
                    sources = (value_node.value if isinstance(value_node, yaml.SequenceNode)
                               else [value_node])
                    for source in sources:
                        if not isinstance(source, yaml.MappingNode):
                            raise _problem(self.file, _mark(source), dotted(path),
                                           "expected a mapping (or a list of them) to merge "
                                           "with '<<'")
                        for k, v in self.build(source, path, depth + 1).items():
                            merged.setdefault(k, v)
                    continue
                if not isinstance(key_node, yaml.ScalarNode):
                    raise _problem(self.file, _mark(key_node), dotted(path),
                                   "expected a plain key, got a mapping or list as key")
                key = self.loader.construct_object(key_node)
                if not isinstance(key, str):
                    key = str(key) if not isinstance(key, bool) else key_node.value
                if key in result:
                    raise _problem(self.file, _mark(key_node), dotted((*path, key)),
                                   f"duplicate key '{key}'")
                self.positions.keys[(*path, key)] = _mark(key_node)
                self.positions.values[(*path, key)] = _mark(value_node)
                result[key] = self.build(value_node, (*path, key), depth + 1)
            return {**{k: v for k, v in merged.items() if k not in result}, **result}
        if isinstance(node, yaml.SequenceNode):
            return [self.build(item, (*path, i), depth + 1) for i, item in enumerate(node.value)]
        return self.loader.construct_object(node)


def load_yaml(path: str | Path) -> LoadedYaml:
    """Read one YAML document safely, keeping positions.

    Raises
    ------
    SpecError
        For a missing, unreadable, oversized, empty or unparsable file, or a
        file with more than one document.
    """
    file = str(path)
    try:
        raw = read_regular_file(Path(path), MAX_FILE_BYTES)
    except FileReadError as exc:
        raise _problem(file, Mark(1, 1), "", exc.problem, rule="read") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise _problem(file, Mark(1, 1), "", f"not UTF-8 text ({exc.reason})", rule="read") from None
    return parse_yaml(text, file)


class FileReadError(Exception):
    """A file that is not there, not a regular file, too large or unreadable."""

    def __init__(self, problem: str) -> None:
        super().__init__(problem)
        self.problem = problem


def read_regular_file(path: Path, limit: int) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes.

    A FIFO, a device (``/dev/zero``), a socket or a directory is refused before it is opened
    for reading, and at most ``limit + 1`` bytes are read, whatever ``st_size`` says.
    """
    try:
        st = path.stat()
    except FileNotFoundError:
        raise FileReadError("file not found") from None
    except OSError as exc:
        raise FileReadError(f"cannot read: {exc.strerror}") from None
    if stat.S_ISDIR(st.st_mode):
        raise FileReadError("is a directory, expected a file")
    if not stat.S_ISREG(st.st_mode):
        raise FileReadError("is not a regular file (a pipe, device or socket); refused")
    if st.st_size > limit:
        raise FileReadError(f"file is {st.st_size} bytes; files above {limit} are refused")
    try:
        with path.open("rb") as handle:
            data = handle.read(limit + 1)
    except OSError as exc:
        raise FileReadError(f"cannot read: {exc.strerror}") from None
    if len(data) > limit:
        raise FileReadError(f"file is over {limit} bytes; refused")
    return data


def parse_yaml(text: str, file: str = "<string>") -> LoadedYaml:
    """Parse YAML text as :func:`load_yaml` does a file."""
    loader = _Loader(text)
    try:
        if not loader.check_node():
            raise _problem(file, Mark(1, 1), "", "file is empty, expected a YAML mapping")
        root = loader.get_node()
        if loader.check_node():
            extra = loader.get_node()
            raise _problem(file, _mark(extra) if extra else Mark(1, 1), "",
                           "more than one YAML document; expected one spec per file")
        if root is None:
            raise _problem(file, Mark(1, 1), "", "file is empty, expected a YAML mapping")
        builder = _Builder(file, loader)
        data = builder.build(root, ())
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = Mark(mark.line + 1, mark.column + 1) if mark else Mark(1, 1)
        raise _problem(file, where, "", f"YAML syntax error: {exc.problem or exc.context}") from None
    except yaml.YAMLError as exc:
        raise _problem(file, Mark(1, 1), "", f"YAML error: {exc}") from None
    finally:
        loader.dispose()
    return LoadedYaml(file, data, builder.positions)
