"""Command-line option values to SI numbers and records: the checks every request makes
before any work, each failure a :class:`UsageError` naming the option."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from impedtool.core.errors import UsageError
from impedtool.core.records import Axis

PLOT_SUFFIXES = (".png", ".svg", ".pdf")


def axis(text: str | None, option: str = "--axis") -> Axis | None:
    if text is None:
        return None
    found = Axis.parse(text)
    if found is None:
        raise UsageError(option, f"expected one of x y z rx ry rz, got '{text}'")
    return found


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def quantities(text: str, kind: str, option: str) -> list[float]:
    """'0.09,0.1' or '1.5 N*s/cm, 2 N*s/cm' -> SI floats."""
    from impedtool.core.units import KINDS, QuantityError, to_si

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


def triple(text: str, kinds: tuple[str, str, str], option: str) -> tuple[float, float, float]:
    """'0.5 N, 1 N, 0 N*m' -> three SI floats, each of its own kind (a bare number is SI)."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3:
        raise UsageError(option, f"expected three comma-separated values, got {len(parts)}")
    a, b, c = (quantities(part, kind, option)[0] for part, kind in zip(parts, kinds, strict=True))
    return a, b, c


def value_range(text: str, kind: str, option: str) -> tuple[float, float, int]:
    """'LO:HI:N' -> (LO, HI, N) in SI, with HI > LO and N >= 2."""
    parts = text.split(":")
    if len(parts) != 3:
        raise UsageError(option, f"expected LO:HI:N, got '{text}'")
    lo, hi = (quantities(p, kind, option)[0] for p in parts[:2])
    try:
        count = int(parts[2])
    except ValueError:
        raise UsageError(option, f"expected a whole number of points N, got '{parts[2]}'") from None
    if count < 2:
        raise UsageError(option, f"expected N >= 2 points, got {count}")
    if not hi > lo:
        raise UsageError(option, f"expected HI > LO, got {lo:g}:{hi:g}")
    return lo, hi, count


def sweep(text: str, kinds: dict[str, str], option: str = "--sweep") -> tuple[str, float, float, int]:
    """'PARAM=LO:HI:N' with PARAM one of ``kinds`` (parameter -> kind of quantity)."""
    name, _, spec_range = text.partition("=")
    if name not in kinds or not spec_range:
        raise UsageError(option, f"expected PARAM=LO:HI:N with PARAM one of "
                                 f"{', '.join(kinds)}, got '{text}'")
    lo, hi, n = value_range(spec_range, kinds[name], option)
    return name, lo, hi, n


def output_path(text: str | None, option: str, suffixes: tuple[str, ...] | None = None,
                inputs: Sequence[Path | str | None] = ()) -> Path | None:
    """A file the command will write: its directory must exist, and it must not be one of the
    command's inputs (checked before any work)."""
    if text is None or text == "-":
        return None
    path = Path(text)
    for given in inputs:
        if given is not None and Path(given).exists() and path.exists() and \
                path.resolve() == Path(given).resolve():
            raise UsageError(option, f"'{text}' is an input of this command; refusing to write "
                                     "over it")
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise UsageError(option, f"expected a {', '.join(suffixes[:-1])} or {suffixes[-1]} file "
                                 f"name, got '{text}'")
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise UsageError(option, f"directory '{directory}' does not exist")
    return path


def positive(value: float, option: str, what: str = "a positive number") -> float:
    if not (math.isfinite(value) and value > 0):
        raise UsageError(option, f"expected {what}, got {value}")
    return value


def jobs(value: int | None) -> int | None:
    if value is not None and value < 1:
        raise UsageError("--jobs", f"expected at least 1 worker, got {value}")
    return value
