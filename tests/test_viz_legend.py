"""The legend opens where it fits: its script run in Node.js on a stand-in page that lays it out like a browser.

The stand-in gives the script the window's size and lays the ``<details>`` block out from its style: ``left``
or ``right``, ``top`` or ``bottom`` [px] from the window's edges, an open size and a collapsed one. No
browser is needed (tests/test_viz_any_hand.py checks the legend in Chromium, when it is installed).
"""

from __future__ import annotations

import json
import shutil
import subprocess

import pytest

from dexmanip.viz import legend

NODE = shutil.which("node")
pytestmark = pytest.mark.skipif(NODE is None, reason="Node.js is not installed (node not on PATH)")

#: The legend's size [px] open and collapsed, as Chromium lays out paper_s1 + paper_s2 (373 x 391 open).
OPEN_SIZE, COLLAPSED_SIZE = (373, 391), (120, 20)

HARNESS = """
var W = %(w)d, H = %(h)d, size = {open: %(open)s, closed: %(closed)s};
var px = function (v) { return v && v !== 'auto' ? parseFloat(v) : null; };
var d = {
  open: false, attrs: {}, style: {left: '6px', top: '6px'},
  setAttribute: function (k, v) { this.attrs[k] = v; },
  querySelector: function () { return {addEventListener: function () {}}; },
  getBoundingClientRect: function () {
    var s = this.open ? size.open : size.closed, st = this.style;
    var x = px(st.left) !== null ? px(st.left) : W - px(st.right) - s[0];
    var y = px(st.top) !== null ? px(st.top) : H - px(st.bottom) - s[1];
    return {left: x, top: y, right: x + s[0], bottom: y + s[1]};
  }
};
var document = {getElementById: function () { return d; }};
var window = {innerWidth: W, innerHeight: H, addEventListener: function () {}};
%(script)s
var r = d.getBoundingClientRect();
console.log(JSON.stringify({open: d.open, corner: d.attrs['data-corner'], rect: [r.left, r.top, r.right, r.bottom]}));
"""


def run_legend(box: tuple[float, float, float, float], w: int, h: int, size: tuple[int, int] = OPEN_SIZE) -> dict:
    """Run the legend's script for a grasps' ``box`` (half view heights) in a ``w`` x ``h`` window."""
    html = legend.legend_script(box)
    script = html.removeprefix("<script>").removesuffix("</script>")
    source = HARNESS % {"w": w, "h": h, "open": list(size), "closed": list(COLLAPSED_SIZE), "script": script}
    assert NODE is not None
    out = subprocess.run([NODE, "-e", source], capture_output=True, text=True, timeout=60, check=True)
    return json.loads(out.stdout)


def grasps_pixels(box: tuple[float, float, float, float], w: int, h: int) -> tuple[float, float, float, float]:
    """Pixel box (x0, y0, x1, y1) of a box in half view heights in a w x h window (three.js pinhole)."""
    left, right, bottom, top = box
    return w / 2 + left * h / 2, h / 2 - top * h / 2, w / 2 + right * h / 2, h / 2 - bottom * h / 2


@pytest.mark.parametrize(
    ("box", "corner", "rect"),
    [
        # a grasp in the middle (x 520..760 px): room left of it, the legend opens at the top left
        pytest.param((-0.3, 0.3, -0.5, 0.5), "top-left", [6, 6, 379, 397], id="top-left"),
        # grasps across the width in the upper half (y 40..360 px): the top left is taken, the bottom free
        pytest.param((-1.5, 1.5, 0.1, 0.9), "bottom-left", [6, 403, 379, 794], id="bottom-left"),
        # a grasp on the left (x 240..720 px), from top to bottom: only the bottom right is free
        pytest.param((-1.0, 0.2, -1.0, 1.0), "bottom-right", [901, 403, 1274, 794], id="bottom-right"),
    ],
)
def test_the_legend_opens_in_the_first_corner_where_it_fits(box, corner, rect):
    w, h = 1280, 800
    out = run_legend(box, w, h)
    assert out["open"] is True and out["corner"] == corner
    assert out["rect"] == rect
    x0, y0, x1, y1 = out["rect"]
    gx0, gy0, gx1, gy1 = grasps_pixels(box, w, h)
    gap = legend.LEGEND_CLEARANCE_PX
    assert x1 + gap <= gx0 or x0 - gap >= gx1 or y1 + gap <= gy0 or y0 - gap >= gy1  # the grasps stay free
    assert 0 <= x0 and x1 <= w and 0 <= y0 and y1 <= h  # inside the window


@pytest.mark.parametrize(
    ("box", "w", "h"),
    [
        pytest.param((-1.5, 1.5, -0.95, 0.95), 1280, 800, id="no-free-corner"),
        pytest.param((-0.3, 0.3, -0.5, 0.5), 1000, 700, id="window-too-small"),
        pytest.param((-float("inf"), float("inf"), -float("inf"), float("inf")), 1920, 1080, id="behind-camera"),
    ],
)
def test_the_legend_stays_collapsed_at_the_top_left_where_it_fits_nowhere(box, w, h):
    out = run_legend(box, w, h)
    assert out["open"] is False and out["corner"] == ""
    assert out["rect"] == [6, 6, 6 + COLLAPSED_SIZE[0], 6 + COLLAPSED_SIZE[1]]
