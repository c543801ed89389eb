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
#: Gap [px] between the legend and the window's edges.
LEGEND_INSET_PX = 6
#: The window corners the legend may open in, in the order tried (meshcat's controls take the top right).
LEGEND_CORNERS = ("top-left", "bottom-left", "bottom-right")


def overlay_html(
    layers: Sequence[GraspLayer], fraction: float, box: tuple[float, float, float, float], notes: Sequence[str] = ()
) -> str:
    """The legend as an HTML block for the viewer page (fixed in a corner of the window, the top left at first).

    Collapsed at first; it opens, in the first of :data:`LEGEND_CORNERS` where it fits, when the window is at
    least :data:`LEGEND_OPEN_MIN_SIZE` and the open legend leaves the grasps' box ``box``
    (:func:`~dexmanip.viz.scene.screen_box`) free (:func:`legend_script`), and follows window resizes until
    the user opens or closes it. Open, it takes at most 30 % of the window's width and 45 % of its height
    (scrolling inside), so even a legend opened by hand on a small window leaves most of the view free.

    Parameters
    ----------
    layers
        The grasps drawn (:class:`~dexmanip.viz.scene.GraspLayer`).
    fraction
        The display scale (each ellipsoid's longest finite semi-axis in object sizes).
    box
        ``(left, right, bottom, top)`` of the grasps in the initial view, in half view heights.
    notes
        Lines added at the end (an animation's frames, where a trajectory stopped and why).

    Returns
    -------
    str
        The ``<details>`` block and its script.
    """
    sw = (
        '<span style="display:inline-block;width:0.85em;height:0.85em;margin-right:0.3em;'
        'vertical-align:-0.08em;border:1px solid #444;background:#{:06x}"></span>'
    )
    names = {k: k for k in COLORS} | {"force": "force (wire)", "reference": "reference point"}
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
        for pd in g.polytopes.values():  # the capacity polytopes asked for: scale, up and down
            rows.append(f"<div>{sw.format(pd.color)}{html.escape(pd.describe(short=True))}</div>")
    rows += [f"<div class='dexmanip-note' style='margin-top:0.3em'>{html.escape(n)}</div>" for n in notes]
    return (
        f'<details id="dexmanip-legend" style="position:fixed;left:{LEGEND_INSET_PX}px;top:{LEGEND_INSET_PX}px;'
        "max-width:min(30vw,380px);max-height:min(45vh,calc(100vh - 12px));overflow:auto;padding:3px 6px;"
        "background:rgba(255,255,255,0.86);border:1px solid #aaa;border-radius:4px;"
        'font:11px/1.3 sans-serif;color:#111"><summary style="cursor:pointer;font-weight:bold">'
        "dexmanip legend</summary>" + "".join(rows) + "</details>" + legend_script(box)
    )


def legend_script(box: tuple[float, float, float, float]) -> str:
    """The script that opens the legend (collapsed at first) where it fits and leaves the grasps free.

    When the window is at least :data:`LEGEND_OPEN_MIN_SIZE`, the legend is opened in each of
    :data:`LEGEND_CORNERS` in turn (:data:`LEGEND_INSET_PX` from the window's edges) and stays open in the first
    where its rectangle, as laid out, lies left of, right of, above or below ``box``
    (:func:`~dexmanip.viz.scene.screen_box`; pixel ``x = W/2 + a H/2``, ``y = H/2 - b H/2`` in a W x H window)
    by :data:`LEGEND_CLEARANCE_PX`; where it fits nowhere, or the window is smaller, it stays collapsed at the
    top left. Evaluated at load and on every resize until the user toggles the legend: a window's size at
    load (an iframe's, a headless browser's) is not always its final one.

    Parameters
    ----------
    box
        ``(left, right, bottom, top)`` of the grasps in the initial view, in half view heights (infinite: the
        whole plane).

    Returns
    -------
    str
        A ``<script>`` element.
    """
    left, right, bottom, top = (f"{x:.6g}" if math.isfinite(x) else ("-1e9" if x < 0 else "1e9") for x in box)
    c, inset = LEGEND_CLEARANCE_PX, LEGEND_INSET_PX
    corners = ",".join(f"'{k}'" for k in LEGEND_CORNERS)
    return (
        "<script>(function(){var d=document.getElementById('dexmanip-legend');if(!d)return;var user=false;"
        "d.querySelector('summary').addEventListener('click',function(){user=true;});"
        "function place(k){var s=d.style,v=k.split('-');"
        f"s.top=v[0]==='top'?'{inset}px':'auto';s.bottom=v[0]==='top'?'auto':'{inset}px';"
        f"s.left=v[1]==='left'?'{inset}px':'auto';s.right=v[1]==='left'?'auto':'{inset}px';}}"
        "function free(r,W,H){"
        f"return r.right+{c}<=W/2+({left})*H/2||r.left-{c}>=W/2+({right})*H/2"
        f"||r.bottom+{c}<=H/2-({top})*H/2||r.top-{c}>=H/2-({bottom})*H/2;}}"
        "function fit(){if(user)return;var W=window.innerWidth,H=window.innerHeight,ks=[" + corners + "];"
        f"if(window.innerWidth>={LEGEND_OPEN_MIN_SIZE[0]}&&window.innerHeight>={LEGEND_OPEN_MIN_SIZE[1]}){{d.open=true;"
        "for(var i=0;i<ks.length;i++){place(ks[i]);if(free(d.getBoundingClientRect(),W,H)){"
        "d.setAttribute('data-corner',ks[i]);return;}}}"
        "d.open=false;place(ks[0]);d.setAttribute('data-corner','');}"
        "fit();window.addEventListener('resize',fit);})();</script>"
    )
