"""The command line: parse options, call one command function, render, choose the exit code.

Exit codes: 0 every requirement met; 1 a requirement failed; 2 bad input or usage;
3 an internal error (a bug: please report it with the output of ``--debug``).
Heavy modules (numpy, scipy, pint, pydantic, matplotlib) are imported inside the
commands so that ``impedtool --help`` starts fast.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Optional

import typer

from impedtool import __version__

if TYPE_CHECKING:
    from impedtool.commands.result import CommandResult
    from impedtool.spec import LoadedSpec

EXIT_INTERNAL = 3

app = typer.Typer(
    name="impedtool",
    help="End-effector impedance requirements for manipulators that push, insert and assemble.\n\n"
    "Exit codes: 0 requirements met, 1 a requirement failed, 2 bad input or usage.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

JsonOption = Annotated[
    Optional[str],  # noqa: UP045 - typer needs Optional at runtime on 3.10
    typer.Option("--json", help="Write the JSON report to PATH ('-' for stdout), atomically.",
                 metavar="PATH"),
]
DebugOption = Annotated[bool, typer.Option("--debug", help="Show a traceback on errors.")]


def _version(value: bool) -> None:
    if value:
        typer.echo(f"impedtool {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    """impedtool: derive, check and verify end-effector impedance specifications."""


def _execute(work: Callable[[], list[CommandResult]], json_target: str | None,
             render: Callable[[list[CommandResult], Any], None] | None, debug: bool,
             after: Callable[[list[CommandResult]], None] | None = None) -> None:
    """Run a command's work, render and report; turn every failure into an exit code.

    With ``--json -`` the JSON report alone goes to stdout and no table is printed.
    """
    from impedtool.errors import ImpedtoolError

    try:
        results = work()
        if render is not None and json_target != "-":
            from impedtool.report.tables import make_console

            render(results, make_console(sys.stdout))
        if after is not None:
            after(results)
        if json_target is not None:
            from impedtool.report.json_report import envelope, write_json

            write_json(envelope(results), json_target)
    except ImpedtoolError as exc:
        if debug:
            raise
        for line in exc.message().splitlines():
            typer.echo(f"error: {line}", err=True)
        raise typer.Exit(exc.exit_code) from None
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        raise typer.Exit(130) from None
    except Exception as exc:
        if debug:
            raise
        typer.echo(f"internal error: {type(exc).__name__}: {exc} (run with --debug for a "
                   "traceback, and please report it)", err=True)
        raise typer.Exit(EXIT_INTERNAL) from None
    raise typer.Exit(0 if all(r.passed for r in results) else 1)


def _load_all(paths: list[Path]) -> list[LoadedSpec]:
    """Load every spec, collecting the problems of all files before failing."""
    from impedtool.errors import SpecError
    from impedtool.spec import load_spec

    loaded, problems = [], []
    for path in paths:
        try:
            loaded.append(load_spec(path))
        except SpecError as exc:
            problems.extend(exc.problems)
    if problems:
        raise SpecError(problems)
    return loaded


@app.command()
def derive(
    specs: Annotated[list[Path], typer.Argument(help="Spec files (YAML).", metavar="SPEC.yaml...")],
    json_target: JsonOption = None,
    debug: DebugOption = False,
) -> None:
    """Force-limit bounds (K <= F/dx, B <= F/dv, J <= F/da, J da + B dv + K dx <= F), chamfer
    and slot jamming, and the stiffest design that meets them (report section 4.1)."""

    def work() -> list[CommandResult]:
        from impedtool.commands.derive import run_derive

        return [run_derive(spec) for spec in _load_all(specs)]

    from impedtool.report import tables

    _execute(work, json_target, tables.render_derive_all, debug)


@app.command()
def schema() -> None:
    """Print the JSON Schema of the spec file format (for editors)."""
    import json

    from impedtool.spec.schema import spec_json_schema

    typer.echo(json.dumps(spec_json_schema(), indent=2))


def main() -> None:
    """Console-script entry point."""
    app(prog_name="impedtool")


if __name__ == "__main__":
    main()
