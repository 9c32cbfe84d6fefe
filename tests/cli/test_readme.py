"""Every YAML block of the README is what it says: a whole spec passes `derive` and `check`;
a spec fragment loads when given a name (and, where it needs them, the models it refers to)."""

from __future__ import annotations

import re

import pytest
import yaml

from tests.support import ROOT

BLOCKS = re.findall(r"```yaml\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
ARM = ("manipulator:\n  delay: 0.09 s\n  axes: {translational: {inertia: 10 kg, damping: 600 N*s/m,"
       " stiffness: 8000 N/m}}\n")


def _spec_blocks() -> list[str]:
    out = []
    for block in BLOCKS:
        text = "\n".join(line[2:] if line.startswith("  ") and block.startswith("  ") else line
                         for line in block.splitlines()) + "\n"
        data = yaml.safe_load(text)
        if isinstance(data, dict) and not {"tool", "uses", "run"} & set(data):
            out.append(text)
    return out


def test_the_readme_has_spec_blocks():
    assert len(_spec_blocks()) >= 3


@pytest.mark.parametrize("block", _spec_blocks(), ids=lambda b: b.split(":")[0])
def test_every_readme_spec_block_loads_and_a_whole_spec_passes(cli, tmp_path, block):
    spec = tmp_path / "readme.yaml"
    if block.startswith("name:"):
        spec.write_text(block)
        assert cli("derive", spec).exit_code == 0
        run = cli("check", spec)
        assert run.exit_code == 0, run.stdout
        return
    text = "name: readme-fragment\n" + block
    if "manipulator:" not in block:
        text += ARM
    spec.write_text(text)
    run = cli("derive", spec)
    assert run.exit_code in (0, 1), run.stderr  # loads: no schema or syntax error (exit 2)
