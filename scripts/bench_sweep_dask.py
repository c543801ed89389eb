"""Sweeps on Dask: the serial solve beside the same sweep on a local cluster of N worker processes.

    .venv/bin/python scripts/bench_sweep_dask.py [--workers 2] [--repeat 2]

Two sweeps: the Shadow hand's (models/sweeps/shadow_sphere.yaml: 729 candidates, one IK over the whole
hand each, since the wrist moves every finger) and a 1,000,000-candidate sweep of the built-in hand (300
IK solves, then the metric of every candidate). For each it prints the best of ``--repeat`` solves, serial
and on the cluster (the cluster started once beforehand: its start-up is printed apart), the speed-up, and
whether the two results are equal (every array of the result, NaN == NaN).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from benchlib import best_of, million_sweep

from dexmanip.distributed import DaskCluster, SweepRecipe, sweep_digest, sweep_recipe, task_sizes
from dexmanip.io.sweeps import load_sweep
from dexmanip.studies.sweep import SweepResult, solve_sweep

ROOT = Path(__file__).resolve().parent.parent
ARRAYS = ("point_indices", "status_code", "task_values", "score", "maximum", "max_axis", "minimum", "rank")


def same(a: SweepResult, b: SweepResult) -> bool:
    return all(np.array_equal(getattr(a, n), getattr(b, n), equal_nan=True) for n in ARRAYS)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    print(f"cores: {os.cpu_count()}; local cluster of {args.workers} worker processes, one thread each")
    with tempfile.TemporaryDirectory() as tmp:
        million = million_sweep(Path(tmp))
        sweeps = [("shadow_sphere (729, IK-bound)", ROOT / "models" / "sweeps" / "shadow_sphere.yaml"),
                  ("three-finger 1,000,000 (metric-bound)", million)]  # fmt: skip
        t0 = time.perf_counter()
        with DaskCluster(None, args.workers) as cluster:
            print(f"cluster start-up: {time.perf_counter() - t0:.2f} s ({cluster.describe()})")
            for label, file in sweeps:
                problem = load_sweep(file)
                t_serial, serial = best_of(lambda p=problem: solve_sweep(p), args.repeat)
                source = SweepRecipe(sweep_recipe(file), sweep_digest(problem))
                group_task_size, chunk_size = task_sizes(problem, args.workers)
                t_dask, dask = best_of(
                    lambda p=problem, s=source, g=group_task_size, c=chunk_size: solve_sweep(
                        p, executor=cluster, source=s, group_task_size=g, chunk_size=c
                    ),
                    args.repeat,
                )
                print(
                    f"{label:<40} serial {t_serial:7.2f} s   Dask x{args.workers} {t_dask:7.2f} s   "
                    f"speed-up {t_serial / t_dask:4.2f}x   same result: {'yes' if same(serial, dask) else 'NO'}"
                )


if __name__ == "__main__":
    main()
