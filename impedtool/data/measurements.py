"""Measured time series at the input boundary: CSV (or NPZ) -> SI arrays, or a :class:`DataError`
that names the file, column and row.

Columns: ``t`` (s), positions ``x y z rx ry rz`` (m, rad) and forces ``fx fy fz tx ty tz``
(N, N*m), any subset. A header may carry units in brackets (``x[mm]``, ``fx[lbf]``,
``t[ms]``); ``mapping`` renames other headers to these names (``{"fx": "Force_X"}``).
"""

from __future__ import annotations

import math
import re
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from impedtool.core.errors import DataError, SpecError, excerpt
from impedtool.core.units import KINDS, QuantityError, to_si
from impedtool.data.bags import BagTopics, is_bag, read_bag
from impedtool.spec.yamlpos import load_yaml, parse_yaml

POSITION_COLUMNS = ("x", "y", "z", "rx", "ry", "rz")
FORCE_COLUMNS = ("fx", "fy", "fz", "tx", "ty", "tz")
FORCE_OF = dict(zip(POSITION_COLUMNS, FORCE_COLUMNS, strict=True))
KIND_OF = {"t": "time", **dict.fromkeys(("x", "y", "z"), "position"),
           **dict.fromkeys(("rx", "ry", "rz"), "angle"),
           **dict.fromkeys(("fx", "fy", "fz"), "force"),
           **dict.fromkeys(("tx", "ty", "tz"), "torque")}
MIN_SAMPLES = 256
MAX_RESAMPLE_FACTOR = 4
"""Resampling to a uniform rate may add at most this factor of samples: a gap that would need
more is refused (a timestamp typo would otherwise ask for terabytes)."""
MIN_TRIAL_SAMPLES = 10
"""A trial's rate, stalls and smoothness need a few samples at least."""
UNIFORM_TOLERANCE = 1e-3
"""Largest relative deviation of a time step from the median step for 'uniform' sampling."""

_HEADER = re.compile(r"^\s*([^\[\]]+?)\s*(?:\[(.*)\])?\s*$")


@dataclass
class Measurement:
    """One record: uniform time base and SI columns, with what loading had to change."""

    file: str
    sample_rate: float
    columns: dict[str, NDArray[Any]]
    notes: list[str] = field(default_factory=list)

    def axes(self) -> list[str]:
        """Axes with both a position and a force column."""
        return [a for a in POSITION_COLUMNS if a in self.columns and FORCE_OF[a] in self.columns]


def _base_name(raw: str) -> str:
    """A header's name before its [unit] bracket."""
    m = _HEADER.match(raw)
    return m.group(1) if m else raw.strip()


def _parse_header(file: str, names: list[str], mapping: Mapping[str, str]
                  ) -> list[tuple[str, float]]:
    """(canonical name, SI scale) per column; unknown columns are kept as ('', 1) and ignored."""
    reverse = {v: k for k, v in mapping.items()}
    out = []
    for raw in names:
        m = _HEADER.match(raw)
        base, unit = (m.group(1), m.group(2)) if m else (raw.strip(), None)
        name = reverse.get(raw.strip(), reverse.get(base, base)).strip().lower()
        if name not in KIND_OF:
            out.append(("", 1.0))
            continue
        scale = 1.0
        if unit:
            try:
                scale = to_si(f"1 {unit}", KINDS[KIND_OF[name]])
            except QuantityError as exc:
                raise DataError(file, f"unit '{unit}' in the header: {exc}", column=raw) from None
        out.append((name, scale))
    return out


REFERENCE = "reference"
"""The key under which `--reference COLUMN`'s column is kept (unscaled: its scale cancels)."""


