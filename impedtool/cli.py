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
from typing import TYPE_CHECKING, Annotated, Any, NoReturn, Optional

import typer

from impedtool import __version__

if TYPE_CHECKING:
    from impedtool.commands.result import CommandResult
    from impedtool.errors import ImpedtoolError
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


def _fail(exc: ImpedtoolError, debug: bool) -> NoReturn:
    """Report a user-facing error on stderr, one line per problem, and exit with its code."""
    if debug:
        raise exc
    for line in exc.message().splitlines():
        typer.echo(f"error: {line}", err=True)
    raise typer.Exit(exc.exit_code) from None


def _execute(work: Callable[[], list[CommandResult]], json_target: str | None,
             render: Callable[[list[CommandResult], Any], None] | None, debug: bool,
             after: Callable[[list[CommandResult]], None] | None = None,
             table_stream: Any = None) -> None:
    """Run a command's work, render and report; turn every failure into an exit code.

    With ``--json -`` the JSON report alone goes to stdout and no table is printed.
    """
    from impedtool.errors import ImpedtoolError

    try:
        results = work()
        if render is not None and json_target != "-":
            from impedtool.report.tables import make_console

            render(results, make_console(table_stream or sys.stdout))
        if after is not None:
            after(results)
        if json_target is not None:
            from impedtool.report.json_report import envelope, write_json

            write_json(envelope(results), json_target)
    except ImpedtoolError as exc:
        _fail(exc, debug)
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


def _quantities(text: str, kind: str, option: str) -> list[float]:
    """'0.09,0.1' or '1.5 N*s/cm, 2 N*s/cm' -> SI floats."""
    from impedtool.errors import UsageError
    from impedtool.units import KINDS, QuantityError, to_si

    out = []
    for part in text.split(","):
        part = part.strip()
        try:
            value = to_si(float(part) if _is_number(part) else part, KINDS[kind])
        except QuantityError as exc:
            raise UsageError(option, str(exc)) from None
        out.append(value)
    if not out:
        raise UsageError(option, "expected at least one value")
    return out


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _range(text: str, kind: str, option: str) -> tuple[float, float, int]:
    from impedtool.errors import UsageError

    parts = text.split(":")
    if len(parts) != 3:
        raise UsageError(option, f"expected LO:HI:N, got '{text}'")
    lo, hi = (_quantities(p, kind, option)[0] for p in parts[:2])
    try:
        count = int(parts[2])
    except ValueError:
        raise UsageError(option, f"expected a whole number of points N, got '{parts[2]}'") from None
    if count < 2:
        raise UsageError(option, f"expected N >= 2 points, got {count}")
    if not hi > lo:
        raise UsageError(option, f"expected HI > LO, got {lo:g}:{hi:g}")
    return lo, hi, count


SWEEP_KINDS = {"delay": "time", "environment_stiffness": "stiffness",
               "environment_inertia": "inertia", "environment_damping": "damping",
               "series_stiffness": "stiffness", "added_inertia": "inertia"}


