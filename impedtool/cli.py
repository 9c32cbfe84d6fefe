"""The command line: the one driver of options, ``--json``, ``--debug`` and exit codes.

Each command builds its request from the options (every check before any work), runs it, and
renders the typed result; :func:`_drive` turns every failure into an exit code: 0 every
requirement met; 1 a requirement failed; 2 bad input or usage; 3 an internal error (a bug:
please report it with the output of ``--debug``). Heavy modules (numpy, scipy, pint, pydantic,
matplotlib) are imported inside the commands so that ``impedtool --help`` starts fast.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, NoReturn, TextIO

import typer

from impedtool import __version__

if TYPE_CHECKING:
    from impedtool.core.errors import ImpedtoolError
    from impedtool.core.parallel import Progress
    from impedtool.core.result import CommandResult

EXIT_INTERNAL = 3

# The analyses' matrices are tiny (2 to 12 states): a BLAS thread pool only adds overhead, and
# with one worker process per core it oversubscribes the machine (`check` over 400 specs took
# 16 s on 2 cores with OpenBLAS's threads, 3.7 s without). Set before numpy is first imported,
# and only where the user has not chosen.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

def _argument_type_hidden(self: Any, ctx: Any) -> str | None:
    """An argument's help shows its metavar alone (SPEC.yaml), as an option's does: typer 0.29
    adds the parameter's type beside an argument's metavar ("SPEC.yaml <path>")."""
    return None if self.metavar is not None else typer.core.TyperArgument.display_type(self, ctx)


typer.core.TyperArgument.display_type_rich = _argument_type_hidden  # type: ignore[method-assign]

app = typer.Typer(
    name="impedtool",
    help="End-effector impedance requirements for manipulators that push, insert and assemble.\n\n"
    "Exit codes: 0 requirements met, 1 a requirement failed or is inconclusive, 2 bad input or "
    "usage, 3 an internal error (impedtool's own bug; --debug shows its traceback), 130 "
    "interrupted.",
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

def _choices(*values: str) -> Callable[[str], list[str]]:
    """Shell completion of an option's values (the options stay strings, so that a wrong value
    gets impedtool's own message, naming what was expected)."""

    def complete(incomplete: str) -> list[str]:
        return [v for v in values if v.startswith(incomplete)]

    return complete


JsonOption = Annotated[
    str | None,
    typer.Option("--json", help="Write the JSON report to PATH ('-' for stdout), atomically.",
                 metavar="PATH"),
]
DebugOption = Annotated[bool, typer.Option("--debug", help="Show a traceback on errors.")]
JobsOption = Annotated[int | None, typer.Option(
    help="Worker processes for sweeps (default: all cores).", metavar="N")]
PlotOption = Annotated[str | None, typer.Option(
    help="Draw the figure to PATH.png|.svg|.pdf.", metavar="PATH")]


def _version(value: bool) -> None:
    if value:
        from impedtool.analysis.insertion_kernel import COMPILED, NOT_COMPILED

        typer.echo(f"impedtool {__version__}")
        typer.echo("insertion step loop: " + ("compiled" if COMPILED else
                                              f"run as Python: {NOT_COMPILED}"))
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


def _guarded(work: Callable[[], int], debug: bool) -> NoReturn:
    """Run ``work`` (which returns the exit code) and map every failure to its exit code."""
    from impedtool.core.errors import ImpedtoolError

    try:
        code = work()
    except ImpedtoolError as exc:
        _fail(exc, debug)
    except KeyboardInterrupt:
        if debug:
            import traceback

            traceback.print_exc()
        typer.echo("interrupted", err=True)
        raise typer.Exit(130) from None
    except typer.Exit:
        raise
    except Exception as exc:
        if debug:
            raise
        typer.echo(f"internal error: {type(exc).__name__}: {exc} (run with --debug for a "
                   "traceback, and please report it)", err=True)
        raise typer.Exit(EXIT_INTERNAL) from None
    raise typer.Exit(code)


