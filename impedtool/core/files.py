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
"""A temporary of ours whose writer cannot be told (no process id in its name) is removed once
older than this (s)."""


def _writer_gone(candidate: Path) -> bool:
    """Whether the run that wrote ``candidate`` (``.NAME.PID.RANDOM.tmp``) has ended: its
    process no longer exists (a kill -9 inside the write window leaves such a file)."""
    import time

    parts = candidate.name.rsplit(".", 3)
    if len(parts) == 4 and parts[1].isdigit():
        pid = int(parts[1])
        if pid == os.getpid():
            return False
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        except OSError:
            return False  # alive, another user's
        return False
    return time.time() - candidate.stat().st_mtime > STALE_AFTER


def _remove_stale_temporaries(directory: Path, name: str) -> None:
    for candidate in directory.glob(f".{name}.*.tmp"):
        try:
            if candidate.is_file() and not candidate.is_symlink() and _writer_gone(candidate):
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
    # The writer's process id in the name: the next write removes what a killed run left.
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp",
                               dir=directory)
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
