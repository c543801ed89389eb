"""Candidates per second of `dexmanip sweep`, for the built-in hand and the Allegro hand.

    .venv/bin/python scripts/bench_sweep.py [--repeat 3] [--naive 40]

For each shipped sweep file it prints the best of ``--repeat`` runs: candidates per second overall
(IK, Jacobians and collision checks per finger and point, plus the batched metrics), the rate of the
metric stage alone, and, for reference, the rate of the naive loop that builds and analyses each
candidate as its own Grasp (place: joint IK over all fingers and the collision check; then analyze) on
``--naive`` candidates. Timings are wall-clock on this machine; os.cpu_count() is printed beside them (numpy may use
several threads for large batches).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np

from dexmanip import analyze, place
from dexmanip.contacts import Contact
from dexmanip.errors import UnreachableContact
from dexmanip.grasp import Grasp
from dexmanip.io.sweeps import load_sweep
from dexmanip.studies.sweep import SweepProblem, solve_sweep

MODELS = Path(__file__).resolve().parent.parent / "models"
SWEEPS = [
    ("three_finger", MODELS / "sweeps" / "paper_s1_contacts.yaml"),
    ("allegro_right", MODELS / "sweeps" / "allegro_sphere.yaml"),
]


def naive_rate(problem: SweepProblem, n: int, seed: int = 0) -> float:
    """Candidates per second when every candidate is its own Grasp (place: IK over all fingers; analyze)."""
    rng = np.random.default_rng(seed)
    counts = [len(c) for c in problem.candidates]
    t0 = time.perf_counter()
    for _ in range(n):
        idx = [int(rng.integers(0, k)) for k in counts]
        contacts = [
            Contact(c.name, c.link, problem.candidates[j][i])
            for j, (c, i) in enumerate(zip(problem.contacts, idx, strict=True))
        ]
        g = Grasp(
            hand=problem.hand,
            obj=problem.obj,
            contacts=contacts,
            ik_start=problem.q_start,
            model=problem.base.model,
        )
        try:
            placed = place(g)  # IK, kinematics and the fingers' clearances
        except UnreachableContact:
            continue
        analyze(placed)
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--naive", type=int, default=40, help="candidates for the naive reference loop (0: skip)")
    args = ap.parse_args()
    py = f"{platform.python_implementation()} {platform.python_version()}"
    print(f"os.cpu_count() = {os.cpu_count()}, numpy {np.__version__}, {py}")
    for hand, path in SWEEPS:
        problem = load_sweep(path)
        best = None
        for _ in range(args.repeat):
            res = solve_sweep(load_sweep(path))
            s = res.summary
            if best is None or s.seconds < best.seconds:
                best = s
        assert best is not None
        line = (
            f"{hand:<14} {path.name:<24} {best.evaluated:>6} candidates ({best.ok} ok, {best.unreachable} unreachable, "
            f"{best.colliding} colliding) from {best.ik_solves} IK solves: {best.seconds:.3f} s -> "
            f"{best.candidates_per_second:,.0f} candidates/s overall, "
            f"{best.evaluated / max(best.seconds_metrics, 1e-9):,.0f} candidates/s in the metric stage "
            f"[cpu_count={os.cpu_count()}]"
        )
        print(line)
        if args.naive:
            rate = naive_rate(problem, args.naive)
            print(f"{'':<14} naive loop (one Grasp + analyze per candidate): {rate:,.1f} candidates/s")


if __name__ == "__main__":
    main()
