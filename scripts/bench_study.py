"""Designs per second of a 64-design study with 1 and with 2 local Dask workers, and the parallel efficiency.

    .venv/bin/python scripts/bench_study.py [--study models/studies/three_finger_links.yaml] [--workers 1 2]

For each worker count a local cluster (127.0.0.1, one thread per worker process) is started and warmed up
(every worker imports dexmanip and solves the base design once), then the whole study runs through
``run_study(..., scheduler=address)`` into a fresh folder: every design's sweep, the Parquet partitions,
the top-k grasp files and the summary. The rate is designs / that wall time; cluster start-up is printed
apart. Speed-up = rate(n) / rate(1) (best of --repeat); efficiency = speed-up / n. "The workers computed
x% of the time" is their CPU time over n x the wall time: below 100%, other processes took the cores; just
before each n-worker run the script measures how much faster n busy Python processes finish n equal jobs
than one finishes one (the speed-up the machine can give at that moment). The tables of all runs must be
equal (objective, status of every design), else the script fails.
"""

from __future__ import annotations

import argparse
import logging
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dexmanip.distributed import evaluate_design, run_study
from dexmanip.io.studies import load_study

MODELS = Path(__file__).resolve().parent.parent / "models"


def _warm(common: dict) -> float:
    """Import everything and solve the base design once in this worker; its wall time [s]."""
    t0 = time.perf_counter()
    evaluate_design(common, {"index": -1, "variables": {}})
    return time.perf_counter() - t0


def _spin(n: int) -> float:
    """Pure-Python busy work (n loop steps); its CPU time [s]."""
    t0 = time.process_time()
    x = 0
    for i in range(n):
        x = (x + i * i) % 1000003
    return time.process_time() - t0


def machine_speedup(workers: int, n: int = 3_000_000) -> float:
    """How much faster ``workers`` processes finish ``workers`` equal jobs than one process finishes one.

    The speed-up this machine can give right now (1.0 x workers when its cores are free; less when other
    processes hold them): the ceiling for the study's speed-up at that moment.
    """
    import concurrent.futures as cf

    with cf.ProcessPoolExecutor(max_workers=workers) as pool:
        list(pool.map(_spin, [1000] * workers))  # start the processes
        t0 = time.perf_counter()
        list(pool.map(_spin, [n]))
        one = time.perf_counter() - t0
        t0 = time.perf_counter()
        list(pool.map(_spin, [n] * workers))
        many = time.perf_counter() - t0
    return workers * one / many


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", type=Path, default=MODELS / "studies" / "three_finger_links.yaml")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeat", type=int, default=1, help="alternate the worker counts this often; best of each")
    args = parser.parse_args()

    from dask.distributed import Client, LocalCluster

    problem = load_study(args.study)
    n = len(problem.designs)
    print(
        f"study {problem.name!r} ({args.study}): {n} designs; {platform.machine()}, os.cpu_count() = {os.cpu_count()}"
    )
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} (other processes slow every rate)")
    rates: dict[int, float] = {}
    ceilings: dict[int, list[float]] = {}
    tables = {}
    with tempfile.TemporaryDirectory(prefix="bench_study_") as tmp:
        for r, w in ((r, w) for r in range(args.repeat) for w in args.workers):
            ceiling = machine_speedup(w) if w > 1 else 1.0
            ceilings.setdefault(w, []).append(ceiling)
            t0 = time.perf_counter()
            with (
                LocalCluster(
                    n_workers=w,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address="127.0.0.1:0",
                    silence_logs=logging.ERROR,
                ) as cluster,
                Client(cluster, set_as_default=False) as client,
            ):
                client.run(_warm, problem.task_data(tmp))
                startup = time.perf_counter() - t0
                t1 = time.perf_counter()
                result = run_study(
                    problem, Path(tmp) / f"w{w}-{r}", scheduler=cluster.scheduler_address, progress=False
                )
                wall = time.perf_counter() - t1
            rate = n / wall
            rates[w] = max(rates.get(w, 0.0), rate)
            tables[(w, r)] = result.table
            col = result.table.column
            mean_wall = float(np.nanmean(col("seconds").to_numpy(zero_copy_only=False)))
            cpu = float(np.nansum(col("cpu_seconds").to_numpy(zero_copy_only=False)))
            statuses = col("status").to_pylist()
            counts = ", ".join(f"{statuses.count(x)} {x}" for x in sorted(set(statuses)))
            print(
                f"{w} worker(s): {n} designs in {wall:6.2f} s = {rate:5.2f} designs/s; per design {mean_wall:.3f} s "
                f"wall, {cpu / n:.3f} s CPU in its worker; the workers computed {cpu / (wall * w):.0%} of the time "
                f"(start-up and warm-up {startup:.1f} s); {counts}"
                + (f"; just before, {w} busy processes ran {ceiling:.2f}x as fast as 1" if w > 1 else "")
            )
    ref = tables[(args.workers[0], 0)]
    for (w, r), t in tables.items():
        same = np.array_equal(
            t.column("objective").to_numpy(zero_copy_only=False),
            ref.column("objective").to_numpy(zero_copy_only=False),
            equal_nan=True,
        )
        same &= t.column("status").to_pylist() == ref.column("status").to_pylist()
        if not same:
            print(
                f"FAIL: the table of run {r + 1} with {w} worker(s) differs from the first run's (did the code or the "
                "hand model change during the benchmark?)",
                file=sys.stderr,
            )
            return 1
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if args.repeat > 1:
        print(f"best of {args.repeat}: " + ", ".join(f"{w} worker(s) {rates[w]:.2f} designs/s" for w in args.workers))
    base = rates.get(1)
    if base:
        for w in args.workers:
            if w == 1:
                continue
            speedup = rates[w] / base
            print(
                f"speed-up with {w} workers: {speedup:.2f}x; parallel efficiency {speedup / w:.0%} (speed-up / {w}); "
                f"the machine's own ceiling just before these runs: {min(ceilings[w]):.2f}x to {max(ceilings[w]):.2f}x"
            )
    print("tables of every run equal (objective and status of every design)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