def _drive(run: Callable[[], Any], json_target: str | None, debug: bool,
           render: Callable[[Sequence[Any], Any], None] | None = None,
           after: Callable[[Sequence[Any]], None] | None = None,
           table_stream: TextIO | None = None,
           inputs: Sequence[Path | None] = ()) -> NoReturn:
    """Run a command, render its results, write its files and report; exit with the verdict.

    With ``--json -`` the JSON report alone goes to stdout and no table is printed. ``inputs``:
    the files the command reads, which no output may replace.
    """

    def work() -> int:
        from impedtool.commands.options import output_path

        output_path(json_target, "--json", inputs=inputs)
        outcome = run()
        results: list[CommandResult[Any, Any]] = (
            list(outcome) if isinstance(outcome, (list, tuple)) else [outcome])
        if render is not None and json_target != "-":
            from impedtool.report.console import make_console

            render(results, make_console(table_stream or sys.stdout))
        if after is not None:
            after(results)
        if json_target is not None:
            from impedtool.report.json_report import envelope, write_json

            write_json(envelope(results), json_target)
        return 1 if any(r.passed is False for r in results) else 0

    _guarded(work, debug)


@contextmanager
def _progress_bar(label: str, total: int, lazy: bool = False) -> Iterator[Progress | None]:
    """A rich progress bar on stderr for long runs at a terminal (none otherwise). ``lazy``:
    the size is known only once the spec is read (a workspace's poses, a scan's steps), so
    the bar appears at the first report of a total of 16 or more."""
    if not sys.stderr.isatty() or (total < 16 and not lazy):
        yield None
        return
    from rich.console import Console
    from rich.progress import Progress as RichProgress

    bar = RichProgress(console=Console(stderr=True), transient=True)
    task = None

    def update(done: int, total: int) -> None:
        nonlocal task
        if task is None:
            if total < 16:
                return
            bar.start()
            task = bar.add_task(label, total=total)
        bar.update(task, completed=done, total=total)

    try:
        if not lazy:
            update(0, total)
        yield update
    finally:
        if task is not None:
            bar.stop()


@app.command()
def derive(
    specs: Annotated[list[Path], typer.Argument(help="Spec files (YAML).", metavar="SPEC.yaml")],
    plot: Annotated[str | None, typer.Option(
        help="Draw the design's step responses with their bounds to PATH.png|.svg|.pdf (one "
             "spec).", metavar="PATH")] = None,
    json_target: JsonOption = None,
    debug: DebugOption = False,
) -> None:
    """Force-limit bounds (K <= F/dx, B <= F/dv, J <= F/da, J da + B dv + K dx <= F), chamfer
    and slot jamming (report section 4.1), the design's step responses against the task's
    transient bounds (section 2.2.1), and `design`'s recommended design."""
    from impedtool.commands import derive as command

    def run() -> Any:
        request = command.DeriveRequest.from_options(specs, plot)
        results = command.run(request)
        if request.plot is not None:
            from impedtool.report.figures import derive as figure

            figure.draw(results[0], request.plot)
        return results

    _drive(run, json_target, debug, command.render, inputs=specs)


@app.command()
def design(
    spec: Annotated[Path, typer.Argument(help="Spec file (YAML).", metavar="SPEC.yaml")],
    axis: Annotated[str | None, typer.Option(help="Design only this axis (and the other "
                                                "axis of its insertion).", metavar="AXIS")] = None,
    simulate: Annotated[bool, typer.Option("--simulate", help="Simulate the recommended design "
                                           "at both ends of the friction range.")] = False,
    jobs: JobsOption = None,
    plot: PlotOption = None,
    json_target: JsonOption = None,
    debug: DebugOption = False,
) -> None:
    """The feasible impedance region of the task (force limits, tracking, jamming, stability
    and delay margins, export caps, at the worst end of every range) and the design with the
    largest smallest margin; when nothing is feasible, the changes that make it so."""
    from impedtool.commands import design as command
    from impedtool.report.figures import design as figure

    def run() -> Any:
        request = command.DesignRequest.from_options(spec, axis, plot, simulate, jobs)
        result = command.run(request)
        if request.plot is not None:
            figure.draw(result, request.plot)
        return result

    _drive(run, json_target, debug, command.render, inputs=[spec])


