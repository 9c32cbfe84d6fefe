"""Readable tables for people, with rich (plain text when not a terminal; NO_COLOR honoured).

The pieces every command's rendering shares: the console, number formatting, a table, the
header and the closing verdict.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from typing import Any, TextIO

from rich import box
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from impedtool.core.result import CommandResult

AnyResult = CommandResult[Any, Any]


class PlainTable:
    """A long table laid out as plain text lines (see PLAIN_ROWS)."""

    def __init__(self, lines: list[str]) -> None:
        self.lines = lines

    def __str__(self) -> str:
        return "\n".join(self.lines)


class _Console(Console):
    """rich's console, writing a PlainTable's lines as they are: rich would crop each to the
    width and split the text once per line (quadratic in the rows)."""

    def print(self, *objects: Any, **options: Any) -> None:
        if len(objects) == 1 and isinstance(objects[0], PlainTable):
            self.file.write(str(objects[0]) + "\n")
            return
        super().print(*objects, **options)


def make_console(stream: TextIO | None = None) -> Console:
    stream = stream or sys.stdout
    is_tty = stream.isatty()
    return _Console(file=stream, no_color="NO_COLOR" in os.environ or not is_tty,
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


PLAIN_ROWS = 200
"""A table of more rows is laid out as plain text, not by rich: rich measures and wraps every
cell (about 0.25 ms a row), which for a 20010-row table costs seconds."""


def table(title: str, columns: Sequence[str], rows: Iterable[Sequence[str]],
          console: Console) -> Table | PlainTable:
    cells = [list(r) for r in rows]
    if len(cells) > PLAIN_ROWS:
        return _plain_table(title, columns, cells)
    # Units in brackets ("[s]", "[rad/s]") are text, not rich markup: escape every cell.
    t = Table(title=escape(title), box=box.SIMPLE_HEAD if console.is_terminal else box.ASCII2,
              title_justify="left", show_edge=False)
    for i, col in enumerate(columns):
        # Folded, never cut with an ellipsis: a header must keep its unit.
        t.add_column(escape(col), justify="left" if i == 0 else "right", overflow="fold")
    for row in cells:
        t.add_row(*(escape(cell) for cell in row))
    return t


def _plain_table(title: str, columns: Sequence[str], rows: list[list[str]]) -> PlainTable:
    """The ASCII layout of a long table: one line per row, columns as wide as their widest
    cell (first left-aligned, the rest right-aligned), nothing folded or cut."""
    widths = [max(len(columns[i]), *(len(r[i]) for r in rows)) for i in range(len(columns))]

    def line(cells: Sequence[str]) -> str:
        return " | ".join(c.ljust(w) if i == 0 else c.rjust(w)
                          for i, (c, w) in enumerate(zip(cells, widths, strict=True)))

    rule = "-+-".join("-" * w for w in widths)
    return PlainTable([title, line(columns), rule, *(line(r) for r in rows)])


def pairs_table(title: str, pairs: Iterable[tuple[str, Any]], console: Console
                ) -> Table | PlainTable:
    """A two-column quantity/value table."""
    return table(title, ["quantity", "value"], ([k, fmt(v)] for k, v in pairs), console)


def verdict(result: AnyResult) -> str:
    if result.passed is None:
        return "NOTHING JUDGED"
    if result.passed:
        return "PASS"
    return "INCONCLUSIVE" if result.inconclusive else "FAIL"


def print_header(result: AnyResult, console: Console) -> None:
    console.print(f"[bold]impedtool {result.command}[/bold]: {result.spec or 'built-in default'}")


def print_notes(result: AnyResult, console: Console) -> None:
    for note in result.notes:
        console.print(f"note: {note}", markup=False)
    style = {True: "green", False: "red", None: "yellow"}[result.passed]
    console.print(f"[bold {style}]{verdict(result)}[/bold {style}]")


def render_summary(results: Sequence[AnyResult], console: Console,
                   columns: Sequence[tuple[str, Callable[[Any], Any]]]) -> None:
    """One row per spec, for runs over many files; notes only for the failing ones."""
    rows = [[r.spec or "-", *(fmt(get(r)) for _, get in columns), verdict(r)] for r in results]
    console.print(table(f"impedtool {results[0].command}: {len(results)} specs",
                        ["spec", *(name for name, _ in columns), "verdict"], rows, console))
    for r in results:
        if r.passed is False:
            for note in r.notes:
                console.print(f"{r.spec}: note: {note}", markup=False)
    failed = sum(r.passed is False for r in results)
    unjudged = sum(r.passed is None for r in results)
    line = f"{len(results) - failed - unjudged} passed, {failed} failed"
    console.print(line + (f", {unjudged} with nothing judged" if unjudged else ""))
