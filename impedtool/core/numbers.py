"""Numbers read against a bound: printed with enough digits to show which side they are on."""

from __future__ import annotations

import math

MOST_DIGITS = 15
"""Significant digits at most (a double's): past them two different numbers print alike."""


def against(value: float, bound: float, digits: int = 4) -> str:
    """``value`` in ``digits`` significant digits, or as many more as it takes not to read as
    ``bound`` when it differs from it: a spectral radius 1.00013 compared with 1 prints
    '1.0001', not '1'; a misalignment of 19.99995 mm against 20 mm prints '19.9999'; a value
    equal to its bound prints as itself (1.5625 against 1.5625: '1.5625', not '1.562').

    >>> against(1.00013, 1.0)
    '1.0001'
    >>> against(0.998, 1.0)
    '0.998'
    >>> against(19.99995, 20.0)
    '19.9999'
    >>> against(1.5625, 1.5625)
    '1.5625'
    >>> against(1.0, 1.0)
    '1'
    """
    if not (math.isfinite(value) and math.isfinite(bound)):
        return f"{value:.{digits}g}"
    for n in range(digits, MOST_DIGITS + 1):
        shown = f"{value:.{n}g}"
        read = float(shown)
        if (read == value) if value == bound else (
                read != bound and (read > bound) == (value > bound)):
            return shown
    return repr(value)
