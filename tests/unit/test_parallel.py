"""`impedtool.core.parallel.parallel_map`: in order, on worker processes, and a worker's own
parallel work kept inside it (no processes of processes oversubscribing the cores)."""

from __future__ import annotations

import os
import sys

import pytest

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


WORKERS_SCRIPT = """
import time
from impedtool.core.parallel import parallel_map
def slow(x):
    time.sleep(60)
    return x
if __name__ == "__main__":
    parallel_map(slow, list(range(8)), jobs=2, threshold=2, chunksize=1)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl's parent-death signal")
@pytest.mark.parametrize("how", ["SIGTERM", "SIGKILL"])
def test_workers_die_with_their_command(tmp_path, how):
    """A command killed while its workers compute (issue 40: they lived on for 20 minutes):
    every worker is gone within a second of its parent."""
    import signal
    import subprocess
    import time

    script = tmp_path / "work.py"
    script.write_text(WORKERS_SCRIPT)
    parent = subprocess.Popen([sys.executable, str(script)])
    children: list[int] = []
    for _ in range(200):  # up to 20 s for the two workers to start
        children = _children(parent.pid)
        if len(children) >= 2:
            break
        time.sleep(0.1)
    assert len(children) >= 2
    parent.send_signal(getattr(signal, how))
    parent.wait(timeout=10)
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline and any(_alive(c) for c in children):
        time.sleep(0.05)
    assert not [c for c in children if _alive(c)]


def _children(pid: int) -> list[int]:
    from pathlib import Path

    out = []
    for task in Path(f"/proc/{pid}/task").glob("*/children"):
        out += [int(c) for c in task.read_text().split()]
    return out


def _alive(pid: int) -> bool:
    from pathlib import Path

    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"