@app.command()
def stability(
    spec: Annotated[Optional[Path], typer.Argument(  # noqa: UP045
        help="Spec file; without it a built-in testbed-like default (Jm 10 kg, Bm 600 N*s/m, "
             "Km 8000 N/m, 4.5 Hz; spring environment 50 lbf/in; delay 0.09 s).",
        metavar="[SPEC.yaml]")] = None,
    axis: Annotated[Optional[str], typer.Option(help="Analyse only this axis.")] = None,  # noqa: UP045
    delay: Annotated[Optional[str], typer.Option(  # noqa: UP045
        help="Delays T[,T2,...] (s, or with units); default the spec's manipulator.delay.")] = None,
    damping: Annotated[Optional[str], typer.Option(  # noqa: UP045
        help="Dampings B1,B2,... for the table (N*s/m, or with units).")] = None,
    damping_range: Annotated[Optional[str], typer.Option(  # noqa: UP045
        "--damping-range", help="Dampings LO:HI:N, log-spaced.")] = None,
    sweep: Annotated[Optional[str], typer.Option(  # noqa: UP045
        help="Trade-off sweep PARAM=LO:HI:N; PARAM is delay, environment_stiffness, "
             "environment_inertia, environment_damping, series_stiffness or added_inertia.")] = None,
    jobs: Annotated[Optional[int], typer.Option(help="Worker processes for sweeps "  # noqa: UP045
                                                     "(default: all cores).")] = None,
    plot: Annotated[Optional[str], typer.Option(  # noqa: UP045
        help="Draw the boundaries (and sweep) to PATH.png|.svg|.pdf.", metavar="PATH")] = None,
    json_target: JsonOption = None,
    debug: DebugOption = False,
) -> None:
    """Exact stability boundaries in the (B, K) plane with computational delay, single and dual
    arm; stiffness and delay margins of the spec's design; trade-off sweeps (report chapter 5)."""

    def work() -> list[CommandResult]:
        import numpy as np

        from impedtool.commands.common import SweepRequest
        from impedtool.commands.stability import StabilityOptions, run_stability
        from impedtool.errors import UsageError
        from impedtool.spec import load_spec

        options = StabilityOptions(axis=axis, jobs=jobs)
        if axis is not None and axis not in ("x", "y", "z", "rx", "ry", "rz"):
            raise UsageError("--axis", f"expected one of x y z rx ry rz, got '{axis}'")
        if delay is not None:
            options.delays = _quantities(delay, "time", "--delay")
            if any(t < 0 for t in options.delays):
                raise UsageError("--delay", "expected delays >= 0")
        if damping is not None and damping_range is not None:
            raise UsageError("--damping", "give --damping or --damping-range, not both")
        if damping is not None:
            options.dampings = _quantities(damping, "damping", "--damping")
        if damping_range is not None:
            lo, hi, n = _range(damping_range, "damping", "--damping-range")
            if lo <= 0:
                raise UsageError("--damping-range", "expected LO > 0 (B = 0 is the neutral edge)")
            options.dampings = [float(v) for v in np.geomspace(lo, hi, n)]
        if options.dampings is not None and any(b <= 0 for b in options.dampings):
            raise UsageError("--damping", "expected dampings > 0 (B = 0 is the neutral edge)")
        if sweep is not None:
            name, _, spec_range = sweep.partition("=")
            if name not in SWEEP_KINDS or not spec_range:
                raise UsageError("--sweep", f"expected PARAM=LO:HI:N with PARAM one of "
                                            f"{', '.join(SWEEP_KINDS)}, got '{sweep}'")
            lo, hi, n = _range(spec_range, SWEEP_KINDS[name], "--sweep")
            if lo < 0 or (name == "series_stiffness" and lo <= 0):
                raise UsageError("--sweep", f"expected {name} values "
                                            f"{'> 0' if name == 'series_stiffness' else '>= 0'}")
            if name == "delay" and delay is not None:
                raise UsageError("--sweep", "a delay sweep and --delay exclude each other")
            options.sweep = SweepRequest(name, lo, hi, n)
            options.progress = _progress_bar(f"sweep {name}", n)
        loaded = load_spec(spec) if spec is not None else None
        try:
            result = run_stability(loaded, options)
        finally:
            if options.progress is not None:
                options.progress(-1, -1)
        return [result]

    def draw(results: list[CommandResult]) -> None:
        if plot is not None:
            from impedtool.report.plots import plot_stability

            plot_stability(results[0], plot)

    from impedtool.report import tables

    _execute(work, json_target, tables.render_stability_all, debug, after=draw)


def _progress_bar(label: str, total: int) -> Callable[[int, int], None] | None:
    """A rich progress bar on stderr for long sweeps at a terminal; (-1, -1) closes it."""
    if total < 16 or not sys.stderr.isatty():
        return None
    from rich.console import Console
    from rich.progress import Progress

    progress = Progress(console=Console(stderr=True), transient=True)
    task = progress.add_task(label, total=total)
    progress.start()

    def update(done: int, of: int) -> None:
        if done < 0:
            progress.stop()
        else:
            progress.update(task, completed=done)

    return update