def load_measurement(path: str | Path, mapping: Mapping[str, str] | None = None,
                     reference: str | None = None, topics: BagTopics | None = None
                     ) -> Measurement:
    """Read a CSV (header row, comma-separated), NPZ or ROS 2 bag record (a rosbag2 folder, an
    .mcap or .db3 file: :mod:`impedtool.data.bags`, ``topics``) and check it.

    Raises
    ------
    DataError
        Missing file, no ``t`` column, non-numeric or NaN cells, time not increasing,
        constant columns, too few samples, no axis with both position and force.
    """
    file = str(path)
    p = Path(path)
    bag = is_bag(p)
    if not bag:
        _require_regular(file, p)
    elif not p.exists():
        raise DataError(file, "no such file or folder")
    mapping = dict(mapping or {})
    leading: list[str] = []
    csv = p.suffix.lower() != ".npz" and not bag
    read_notes: list[str] = []
    if bag:
        names, data, read_notes = read_bag(file, p, topics or BagTopics())
    elif not csv:
        names, data = _read_npz(file, p)
    else:
        names, data = _read_csv(file, p, leading)

    def line_of(data_row: int) -> int | None:
        """The file line of a data row as an editor shows it (None in an NPZ)."""
        return _file_line(p, len(leading), data_row) if csv else data_row + 1

    parsed = _parse_header(file, names, mapping)
    columns: dict[str, NDArray[Any]] = {}
    raw_names: dict[str, str] = {}
    if reference is not None:
        # The header as written, or its name before a [unit] bracket.
        found = [i for i, raw in enumerate(names)
                 if raw.strip() == reference or _base_name(raw) == reference]
        if not found:
            shown = ", ".join(excerpt(n) for n in names[:8]) + (", ..." if len(names) > 8 else "")
            raise DataError(file, f"expected the reference column '{excerpt(reference)}' "
                                  f"(--reference); header has {shown}")
        parsed = [("", 1.0) if i == found[0] else p for i, p in enumerate(parsed)]
    for (name, scale), raw, col in zip(parsed, names, data.T, strict=True):
        if not name:
            continue
        if name in columns:
            raise DataError(file, f"column '{name}' appears twice", column=raw)
        columns[name] = col * scale if scale != 1.0 else col
        raw_names[name] = raw
    if "t" not in columns:
        shown = ", ".join(excerpt(n) for n in names[:8]) + (", ..." if len(names) > 8 else "")
        raise DataError(file, f"expected a time column 't'; header has {shown}")
    if reference is not None:
        columns[REFERENCE] = data.T[found[0]]
        raw_names[REFERENCE] = names[found[0]]
    for name, col in columns.items():
        bad = np.flatnonzero(~np.isfinite(col))
        if bad.size:
            raise DataError(file, "expected a number, got NaN or an empty cell",
                            column=raw_names[name], row=line_of(int(bad[0])))
    n = columns["t"].size
    if n < MIN_SAMPLES:
        raise DataError(file, f"expected at least {MIN_SAMPLES} samples, got {n}")
    t = columns["t"]
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        raise DataError(file, f"expected increasing time, got t = {t[bad[0] + 1]:g} s after "
                              f"{t[bad[0]]:g} s", column=raw_names["t"],
                        row=line_of(int(bad[0]) + 1))
    step = float(np.median(dt))
    notes = list(read_notes)
    # Nothing read is dropped silently: a column impedtool does not use is named.
    unused = [raw for i, ((name, _), raw) in enumerate(zip(parsed, names, strict=True))
              if not name and (reference is None or i != found[0])]
    if unused:
        notes.append(f"{file}: column{'s' if len(unused) > 1 else ''} "
                     f"{', '.join(repr(excerpt(u)) for u in unused[:8])}"
                     f"{', ...' if len(unused) > 8 else ''} read and not used (impedtool uses "
                     "t, the positions x y z rx ry rz and the forces and torques fx fy fz tx "
                     "ty tz; --column NAME=HEADER maps another header)")

    deviation = float(np.max(np.abs(dt - step)) / step)
    if deviation > UNIFORM_TOLERANCE:
        length = (t[-1] - t[0]) / step + 1
        if length > MAX_RESAMPLE_FACTOR * n:
            jump = int(np.argmax(dt))
            raise DataError(file, f"a time step of {dt[jump]:g} s against the median {step:g} s "
                            f"would resample the record to {length:.3g} samples (a typo in t?); "
                            f"at most {MAX_RESAMPLE_FACTOR} times its {n} are made",
                            column=raw_names["t"],
                            row=_file_line(p, 0, jump + 1) if csv else None)
        uniform = t[0] + step * np.arange(math.floor((t[-1] - t[0]) / step) + 1)
        for name in list(columns):
            if name != "t":
                columns[name] = np.interp(uniform, t, columns[name])
        columns["t"] = uniform
        notes.append(f"{file}: time steps vary by up to {deviation:.1%} of the median "
                      f"{step:.6g} s; resampled linearly to a uniform {1 / step:.6g} Hz")
    for name, col in columns.items():
        if name != "t" and np.ptp(col) == 0:
            raise DataError(file, "column is constant: nothing to identify from it",
                            column=raw_names[name])
    measurement = Measurement(file, 1.0 / step, columns, notes)
    if not measurement.axes():
        present = sorted(c for c in columns if c != "t")
        raise DataError(file, "expected at least one axis with both a position and its force "
                              f"(x and fx, ..., rz and tz); found {', '.join(present) or 'none'}")
    for axis in POSITION_COLUMNS:
        alone = (axis in columns) != (FORCE_OF[axis] in columns)
        if alone:
            missing = FORCE_OF[axis] if axis in columns else axis
            notes.append(f"{file}: '{missing}' is missing, so axis {axis} is not identified")
    return measurement


