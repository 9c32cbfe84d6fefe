"""A number printed beside its bound reads on the side it is on (issue 40)."""

from __future__ import annotations

import doctest

import pytest
from hypothesis import given
from hypothesis import strategies as st

import impedtool.core.numbers as numbers
from impedtool.core.numbers import against


def test_the_examples():
    assert doctest.testmod(numbers).failed == 0


@pytest.mark.parametrize(("value", "bound", "shown"), [
    (1.00013, 1.0, "1.0001"), (0.99987, 1.0, "0.9999"), (19.99995, 20.0, "19.9999"),
    (1.5625, 1.5625, "1.5625"), (1.0, 1.0, "1"), (1 + 1e-12, 1.0, "1.000000000001"), (0.5, 1.0, "0.5")])
def test_each_reads_on_its_side(value, bound, shown):
    assert against(value, bound) == shown


@given(st.floats(0.5, 2.0), st.floats(0.5, 2.0))
def test_the_printed_number_keeps_the_side(value, bound):
    printed = float(against(value, bound))
    assert (printed > bound) == (value > bound) and (printed < bound) == (value < bound)
