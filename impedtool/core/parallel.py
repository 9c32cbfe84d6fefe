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


PR_SET_PDEATHSIG = 1
"""prctl(2)'s option: the signal the kernel sends this process when its parent dies."""


def _die_with(parent: int) -> None:
    """Linux: the kernel kills this worker when the process that forked it dies, by any signal
    (a CI job's timeout, SIGKILL included): no worker computes on for a command that is gone.
    A parent already gone before the request is caught by its pid."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes
    import signal

    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:
        os._exit(1)


def _one_thread_each(parent: int) -> None:
    """A worker's BLAS and OpenMP pools at one thread: the processes already use every core,
    and OpenBLAS's own threads, two per process on two cores, spin against each other (the
    workspace analysis ran eight times slower on two processes than on one). A worker's own
    parallel_map runs in the worker, for the same reason (`check`'s files over the cores, each
    file's sweeps inside). The worker dies with ``parent`` (:func:`_die_with`)."""
    global _in_worker
    from threadpoolctl import threadpool_limits

    _die_with(parent)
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
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context,
                               initializer=_one_thread_each, initargs=(os.getpid(),))
    try:
        for result in pool.map(fn, items, chunksize=chunk):
            out.append(result)
            if progress is not None:
                progress(len(out), total)
    except BaseException:
        # Interrupted (Ctrl-C, SIGTERM turned into an exit, a worker's error): the workers are
        # stopped now, not waited for, whatever they still had to do.
        _stop(pool)
        raise
    pool.shutdown(wait=True)
    return out


def _stop(pool: ProcessPoolExecutor) -> None:
    """Terminate a pool's workers at once and let it go."""
    processes = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=1.0)
        if process.is_alive():
            process.kill()
