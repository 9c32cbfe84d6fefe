"""One way to spread independent work over the machine's cores, with progress.

Every sweep, batch and check uses :func:`parallel_map`. Workers are forked (POSIX), so they
inherit the loaded modules and start in milliseconds; below ``threshold`` items, or with one
job, the work runs in this process, where workers would cost more than they save.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Protocol, TypeVar

T = TypeVar("T")
U = TypeVar("U")


class Progress(Protocol):
    """Told how many of the items are done (the command line draws a bar from it)."""

    def __call__(self, done: int, total: int) -> None: ...


def default_jobs() -> int:
    return os.cpu_count() or 1


_in_worker = False
"""True in a worker of :func:`parallel_map`: work it hands on runs in that worker."""


def _one_thread_each() -> None:
    """A worker's BLAS and OpenMP pools at one thread: the processes already use every core,
    and OpenBLAS's own threads, two per process on two cores, spin against each other (the
    workspace analysis ran eight times slower on two processes than on one). A worker's own
    parallel_map runs in the worker, for the same reason (`check`'s files over the cores, each
    file's sweeps inside)."""
    global _in_worker
    from threadpoolctl import threadpool_limits

    _in_worker = True
    threadpool_limits(1)


def parallel_map(fn: Callable[[T], U], items: Sequence[T], jobs: int | None = None,
                 progress: Progress | None = None, threshold: int = 16,
                 chunksize: int | None = None) -> list[U]:
    """``[fn(item) for item in items]``, in order, on ``jobs`` processes (default: all cores).

    ``fn`` must be a module-level function and the items picklable. ``progress`` is called
    after each finished item.
    """
    workers = jobs if jobs is not None else default_jobs()
    total = len(items)
    out: list[U] = []
    if workers <= 1 or total < threshold or sys.platform == "win32" or _in_worker:
        for item in items:
            out.append(fn(item))
            if progress is not None:
                progress(len(out), total)
        return out
    chunk = chunksize or max(1, math.ceil(total / (workers * 4)))
    context = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context,
                             initializer=_one_thread_each) as pool:
        for result in pool.map(fn, items, chunksize=chunk):
            out.append(result)
            if progress is not None:
                progress(len(out), total)
    return out
