"""What the benchmark scripts share: the best wall time of repeated runs, the 1M-candidate sweep (bench_*.py)."""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any


def best_of(fn: Callable[[], Any], repeat: int) -> tuple[float, Any]:
    """The smallest wall time [s] of ``repeat`` calls of ``fn`` (at least one), and the last call's result."""
    best, result = float("inf"), None
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
    return best, result


def best_time(fn: Callable[[], Any], repeat: int) -> float:
    """The smallest wall time [s] of ``repeat`` calls of ``fn``."""
    return best_of(fn, repeat)[0]


def wall(cmd: list[str], repeat: int, **kw: Any) -> float:
    """The smallest wall time [s] of ``repeat`` runs of a command (each must succeed)."""
    return best_time(lambda: subprocess.run(cmd, check=True, capture_output=True, **kw), repeat)


def million_sweep(folder: Path) -> Path:
    """Write the 1,000,000-candidate S1 sweep (100 points per fingertip, metric-bound) into ``folder``."""
    base = Path(__file__).resolve().parent.parent / "models" / "grasps" / "paper_s1.yaml"
    path = folder / "million.yaml"
    path.write_text(
        f"name: million\nbase: {base}\nmetric: velocity\ntask_direction: [1, 0, 0]\ntop_k: 5\nik_restarts: 0\n"
        "regions:\n"
        "  c1: {azimuth_deg: [150, 210], elevation_deg: [-30, 30], grid: [10, 10]}\n"
        "  c2: {azimuth_deg: [270, 330], elevation_deg: [-30, 30], grid: [10, 10]}\n"
        "  c3: {azimuth_deg: [30, 90], elevation_deg: [-30, 30], grid: [10, 10]}\n"
    )
    return path
