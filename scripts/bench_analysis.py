"""Benchmark the analysis pipeline: grasp analyses per second and directional metrics per second.

Usage: python scripts/bench_analysis.py [--repeat N]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np
from benchlib import best_time

from dexmanip import analyze, load_grasp, place
from dexmanip.directions import direction_grid

GRASPS = Path(__file__).resolve().parent.parent / "models" / "grasps"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    print(f"cores: {os.cpu_count()}, numpy {np.__version__}")
    for name in ("paper_s1", "paper_s2"):
        grasp = place(load_grasp(GRASPS / f"{name}.yaml"))  # placed once (IK for S2): analyze() times the metrics
        n = 200
        t = best_time(lambda g=grasp, n=n: [analyze(g) for _ in range(n)], args.repeat)
        print(f"{name}: analyze()            {n / t:10.0f} analyses/s   ({t / n * 1e3:.3f} ms each)")
        for model in ("hard_finger", "soft_finger"):
            g = place(load_grasp(GRASPS / f"{name}.yaml", model=model))
            t = best_time(lambda g=g, n=n: [analyze(g) for _ in range(n)], args.repeat)
            print(f"{name}: analyze({model:<11}) {n / t:10.0f} analyses/s")
        result = analyze(grasp)
        grid = direction_grid(0.5)
        m = grid.directions.size // 3
        t = best_time(
            lambda r=result, grid=grid: [r.metric(k, grid.directions) for k in ("velocity", "angular", "force")],
            args.repeat,
        )
        print(f"{name}: metric() on a 0.5 deg grid, 3 metrics: {3 * m / t / 1e6:.2f} M directions/s ({m} directions)")
        t = best_time(lambda name=name: place(load_grasp(GRASPS / f"{name}.yaml")), args.repeat)
        print(f"{name}: load_grasp + place (cached hand, IK if needed): {t * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
