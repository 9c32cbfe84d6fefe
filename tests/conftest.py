"""Fixtures, and the Hypothesis profile: derandomised (the same examples every run, in CI and
at a desk) with a fixed example budget, and no deadline (a 2-core CI machine under load)."""

from __future__ import annotations

import os

# One BLAS thread per test process: pytest-xdist runs a worker per core, and a multithreaded
# BLAS in each (numpy's eigenvalue problems) oversubscribes the cores, which made the
# spectral-count tests 10 to 20 times slower. Set before numpy is first imported.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import pytest  # noqa: E402
from hypothesis import HealthCheck, settings
from typer.testing import CliRunner

from impedtool.cli import app
from tests.support import Run

settings.register_profile("impedtool", derandomize=True, max_examples=40, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("impedtool")


@pytest.fixture
def cli():
    """Run the CLI in-process; stdout and stderr apart."""
    runner = CliRunner()

    def run(*args: str) -> Run:
        result = runner.invoke(app, [str(a) for a in args], catch_exceptions=False)
        return Run(result.exit_code, result.stdout, result.stderr)

    return run
