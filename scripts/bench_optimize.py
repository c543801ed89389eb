"""Time and metric evaluations per second of `dexmanip optimize`, on the built-in hand and three real hands.

    PYTHONPATH=src .venv/bin/python scripts/bench_optimize.py [--repeat 1] [--unconstrained] [--only NAME]

The files: three_finger_push_x and three_finger_path (the built-in hand), allegro_push_x (example-robot-data's
Allegro, 16 joints, four rolling fingertips), menagerie_allegro_push_x (MuJoCo Menagerie's Allegro MJCF) and
shadow_push_x (the Menagerie Shadow hand MJCF, 24 joints with the wrist and its tendon couplings).
For each shipped optimisation file (default settings) it prints the wall-clock time of a whole run (coarse
sweep and manifold samples, local SLSQP solves, final checks), the split between the coarse and local
stages, the number of metric evaluations (postures assembled: coarse candidates and combinations, local
iterates, finite-difference postures, final grasps) and their rate, the value reached and the base grasp's.
``--unconstrained`` adds the built-in hand without stability and finger collisions (the exhaustive-search
case). The best of ``--repeat`` runs is printed; os.cpu_count() and the load average are printed beside
them, since other processes on the machine slow every number down.
"""

from __future__ import annotations

import argparse
import os
import platform
from dataclasses import replace
from pathlib import Path

from dexmanip.io.optimizations import load_optimization
from dexmanip.studies.optimize import OptimizationResult, optimize

MODELS = Path(__file__).resolve().parent.parent / "models"
FILES = [
    ("three_finger", MODELS / "optimizations" / "three_finger_push_x.yaml"),
    ("three_finger_path", MODELS / "optimizations" / "three_finger_path.yaml"),
    ("allegro_right", MODELS / "optimizations" / "allegro_push_x.yaml"),
    ("menagerie_allegro", MODELS / "optimizations" / "menagerie_allegro_push_x.yaml"),
    ("shadow", MODELS / "optimizations" / "shadow_push_x.yaml"),
]


def _line(label: str, r: OptimizationResult) -> str:
    p = r.problem
    base = "n/a" if r.base_value is None else f"{r.base_value:.4e}"
    ratio = "" if r.improvement is None else f" ({r.improvement:.1f}x)"
    local = r.seconds - r.seconds_coarse
    n_local = sum(s.evaluations for s in r.starts)
    return (
        f"{label}\n"
        f"  time {r.seconds:.2f} s: coarse {r.seconds_coarse:.2f} s, local {local:.2f} s ({len(r.starts)} starts)\n"
        f"  metric evaluations: {r.evaluations} in all, {r.evaluations / r.seconds:.0f}/s (coarse combinations "
        f"batched); local solves {n_local}, {n_local / local if local > 0 else 0:.0f}/s\n"
        f"  {p.metric.symbol} = {r.value:.10e} {p.metric.units}{ratio}, base {base}; feasible {r.is_feasible()}, "
        f"epsilon {r.report.epsilon:.4f}; {r.n_converged}/{len(r.starts)} starts converged to a feasible grasp\n"
        f"  collision check ({r.report.geometry_method}): deepest shape "
        f"{'n/a' if r.report.geometry_finger_object is None else f'{r.report.geometry_finger_object * 1e3:.4f} mm'} "
        "from the object"
    )


def main() -> None:
    """Run the benchmark and print one line per problem."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=1, help="runs per problem (the fastest is printed)")
    parser.add_argument("--unconstrained", action="store_true", help="also the built-in hand without constraints")
    parser.add_argument("--only", action="append", default=[], help="only this label (repeatable)")
    args = parser.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load average {load:.2f}")
    jobs = []
    for label, path in FILES:
        if args.only and label not in args.only:
            continue
        jobs.append((label, load_optimization(path)))
        if args.unconstrained and label == "three_finger":
            p = jobs[-1][1]
            free = replace(p.constraints, stability="none", finger_collisions=False)
            jobs.append((f"{label} (no stability, fingers)", replace(p, constraints=free)))
    for label, problem in jobs:
        runs = [optimize(problem) for _ in range(max(1, args.repeat))]
        print(_line(label, min(runs, key=lambda r: r.seconds)))


if __name__ == "__main__":
    main()
