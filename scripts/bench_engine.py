"""Benchmark the one engine: analyze, analyze_many, start-up, grasp loading and a 1M-candidate sweep.

Prints the figures of issue 9's "Done when", each measured in this one run (ratios between numbers of
this run only). Usage: python scripts/bench_engine.py [--repeat N] [--postures N] [--skip-sweep]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from benchlib import best_time, million_sweep, wall

ROOT = Path(__file__).resolve().parent.parent
GRASPS = ROOT / "models" / "grasps"
DEXMANIP = [sys.executable, "-m", "dexmanip.cli"]
QUIET = {"check": True, "capture_output": True, "text": True}


def walls(commands: dict[str, tuple[list[str], dict]], repeat: int) -> dict[str, float]:
    """The best wall time [s] of each command (``name -> (argv, subprocess.run keywords)``), run in turns."""
    best = dict.fromkeys(commands, float("inf"))
    for _ in range(max(1, repeat)):
        for name, (cmd, kw) in commands.items():
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True, **kw)
            best[name] = min(best[name], time.perf_counter() - t0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--postures", type=int, default=10_000)
    parser.add_argument("--skip-sweep", action="store_true")
    args = parser.parse_args()

    import pinocchio as pin

    import dexmanip as dm
    from dexmanip.hand import LOCAL_WORLD_ALIGNED

    print(f"cores: {os.cpu_count()}, numpy {np.__version__}, pinocchio {pin.__version__}")

    # ---- analyze() on S1 (placed once: analyze is the metric work)
    s1 = dm.place(dm.load_grasp(GRASPS / "paper_s1.yaml"))
    n = 500

    def analyze_n(grasp) -> None:  # each result dropped, as a script analysing grasp after grasp does
        for _ in range(n):
            dm.analyze(grasp)

    t = best_time(lambda: analyze_n(s1), args.repeat)
    print(f"analyze(S1, placed):                 {t / n * 1e6:8.1f} us per grasp   (target <= 200 us)")
    g = dm.load_grasp(GRASPS / "paper_s1.yaml")
    t = best_time(lambda: analyze_n(g), args.repeat)
    print(f"analyze(S1, place + analyze):        {t / n * 1e6:8.1f} us per grasp")

    # ---- analyze_many over N postures, beside the bare Pinocchio Jacobian loop of the same postures
    hand = s1.hand
    rng = np.random.default_rng(0)
    lo, hi = hand.lower_limits, hand.upper_limits
    Q = rng.uniform(lo, hi, size=(args.postures, hand.nq))
    t_many = best_time(lambda: dm.analyze_many(s1, Q).metrics[dm.Metric.VELOCITY].maximum, max(1, args.repeat // 2))
    model, data = hand.model, hand.model.createData()
    fids = [hand.frame_id(c.contact.link) for c in s1.contact_states]

    def pinocchio_loop() -> None:
        for q in Q:
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            for f in fids:
                pin.getFrameJacobian(model, data, f, LOCAL_WORLD_ALIGNED)

    t_pin = best_time(pinocchio_loop, max(1, args.repeat // 2))
    N = args.postures
    print(
        f"analyze_many ({N} postures, M_v + Problem 1): {t_many / N * 1e6:6.2f} us per posture   (target <= 25 us); "
        f"Pinocchio Jacobian loop alone {t_pin / N * 1e6:.2f} us per posture; ratio {t_many / t_pin:.1f}x "
        "(target <= 10x)"
    )

    # ---- start-up and the analyze command, wall clock. The expansion cache (dexmanip.hand.cache) in a folder of
    # this run's own: "warm" after one run has filled it, "off" (DEXMANIP_CACHE_DIR="") as a first run ever. The
    # commands take turns, round after round (best of each), so that a shared machine's load weighs on all alike
    cache_dir = tempfile.TemporaryDirectory()
    warm = {"env": {**os.environ, "DEXMANIP_CACHE_DIR": cache_dir.name}}
    off = {"env": {**os.environ, "DEXMANIP_CACHE_DIR": ""}}
    floor_cmd = [sys.executable, "-c", "import numpy, pinocchio, scipy.spatial, pydantic, click, xacro"]
    commands: dict[str, tuple[list[str], dict]] = {"help": ([*DEXMANIP, "--help"], {}), "floor": (floor_cmd, {})}
    for name in ("paper_s1", "shadow_sphere", "menagerie_allegro_sphere"):  # real hands: MJCF, meshes not loaded
        cmd = [*DEXMANIP, "analyze", str(GRASPS / f"{name}.yaml")]
        wall(cmd, 1, **warm)  # fills the cache
        commands[f"{name} warm"] = (cmd, warm)
        commands[f"{name} off"] = (cmd, off)
    t = walls(commands, args.repeat)
    floor = t["floor"]
    print(f"dexmanip --help:                     {t['help']:8.3f} s wall   (target <= 0.15 s)")
    s1, s1_off = t["paper_s1 warm"], t["paper_s1 off"]
    print(f"dexmanip analyze paper_s1.yaml:      {s1:8.3f} s wall   (target <= 0.5 s; expansion cache warm)")
    # the floor: importing the command's dependencies alone, measured in this run (issue 18's ratio)
    print(
        f"  import floor (numpy, pinocchio, scipy.spatial, pydantic, click, xacro): {floor:.3f} s; "
        f"analyze / floor = {s1 / floor:.2f}x   (target <= 1.25x); expansion cache off: {s1_off:.3f} s, "
        f"{s1_off / floor:.2f}x"
    )
    for name in ("shadow_sphere", "menagerie_allegro_sphere"):
        print(
            f"dexmanip analyze {name + '.yaml:':<30} {t[name + ' warm']:8.3f} s wall, cold process, expansion "
            f"cache warm; {t[name + ' off']:.3f} s with it off (the sandbox starts)   (issue 8 target < 1 s)"
        )
    cache_dir.cleanup()

    # ---- loading the Allegro grasp (the old Grasp.from_file): cached, and cold in a fresh process
    allegro = GRASPS / "allegro_sphere.yaml"
    dm.load_grasp(allegro)
    t = best_time(lambda: dm.load_grasp(allegro), args.repeat)
    print(f"load_grasp(allegro), hand cached:    {t * 1e3:8.2f} ms   (target <= 10 ms)")
    code = (
        "import time; import numpy, pinocchio, pydantic, yaml; t0=time.perf_counter();"
        "from dexmanip.io.files import load_grasp; t1=time.perf_counter();"
        f"load_grasp({str(allegro)!r}); print(time.perf_counter()-t1, t1-t0)"
    )
    runs = [
        [float(x) for x in subprocess.run([sys.executable, "-c", code], **QUIET).stdout.split()]
        for _ in range(args.repeat)
    ]
    cold, layer = min(r[0] for r in runs), min(r[1] for r in runs)
    print(f"load_grasp(allegro), cold process:   {cold * 1e3:8.2f} ms   (target <= 30 ms; imports excluded)")
    print(
        f"  import of dexmanip's file layer:    {layer * 1e3:8.2f} ms   (its modules and the grasp "
        "schema compiled; numpy, pinocchio, pydantic imported before)"
    )

    # ---- a 1M-candidate sweep, end to end with its Parquet table
    if args.skip_sweep:
        return
    with tempfile.TemporaryDirectory() as tmp:
        sweep = million_sweep(Path(tmp))
        for table in ("parquet", "csv"):
            out = Path(tmp) / f"out_{table}"
            t0 = time.perf_counter()
            subprocess.run(
                [*DEXMANIP, "sweep", str(sweep), "--out-dir", str(out), "--no-progress", "--table", table],
                check=True,
                capture_output=True,
            )
            t = time.perf_counter() - t0
            size = (out / f"candidates.{table}").stat().st_size / 1e6
            print(
                f"dexmanip sweep, 1,000,000 candidates, {table:<7}: {t:6.2f} s wall end to end -> "
                f"{1e6 / t:9.0f} candidates/s (target >= 200,000/s), table {size:.0f} MB"
            )


if __name__ == "__main__":
    main()
