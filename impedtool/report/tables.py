"""Readable tables of command results, with rich (plain text when not a terminal; NO_COLOR honoured)."""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from typing import Any, TextIO

from rich import box
from rich.console import Console
from rich.table import Table

from impedtool.commands.result import CommandResult

ROTATIONAL_UNITS_NOTE = "rotational axes (rx ry rz): N*m/rad, N*m*s/rad, kg*m^2, N*m, rad"


def make_console(stream: TextIO | None = None) -> Console:
    stream = stream or sys.stdout
    is_tty = stream.isatty()
    return Console(file=stream, no_color="NO_COLOR" in os.environ or not is_tty,
                   highlight=False, soft_wrap=False, width=None if is_tty else 160)


def fmt(value: Any, digits: int = 4) -> str:
    """A number for a table: 4 significant digits, '-' for unknown, 'inf' for infinite."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "NO"
    if isinstance(value, str):
        return value
    if isinstance(value, float) and not math.isfinite(value):
        return "inf" if value > 0 else ("-inf" if value < 0 else "nan")
    if value == 0:
        return "0"
    magnitude = abs(value)
    if 1e-3 <= magnitude < 1e5:
        return f"{value:.{digits}g}"
    return f"{value:.{digits - 1}e}"


def table(title: str, columns: Sequence[str], rows: Iterable[Sequence[str]],
          console: Console) -> Table:
    t = Table(title=title, box=box.SIMPLE_HEAD if console.is_terminal else box.ASCII2,
              title_justify="left", show_edge=False)
    for i, col in enumerate(columns):
        t.add_column(col, justify="left" if i == 0 else "right")
    for row in rows:
        t.add_row(*row)
    return t


def verdict(result: CommandResult) -> str:
    return "PASS" if result.passed else "FAIL"


def print_header(result: CommandResult, console: Console) -> None:
    console.print(f"[bold]impedtool {result.command}[/bold]: {result.spec or 'built-in default'}")


def print_notes(result: CommandResult, console: Console) -> None:
    for note in result.notes:
        console.print(f"note: {note}")
    style = "green" if result.passed else "red"
    console.print(f"[bold {style}]{verdict(result)}[/bold {style}]")


def render_derive(result: CommandResult, console: Console) -> None:
    print_header(result, console)
    tasks = result.inputs["task"]
    designs = result.inputs["impedance"]
    rows = []
    for axis, bounds in result.results["axes"].items():
        task = tasks[axis]
        design = designs.get(axis, {})
        rows.append([
            axis, fmt(task["force_limit"]), fmt(task["max_position_error"]),
            fmt(task["max_velocity_error"]), fmt(task["max_acceleration_error"]),
            fmt(bounds["stiffness_max"]), fmt(bounds["damping_max"]), fmt(bounds["inertia_max"]),
            fmt(design.get("stiffness")), fmt(design.get("damping")), fmt(design.get("inertia")),
            fmt(bounds["peak_force"]), fmt(bounds["force_margin"]),
            fmt(bounds["within_force_limit"]),
        ])
    console.print(table(
        "Force-limit bounds (eqs. 4-3 to 4-6)",
        ["axis", "F_M [N]", "dx [m]", "dv [m/s]", "da [m/s^2]", "K_max [N/m]", "B_max [N*s/m]",
         "J_max [kg]", "K", "B", "J", "peak [N]", "margin [N]", "ok"], rows, console))
    if any(a in ("rx", "ry", "rz") for a in result.results["axes"]):
        console.print(f"  {ROTATIONAL_UNITS_NOTE}")
    ins = result.results.get("insertion")
    if ins:
        pairs: list[tuple[str, Any]] = [
            ("insertion / lateral axis", f"{ins['insertion_axis']} / {ins['lateral_axis']}"),
            ("geometry factor Y_mis/(Z_R-Z_D)", ins["geometry_factor"]),
            ("friction limit cot(theta)", ins["friction_limit"]),
            ("min K_ins/K_lat, chamfer (eq. 4-16)", ins["min_stiffness_ratio"]),
            ("min K_ins/K_lat, slot", ins["min_slot_stiffness_ratio"]),
            ("design K_ins/K_lat", ins["stiffness_ratio"]),
            ("design max friction, chamfer", ins["max_friction"]),
            ("design max friction, slot", ins["slot_max_friction"]),
            ("chamfer margin F_T - F_mu [N]", ins["chamfer_margin"]),
            ("slot margin [N]", ins["slot_margin"]),
            ("chamfer ok", ins["chamfer_ok"]),
            ("slot ok", ins["slot_ok"]),
        ]
        console.print(table("Chamfered insertion (section 4.1.2)", ["quantity", "value"],
                            ([k, fmt(v)] for k, v in pairs), console))
    rec = result.results.get("recommended")
    if rec:
        console.print(table(
            "Recommended design: stiffest within force limits and jamming ratio",
            ["axis", "K", "B", "J", "peak [N]", "margin [N]", "limited by"],
            ([a, fmt(r["stiffness"]), fmt(r["damping"]), fmt(r["inertia"]), fmt(r["peak_force"]),
              fmt(r["force_margin"]), r["limited_by"]] for a, r in rec.items()), console))
    elif rec is None:
        console.print("Recommended design: none (no stiffness ratio avoids jamming)")
    print_notes(result, console)


def render_summary(results: Sequence[CommandResult], console: Console,
                   columns: Sequence[tuple[str, Callable[[CommandResult], Any]]]) -> None:
    """One row per spec, for runs over many files; notes only for the failing ones."""
    rows = [[r.spec or "-", *(fmt(get(r)) for _, get in columns), verdict(r)] for r in results]
    console.print(table(f"impedtool {results[0].command}: {len(results)} specs",
                        ["spec", *(name for name, _ in columns), "verdict"], rows, console))
    for r in results:
        if not r.passed:
            for note in r.notes:
                console.print(f"{r.spec}: note: {note}")
    failed = sum(not r.passed for r in results)
    console.print(f"{len(results) - failed} passed, {failed} failed")


def _insertion(key: str) -> Callable[[CommandResult], Any]:
    return lambda r: (r.results.get("insertion") or {}).get(key)


def _force_ok(r: CommandResult) -> Any:
    verdicts = [a["within_force_limit"] for a in r.results["axes"].values()
                if a["within_force_limit"] is not None]
    return all(verdicts) if verdicts else None


def render_derive_all(results: Sequence[CommandResult], console: Console) -> None:
    """Full tables for one spec; a summary row per spec for several."""
    if len(results) == 1:
        render_derive(results[0], console)
        return
    render_summary(results, console, [
        ("force ok", _force_ok),
        ("K_ins/K_lat", _insertion("stiffness_ratio")),
        ("min ratio", _insertion("required_stiffness_ratio")),
        ("max friction", _insertion("max_friction")),
        ("chamfer ok", _insertion("chamfer_ok")),
        ("slot ok", _insertion("slot_ok")),
    ])
