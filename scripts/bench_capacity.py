"""Benchmark the capacities: all four of S1 per grasp, and the 42,875-candidate S1 sweep ranked by force capacity.

Prints the figures of issue 20's "Done when" (targets: <= 2 ms per grasp for the four capacities of S1;
<= 60 s for the sweep ranked by force capacity on 2 cores), each the best of --repeat runs, with the CPU
time beside the wall time (on a shared machine the wall time includes waiting for a core).
Usage: python scripts/bench_capacity.py [--repeat N] [--workers N] [--skip-sweep]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
from benchlib import best_of

ROOT = Path(__file__).resolve().parent.parent


def cpu_and_wall(fn, repeat: int) -> tuple[float, float]:
    """Best CPU time and best wall time [s] of ``repeat`` calls of ``fn``."""
    cpu = float("inf")
    for _ in range(max(1, repeat)):
        t0 = time.process_time()
        fn()
        cpu = min(cpu, time.process_time() - t0)
    return cpu, best_of(fn, repeat)[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--skip-sweep", action="store_true")
    args = parser.parse_args()

    import scipy

    import dexmanip as dm
    from dexmanip.capacity import build_capacity
    from dexmanip.capacity.ranking import rank_by_capacity

    print(f"cores: {os.cpu_count()}, load average {os.getloadavg()[0]:.1f}, scipy {scipy.__version__} (HiGHS)")
    s1 = dm.place(dm.load_grasp(ROOT / "models" / "grasps" / "paper_s1.yaml"))
    d = np.array([0.0, 0.0, 1.0])
    n = 200
    problem = build_capacity(s1)

    def solve_n() -> None:
        for _ in range(n):
            problem.solve(d)

    def build_solve_n() -> None:
        for _ in range(n):
            build_capacity(s1).solve(d)

    def build_n() -> None:
        for _ in range(n):
            build_capacity(s1)

    for label, fn in (
        ("build (placed S1)", build_n),
        ("solve all four (one HiGHS call)", solve_n),
        ("build + solve all four", build_solve_n),
    ):
        cpu, wall = cpu_and_wall(fn, args.repeat)
        print(f"{label:<36} {wall / n * 1e3:7.3f} ms wall, {cpu / n * 1e3:7.3f} ms CPU per grasp  (target <= 2 ms)")

    if args.skip_sweep:
        return
    t0 = time.perf_counter()
    sweep = dm.sweep(ROOT / "models" / "sweeps" / "paper_s1_contacts.yaml")
    t_sweep = time.perf_counter() - t0
    ranking = rank_by_capacity(sweep, d, workers=args.workers)
    total = t_sweep + ranking.seconds_blocks + ranking.seconds_lp
    ok = int(np.sum(sweep.status_code == 0))
    print(
        f"sweep of {len(sweep)} candidates ({ok} ok) ranked by force capacity along +z: {total:.1f} s "
        f"(sweep {t_sweep:.1f} s, blocks {ranking.seconds_blocks:.2f} s, {ok} LPs {ranking.seconds_lp:.1f} s "
        f"on {ranking.workers} workers)  (target <= 60 s)"
    )
    by_m = sweep.top(5)
    print("  top 5 by force capacity [N]:", ", ".join(f"{i} ({ranking.values[i]:.1f})" for i in ranking.top(5)))
    print(
        "  top 5 by M_v(+z) [m^2]:      ",
        ", ".join(f"{i} ({sweep.score[i]:.3e}; {ranking.values[i]:.1f} N)" for i in by_m),
    )


if __name__ == "__main__":
    main()
