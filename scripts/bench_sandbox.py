"""Benchmark the sandbox: what an uncached model load costs beyond the work of loading it.

Prints, each measured in this one run: the first load of a process (it starts the sandbox), the sandbox's
round trip alone (a one-joint URDF check: a worker started, the text parsed, the answer back), an uncached
xacro hand and an MJCF hand through ``load_hand`` (and from the expansion cache, which starts no sandbox),
and the same xacro expansion run in this process without a sandbox (what the sandbox adds is the
difference). Usage: python scripts/bench_sandbox.py [--repeat N]
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

from benchlib import best_of

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"
URDF = (
    '<robot name="r"><link name="base"/><link name="tip"/><joint name="j" type="revolute"><parent link="base"/>'
    '<child link="tip"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=10)
    args = parser.parse_args()

    import xacro

    import dexmanip as dm
    from dexmanip import sandbox
    from dexmanip.hand.cache import HAND_CACHE, SETTLE_SECONDS

    with tempfile.TemporaryDirectory() as tmp:
        hand = Path(tmp) / "hand.urdf.xacro"  # a model file, not the built-in hand: expanded in the sandbox
        shutil.copy(MODELS / "three_finger_hand.urdf.xacro", hand)
        mjcf = MODELS / "hands" / "wonik_allegro" / "right_hand.xml"

        t0 = time.perf_counter()
        dm.load_hand(hand, cache=False)
        first = time.perf_counter() - t0
        print(f"first uncached xacro load of the process (starts the sandbox): {first * 1e3:7.1f} ms")

        def trip() -> None:
            sandbox.check_urdf(URDF, label="bench", seconds=30)

        t, _ = best_of(trip, args.repeat)
        print(f"sandbox round trip alone (one-joint URDF check):               {t * 1e3:7.1f} ms")
        t, _ = best_of(lambda: dm.load_hand(hand, cache=False), args.repeat)
        print(f"load_hand, xacro hand, uncached:                               {t * 1e3:7.1f} ms")
        t_mjcf, _ = best_of(lambda: dm.load_hand(mjcf, cache=False), args.repeat)
        print(f"load_hand, MJCF Allegro hand, uncached:                        {t_mjcf * 1e3:7.1f} ms")
        os.environ["DEXMANIP_CACHE_DIR"] = str(Path(tmp) / "cache")  # this process's own: the user's stays alone
        time.sleep(SETTLE_SECONDS)  # the copied hand has settled: its expansion may be stored

        def from_disk(source: Path) -> float:
            dm.load_hand(source)  # the expansion stored (or found)
            HAND_CACHE.clear()  # as a new process finds it: no hand in memory, the expansion on disk
            return best_of(lambda: (HAND_CACHE.clear(), dm.load_hand(source)), args.repeat)[0]

        t_xacro, t_mjcf = from_disk(hand), from_disk(mjcf)
        print(
            f"load_hand from the expansion cache (no sandbox): xacro hand {t_xacro * 1e3:.1f} ms, MJCF Allegro "
            f"hand {t_mjcf * 1e3:.1f} ms"
        )

        def expand() -> None:
            sandbox.expand_xacro(hand, {}, label="bench", roots=[hand.parent], trusted=False, seconds=30, check=False)

        t_box, _ = best_of(expand, args.repeat)
        t_here, _ = best_of(lambda: xacro.process_file(str(hand)).toxml(), args.repeat)
        print(
            f"xacro expansion in the sandbox {t_box * 1e3:.1f} ms, in this process {t_here * 1e3:.1f} ms: "
            f"the sandbox adds {(t_box - t_here) * 1e3:.1f} ms"
        )


if __name__ == "__main__":
    main()
