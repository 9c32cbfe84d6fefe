"""Data files at the input boundary: measurements and trials (:mod:`impedtool.data.measurements`),
read into SI arrays, with errors that name file, column and row."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TypeVar

from impedtool.core.errors import DataError, ManyDataError

T = TypeVar("T")


def load_each(paths: Sequence[str | Path], load: Callable[[str | Path], T]) -> list[T]:
    """Load every data file, collecting every file's problem before failing."""
    loaded, problems = [], []
    for path in paths:
        try:
            loaded.append(load(path))
        except DataError as exc:
            problems.append(exc)
    if len(problems) == 1:
        raise problems[0]
    if problems:
        raise ManyDataError(problems)
    return loaded
