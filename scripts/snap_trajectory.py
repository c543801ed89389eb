"""Screenshot the animated trajectory view: frames of meshcat's animation in headless Chromium, side by side.

The README's picture of ``dexmanip trajectory --html``: the page is built by
:func:`dexmanip.viz.trajectory_view.trajectory_html` with ``play=True`` (the same scene and animation, started
as the page opens) and rendered by :func:`dexmanip.viz.browser.screenshot` after a virtual time that lands on
the first, middle and last frame; the shots are tiled left to right.

Usage: python scripts/snap_trajectory.py models/trajectories/turn_z.yaml docs/img/turn_z_animation.png
       [--frames 3] [--width 600] [--height 520] [--camera auto]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

import dexmanip as dm
from dexmanip.errors import VisualizationError
from dexmanip.viz.browser import screenshot
from dexmanip.viz.trajectory_view import trajectory_html

#: Frames per second of the page: slow enough that a virtual-time budget lands inside one frame.
FPS = 2
#: Virtual time before the animation's first frame shows [ms] (the page loads and draws first).
LOAD_MS = 600


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trajectory", type=Path)
    parser.add_argument("out_png", type=Path)
    parser.add_argument("--frames", type=int, default=3)
    parser.add_argument("--width", type=int, default=600)
    parser.add_argument("--height", type=int, default=520)
    parser.add_argument("--camera", default="auto")
    args = parser.parse_args()

    result = dm.trajectory(args.trajectory)
    page, drawn = trajectory_html(result, fps=FPS, repetitions=1, camera=args.camera, play=True)
    n = len(drawn.waypoints)
    picks = sorted({round(i * (n - 1) / max(args.frames - 1, 1)) for i in range(args.frames)})
    shots = []
    with tempfile.TemporaryDirectory() as tmp:
        html = Path(tmp) / "page.html"
        html.write_text(page)
        for k in picks:
            budget = LOAD_MS + int(1000 * (k + 0.5) / FPS)  # the middle of frame k
            for attempt in range(3):  # headless Chromium now and then misses its virtual-time budget
                try:
                    shot = Path(tmp) / f"{k}.png"
                    png = screenshot(html, shot, width=args.width, height=args.height, budget_ms=budget)
                    break
                except VisualizationError:
                    if attempt == 2:
                        raise
            shots.append(np.asarray(Image.open(png).convert("RGB")))
            print(f"frame {k} (waypoint {drawn.waypoints[k]}) at {budget} ms")
    Image.fromarray(np.concatenate(shots, axis=1)).save(args.out_png)
    print(f"{args.out_png}: {len(shots)} frames of {result.problem.name}, {n} waypoints")


if __name__ == "__main__":
    main()
