"""The JSON report's encoder: the standard library's values, laid out for reading and encoded
fast (long lists of plain values on one line, long lists of objects one object a line)."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from impedtool.report.json_report import LEAF_LIST, RECORD_LIST, encode, jsonable


def _document(poses: int) -> dict[str, object]:
    return {
        "boundary": [float(k) for k in range(20010)],
        "short": [1, 2],
        "intervals": [[0.0, 1.5], [2.0, 3.25]] * LEAF_LIST,
        "poses": [{"index": i, "margin": {"x": 1.0 / (i + 1), "y": None}, "pass": i % 2 == 0,
                   "name": f"pose \"{i}\" \u00e9"} for i in range(poses)],
    }


@pytest.mark.parametrize("poses", [3, RECORD_LIST - 1, RECORD_LIST, 1000])
def test_the_encoding_is_the_standard_librarys_json(poses):
    # Reference: json.dumps of the same document (the values, whatever the layout).
    document = _document(poses)
    text = encode(document)
    assert json.loads(text) == json.loads(json.dumps(document))


def test_long_lists_are_one_line_and_records_one_a_line():
    lines = encode(_document(1000)).splitlines()
    boundary = [line for line in lines if line.lstrip().startswith('"boundary"')]
    assert len(boundary) == 1 and boundary[0].rstrip(",").count(",") == 20009
    pose_lines = [line for line in lines if '"index": ' in line]
    assert len(pose_lines) == 1000  # each pose whole on its own line
    assert all(json.loads(line.strip().rstrip(","))["index"] == i
               for i, line in enumerate(pose_lines))
    # A short list of objects keeps the indented layout: its keys on lines of their own.
    short = encode(_document(3)).splitlines()
    assert sum('"index": ' in line for line in short) == 3
    assert not any('"index": ' in line and '"margin"' in line for line in short)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_nan_and_infinity_are_refused_in_every_layout(bad):
    for document in ({"x": bad}, {"xs": [bad] * LEAF_LIST},
                     {"rs": [{"v": bad}] * RECORD_LIST}):
        with pytest.raises(ValueError, match="not JSON compliant"):
            encode(document)


def _item_by_item(value):
    """The reference: every value converted on its own (what jsonable did before its table
    shapes): non-finite floats to their strings, tuples to lists."""
    if isinstance(value, (list, tuple)):
        return [_item_by_item(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


_numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.none(), st.integers(),
                     st.booleans())
_shapes = st.one_of(
    st.lists(_numbers, max_size=12),
    st.lists(st.tuples(st.floats(), st.floats()), max_size=8),
    st.lists(st.lists(st.tuples(st.floats(), st.floats()), max_size=3).map(tuple), max_size=8),
    st.lists(st.lists(_numbers, max_size=3), max_size=6),
    st.lists(st.lists(st.lists(_numbers, max_size=2), max_size=3), max_size=4),
)


@settings(max_examples=400, deadline=None)
@given(_shapes)
def test_table_shapes_are_converted_as_each_item_would_be(value):
    # jsonable's fast shapes (a column of floats and None, lines of float pairs, lines of lists
    # of float pairs) are chosen by the types they hold; mixed shapes (ints, booleans, None
    # among pairs) must take the general path. Reference: item-by-item conversion.
    assert jsonable(value) == _item_by_item(value)
    assert jsonable(tuple(value)) == _item_by_item(value)


def test_a_boundary_tables_intervals_keep_infinity_as_a_string():
    table = ((2002.1, math.inf),), ((0.0, 5.0), (7.5, math.inf)), ()
    assert jsonable(table) == [[[2002.1, "inf"]], [[0.0, 5.0], [7.5, "inf"]], []]
    assert jsonable((1.0, None, math.nan, -math.inf)) == [1.0, None, "nan", "-inf"]
