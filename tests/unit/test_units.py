"""The unit boundary: pint reads every quantity text (one registry, pint's own definition cache
only), and impedtool writes nothing of its own under the user's home or cache folders."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from impedtool.core.units import KINDS, to_si
from tests.support import ROOT, SPECS


@pytest.mark.parametrize(("text", "kind", "expected"), [
    # Conversion factors from NIST SP 811 (lbf = 4.4482216152605 N, in = 0.0254 m exactly).
    ("50 lbf/in", "stiffness", 50 * 4.4482216152605 / 0.0254),
    ("0.62 N/cm", "stiffness", 62.0),
    ("1.26 Nt-sec/cm", "damping", 126.0),
    ("45 deg", "angle", 0.7853981633974483),
    ("30 ms", "time", 0.03),
    ("3 kg*m^2", "rot_inertia", 3.0),
])
def test_a_quantity_text_reads_as_its_si_value(text, kind, expected):
    assert to_si(text, KINDS[kind]) == pytest.approx(expected, rel=1e-12)


def test_a_reading_is_judged_for_its_kind_at_each_use():
    assert to_si("3 N/m", KINDS["stiffness"]) == 3.0
    with pytest.raises(ValueError, match="expected a force"):
        to_si("3 N/m", KINDS["force"])


def test_derive_and_check_write_nothing_of_impedtools_under_home(tmp_path):
    # A fresh home and cache folder: the commands may leave pint's own cache of its parsed
    # definitions (pint/ under the cache folder), and nothing else.
    home = tmp_path / "home"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "XDG_CACHE_HOME"}
    env["HOME"] = str(home)
    spec = SPECS / "planar_insertion.yaml"
    for command in (["derive", str(spec)], ["check", str(spec)]):
        subprocess.run([sys.executable, "-m", "impedtool", *command], cwd=ROOT, env=env,
                       capture_output=True, timeout=120, check=True)
    written = sorted(str(p.relative_to(home)) for p in home.rglob("*") if p.is_file())
    assert all(p.startswith(".cache/pint/") for p in written), written


def test_pints_optional_packages_are_hidden_from_its_import_and_only_from_it():
    # A fresh process: pint loads without dask, babel or scipy (about 0.15 s of every start),
    # the quantity is still parsed, and each installed one imports as usual afterwards
    # (Monte-Carlo's --scheduler, the sampled analyses; scipy is always installed).
    code = (
        "import importlib, importlib.util, sys\n"
        "from impedtool.core.units import KINDS, PINT_OPTIONAL, to_si\n"
        # 1 lbf = 4.4482216152605 N and 1 in = 0.0254 m exactly (NIST SP 811).
        "k = to_si('50 lbf/in', KINDS['stiffness'])\n"
        "assert abs(k - 50 * 4.4482216152605 / 0.0254) <= 1e-12 * k, k\n"
        "import pint.compat\n"
        "assert not set(PINT_OPTIONAL) & set(sys.modules), sys.modules.keys()\n"
        "assert not pint.compat.HAS_DASK and not pint.compat.HAS_BABEL\n"
        "installed = [n for n in PINT_OPTIONAL if importlib.util.find_spec(n) is not None]\n"
        "print(' '.join(importlib.import_module(n).__name__ for n in installed))\n")
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "scipy" in run.stdout.split()
