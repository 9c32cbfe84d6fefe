"""The architecture, checked: dependencies run one way, results are typed records, and the JSON
report is generated from them by the rules of `impedtool.core.jsonfields`."""

from __future__ import annotations

import ast
import dataclasses
import typing
from pathlib import Path

import pytest

import impedtool
from impedtool.core.jsonfields import figure_data, flattened, omitted_when_none
from impedtool.report.json_report import jsonable

PACKAGE = Path(impedtool.__file__).resolve().parent
"""The installed package (with the editable install of the README, the checkout's `impedtool/`)."""
LAYERS = ("core", "spec", "data", "analysis", "evaluation", "report", "check", "commands", "cli")
"""impedtool's packages, lowest first: a module imports from its own package and those below
it, never above. core: records, errors, files, units, JSON rules; spec and data: the input
boundary; analysis: the pure analyses on records; evaluation: a loaded spec judged by them
(what the commands and check share); report: text, JSON and figures; check: the CI gate;
commands: options, run and rendering; cli: the command line."""
NO_CONSOLE = ("core", "spec", "data", "analysis", "evaluation", "check")
"""Layers that print nothing: no typer or rich."""


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


def _layer(module_path: Path) -> str:
    first = module_path.relative_to(PACKAGE).parts[0]
    return first.removesuffix(".py")


MODULES = sorted(p for p in PACKAGE.rglob("*.py") if _layer(p) not in ("__init__", "__main__"))


def test_every_module_is_in_a_layer():
    assert {_layer(p) for p in MODULES} == set(LAYERS)


def _above(layer: str, imported: set[str]) -> set[str]:
    """The imports of impedtool's own modules that lie above ``layer``."""
    return {m for m in imported if m.startswith("impedtool.") and m != "impedtool.__version__"
            and LAYERS.index(m.split(".")[1]) > LAYERS.index(layer)}


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_a_module_imports_nothing_above_its_layer(path):
    above = _above(_layer(path), _imports(path))
    assert not above, f"{path.relative_to(PACKAGE)} imports from above its layer: {above}"
    if _layer(path) in NO_CONSOLE:
        assert not {m for m in _imports(path) if m.split(".")[0] in ("typer", "rich")}, path


def test_the_contract_sees_an_upward_import():
    imported = {"impedtool.commands.stability", "impedtool.spec", "impedtool.check.context"}
    assert _above("check", imported) == {"impedtool.commands.stability"}


def test_spec_models_need_no_type_ignore():
    assert "type: ignore" not in (PACKAGE / "spec" / "models.py").read_text()


@pytest.mark.parametrize("module", ["derive", "stability", "verify", "export", "simulate", "rank"])
def test_every_command_result_is_made_of_records(module):
    import importlib

    from impedtool.core.result import CommandResult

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
    passed: bool
    inner: _Inner = flattened()
    maybe: float | None = omitted_when_none()
    present: float | None = None
    arrays: object = figure_data()


def test_json_follows_the_field_rules():
    record = _Outer(True, _Inner(1.0, float("inf")), None, None, object())
    assert jsonable(record) == {"pass": True, "a": 1.0, "b": "inf", "present": None}
    assert jsonable(_Outer(False, _Inner(0.0, 0.0), 2.0))["maybe"] == 2.0