@app.command()
def verify(
    measurements: Annotated[Optional[list[Path]], typer.Argument(  # noqa: UP045
        help="Measurement files (CSV with a header row, or NPZ); several = several runs. "
             "Default: the spec's verification.measurements.",
        metavar="[MEASUREMENT.csv...]")] = None,
    spec: Annotated[Optional[Path], typer.Option(  # noqa: UP045
        help="Spec whose impedance (and verification tolerances) to compare with.")] = None,
    axis: Annotated[Optional[str], typer.Option(help="Identify only this axis.")] = None,  # noqa: UP045
    excitation: Annotated[Optional[str], typer.Option(  # noqa: UP045
        help="Which signal was excited: 'force' (identifies the manipulator) or 'position' "
             "(the environment). Default: the spec's, else force.")] = None,
    band: Annotated[Optional[str], typer.Option(  # noqa: UP045
        help="Fit band LO:HI in Hz instead of the automatic coherent band.")] = None,
    column: Annotated[Optional[list[str]], typer.Option(  # noqa: UP045
        help="Map a column: NAME=HEADER, e.g. fx=Force_X (repeatable).")] = None,
    fit_inertia: Annotated[Optional[bool], typer.Option(  # noqa: UP045
        "--fit-inertia/--no-fit-inertia",
        help="Fit the inertia J too (default: only where the spec's design has one; J and the "
             "delay are hard to separate over a low band).")] = None,
    plot: Annotated[Optional[str], typer.Option(  # noqa: UP045
        help="Draw Bode plots and coherence to PATH.png|.svg|.pdf.", metavar="PATH")] = None,
    json_target: JsonOption = None,
    debug: DebugOption = False,
) -> None:
    """Identify the achieved end-effector impedance from measured force and position time series
    (Welch cross-spectra, coherent band, fit of K, B, J and delay) and compare it with the spec
    (report chapter 6)."""

    def work() -> list[CommandResult]:
        from impedtool.commands.verify import (
            VerifyOptions,
            load_all,
            parse_band,
            parse_mapping,
            require_spec_measurements,
            run_verify,
        )
        from impedtool.errors import UsageError
        from impedtool.spec import load_spec

        if excitation is not None and excitation not in ("force", "position"):
            raise UsageError("--excitation", f"expected 'force' or 'position', got '{excitation}'")
        options = VerifyOptions(axis=axis, excitation=excitation,
                                band=parse_band(band) if band else None,
                                column_mapping=parse_mapping(column or []),
                                fit_inertia=fit_inertia)
        loaded = load_spec(spec) if spec is not None else None
        if measurements:
            paths: list[Path] = list(measurements)
        elif loaded is not None:
            paths = require_spec_measurements(loaded)
        else:
            raise UsageError("MEASUREMENT", "give measurement files, or --spec with "
                                            "verification.measurements")
        records = load_all(paths, options.column_mapping)
        return [run_verify(records, loaded, options)]

    def draw(results: list[CommandResult]) -> None:
        if plot is not None:
            from impedtool.report.plots import plot_verify

            plot_verify(results[0], plot)

    from impedtool.report import tables

    _execute(work, json_target, tables.render_verify_all, debug, after=draw)


