"""What every figure shares: matplotlib with the non-interactive Agg backend (imported only
when a figure is drawn), and saving atomically in the format the file name asks for."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

from impedtool.core.files import write_atomic


def pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig: Any, path: Path) -> None:
    """Write the figure to ``path`` (.png, .svg or .pdf, checked by the request) atomically."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format=path.suffix.lower()[1:], dpi=130, bbox_inches="tight")
    write_atomic(path, buffer.getvalue(), option="--plot")
