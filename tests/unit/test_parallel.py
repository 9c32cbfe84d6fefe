"""`impedtool.core.parallel.parallel_map`: in order, on worker processes, and a worker's own
parallel work kept inside it (no processes of processes oversubscribing the cores)."""

from __future__ import annotations

import os

from impedtool.core.parallel import parallel_map


def _square(x: int) -> int:
    return x * x


def _pid(_: int) -> int:
    return os.getpid()


def _parent(_: int) -> int:
    return os.getppid()


def _nested(_: int) -> list[int]:
    return parallel_map(_parent, range(4), 2, threshold=1)


def test_results_come_in_order_from_worker_processes():
    assert parallel_map(_square, range(50), 2, threshold=1) == [x * x for x in range(50)]
    assert os.getpid() not in parallel_map(_pid, range(4), 2, threshold=1)


def test_a_workers_own_parallel_map_runs_in_that_worker():
    # Run in the worker, the inner items' process is a child of this one; in a pool of the
    # worker's own, it would be the worker's child.
    for inner in parallel_map(_nested, range(2), 2, threshold=1, chunksize=1):
        assert inner == [os.getpid()] * 4