def _read_npz(file: str, p: Path) -> tuple[list[str], NDArray[Any]]:
    try:
        # Our own handle, so that it is closed even when numpy refuses the archive.
        with p.open("rb") as handle, np.load(handle, allow_pickle=False) as archive:
            names = list(archive.files)
            arrays = [np.asarray(archive[n], dtype=float).ravel() for n in names]
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise DataError(file, f"cannot read as NPZ (truncated or not an NPZ archive): "
                        f"{excerpt(str(exc), 60)}") from None
    lengths = {a.size for a in arrays}
    if len(lengths) != 1:
        raise DataError(file, f"arrays differ in length: {sorted(lengths)}")
    return names, np.column_stack(arrays)


_ROW_COL = re.compile(r"at row (\d+), column (\d+)")
_COLUMNS_CHANGED = re.compile(r"number of columns changed from (\d+) to (\d+) at row (\d+)")


def _file_line(p: Path, skipped: int, data_row: int) -> int:
    """The file's line number (1-based, as an editor shows it) of the ``data_row``-th data line
    (0-based) after the header: comment and blank lines are counted as the file has them."""
    with p.open("r", encoding="utf-8-sig", errors="replace") as handle:
        seen = -1
        for number, line in enumerate(handle, start=1):
            if number <= skipped + 1:
                continue
            stripped = line.strip()
            if not stripped or stripped.startswith("#"):
                continue
            seen += 1
            if seen == data_row:
                return number
    return skipped + 2 + data_row


def _require_regular(file: str, p: Path) -> None:
    """A data file must be a regular file: a FIFO would block and a device never end."""
    import stat

    try:
        mode = p.stat().st_mode
    except FileNotFoundError:
        raise DataError(file, "file not found") from None
    except OSError as exc:
        raise DataError(file, f"cannot read: {exc.strerror}") from None
    if stat.S_ISDIR(mode):
        raise DataError(file, "is a directory, expected a data file")
    if not stat.S_ISREG(mode):
        raise DataError(file, "is not a regular file (a pipe, device or socket); refused")


def _read_csv(file: str, p: Path, comments: list[str] | None = None
              ) -> tuple[list[str], NDArray[Any]]:
    """Header names and data; leading '#' lines are skipped (and collected into ``comments``)."""
    skipped = 0
    # utf-8-sig: the byte-order mark that spreadsheet programs write is not part of the header.
    with p.open("r", encoding="utf-8-sig", errors="replace") as handle:
        header = handle.readline()
        while header.startswith("#"):
            if comments is not None:
                comments.append(header[1:].strip())
            skipped += 1
            header = handle.readline()
        if not header.strip():
            raise DataError(file, "expected a header row naming the columns, got an empty line",
                            row=skipped + 1)
        names = [h.strip() for h in header.rstrip("\n\r").split(",")]
        try:
            data = np.loadtxt(handle, delimiter=",", dtype=float, ndmin=2)
        except ValueError as exc:
            text = str(exc)
            m = _ROW_COL.search(text)
            if m:
                row, col = int(m.group(1)), int(m.group(2))
                column = names[col - 1] if 0 < col <= len(names) else str(col)
                found = re.search(r"could not convert string '([^']*)'", text)
                # A short excerpt only: the file may not be a measurement at all.
                what = f"'{excerpt(found.group(1))}'" if found else "text"
                # numpy counts the data rows from 0, leaving out comment and blank lines.
                raise DataError(file, f"expected a number, got {what}", column=column,
                                row=_file_line(p, skipped, row)) from None
            short = _COLUMNS_CHANGED.search(text)
            if short:
                # Here numpy counts the data rows from 1.
                raise DataError(file, f"expected {len(names)} cells as the header names, got "
                                f"{short.group(2)}", row=_file_line(p, skipped,
                                                                     int(short.group(3)) - 1)
                                ) from None
            raise DataError(file, f"cannot read the rows: {text.splitlines()[0]}") from None
    if data.size == 0:
        raise DataError(file, "no data rows after the header")
    if data.shape[1] != len(names):
        raise DataError(file, f"header names {len(names)} columns, rows have {data.shape[1]}")
    return names, data