@app.command()
def check(
    paths: Annotated[Optional[list[str]], typer.Argument(  # noqa: UP045
        help="Spec files or directories (every *.yaml / *.yml below); default from "
             "[tool.impedtool] paths in pyproject.toml, else specs/.", metavar="[PATH...]")] = None,
    output_format: Annotated[Optional[str], typer.Option(  # noqa: UP045
        "--format", help="text, json, github (workflow annotations) or sarif; default github "
                         "under GitHub Actions, else text.")] = None,
    strict: Annotated[Optional[bool], typer.Option(  # noqa: UP045
        "--strict/--no-strict", help="Fail (exit 1) on warnings too.")] = None,
    select: Annotated[Optional[str], typer.Option(help="Only these rules (comma list).")] = None,  # noqa: UP045
    ignore: Annotated[Optional[str], typer.Option(help="Skip these rules (comma list).")] = None,  # noqa: UP045
    list_rules: Annotated[bool, typer.Option("--list-rules", help="Print every rule's "
                                             "documentation and exit.")] = False,
    jobs: Annotated[Optional[int], typer.Option(help="Worker processes (default: all "  # noqa: UP045
                                                     "cores, for 32 files or more).")] = None,
    debug: DebugOption = False,
) -> None:
    """The CI gate: check spec files against force limits, jamming, stability margins and
    measured evidence; one line per problem at its YAML position.

    Exit codes: 0 clean, 1 a rule failed (warnings too with --strict), 2 a file could not be
    read or parsed. Suppress with '# impedtool: ignore[rule-id] reason' on the line (or the
    line above), or '# impedtool: ignore-file[rule-id] reason'."""
    import os

    from impedtool.errors import ImpedtoolError

    try:
        from impedtool.check.formats import format_github, format_json, format_sarif, format_text
        from impedtool.check.rules import RULES
        from impedtool.commands.check import CheckOptions, load_config, rule_ids, run_check
        from impedtool.errors import UsageError

        if list_rules:
            for rule in RULES.values():
                typer.echo(f"{rule.id} ({rule.severity})")
                typer.echo("    " + rule.doc.strip().replace("\n    ", "\n    ") + "\n")
            raise typer.Exit(0)
        config = load_config()
        fmt = output_format or ("github" if os.environ.get("GITHUB_ACTIONS") == "true" else "text")
        if fmt not in ("text", "json", "github", "sarif"):
            raise UsageError("--format", f"expected text, json, github or sarif, got '{fmt}'")
        options = CheckOptions(
            paths=list(paths or config.get("paths") or ["specs"]),
            select=rule_ids(select if select is not None else config.get("select"), "--select"),
            ignore=rule_ids(ignore if ignore is not None else config.get("ignore"), "--ignore")
            or set(),
            strict=bool(strict if strict is not None else config.get("strict", False)),
            jobs=jobs,
        )
        report = run_check(options)
        if fmt == "json":
            text = format_json(report.problems, report.files,
                               report.exit_code(options.strict) == 0)
        elif fmt == "github":
            text = format_github(report.problems) + format_text([], len(report.files))
        elif fmt == "sarif":
            text = format_sarif(report.problems, {r.id: (r.severity, r.doc) for r in RULES.values()})
        else:
            text = format_text(report.problems, len(report.files))
        sys.stdout.write(text)
        code = report.exit_code(options.strict)
    except ImpedtoolError as exc:
        _fail(exc, debug)
    raise typer.Exit(code)


@app.command()
def export(
    spec: Annotated[Path, typer.Argument(help="Spec with the design to export.",
                                         metavar="SPEC.yaml")],
    to: Annotated[str, typer.Option("--to", help="ros2-admittance, iiwa or franka.")],
    output: Annotated[Optional[str], typer.Option(  # noqa: UP045
        help="Write the parameters to PATH (atomically); default stdout.", metavar="PATH")] = None,
    tolerance: Annotated[float, typer.Option(
        help="Largest relative departure of exported K or B from the spec that still passes.")
    ] = 0.01,
    min_mass: Annotated[float, typer.Option(
        help="ros2-admittance: mass (kg) written where the spec's J is 0.")] = 0.1,
    json_target: JsonOption = None,
    debug: DebugOption = False,
) -> None:
    """Turn a design into the parameters of a real controller (ros2_controllers'
    admittance_controller, KUKA Sunrise CartesianImpedanceControlMode, franka_ros' Cartesian
    impedance example), saying what the target cannot represent. Exit 1 when the exported
    behaviour departs from the spec by more than --tolerance, or the target cannot represent it."""
    from impedtool.export import TARGETS

    def work() -> list[CommandResult]:
        from impedtool.commands.export import run_export
        from impedtool.errors import UsageError
        from impedtool.spec import load_spec

        if to not in TARGETS:
            raise UsageError("--to", f"expected one of {', '.join(TARGETS)}, got '{to}'")
        if not (tolerance >= 0 and min_mass > 0):
            raise UsageError("--tolerance", "expected --tolerance >= 0 and --min-mass > 0")
        return [run_export(load_spec(spec), to, tolerance, min_mass)]

    def write(results: list[CommandResult]) -> None:
        text = results[0].extra.get("text")
        if text is None:
            return
        if output is None:
            sys.stdout.write(text)
        else:
            from impedtool.report.json_report import write_atomic

            write_atomic(Path(output), text, option="--output")

    from impedtool.report import tables

    # The parameters go to stdout unless --output: the table then goes to stderr.
    _execute(work, json_target, tables.render_export_all, debug, after=write,
             table_stream=sys.stderr if output is None else None)


