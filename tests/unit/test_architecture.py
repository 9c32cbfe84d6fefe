"""The architecture, checked: dependencies run one way, results are typed records, and the JSON
report is generated from them by the rules of `impedtool.jsonfields`."""

from __future__ import annotations

import ast
import dataclasses
import typing
from pathlib import Path

import pytest

from impedtool.jsonfields import figure_data, flattened, omitted_when_none, renamed
from impedtool.report.json_report import jsonable

PACKAGE = Path(__file__).resolve().parents[2] / "impedtool"
ANALYSES = ["requirements.py", "stability", "identification.py", "insertion.py", "ranking.py",
            "export.py", "verification.py", "parallel.py"]
BOTTOM = ["records.py", "jsonfields.py", "errors.py", "units.py", "files.py"]
INPUT = ["spec", "data"]
UPPER = ("impedtool.cli", "impedtool.commands", "impedtool.check", "impedtool.report")


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


def _files(names: list[str]) -> list[Path]:
    files = []
    for name in names:
        p = PACKAGE / name
        files.extend(sorted(p.rglob("*.py")) if p.is_dir() else [p])
    return files


@pytest.mark.parametrize("path", _files(ANALYSES + INPUT + BOTTOM), ids=lambda p: p.name)
def test_lower_layers_import_nothing_above_them(path):
    imported = _imports(path)
    assert not {m for m in imported if m.split(".")[0] in ("typer", "rich")}, path
    assert not {m for m in imported if m.startswith(UPPER)}, path


@pytest.mark.parametrize("path", _files(INPUT + BOTTOM), ids=lambda p: p.name)
def test_spec_data_and_records_do_not_import_the_analyses(path):
    analyses = tuple("impedtool." + n.removesuffix(".py") for n in ANALYSES)
    assert not {m for m in _imports(path) if m.startswith(analyses)}, path


def test_spec_models_need_no_type_ignore():
    assert "type: ignore" not in (PACKAGE / "spec" / "models.py").read_text()


@pytest.mark.parametrize("module", ["derive", "stability", "verify", "export", "simulate", "rank"])
def test_every_command_result_is_made_of_records(module):
    import importlib

    from impedtool.commands.result import CommandResult

    command = importlib.import_module(f"impedtool.commands.{module}")
    aliases = [v for v in vars(command).values() if typing.get_origin(v) is CommandResult]
    assert len(aliases) == 1
    for part in typing.get_args(aliases[0]):
        for cls in typing.get_args(part) or (part,):
            assert dataclasses.is_dataclass(cls), (module, cls)


@dataclasses.dataclass(frozen=True)
class _Inner:
    a: float
    b: float


@dataclasses.dataclass(frozen=True)
class _Outer:
    passed: bool = renamed("pass")
    inner: _Inner = flattened()
    maybe: float | None = omitted_when_none()
    present: float | None = None
    arrays: object = figure_data()


def test_json_follows_the_field_rules():
    record = _Outer(True, _Inner(1.0, float("inf")), None, None, object())
    assert jsonable(record) == {"pass": True, "a": 1.0, "b": "inf", "present": None}
    assert jsonable(_Outer(False, _Inner(0.0, 0.0), 2.0))["maybe"] == 2.0
