"""The JSON Schema of the spec format, from the pydantic models, made as strict as JSON Schema
can say what the loader checks, and with each property's documentation on the property itself
(where an editor shows it on completion), not only inside one branch of an ``anyOf``."""

from __future__ import annotations

import ast
import inspect
import itertools
from functools import lru_cache
from pathlib import Path
from typing import Any

from pydantic.json_schema import GenerateJsonSchema, JsonSchemaValue
from pydantic_core import core_schema

from impedtool import __version__
from impedtool.spec import models
from impedtool.spec.models import Spec


def spec_json_schema() -> dict[str, Any]:
    schema = Spec.model_json_schema(mode="validation", schema_generator=_DocumentedFields)
    _hoist(schema, schema.get("$defs", {}))
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        # A URI, as JSON Schema wants an $id (a tag: it names, it is not fetched).
        "$id": f"tag:impedtool,2026:spec-{__version__}",
        **schema,
    }


@lru_cache(maxsize=1)
def _attribute_docstrings() -> dict[str, dict[str, str]]:
    """Each model class's field docstrings (the string right after a field's annotation), by
    class name, from the models' source: what pydantic's ``use_attribute_docstrings`` reads."""
    tree = ast.parse(Path(models.__file__).read_text(encoding="utf-8"))
    out: dict[str, dict[str, str]] = {}
    for node in tree.body:
        if not isinstance(node, ast.ClassDef):
            continue
        docs: dict[str, str] = {}
        for field, after in itertools.pairwise(node.body):
            if (isinstance(field, ast.AnnAssign) and isinstance(field.target, ast.Name)
                    and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                    and isinstance(after.value.value, str)):
                docs[field.target.id] = inspect.cleandoc(after.value.value)
        out[node.name] = docs
    return out


class _DocumentedFields(GenerateJsonSchema):
    """pydantic's schema, with each field's docstring as its description (the nearest class
    in the model's MRO that documents it, as pydantic would)."""

    def model_schema(self, schema: core_schema.ModelSchema) -> JsonSchemaValue:
        json_schema = super().model_schema(schema)
        documented = _attribute_docstrings()
        for klass in reversed(schema["cls"].__mro__):
            if klass.__module__ != models.__name__:
                continue
            for name, text in documented.get(klass.__name__, {}).items():
                prop = json_schema.get("properties", {}).get(name)
                if isinstance(prop, dict):
                    prop["description"] = text
        return json_schema


def _flatten(any_of: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Nested ``anyOf`` branches (a quantity inside an optional), lifted one level."""
    out = []
    for branch in any_of:
        if set(branch) <= {"anyOf", "description", "x-unit"} and "anyOf" in branch:
            out.extend(_flatten(branch["anyOf"]))
        else:
            out.append(branch)
    return out


def _section_description(prop: dict[str, Any], defs: dict[str, Any]) -> str | None:
    """The first sentence of the model a section property refers to."""
    refs = [b["$ref"] for b in prop.get("anyOf", [prop]) if isinstance(b, dict) and "$ref" in b]
    if not refs:
        return None
    text = str(defs.get(refs[0].rsplit("/", 1)[-1], {}).get("description", "")).strip()
    return text.split(". ")[0].rstrip(".").replace("\n", " ") + "." if text else None


def _hoist(node: Any, defs: dict[str, Any]) -> None:
    """Below every ``properties``: a property's ``anyOf`` flattened, and the description of the
    quantity it takes moved onto the property (after the field's own documentation); a section
    takes its model's first sentence."""
    if isinstance(node, list):
        for item in node:
            _hoist(item, defs)
        return
    if not isinstance(node, dict):
        return
    for name, prop in (node.get("properties") or {}).items():
        if isinstance(prop, dict) and "description" not in prop:
            section = _section_description(prop, defs)
            if section is not None:
                prop["description"] = section
        if isinstance(prop, dict) and "anyOf" in prop:
            quantity = [b for b in prop["anyOf"] if isinstance(b, dict) and "x-unit" in b]
            quantity += [b["items"] for b in prop["anyOf"] if isinstance(b, dict)
                         and isinstance(b.get("items"), dict) and "x-unit" in b["items"]]
            prop["anyOf"] = _flatten(prop["anyOf"])
            if quantity:
                own = prop.get("description")
                text = quantity[0]["description"]
                prop["description"] = f"{own} ({text})" if own else text
                prop["x-unit"] = quantity[0]["x-unit"]
            elif "x-unit" in prop and "x-unit" not in str(prop.get("description")):
                prop["description"] = (f"{prop.get('description', name)} (SI unit "
                                       f"{prop['x-unit']}, or a string with units)")
        elif isinstance(prop, dict) and "description" not in prop and "$ref" not in prop:
            prop.setdefault("description", name.replace("_", " "))
    for value in node.values():
        _hoist(value, defs)
