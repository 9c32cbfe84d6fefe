"""The numerics' array type: numpy arrays of floats (SI units), as the analyses pass them."""

from __future__ import annotations

from typing import Any

from numpy.typing import NDArray

FloatArray = NDArray[Any]
"""A numpy array of floats. numpy's scalar types leak into float arithmetic, so the element
type is left open."""
