"""What the baselines of the stability benchmarks share: bisection on K for K_min."""

from __future__ import annotations

from collections.abc import Callable


def bisect_stiffness_min(unstable: Callable[[float], bool], top: float = 2e4,
                         steps: int = 40) -> float:
    """The smallest stable K in [0, top] by bisection on a stability test (0 when K -> 0 is
    stable), as a user with a pole check and no boundary method would find it."""
    lo, hi = 0.0, top
    if not unstable(lo):
        return 0.0
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if unstable(mid) else (lo, mid)
    return hi
