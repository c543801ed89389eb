"""What the benchmark scripts share: the best wall time of repeated runs (scripts/bench_*.py import it)."""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable
from typing import Any


def best_of(fn: Callable[[], Any], repeat: int) -> tuple[float, Any]:
    """The smallest wall time [s] of ``repeat`` calls of ``fn`` (at least one), and the last call's result."""
    best, result = float("inf"), None
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
    return best, result


def wall(cmd: list[str], repeat: int, **kw: Any) -> float:
    """The smallest wall time [s] of ``repeat`` runs of a command (each must succeed)."""
    return best_of(lambda: subprocess.run(cmd, check=True, capture_output=True, **kw), repeat)[0]
