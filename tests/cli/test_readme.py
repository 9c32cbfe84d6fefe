"""Every YAML block of the README and of the docs site is what it says: a whole spec passes
`derive` and `check`; a spec fragment loads when given a name (and, where it needs them, the
models it refers to). Every check rule's examples, from its docstring (the rules page), pass
and fail that rule."""

from __future__ import annotations

import re
import shutil
import sys

import pytest
import yaml

from tests.support import ROOT, SPECS

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
BLOCKS = [(page, block) for page in PAGES
          for block in re.findall(r"```yaml\n(.*?)```", page.read_text(), flags=re.S)]
ARM = ("manipulator:\n  delay: 0.09 s\n  axes: {translational: {inertia: 10 kg, damping: 600 N*s/m,"
       " stiffness: 8000 N/m}}\n")


def _spec_blocks() -> list[tuple[str, str]]:
    out = []
    for page, block in BLOCKS:
        text = "\n".join(line[2:] if line.startswith("  ") and block.startswith("  ") else line
                         for line in block.splitlines()) + "\n"
        data = yaml.safe_load(text)
        if isinstance(data, dict) and not {"tool", "uses", "run", "repos", "jobs"} & set(data):
            out.append((str(page.relative_to(ROOT)), text))
    return out


def test_the_pages_have_spec_blocks():
    pages = {page for page, _ in _spec_blocks()}
    assert "README.md" in pages and "docs/spec.md" in pages


@pytest.mark.parametrize(("page", "block"), _spec_blocks(),
                         ids=lambda b: b.split(":")[0] if "\n" in b else b)
def test_every_spec_block_loads_and_a_whole_spec_passes(cli, tmp_path, page, block):
    shutil.copytree(SPECS / "robots", tmp_path / "robots")  # the robot sections name them
    spec = tmp_path / "readme.yaml"
    if block.startswith("name:"):
        spec.write_text(block)
        assert cli("derive", spec).exit_code == 0, page
        run = cli("check", spec)
        assert run.exit_code == 0, (page, run.stdout)
        return
    text = "name: readme-fragment\n" + block
    if "manipulator:" not in block:
        text += ARM
    spec.write_text(text)
    run = cli("derive", spec)
    assert run.exit_code in (0, 1), (page, run.stderr)  # loads: no schema or syntax error


def _merged(base: dict, change: dict) -> dict:
    out = dict(base)
    for key, value in change.items():
        out[key] = (_merged(out[key], value) if isinstance(value, dict)
                    and isinstance(out.get(key), dict) else value)
    return out


def _rule_examples() -> list[tuple[str, str, str]]:
    """(rule id, passing spec text, failing spec text): a Fails example is the Passes example
    with its sections changed as written (a merge), unless it changes nothing in YAML (a
    comment), where it is the whole text."""
    sys.path.insert(0, str(ROOT / "docs"))
    try:
        from hooks import literal_blocks
    finally:
        sys.path.pop(0)
    from impedtool.check.rules import RULES

    out = []
    for rule in RULES.values():
        blocks = re.findall(r"(Passes|Fails)[^\n]*:\n\n```yaml\n(.*?)```", literal_blocks(rule.doc),
                            flags=re.S)
        passes = [b for kind, b in blocks if kind == "Passes"]
        fails = [b for kind, b in blocks if kind == "Fails"]
        assert len(passes) == 1 and fails, rule.id
        base = yaml.safe_load(passes[0])
        for fail in fails:
            change = yaml.safe_load(fail)
            failing = fail if change == base or "# impedtool:" in fail else yaml.safe_dump(
                _merged(base, change), sort_keys=False)
            out.append((rule.id, passes[0], failing))
    return out


@pytest.mark.parametrize(("rule", "passing", "failing"), _rule_examples(),
                         ids=lambda v: v if "\n" not in v else "")
def test_every_rule_example_passes_and_fails_that_rule(cli, tmp_path, rule, passing, failing):
    # Written beside a copy of the shipped measurements and robots, which the evidence and
    # workspace rules' examples name.
    shutil.copytree(SPECS / "measurements", tmp_path / "measurements")
    shutil.copytree(SPECS / "robots", tmp_path / "robots")
    for text, expected in ((passing, 0), (failing, 1)):
        spec = tmp_path / "example.yaml"
        spec.write_text("name: rule-example\n" + text)
        run = cli("check", spec, "--format", "json")
        found = {p["rule"] for p in run.json()["problems"]} if run.stdout.strip() else set()
        assert (rule in found) == (expected == 1), (rule, expected, run.stdout, text)
