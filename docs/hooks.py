"""mkdocs hooks: pages generated from the code when the site is built, so they cannot drift.

- ``<!-- impedtool:spec-fields -->``: one table per section of the spec, from the JSON Schema
  (`impedtool schema`, itself from the pydantic models and their field docstrings);
- ``<!-- impedtool:rules -->``: every rule of `impedtool check`, from its module's docstring;
- ``<!-- impedtool:changelog -->``: CHANGELOG.md.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent


def _type(node: dict[str, Any]) -> str:
    """A field's type as a person reads it."""
    if "$ref" in node:
        name = node["$ref"].rsplit("/", 1)[1]
        return f"[{name}](#{name.lower()})"
    if "anyOf" in node:
        parts = [_type(n) for n in node["anyOf"] if n.get("type") != "null"]
        return " or ".join(dict.fromkeys(parts))
    if node.get("type") == "array":
        return f"list of {_type(node.get('items', {}))}"
    if "enum" in node:
        return " \\| ".join(f"`{v}`" for v in node["enum"])
    if "const" in node:
        return f"`{node['const']}`"
    kind = node.get("type")
    if kind == "object" and "additionalProperties" in node and isinstance(
            node["additionalProperties"], dict):
        return f"mapping of {_type(node['additionalProperties'])}"
    return {"string": "text or quantity", "number": "number", "integer": "integer",
            "boolean": "yes/no", "object": "mapping"}.get(str(kind), str(kind or "any"))


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _table(title: str, schema: dict[str, Any]) -> str:
    required = set(schema.get("required", ()))
    rows = [f"### {title}", ""]
    if schema.get("description"):
        rows += [_cell(schema["description"]), ""]
    rows += ["| field | type | required | what it is |", "| --- | --- | --- | --- |"]
    for name, prop in schema.get("properties", {}).items():
        rows.append(f"| `{name}` | {_type(prop)} | {'yes' if name in required else ''} | "
                    f"{_cell(prop.get('description', ''))} |")
    return "\n".join(rows) + "\n"


def spec_fields() -> str:
    from impedtool.spec.schema import spec_json_schema

    schema = spec_json_schema()
    out = [_table("The spec file", schema)]
    for name, definition in sorted(schema.get("$defs", {}).items()):
        out.append(f'<a id="{name.lower()}"></a>\n\n' + _table(name, definition))
    return "\n".join(out)


def rules() -> str:
    from impedtool.check.rules import RULES

    return "\n".join(f"## `{rule.id}` ({rule.severity})\n\n{literal_blocks(rule.doc)}\n"
                     for rule in RULES.values())


def literal_blocks(doc: str) -> str:
    """reStructuredText's literal blocks (a paragraph ending in ``::``, then an indented
    block) as fenced YAML blocks: the form the rule docstrings write their examples in."""
    out: list[str] = []
    inside = False
    for line in doc.splitlines():
        if inside and line.strip() and not line.startswith("    "):
            while out and not out[-1].strip():
                out.pop()
            out += ["```", ""]
            inside = False
        if inside:
            if line.strip() or out[-1] != "```yaml":
                out.append(line[4:])
            continue
        if line.rstrip().endswith("::"):
            out += [line.rstrip()[:-2].rstrip() + ":", "", "```yaml"]
            inside = True
            continue
        out.append(line)
    if inside:
        while out and not out[-1].strip():
            out.pop()
        out.append("```")
    return "\n".join(out)


GENERATED = {"<!-- impedtool:spec-fields -->": spec_fields, "<!-- impedtool:rules -->": rules,
             "<!-- impedtool:changelog -->": lambda: (ROOT / "CHANGELOG.md").read_text()}


def on_page_markdown(markdown: str, **_: Any) -> str:
    for marker, make in GENERATED.items():
        if marker in markdown:
            markdown = markdown.replace(marker, make())
    return markdown
