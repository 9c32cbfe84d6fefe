"""How a result record's fields appear in the JSON report (read by `report.json_report.jsonable`).

Result records are frozen dataclasses whose field names are the report's keys; these helpers
mark the fields that are not a plain key: data kept for figures only, a nested record whose
keys belong to its parent, a key left out where it does not apply, and keys that are Python
keywords (``pass``).
"""

from __future__ import annotations

from dataclasses import field
from typing import Any

SKIP = "skip"
FLATTEN = "flatten"
OMIT_NONE = "omit_none"


def figure_data(default: Any = None) -> Any:
    """A field for figures and renderers only: not written to the JSON report."""
    return field(default=default, metadata={"json": SKIP}, repr=False, compare=False)


def flattened(default: Any = ...) -> Any:
    """A nested record whose keys are written into its parent's (nothing when None)."""
    if default is ...:
        return field(metadata={"json": FLATTEN})
    return field(default=default, metadata={"json": FLATTEN})


def omitted_when_none(default: Any = None) -> Any:
    """A key written only when it has a value (the report's optional sections)."""
    return field(default=default, metadata={"json": OMIT_NONE})


def renamed(name: str, default: Any = ..., omit_none: bool = False) -> Any:
    """A field written under another key (``passed`` as ``pass``)."""
    metadata = {"json_name": name, **({"json": OMIT_NONE} if omit_none else {})}
    if default is ...:
        return field(metadata=metadata)
    return field(default=default, metadata=metadata)
