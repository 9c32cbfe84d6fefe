"""Measured stability points to overlay on a boundary (report figures 5-6 and 5-8): a CSV of
(B, K, stable) observations, as the report's experiments recorded them.

Columns (a header row first; `#` lines and blank lines are skipped): ``damping`` (N*s/m),
``stiffness`` (N/m), ``stable`` (yes/no, true/false or 1/0) and optionally ``axis`` (x ... rz;
without it, every single-arm axis). Values are plain numbers in SI units. An error names the
file, the column and the row as an editor numbers it.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

from impedtool.core.errors import DataError
from impedtool.core.records import Axis
from impedtool.spec.yamlpos import FileReadError, read_regular_file

MAX_BYTES = 10_000_000
MAX_POINTS = 100_000
TRUE, FALSE = ("yes", "true", "1", "stable"), ("no", "false", "0", "unstable")
REQUIRED = ("damping", "stiffness", "stable")


@dataclass(frozen=True)
class Observation:
    """One measured point: at impedance (B, K) the loop was seen stable or not."""

    damping: float
    stiffness: float
    stable: bool
    axis: Axis | None = None


def load_observations(path: Path) -> tuple[Observation, ...]:
    file = str(path)
    try:
        raw = read_regular_file(path, MAX_BYTES)
    except FileReadError as exc:
        raise DataError(file, exc.problem) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataError(file, f"not UTF-8 text ({exc.reason})") from None
    rows = [(number, line) for number, line in enumerate(text.splitlines(), start=1)
            if line.strip() and not line.lstrip().startswith("#")]
    if not rows:
        raise DataError(file, "expected a header row (damping, stiffness, stable), found "
                              "nothing")
    header_line, header = rows[0][0], next(csv.reader([rows[0][1]]))
    names = [h.strip().lower() for h in header]
    missing = [c for c in REQUIRED if c not in names]
    if missing:
        raise DataError(file, f"expected columns {', '.join(REQUIRED)} (and optionally axis); "
                              f"found {', '.join(names) or 'none'}", row=header_line)
    if len(rows) - 1 > MAX_POINTS:
        raise DataError(file, f"expected at most {MAX_POINTS} observations, found "
                              f"{len(rows) - 1}")
    index = {n: i for i, n in enumerate(names)}
    out = []
    for number, line in rows[1:]:
        cells = next(csv.reader([line]))
        if len(cells) != len(names):
            raise DataError(file, f"expected {len(names)} values, found {len(cells)}",
                            row=number)

        def number_in(column: str, cells: list[str] = cells, number: int = number) -> float:
            cell = cells[index[column]].strip()
            try:
                value = float(cell)
            except ValueError:
                raise DataError(file, f"expected a number in SI units, found '{cell}'",
                                column=column, row=number) from None
            if not (math.isfinite(value) and value > 0):
                raise DataError(file, f"expected a positive finite number, found '{cell}'",
                                column=column, row=number)
            return value

        flag = cells[index["stable"]].strip().lower()
        if flag not in TRUE + FALSE:
            raise DataError(file, f"expected yes/no, true/false or 1/0, found '{flag}'",
                            column="stable", row=number)
        axis = None
        if "axis" in index:
            name = cells[index["axis"]].strip()
            axis = Axis.parse(name)
            if axis is None:
                raise DataError(file, f"expected an axis x, y, z, rx, ry or rz, found "
                                      f"'{name}'", column="axis", row=number)
        out.append(Observation(number_in("damping"), number_in("stiffness"), flag in TRUE,
                               axis))
    return tuple(out)
