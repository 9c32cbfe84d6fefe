"""Pieces several commands share."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import numpy as np

from impedtool.errors import DataError, ManyDataError

T = TypeVar("T")


@dataclass(frozen=True)
class SweepRequest:
    """A parameter sweep, ``--sweep PARAM=LO:HI:N``: N evenly spaced values from LO to HI."""

    parameter: str
    low: float
    high: float
    count: int

    def values(self) -> list[float]:
        return [float(v) for v in np.linspace(self.low, self.high, self.count)]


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