@app.command()
def simulate(
    spec: Annotated[Path, typer.Argument(help="Spec with task.insertion and an impedance.",
                                         metavar="SPEC.yaml")],
    duration: Annotated[Optional[float], typer.Option(  # noqa: UP045
        help="Simulated time (s); default: until the reference ends plus the hold time.")] = None,
    sweep: Annotated[Optional[str], typer.Option(  # noqa: UP045
        help="PARAM=LO:HI:N with PARAM stiffness_ratio (K_ins/K_lat), friction, "
             "lateral_misalignment, insertion_speed or angular_misalignment (SI).")] = None,
    jobs: Annotated[Optional[int], typer.Option(help="Worker processes for sweeps.")] = None,  # noqa: UP045
    csv: Annotated[Optional[str], typer.Option(  # noqa: UP045
        help="Write the time histories (the trial format `rank` reads).", metavar="PATH")] = None,
    plot: Annotated[Optional[str], typer.Option(  # noqa: UP045
        help="Draw position and force histories to PATH.png|.svg|.pdf.", metavar="PATH")] = None,
    json_target: JsonOption = None,
    debug: DebugOption = False,
) -> None:
    """Simulate the planar peg insertion (translational and rotational misalignment, chamfer,
    one- and two-point contact, friction with stiction) under the spec's impedance (report
    section 4.2); sweep a parameter for the empirical jamming boundary."""

    def work() -> list[CommandResult]:
        from impedtool.commands.common import SweepRequest
        from impedtool.commands.simulate import run_simulate
        from impedtool.errors import UsageError
        from impedtool.spec import load_spec

        if duration is not None and not duration > 0:
            raise UsageError("--duration", f"expected a positive time, got {duration}")
        request = None
        progress = None
        if sweep is not None:
            name, _, spec_range = sweep.partition("=")
            lo, hi, n = _range(spec_range, "dimensionless", "--sweep") if spec_range else (0, 0, 0)
            if not spec_range:
                raise UsageError("--sweep", f"expected PARAM=LO:HI:N, got '{sweep}'")
            request = SweepRequest(name, lo, hi, n)
            progress = _progress_bar(f"sweep {name}", n)
        try:
            return [run_simulate(load_spec(spec), duration, request, jobs, progress)]
        finally:
            if progress is not None:
                progress(-1, -1)

    def write(results: list[CommandResult]) -> None:
        from impedtool.commands.simulate import trajectory_csv
        from impedtool.report.json_report import write_atomic

        r = results[0]
        if csv is not None:
            write_atomic(Path(csv), trajectory_csv(r.extra["case"], r.extra["trajectory"]),
                         option="--csv")
        if plot is not None:
            from impedtool.report.plots import plot_simulation

            plot_simulation(r, plot)

    from impedtool.report import tables

    _execute(work, json_target, tables.render_simulate_all, debug, after=write)


@app.command()
def rank(
    trials: Annotated[list[Path], typer.Argument(help="Trial CSV files (time histories).",
                                                 metavar="TRIAL.csv...")],
    spec: Annotated[Optional[Path], typer.Option(  # noqa: UP045
        help="Spec whose task.insertion gives the insertion axis and target depth.")] = None,
    insertion_axis: Annotated[Optional[str], typer.Option(  # noqa: UP045
        help="Column of the insertion axis (default: the trial's target header, or the spec).")
    ] = None,
    target: Annotated[Optional[float], typer.Option(  # noqa: UP045
        help="Depth (m) at which the insertion counts as complete.")] = None,
    tolerance: Annotated[float, typer.Option(help="Completion tolerance (m).")] = 0.001,
    json_target: JsonOption = None,
    debug: DebugOption = False,
) -> None:
    """Rank recorded trials by the report's criteria (section 4.3): completion, then minimum
    interface force, then smooth insertion (stall time, force oscillation, jerk); recommend the
    best impedance with the reasons."""

    def work() -> list[CommandResult]:
        from impedtool.commands.rank import load_trials, run_rank
        from impedtool.spec import load_spec

        loaded = load_spec(spec) if spec is not None else None
        return [run_rank(load_trials(trials), loaded, insertion_axis, target, tolerance)]

    from impedtool.report import tables

    _execute(work, json_target, tables.render_rank_all, debug)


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