@app.command()
def stability(
    spec: Annotated[Path | None, typer.Argument(
        help="Spec file; without it a built-in testbed-like default (Jm 10 kg, Bm 600 N*s/m, "
             "Km 8000 N/m, 4.5 Hz; spring environment 50 lbf/in; delay 0.09 s).",
        metavar="SPEC.yaml")] = None,
    axis: Annotated[str | None, typer.Option(help="Analyse only this axis.", metavar="AXIS")] = None,
    delay: Annotated[str | None, typer.Option(
        help="Delays T[,T2,...] (s, or with units); default the spec's manipulator.delay.",
            metavar="T[,T2,...]")] = None,
    damping: Annotated[str | None, typer.Option(
        help="Dampings B1,B2,... for the table (N*s/m, or with units).", metavar="B[,B2,...]")] = None,
    damping_range: Annotated[str | None, typer.Option(
        "--damping-range", help="Dampings LO:HI:N, log-spaced.", metavar="LO:HI:N")] = None,
    sweep: Annotated[str | None, typer.Option(
        help="Trade-off sweep PARAM=LO:HI:N; PARAM is delay, environment_stiffness, "
             "environment_inertia, environment_damping, series_stiffness or added_inertia.",
                 metavar="PARAM=LO:HI:N")] = None,
    observed: Annotated[Path | None, typer.Option(
        "--observed", help="A CSV of measured points (columns damping, stiffness, stable, "
                           "optionally axis; SI) compared with the boundary and drawn on the "
                           "plot.", metavar="FILE")] = None,
    sample_period: Annotated[str | None, typer.Option(
        "--sample-period", help="A digital controller's period (s, or with units, e.g. 30ms): "
                                "the sampled-data loop; overrides the spec's "
                                "controller.sample_period.", metavar="T")] = None,
    filter_name: Annotated[str | None, typer.Option(
        "--filter", autocompletion=_choices("backward-euler", "tustin"),
        help="Discretisation of the impedance filter of a sampled position-based loop: "
             "backward-euler or tustin; overrides controller.filter.",
        metavar="[backward-euler|tustin]")] = None,
    jobs: JobsOption = None,
    plot: PlotOption = None,
    full: Annotated[bool, typer.Option("--full", help="Print every row of long tables at a "
                                       "terminal (the JSON has them all).")] = False,
    json_target: JsonOption = None,
    debug: DebugOption = False,
) -> None:
    """Exact stability boundaries in the (B, K) plane with computational delay, single and dual
    arm; stiffness and delay margins of the spec's design; trade-off sweeps (report chapter 5)."""
    from impedtool.commands import stability as command
    from impedtool.report.figures import stability as figure

    def run() -> Any:
        request = command.StabilityRequest.from_options(spec, axis, delay, damping,
                                                        damping_range, sweep, jobs, plot,
                                                        sample_period, filter_name, observed)
        from impedtool.analysis.stability.analysis import BOUNDARY_CHUNK

        sweep_spec = request.options.sweep
        table = len(request.options.dampings or ())
        # A bar for a sweep, or for a boundary table long enough to take seconds (its pieces).
        total = (sweep_spec.count if sweep_spec is not None
                 else (table // BOUNDARY_CHUNK if table >= 4 * BOUNDARY_CHUNK else 0))
        label = f"sweep {sweep_spec.parameter}" if sweep_spec else "stability"
        # Without a sweep or a long table the work's size (a workspace's poses, a delay scan)
        # is known once the spec is read: the bar appears then, if the work is long.
        with _progress_bar(label, max(total, 16) if total else 0, lazy=not total) as bar:
            result = command.run(request, bar)
        if request.plot is not None:
            figure.draw(result, request.plot)
        return result

    _drive(run, json_target, debug, lambda r, c: command.render(r, c, full=full), inputs=[spec])


@app.command()
def verify(
    measurements: Annotated[list[Path] | None, typer.Argument(
        help="Measurement files (CSV with a header row, NPZ, or a ROS 2 bag: a rosbag2 "
             "folder, .mcap or .db3); several = several runs. "
             "Default: the spec's verification.measurements.",
        metavar="MEASUREMENT.csv")] = None,
    spec: Annotated[Path | None, typer.Option(
        help="Spec whose impedance (and verification tolerances) to compare with.",
            metavar="SPEC.yaml")] = None,
    axis: Annotated[str | None, typer.Option(help="Identify only this axis.", metavar="AXIS")] = None,
    excitation: Annotated[str | None, typer.Option(
        help="Which signal was excited: 'force' (identifies the manipulator) or 'position' "
             "(the environment). Default: the spec's, else force.", metavar="[force|position]")] = None,
    band: Annotated[str | None, typer.Option(
        help="Fit band LO:HI in Hz instead of the automatic coherent band.", metavar="LO:HI")] = None,
    column: Annotated[list[str] | None, typer.Option(
        help="Map a column: NAME=HEADER, e.g. fx=Force_X (repeatable).", metavar="NAME=HEADER")] = None,
    fit_inertia: Annotated[bool | None, typer.Option(
        "--fit-inertia/--no-fit-inertia",
        help="Only the models with (or without) the inertia J (default: the models K B, K B T, "
             "K B J, K B J T are compared by an F-test).")] = None,
    reference: Annotated[str | None, typer.Option(
        help="An exogenous reference column (arm 2's position, a commanded position): the "
             "estimate Z = S_rf / S_rx uses it as instrument, unbiased by noise inside the "
             "loop.", metavar="COLUMN")] = None,
    model: Annotated[str | None, typer.Option(
        help="Fit exactly these parameters: K,B or K,B,T or K,B,J or K,B,J,T (default: the "
             "spec's verification.model, else the F-test chooses).",
        metavar="K,B[,J][,T]")] = None,
    force_topic: Annotated[str | None, typer.Option(
        help="A ROS 2 bag's geometry_msgs/msg/WrenchStamped topic (default: its only one).",
        metavar="TOPIC")] = None,
    pose_topic: Annotated[str | None, typer.Option(
        help="A ROS 2 bag's geometry_msgs/msg/PoseStamped topic (default: its only one).",
        metavar="TOPIC")] = None,
    plot: PlotOption = None,
    allow_path: Annotated[list[Path] | None, typer.Option(
        "--allow-path", help="A directory outside the spec's project whose files the spec may "
                             "name (repeatable).", metavar="DIR")] = None,
    json_target: JsonOption = None,
    debug: DebugOption = False,
) -> None:
    """Identify the achieved end-effector impedance from measured force and position time series
    (Welch cross-spectra, coherent band, fit of K, B, J and delay) and compare it with the spec
    (report chapter 6)."""
    from impedtool.commands import verify as command
    from impedtool.report.figures import verify as figure

    def run() -> Any:
        request = command.VerifyRequest.from_options(measurements, spec, axis, excitation, band,
                                                     column, fit_inertia, plot, allow_path or [],
                                                     reference, model, force_topic,
                                                     pose_topic)
        result = command.run(request)
        if request.plot is not None:
            figure.draw(result, request.plot)
        return result

    _drive(run, json_target, debug, command.render, inputs=[*(measurements or []), spec])


@app.command()
def check(
    paths: Annotated[list[str] | None, typer.Argument(
        help="Spec files or directories (every *.yaml / *.yml below); default from "
             "[tool.impedtool] paths in pyproject.toml, else specs/.", metavar="PATH")] = None,
    output_format: Annotated[str | None, typer.Option(
        "--format", autocompletion=_choices("text", "json", "github", "sarif"),
        help="text, json, github (workflow annotations) or sarif; default github "
                         "under GitHub Actions, else text.", metavar="[text|json|github|sarif]")] = None,
    strict: Annotated[bool | None, typer.Option(
        "--strict/--no-strict", help="Fail (exit 1) on warnings too.")] = None,
    select: Annotated[str | None, typer.Option(help="Only these rules (comma list).",
        metavar="RULES")] = None,
    ignore: Annotated[str | None, typer.Option(help="Skip these rules (comma list).",
        metavar="RULES")] = None,
    list_rules: Annotated[bool, typer.Option("--list-rules", help="Print every rule's "
                                             "documentation and exit.")] = False,
    jobs: Annotated[int | None, typer.Option(help="Worker processes (default: all "
                                                     "cores, for 32 files or more).", metavar="N")] = None,
    allow_path: Annotated[list[Path] | None, typer.Option(
        "--allow-path", help="A directory outside a spec's project whose files specs may name "
                             "(repeatable).", metavar="DIR")] = None,
    file_budget: Annotated[float | None, typer.Option(
        "--file-budget", help="Seconds one file's analyses may take (default: no wall-clock "
                              "limit; every analysis is bounded by counts); a file over budget "
                              "is an error, not checked.", metavar="SECONDS")] = None,
    exclude: Annotated[list[str] | None, typer.Option(
        "--exclude", help="A glob of files not to check under the paths (repeatable; adds to "
                          "[tool.impedtool] exclude).", metavar="GLOB")] = None,
    sarif_root: Annotated[Path | None, typer.Option(
        "--sarif-root", help="The directory SARIF URIs are relative to (default: git's top "
                             "level).", metavar="DIR")] = None,
    debug: DebugOption = False,
) -> None:
    """The CI gate: check spec files against force limits, jamming, stability margins and
    measured evidence; one line per problem at its YAML position.

    Exit codes: 0 clean, 1 a rule failed (warnings too with --strict), 2 a file could not be
    read or parsed, 3 an internal error. Suppress with '# impedtool: ignore[rule-id] reason' on
    the line (or the line above), or '# impedtool: ignore-file[rule-id] reason'."""
    from impedtool.commands import check as command

    def work() -> int:
        if list_rules:
            typer.echo(command.rule_documentation(), nl=False)
            return 0
        request = command.CheckRequest.from_options(paths, output_format, strict, select,
                                                    ignore, jobs, allow_path or [], file_budget,
                                                    exclude or [], sarif_root)
        report = command.run(request)
        sys.stdout.write(command.render(report, request))
        summary_file = os.environ.get("GITHUB_STEP_SUMMARY")
        text = command.job_summary(report, request)
        if summary_file and text is not None:
            # Appended, as the runner expects: other steps write the same file.
            with open(summary_file, "a", encoding="utf-8") as handle:
                handle.write(text)
        if debug and report.exit_code(request.strict) == EXIT_INTERNAL:
            # --debug: the traceback of the first file that failed, rerun in this process.
            from impedtool.check.engine import INTERNAL, _check_file

            broken = next(p for p in report.problems if p.rule == INTERNAL)
            _check_file(Path(broken.file), request.selected, request.allowed_paths)
        return report.exit_code(request.strict)

    _guarded(work, debug)


@app.command()
def export(
    spec: Annotated[Path, typer.Argument(help="Spec with the design to export.",
                                         metavar="SPEC.yaml")],
    to: Annotated[str | None, typer.Option(
        "--to", autocompletion=_choices("ros2-admittance", "iiwa", "franka", "crisp"),
        help="ros2-admittance, iiwa, franka or crisp (crisp_controllers); default the spec's export.target.",
            metavar="[ros2-admittance|iiwa|franka|crisp]")] = None,
    output: Annotated[str | None, typer.Option(
        help="Write the parameters to PATH (atomically); default stdout.", metavar="PATH")] = None,
    tolerance: Annotated[float, typer.Option(
        help="Largest relative departure of exported K or B from the spec that still passes.", metavar="TOL")
    ] = 0.01,
    min_mass: Annotated[float, typer.Option(
        help="ros2-admittance: the smallest mass (kg) written where the spec's J is 0.", metavar="KG")] = 0.1,
    rate: Annotated[float | None, typer.Option(
        help="The controller's update rate in Hz; default the spec's export.rate, else "
             "1/controller.sample_period (franka: 1000). ros2-admittance needs one: its "
             "integration step is checked there.", metavar="HZ")] = None,
    base: Annotated[Path | None, typer.Option(
        help="ros2-admittance: your controller's parameter file; the admittance block is merged "
             "into it, everything else kept.", metavar="FILE")] = None,
    controller_name: Annotated[str | None, typer.Option(
        "--controller-name", help="ros2-admittance: the controller's node name (default "
                                  "admittance_controller, or the --base file's).", metavar="NAME")] = None,
    json_target: JsonOption = None,
    debug: DebugOption = False,
) -> None:
    """Turn a design into the parameters of a real controller (ros2_controllers'
    admittance_controller, KUKA Sunrise CartesianImpedanceControlMode, franka_ros' Cartesian
    impedance example), saying what the target cannot represent. Exit 1 when the exported
    behaviour departs from the spec by more than --tolerance, the target's update is not stable
    at its rate, the target cannot represent it, or the spec's design fails derive or stability
    (the file is still written, with the failure in its header)."""
    from impedtool.commands import export as command

    request: list[Any] = []

    def run() -> Any:
        from impedtool.core.errors import UsageError

        if json_target == "-" and output is None:
            raise UsageError("--json", "with '--json -' the report takes stdout; write the "
                                       "parameters with --output PATH")
        request.append(command.ExportRequest.from_options(spec, to, tolerance, min_mass, output,
                                                          rate, base, controller_name))
        return command.run(request[0])

    def write(results: Sequence[Any]) -> None:
        text = command.parameter_text(results[0])
        if text is None:
            return
        if request[0].output is None:
            sys.stdout.write(text)
        else:
            from impedtool.core.files import write_atomic

            write_atomic(request[0].output, text, option="--output")

    # The parameters go to stdout unless --output: the table then goes to stderr.
    _drive(run, json_target, debug, command.render, after=write,
           table_stream=sys.stderr if output is None else None, inputs=[spec])


@app.command()
def simulate(
    spec: Annotated[Path, typer.Argument(help="Spec with task.insertion and an impedance.",
                                         metavar="SPEC.yaml")],
    duration: Annotated[float | None, typer.Option(
        help="Simulated time (s); default: until the reference ends plus the hold time.",
            metavar="SECONDS")] = None,
    sweep: Annotated[str | None, typer.Option(
        help="PARAM=LO:HI:N with PARAM stiffness_ratio (K_ins/K_lat), friction, "
             "lateral_misalignment, insertion_speed or angular_misalignment (SI).",
                 metavar="PARAM=LO:HI:N")] = None,
    jobs: JobsOption = None,
    csv: Annotated[str | None, typer.Option(
        help="Write the time histories (the trial format `rank` reads).", metavar="PATH")] = None,
    monte_carlo: Annotated[int | None, typer.Option(
        "--monte-carlo", help="Run N trials with the insertion's ranges (LO..HI) sampled "
                              "uniformly: the probability of insertion and the worst cases.",
        metavar="N")] = None,
    seed: Annotated[int | None, typer.Option(
        help="The Monte-Carlo samples' seed (default: a new one, reported).", metavar="N")] = None,
    scheduler: Annotated[str | None, typer.Option(
        help="Run the Monte-Carlo trials on the Dask cluster at ADDRESS (tcp://host:8786; "
             "needs impedtool[dask]); default: this machine's cores.", metavar="ADDRESS")
    ] = None,
    applied: Annotated[str | None, typer.Option(
        help="Constant load at the peg's tip, replacing simulation.applied: lateral and "
             "insertion force and moment, as '0.4 N,1 N,0 N*m' (bare numbers: N, N*m).",
        metavar="FL,FI,M")] = None,
    initial_pose: Annotated[str | None, typer.Option(
        "--initial-pose", help="Where the tip starts, replacing simulation.initial_pose: "
                               "lateral from the slot axis, depth below the chamfer top and "
                               "tilt, as '-1 cm,3.4 cm,1.2 deg' (bare numbers: m, rad).",
        metavar="L,D,TILT")] = None,
    jamming_diagram: Annotated[str | None, typer.Option(
        "--jamming-diagram", help="Whitney's jamming diagram at these depths below the slot's "
                                  "entrance (as '1 cm,3 cm'): jam, wedge, slide or one-point "
                                  "contact over F_l/F_a and M/(r F_a) from the exact two-point "
                                  "pose, against the exact sliding line and wedging condition.",
        metavar="DEPTHS")] = None,
    plot: PlotOption = None,
    json_target: JsonOption = None,
    debug: DebugOption = False,
) -> None:
    """Simulate the planar peg insertion (translational and rotational misalignment, chamfer,
    one- and two-point contact, friction with stiction) under the spec's impedance (report
    section 4.2); sweep a parameter for the empirical jamming boundary."""
    from impedtool.commands import simulate as command

    def run() -> Any:
        request = command.SimulateRequest.from_options(spec, duration, sweep, jobs, csv, plot,
                                                       monte_carlo, seed, scheduler, applied,
                                                       initial_pose, jamming_diagram)
        total = len(request.sweep[1]) if request.sweep else (request.monte_carlo or 0)
        label = (f"sweep {request.sweep[0]}" if request.sweep else "monte carlo")
        with _progress_bar(label, total) as bar:
            result = command.run(request, bar)
        command.write_files(result, request)
        return result

    _drive(run, json_target, debug, command.render, inputs=[spec])


@app.command()
def rank(
    trials: Annotated[list[Path], typer.Argument(help="Trial CSV files (time histories).",
                                                 metavar="TRIAL.csv")],
    spec: Annotated[Path | None, typer.Option(
        help="Spec whose task.insertion gives the insertion axis and target depth.",
            metavar="SPEC.yaml")] = None,
    insertion_axis: Annotated[str | None, typer.Option(
        help="Column of the insertion axis (default: the trial's target header, or the spec).",
            metavar="AXIS")
    ] = None,
    target: Annotated[float | None, typer.Option(
        help="Depth (m) at which the insertion counts as complete.", metavar="DEPTH")] = None,
    tolerance: Annotated[float | None, typer.Option(
        help="Completion tolerance (m); default the trial's own (simulate writes it), else "
             "1 mm.", metavar="TOL")] = None,
    json_target: JsonOption = None,
    debug: DebugOption = False,
) -> None:
    """Rank recorded trials by the report's criteria (section 4.3): completion, then minimum
    interface force, then smooth insertion (stall time, force oscillation, jerk); recommend the
    best impedance with the reasons."""
    from impedtool.commands import rank as command

    request = command.RankRequest(tuple(trials), spec, insertion_axis, target, tolerance)
    _drive(lambda: command.run(request), json_target, debug, command.render,
           inputs=[*trials, spec])


@app.command()
def schema() -> None:
    """Print the JSON Schema of the spec file format (for editors)."""
    import json

    from impedtool.spec.schema import spec_json_schema

    typer.echo(json.dumps(spec_json_schema(), indent=2))


def main() -> None:
    """Console-script entry point. SIGTERM (a CI job's timeout, `timeout`) ends the command as
    an exit does, so its workers are stopped and its temporary files removed (SIGKILL: the
    workers die with it, see :func:`impedtool.core.parallel.parallel_map`)."""
    import signal

    def terminated(signum: int, _frame: object) -> None:
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, terminated)
    app(prog_name="impedtool")


if __name__ == "__main__":
    main()
