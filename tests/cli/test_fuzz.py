"""A seeded fuzz test: hundreds of mutants of the shipped specs through `check` and `derive`.
Every run must end in exit 0, 1 or 2 with parseable JSON and no traceback: a mutant is a
valid spec, a failing one, or bad input, never an internal error."""

from __future__ import annotations

import json
import random

import pytest

from tests.support import SPECS

HOSTILE = ["1" + "0" * 400, "-1", "0", "nan", ".inf", "'1e-400 N/m'", "'\u22121 N/m'", "'1,5'",
           "'10**10**10 m'", "017", "1:30", "[]", "{}", "null", "''", "'3 kg'", "'45 deg'",
           "'1 N/m/rad'", "yes", "'x' * 3", "&a 1", "*a", "1e308", "-1e-308", "'0 N'",
           "{stiffness: 1}", "[[[[[[]]]]]]", "'\\t'", "~", "!!python/object:os.system ''"]
N_MUTANTS = 240


def _mutate(text: str, rng: random.Random) -> str:
    lines = text.splitlines()
    for _ in range(rng.randint(1, 3)):
        i = rng.randrange(len(lines))
        kind = rng.randrange(6)
        line = lines[i]
        if kind == 0 and ":" in line:  # a value replaced by a hostile one
            key, _, _ = line.partition(":")
            lines[i] = f"{key}: {rng.choice(HOSTILE)}"
        elif kind == 1:
            del lines[i]
            if not lines:
                lines = ["name: x"]
        elif kind == 2:
            lines.insert(i, line)
        elif kind == 3:
            cut = rng.randrange(len(line) + 1)
            lines[i] = line[:cut] + rng.choice(["{", "}", "[", ":", "'", '"', "#", "&", "*", "!"]) \
                + line[cut:]
        elif kind == 4:  # a number scaled by a large or tiny factor, or its sign flipped
            lines[i] = line.replace("0.", rng.choice(["-0.", "1e300*", "0.000000000"]), 1)
        else:
            lines[i] = "  " * rng.randint(0, 3) + line.strip()
    return "\n".join(lines) + "\n"


@pytest.mark.slow
def test_mutants_never_crash_check_or_derive(cli, tmp_path):
    rng = random.Random(20261213)
    sources = sorted(p for p in SPECS.glob("*.yaml"))
    for n in range(N_MUTANTS):
        source = sources[n % len(sources)]
        (tmp_path / f"m{n:03d}_{source.name}").write_text(_mutate(source.read_text(), rng))
    run = cli("check", tmp_path, "--format", "json")
    assert run.exit_code in (0, 1, 2), run.stderr
    report = json.loads(run.stdout)
    assert len(report["files"]) == N_MUTANTS
    assert not [p for p in report["problems"] if p["rule"] == "internal-error"]
    for path in sorted(tmp_path.glob("m*.yaml"))[::8]:
        derived = cli("derive", path, "--json", "-")
        assert derived.exit_code in (0, 1, 2), (path.read_text(), derived.stderr)
        assert "Traceback" not in derived.stderr and "internal error" not in derived.stderr
        if derived.exit_code != 2:
            json.loads(derived.stdout)


@pytest.mark.slow
def test_robot_spec_mutants_never_crash_check(cli, tmp_path):
    # The robot pipeline (model loading, poses, the workspace's loops) under the same mutations,
    # with the models beside the mutants so that their paths resolve; three poses keep it short.
    import shutil

    shutil.copytree(SPECS / "robots", tmp_path / "robots")
    text = (SPECS / "iiwa_peg_workspace.yaml").read_text()
    head, tail = text.split("    configurations:\n")
    base = (head.replace("nominal: 7", "nominal: 1") + "    configurations:\n"
            + "\n".join(tail.splitlines()[:3]) + "\n")
    rng = random.Random(20261217)
    for n in range(40):
        (tmp_path / f"r{n:03d}.yaml").write_text(_mutate(base, rng))
    run = cli("check", tmp_path, "--format", "json")
    assert run.exit_code in (0, 1, 2), run.stderr
    report = json.loads(run.stdout)
    assert len(report["files"]) == 40
    assert not [p for p in report["problems"] if p["rule"] == "internal-error"]
