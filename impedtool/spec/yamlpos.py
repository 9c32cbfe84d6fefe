"""Safe YAML loading that keeps the line and column of every key and value.

PyYAML's composer gives nodes with marks; this module turns the node tree into
plain Python data while recording, for each key path, where its key and its
value stand. Aliases are followed with an expansion budget, so that an alias
bomb ("billion laughs") is refused after a bounded amount of work, and files
above a size limit are refused before parsing.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from impedtool.errors import SpecError, SpecProblem

MAX_FILE_BYTES = 1_000_000
"""Spec files are small; anything larger is refused unread."""
MAX_NODES = 100_000
"""How many nodes a document may expand to, aliases followed."""

KeyPath = tuple[str | int, ...]

# libyaml's parser is several times faster and keeps marks just the same.
_Loader: type[yaml.SafeLoader] = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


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

    def build(self, node: yaml.Node, path: KeyPath) -> Any:
        self.budget -= 1
        if self.budget < 0:
            raise _problem(self.file, _mark(node), "",
                           f"document expands to more than {MAX_NODES} nodes "
                           "(aliases nested too deeply?); refused")
        self.positions.values.setdefault(path, _mark(node))
        if isinstance(node, yaml.MappingNode):
            result: dict[str, Any] = {}
            for key_node, value_node in node.value:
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
                result[key] = self.build(value_node, (*path, key))
            return result
        if isinstance(node, yaml.SequenceNode):
            return [self.build(item, (*path, i)) for i, item in enumerate(node.value)]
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
    p = Path(path)
    try:
        size = p.stat().st_size
    except FileNotFoundError:
        raise _problem(file, Mark(1, 1), "", "file not found", rule="read") from None
    except OSError as exc:
        raise _problem(file, Mark(1, 1), "", f"cannot read: {exc.strerror}", rule="read") from None
    if p.is_dir():
        raise _problem(file, Mark(1, 1), "", "is a directory, expected a YAML file", rule="read")
    if size > MAX_FILE_BYTES:
        raise _problem(file, Mark(1, 1), "",
                       f"file is {size} bytes; spec files above {MAX_FILE_BYTES} are refused", rule="read")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise _problem(file, Mark(1, 1), "", f"not UTF-8 text ({exc.reason})", rule="read") from None
    except OSError as exc:
        raise _problem(file, Mark(1, 1), "", f"cannot read: {exc.strerror}", rule="read") from None
    return parse_yaml(text, file)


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
