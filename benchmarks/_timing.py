"""The one timer of the benchmark scripts."""

from __future__ import annotations

import time


def best_of(fn, repeat: int, *args, **kwargs) -> tuple[float, object]:
    """Best wall time of ``repeat`` calls ``fn(*args, **kwargs)`` (s), and the last call's result."""
    best, out = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn(*args, **kwargs)
        best = min(best, time.perf_counter() - start)
    return best, out