@dataclass
class Trial:
    """A recorded insertion: SI columns (``t``; per axis position ``y``, reference ``y_ref``,
    force ``fy`` ...), the impedance used and the target depth, from the file's header comments
    (``# impedance: {...}``, ``# target: {...}``, YAML flow mappings) or a side-car YAML."""

    file: str
    columns: dict[str, NDArray[Any]]
    impedance: dict[str, dict[str, float]]
    target: dict[str, float]
    completion_tolerance: float | None = None
    """How close to the target (m) counts as complete, where the trial says (simulate does)."""


def _trial_kind(name: str) -> str | None:
    base = name[:-4] if name.endswith("_ref") else name
    if base in KIND_OF:
        return KIND_OF[base]
    if base.startswith("f") and base[1:] in KIND_OF:
        return "torque" if base[1:].startswith("r") else "force"
    return None


def load_trial(path: str | Path) -> Trial:
    """Read a trial CSV (as `impedtool simulate --csv` writes, or from hardware)."""
    file = str(path)
    p = Path(path)
    _require_regular(file, p)
    comments: list[str] = []
    names, data = _read_csv(file, p, comments)
    meta: dict[str, Any] = {}
    for line in comments:
        key, sep, value = line.partition(":")
        if sep and key.strip() in ("impedance", "target", "completion_tolerance"):
            # The spec loader's protections (size, alias budget, depth) for every YAML read.
            try:
                meta[key.strip()] = parse_yaml(value, file).data
            except SpecError as exc:
                raise DataError(file, f"header '{key.strip()}:' is not a YAML mapping: "
                                f"{exc.problems[0].problem}") from None
    sidecar = p.with_suffix(".yaml")
    if sidecar.is_file():
        try:
            extra = load_yaml(sidecar).data or {}
        except SpecError as exc:
            raise DataError(str(sidecar), exc.problems[0].problem) from None
        if not isinstance(extra, dict):
            raise DataError(str(sidecar), "expected a mapping with 'impedance' and 'target'")
        meta.update({k: v for k, v in extra.items() if k in ("impedance", "target")})
    columns: dict[str, NDArray[Any]] = {}
    for raw, col in zip(names, data.T, strict=True):
        m = _HEADER.match(raw)
        base, unit = (m.group(1).strip(), m.group(2)) if m else (raw.strip(), None)
        kind = _trial_kind(base)
        if kind is None:
            continue
        scale = 1.0
        if unit:
            try:
                scale = to_si(f"1 {unit}", KINDS[kind])
            except QuantityError as exc:
                raise DataError(file, f"unit '{unit}' in the header: {exc}", column=raw) from None
        bad = np.flatnonzero(~np.isfinite(col))
        if bad.size:
            raise DataError(file, "expected a number, got NaN", column=raw,
                            row=_file_line(p, len(comments), int(bad[0])))
        if base in columns:
            raise DataError(file, f"column '{base}' appears twice (as '{excerpt(raw)}' too)",
                            column=raw)
        columns[base] = col * scale
    if "t" not in columns:
        raise DataError(file, "expected a time column 't'")
    if columns["t"].size < MIN_TRIAL_SAMPLES:
        raise DataError(file, f"expected at least {MIN_TRIAL_SAMPLES} samples in a trial, got "
                        f"{columns['t'].size}")
    if np.any(np.diff(columns["t"]) <= 0):
        row = _file_line(p, len(comments), int(np.flatnonzero(np.diff(columns["t"]) <= 0)[0]) + 1)
        raise DataError(file, "expected increasing time", column="t", row=row)
    impedance = meta.get("impedance") or {}
    target = meta.get("target") or {}
    if not isinstance(impedance, dict) or not isinstance(target, dict):
        raise DataError(file, "expected 'impedance' and 'target' to be mappings")
    depths = {}
    for k, v in target.items():
        if not _finite(v):
            raise DataError(file, f"expected '# target:' depths in m as numbers, got "
                            f"{k}: {excerpt(repr(v))} (not a finite number)",
                            row=_header_line(comments, "target"))
        depths[str(k)] = float(v)
    tolerance = meta.get("completion_tolerance")
    if tolerance is not None and (not _finite(tolerance) or not tolerance >= 0):
        raise DataError(file, f"expected '# completion_tolerance:' in m, got "
                        f"{excerpt(repr(tolerance))}",
                        row=_header_line(comments, "completion_tolerance"))
    return Trial(file, columns, impedance, depths,
                 None if tolerance is None else float(tolerance))


def _finite(value: object) -> bool:
    """A finite number as YAML gives it (an integer of 400 digits is no float: not finite)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def _header_line(comments: list[str], key: str) -> int | None:
    """The file's line (1-based) of the comment header ``# key:``, where there is one."""
    return next((i + 1 for i, line in enumerate(comments)
                 if line.partition(":")[0].strip() == key), None)
