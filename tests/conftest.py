"""Fixtures, and the Hypothesis profile: derandomised (the same examples every run, in CI and
at a desk) with a fixed example budget, and no deadline (a 2-core CI machine under load)."""

from __future__ import annotations

import pytest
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
