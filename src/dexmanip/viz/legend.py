"""The viewer's legend: an HTML block over the scene (colours, display scales, best axes) that opens where it fits."""

from __future__ import annotations

import html
import math
from collections.abc import Sequence

from .scene import COLORS, METRIC_KINDS, GraspLayer

#: Smallest window (width, height) [px] in which the legend opens at first; smaller ones show it collapsed.
LEGEND_OPEN_MIN_SIZE = (1200, 760)
#: Smallest gap [px] the open legend leaves to the grasps' projected box; else it stays collapsed.
LEGEND_CLEARANCE_PX = 8


def overlay_html(layers: Sequence[GraspLayer], fraction: float, box: tuple[float, float, float, float]) -> str:
    """The legend as an HTML block for the viewer page (fixed at the top left).

    Collapsed at first; it opens when the window is at least :data:`LEGEND_OPEN_MIN_SIZE` and the open
    legend leaves the grasps' box ``box`` (:func:`~dexmanip.viz.scene.screen_box`) free, and follows window
    resizes until the user opens or closes it.
    """
    sw = (
        '<span style="display:inline-block;width:0.85em;height:0.85em;margin-right:0.3em;'
        'vertical-align:-0.08em;border:1px solid #444;background:#{:06x}"></span>'
    )
    names = {
        "object": "object",
        "velocity": "velocity",
        "force": "force (wire)",
        "angular": "angular",
        "contacts": "contacts",
        "reference": "reference point",
    }
    keys = "".join(f"<span style='margin-right:0.7em'>{sw.format(c)}{names[k]}</span>" for k, c in COLORS.items())
    rows = [
        f"<div>{keys}</div>",
        "<div style='margin-top:0.2em'>display scale: each ellipsoid's longest finite semi-axis is drawn "
        f"{fraction:g} &times; the object's size. Arrows through the reference point: thick = best "
        "axis (max M), thin pale = worst axis (min M)</div>",
    ]
    for g in layers:
        rows.append(f"<div style='margin-top:0.3em'><b>{html.escape(g.name)}</b> ({html.escape(g.model)} model)</div>")
        for kind in METRIC_KINDS:
            text = html.escape(g.ellipsoids[kind].describe(short=True))
            rows.append(f"<div>{sw.format(COLORS[kind])}{text}</div>")
        opt = "; ".join(g.axes[f"{k}_max"].describe(short=True) for k in METRIC_KINDS)
        rows.append(f"<div>best axes: {html.escape(opt)}</div>")
    return (
        '<details id="dexmanip-legend" style="position:fixed;left:6px;top:6px;'
        "max-width:min(30vw,380px);max-height:min(45vh,calc(100vh - 12px));overflow:auto;padding:3px 6px;"
        "background:rgba(255,255,255,0.86);border:1px solid #aaa;border-radius:4px;"
        'font:11px/1.3 sans-serif;color:#111"><summary style="cursor:pointer;font-weight:bold">'
        "dexmanip legend</summary>" + "".join(rows) + "</details>" + legend_script(box)
    )


def legend_script(box: tuple[float, float, float, float]) -> str:
    """The script that opens the legend (collapsed at first) when it fits and leaves the grasps free.

    It opens when the window is at least :data:`LEGEND_OPEN_MIN_SIZE` and the open legend's rectangle (as laid
    out) stays left of or above ``box`` (:func:`~dexmanip.viz.scene.screen_box`) by :data:`LEGEND_CLEARANCE_PX`.
    Evaluated at load and on every resize until the user toggles the legend: a window's size at load (an
    iframe's, a headless browser's) is not always its final one.
    """
    left, _, _, top = (f"{x:.6g}" if math.isfinite(x) else ("-1e9" if x < 0 else "1e9") for x in box)
    return (
        "<script>(function(){var d=document.getElementById('dexmanip-legend');if(!d)return;var user=false;"
        "d.querySelector('summary').addEventListener('click',function(){user=true;});"
        "function fit(){if(user)return;var W=window.innerWidth,H=window.innerHeight,open=false;"
        f"if(window.innerWidth>={LEGEND_OPEN_MIN_SIZE[0]}&&window.innerHeight>={LEGEND_OPEN_MIN_SIZE[1]})"
        "{d.open=true;var r=d.getBoundingClientRect();"
        f"open=r.right+{LEGEND_CLEARANCE_PX}<=W/2+{left}*H/2||r.bottom+{LEGEND_CLEARANCE_PX}<=H/2-{top}*H/2;}}"
        "d.open=open;}fit();window.addEventListener('resize',fit);})();</script>"
    )
