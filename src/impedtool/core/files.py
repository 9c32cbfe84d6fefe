"""Files written whole: a reader sees the old file or the new one, never part of it."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from impedtool.core.errors import UsageError


def _ordinary_mode(path: Path) -> int:
    """The permissions ``open(path, "w")`` would leave: an existing file's own, else 0666 less
    the umask."""
    try:
        return path.stat().st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


STALE_AFTER = 600.0
"""A temporary of ours older than this (s) was left by a run that was killed: removed. A
younger one may belong to a run writing now, and is left alone."""


def _remove_stale_temporaries(directory: Path, name: str) -> None:
    import time

    now = time.time()
    for candidate in directory.glob(f".{name}.*.tmp"):
        try:
            if candidate.is_file() and not candidate.is_symlink() and \
                    now - candidate.stat().st_mtime > STALE_AFTER:
                candidate.unlink()
        except OSError:
            continue


def write_atomic(path: Path, text: str | bytes, option: str) -> None:
    """Write ``text`` to ``path`` through a temporary file renamed over it: a reader sees the old
    file or the whole new one. A symbolic link is written through (its target is replaced), and
    the file gets the permissions an ordinary write would give it."""
    if path.is_symlink():
        path = path.resolve()
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise UsageError(option, f"directory '{directory}' does not exist")
    mode = _ordinary_mode(path)
    _remove_stale_temporaries(directory, path.name)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(text.encode("utf-8") if isinstance(text, str) else text)
            handle.flush()
            os.fchmod(handle.fileno(), mode)
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise UsageError(option, f"cannot write '{path}': {exc.strerror}") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
