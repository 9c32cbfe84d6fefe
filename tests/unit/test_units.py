"""The unit boundary's on-disk cache of pint's readings (impedtool.units._ParseCache)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from impedtool.units import KINDS, _ParseCache, _pint_parse, to_si
from tests.support import ROOT, SPECS

# What a process reports: whether pint was imported, and every spec value it read, in SI.
READ_SPECS = """\
import json, sys
from impedtool.spec.loader import load_spec
values = {}
for name in sys.argv[1:]:
    values[name] = repr(load_spec(name).spec)
print(json.dumps({"pint": "pint" in sys.modules, "specs": values}))
"""


def _read(folder, *specs):
    env = {**os.environ, "IMPEDTOOL_CACHE_DIR": str(folder)}
    run = subprocess.run([sys.executable, "-c", READ_SPECS, *map(str, specs)], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=120, check=True)
    return json.loads(run.stdout)


def test_a_warm_cache_reads_the_same_values_without_pint(tmp_path):
    # Every shipped spec read twice with one cache folder: the first run parses with pint and
    # writes the cache; the second reads every value from it and must not import pint, with
    # every validated field equal to the first run's (the models' repr, all fields in SI).
    specs = sorted(SPECS.glob("*.yaml"))
    cold = _read(tmp_path, *specs)
    warm = _read(tmp_path, *specs)
    assert cold["pint"] and not warm["pint"]
    assert warm["specs"] == cold["specs"]
    (written,) = tmp_path.glob("units-*-pint-*.json")
    assert oct(written.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@pytest.mark.parametrize("content", ["{not json", "[1, 2]", '{"1 N": [1, [], 0.0, false]}',
                                     '{"1 N": [1.0, [["[mass]", "1"]], 0.0, false]}',
                                     '{"1 N": [1.0, [], 0.0]}'])
def test_a_cache_file_not_as_written_is_ignored(tmp_path, monkeypatch, content):
    # A damaged or foreign file is not half-read: every text goes to pint again.
    monkeypatch.setenv("IMPEDTOOL_CACHE_DIR", str(tmp_path))
    cache = _ParseCache()
    cache.path().write_text(content)
    assert cache.get("1 N") == _pint_parse("1 N")
    assert cache.get("2.5 lbf/in").magnitude == pytest.approx(2.5 * 4.4482216152605 / 0.0254,
                                                              rel=1e-12)


def test_the_cache_keeps_readings_not_verdicts(tmp_path, monkeypatch):
    # A reading taken from the disk still goes through every check of to_si: the kind is
    # judged at each use, not cached with the text.
    from impedtool import units

    monkeypatch.setenv("IMPEDTOOL_CACHE_DIR", str(tmp_path))
    first = _ParseCache()
    for text in ("3 N/m", "1 N/m", "1 N"):  # the value, and the two kinds' SI units
        first.get(text)
    first.save()
    from_disk = _ParseCache()
    monkeypatch.setattr(units, "_CACHE", from_disk)
    units._parse.cache_clear()
    try:
        assert to_si("3 N/m", KINDS["stiffness"]) == 3.0
        with pytest.raises(ValueError, match="expected a force"):
            to_si("3 N/m", KINDS["force"])
        assert not from_disk._new  # both read from the file, none parsed again
    finally:
        units._parse.cache_clear()


def test_an_unwritable_cache_folder_is_no_error(tmp_path, monkeypatch):
    blocked = tmp_path / "file"
    blocked.write_text("")
    monkeypatch.setenv("IMPEDTOOL_CACHE_DIR", str(blocked / "cache"))
    cache = _ParseCache()
    assert cache.get("1 m").magnitude == 1.0
    cache.save()  # mkdir fails under a file: nothing written, nothing raised
    assert not (blocked / "cache").exists()


def test_an_empty_cache_dir_turns_the_cache_off(monkeypatch):
    monkeypatch.setenv("IMPEDTOOL_CACHE_DIR", "")
    assert _ParseCache().path() is None
