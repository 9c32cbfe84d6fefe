"""The unit boundary's on-disk cache of pint's readings (impedtool.units._UnitCache), and
the number-times-reading path it serves, against pint reading each text whole."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from impedtool.units import KINDS, _parse, _pint_parse, _UnitCache, to_si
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
    """Read specs in a new process with the cache in ``folder`` ('' turns it off)."""
    env = {**os.environ, "IMPEDTOOL_CACHE_DIR": str(folder)}
    run = subprocess.run([sys.executable, "-c", READ_SPECS, *map(str, specs)], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=120, check=True)
    return json.loads(run.stdout)


def test_a_warm_cache_reads_the_same_values_without_pint(tmp_path):
    # Every shipped spec read twice with one cache folder, and once with the cache off: the
    # first run parses with pint and writes the cache; the second reads every unit from it and
    # must not import pint, with every validated field equal to the other runs' (the models'
    # repr, all fields in SI).
    specs = sorted(SPECS.glob("*.yaml"))
    cold = _read(tmp_path, *specs)
    warm = _read(tmp_path, *specs)
    off = _read("", *specs)
    assert cold["pint"] and off["pint"] and not warm["pint"]
    assert warm["specs"] == cold["specs"] == off["specs"]
    (written,) = tmp_path.glob("units-*-pint-*.json")
    assert oct(written.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


UNITS = ["N/m", "N/cm", "lbf/in", "N*s/m", "Nt*sec/cm", "mm", "cm", "mm/s", "deg", "rad",
         "kg", "g", "kg*m^2", "kg*m**2", "N*m/rad", "N m s/rad", "N*m*s/rad", "Hz", "ms", "lbf",
         "in", "ft", "mN", "kN/m", "deg/s", "m/s^2", "m/s/s", "g*cm^2", "ozf*in", "percent",
         "inch", "minute", "arcmin"]


def test_a_number_times_the_units_reading_is_pints_reading_to_the_last_bit():
    # The path that lets a warm run skip pint: a plain number and unit is read as the number
    # times the unit's reading at 1. Against pint reading each text whole, over 3000 texts
    # (integers, decimals, exponents, signs, no space): magnitudes equal with ==, dimensions
    # and angle powers identical.
    import random

    random.seed(15)
    for unit in UNITS:
        for _ in range(90):
            kind = random.randrange(5)
            number = (str(random.randint(0, 10**6)) if kind == 0 else
                      f"{random.uniform(-1e4, 1e4)!r}" if kind == 1 else
                      f"{random.uniform(0, 9):.3f}e{random.randint(-12, 12)}" if kind == 2 else
                      f"{random.uniform(0, 100):.2f}" if kind == 3 else
                      f"-{random.uniform(0, 1):.6g}")
            text = f"{number}{random.choice([' ', '  ', ''])}{unit}"
            ours, pints = _parse(text), _pint_parse(text)
            assert ours == pints, text


@pytest.mark.parametrize("text", ["20 degC", "2*3 N", "5 m + 3 cm", "3 1/s", "(2) m",
                                  "2 N/(m*s)", "1e5", "0.3", "  7  "])
def test_other_texts_are_read_by_pint_whole(text):
    # Offset units, arithmetic, and forms outside the plain pattern give pint's own reading;
    # plain numbers need no pint at all.
    assert _parse(text) == _pint_parse(text)


def test_an_offset_unit_is_not_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("IMPEDTOOL_CACHE_DIR", str(tmp_path))
    cache = _UnitCache()
    assert cache.reading("degC") is None
    assert cache.reading("N/m") is not None
    cache.save()
    assert list(json.loads(cache.path().read_text())) == ["N/m"]


@pytest.mark.parametrize("content", ["{not json", "[1, 2]", '{"N": [1, [], 0.0]}',
                                     '{"N": [1.0, [["[mass]", "1"]], 0.0]}',
                                     '{"N": [1.0, []]}'])
def test_a_cache_file_not_as_written_is_ignored(tmp_path, monkeypatch, content):
    # A damaged or foreign file is not half-read: every unit goes to pint again.
    monkeypatch.setenv("IMPEDTOOL_CACHE_DIR", str(tmp_path))
    cache = _UnitCache()
    cache.path().write_text(content)
    assert cache.reading("N") == _pint_parse("1 N")
    assert cache.reading("lbf/in").magnitude == pytest.approx(4.4482216152605 / 0.0254,
                                                              rel=1e-12)


def test_the_cache_keeps_readings_not_verdicts(tmp_path, monkeypatch):
    # A reading taken from the disk still goes through every check of to_si: the kind is
    # judged at each use, not cached with the unit.
    from impedtool import units

    monkeypatch.setenv("IMPEDTOOL_CACHE_DIR", str(tmp_path))
    first = _UnitCache()
    for unit in ("N/m", "N"):  # the value's unit, and the other kind's SI unit
        first.reading(unit)
    first.save()
    from_disk = _UnitCache()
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
    cache = _UnitCache()
    assert cache.reading("m").magnitude == 1.0
    cache.save()  # mkdir fails under a file: nothing written, nothing raised
    assert not (blocked / "cache").exists()


def test_an_empty_cache_dir_turns_the_cache_off(monkeypatch):
    monkeypatch.setenv("IMPEDTOOL_CACHE_DIR", "")
    assert _UnitCache().path() is None
