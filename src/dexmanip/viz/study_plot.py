"""A study's objective over two design variables: a heat map (a full grid) or a scatter, the best design marked.

Each point (x, y) shows the best ``ok`` design there: when the study has other variables, the plot takes
the largest objective over them (the title says so). Designs with no ``ok`` result at a point are drawn
grey with a cross. The objective is the best candidate's score of each design's sweep, in the metric's
units (M_v: m^2), scaled by a power of ten that the colour bar's label states. Figures use matplotlib's Agg
canvas directly, with no GUI backend, and are written atomically.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from ..errors import VisualizationError
from .plots import COLORMAP, MARKER_COLOR, SUPERSCRIPT, save_figure

#: Colour of designs without an ok result (the others: :data:`~dexmanip.viz.plots.COLORMAP`, the best marked
#: in :data:`~dexmanip.viz.plots.MARKER_COLOR`, as the direction plots' optimum).
FAILED_COLOR = "#c8c8c8"
#: Heat maps with at most this many cells print each cell's value.
ANNOTATE_MAX_CELLS = 144


@dataclass
class StudyPlotInfo:
    """What :func:`plot_study` drew, for checks.

    Attributes
    ----------
    path
        The image written.
    figure, axes
        The matplotlib figure (Agg canvas) and the plot's axes.
    kind
        ``heatmap`` (every (x, y) of a grid has a design), ``scatter``, or ``line`` (one variable).
    x, y
        The variables on the axes (``y`` None for a line).
    best_design
        Index of the best ``ok`` design (None when no design is ok).
    best_xy
        Its (x, y) in the variables' units (y None for a line).
    best_px
        The best marker's position in image pixels (x right, y down, origin top-left), or None.
    points
        Number of (x, y) points drawn; ``failed_points`` of them have no ``ok`` design.
    scale_exponent
        The objective is drawn in units of 10^scale_exponent of the metric's units.
    notes
        What the title says about aggregation and failures.
    """

    path: Path
    figure: Figure
    axes: Axes
    kind: str
    x: str
    y: str | None
    best_design: int | None = None
    best_xy: tuple[float, float | None] | None = None
    best_px: tuple[float, float] | None = None
    points: int = 0
    failed_points: int = 0
    scale_exponent: int = 0
    notes: list[str] = field(default_factory=list)


def _units_text(units: str) -> str:
    """``m^2`` -> ``m²``; ``1`` -> ``""``."""
    if units in ("", "1"):
        return ""
    return units.replace("^", "").translate(SUPERSCRIPT) if "^" in units else units


def _label(name: str, units: str) -> str:
    return f"{name} [{units}]" if units else name


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def plot_study(
    out_dir: str | Path,
    path_png: str | Path,
    x: str | None = None,
    y: str | None = None,
    *,
    force: bool = False,
    dpi: int = 120,
    inputs: Sequence[str | Path] = (),
) -> StudyPlotInfo:
    """Plot a study's objective over design variables ``x`` and ``y`` into ``path_png``, the best design marked.

    Parameters
    ----------
    out_dir
        The study's folder (``study.json`` and ``designs/``).
    path_png
        Image to write (PNG, or another format matplotlib knows by the suffix), atomically.
    x, y
        Numeric design variables for the axes; default: the first two (one variable: a line plot).
    force
        Overwrite an existing image.
    dpi
        Resolution [dots per inch].
    inputs
        Files the image must never go over (the study's own files always count).

    Returns
    -------
    StudyPlotInfo
        What was drawn, with the best marker's pixel position.

    Raises
    ------
    VisualizationError
        An unknown or non-numeric variable, or the image cannot be written.
    DataFileError
        The folder holds no study results.
    """
    from ..io.studies import read_designs, read_study_info
    from ..studies.study import ranked_rows

    info = read_study_info(out_dir)
    table = read_designs(out_dir)
    variables: list[dict[str, Any]] = list(info["variables"])
    numeric = [v["name"] for v in variables if v.get("numeric")]
    by_name = {v["name"]: v for v in variables}
    for which, name in (("x", x), ("y", y)):
        if name is None:
            continue
        if name not in by_name:
            raise VisualizationError(
                f"{which}: the study has no variable {name!r}; its variables: {', '.join(by_name)}"
            )
        if name not in numeric:
            raise VisualizationError(
                f"{which}: variable {name!r} is not numeric; numeric variables: {', '.join(numeric) or 'none'}"
            )
    if x is None:
        if not numeric:
            raise VisualizationError(
                f"the study has no numeric variable to plot over; its variables: {', '.join(by_name)}"
            )
        x = numeric[0]
        if y is None and len(numeric) > 1:
            y = numeric[1]
    if y == x:
        raise VisualizationError(f"x and y are both {x!r}; choose two variables")

    # ---- the best ok design at each (x, y)
    xs = np.asarray(table.column(x).to_numpy(zero_copy_only=False), dtype=float)
    ys = None if y is None else np.asarray(table.column(y).to_numpy(zero_copy_only=False), dtype=float)
    objective = np.asarray(table.column("objective").to_numpy(zero_copy_only=False), dtype=float)
    status = np.array(table.column("status").to_pylist(), dtype=object)
    design = np.asarray(table.column("design").to_numpy())
    ok = (status == "ok") & np.isfinite(objective)
    points: dict[tuple[float, float], tuple[float, int | None]] = {}
    for i in range(table.num_rows):
        key = (float(xs[i]), float(ys[i]) if ys is not None else 0.0)
        val, _ = points.get(key, (-math.inf, None))
        if ok[i] and objective[i] > val:
            points[key] = (float(objective[i]), int(design[i]))
        elif key not in points:
            points[key] = (-math.inf, None)
    others = [v["name"] for v in variables if v["name"] not in (x, y)]
    notes = []
    if others:
        notes.append(f"best over {', '.join(others)}")
    failed = sum(1 for v, _ in points.values() if v == -math.inf)
    if failed:
        notes.append(f"{failed} point(s) without an ok design (grey)")
    ranked = ranked_rows(table)  # the ok designs, best first (ties: the smaller design)
    best_i = ranked[0] if ranked else None
    finite = np.array([v for v, _ in points.values() if v > -math.inf])
    peak = float(np.max(np.abs(finite))) if finite.size else 1.0
    exponent = math.floor(math.log10(peak)) if peak > 0 else 0
    scale = 10.0**exponent
    units = _units_text(str(info.get("units", "")))
    symbol = str(info.get("metric_symbol", "M"))
    dirs = info.get("task_directions")
    along = "" if not dirs else " along " + ", ".join("[" + " ".join(f"{c:g}" for c in d) + "]" for d in dirs)
    unit_scale = (f"10{str(exponent).translate(SUPERSCRIPT)} " if exponent else "") + units
    cbar_label = f"objective: best {symbol}{along} [{unit_scale.strip() or 'dimensionless'}]"

    fig = Figure(figsize=(7.6, 6.0), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    x_units = str(by_name[x].get("units", ""))
    ax.set_xlabel(_label(x, x_units))
    kind: str
    if y is None:
        kind = "line"
        keys = sorted(points)
        px = np.array([k[0] for k in keys])
        py = np.array([points[k][0] for k in keys])
        good = py > -math.inf
        ax.plot(px[good], py[good] / scale, "o-", color="#3b528b")
        ax.plot(px[~good], np.zeros(int(np.sum(~good))), "x", color=FAILED_COLOR, markersize=9, mew=2)
        ax.set_ylabel(cbar_label)
    else:
        y_units = str(by_name[y].get("units", ""))
        ax.set_ylabel(_label(y, y_units))
        ux = np.unique([k[0] for k in points])
        uy = np.unique([k[1] for k in points])
        full = len(points) == len(ux) * len(uy) and len(ux) > 1 and len(uy) > 1
        import matplotlib as mpl

        cmap = mpl.colormaps[COLORMAP].with_extremes(bad=FAILED_COLOR)
        if full:
            kind = "heatmap"
            grid = np.full((len(uy), len(ux)), np.nan)
            for (kx, ky), (v, _) in points.items():
                if v > -math.inf:
                    grid[np.searchsorted(uy, ky), np.searchsorted(ux, kx)] = v / scale
            mesh = ax.pcolormesh(_edges(ux), _edges(uy), np.ma.masked_invalid(grid), cmap=cmap, shading="flat")
            fig.colorbar(mesh, ax=ax, label=cbar_label)
            ax.set_xticks(ux, [_fmt(v) for v in ux], rotation=45 if len(ux) > 6 else 0)
            ax.set_yticks(uy, [_fmt(v) for v in uy])
            if grid.size <= ANNOTATE_MAX_CELLS:
                lo, hi = (np.nanmin(grid), np.nanmax(grid)) if np.isfinite(grid).any() else (0, 1)
                for r, ky in enumerate(uy):
                    for c, kx in enumerate(ux):
                        v = grid[r, c]
                        if np.isfinite(v):  # dark text on the light end of the colour map
                            dark = hi > lo and (v - lo) / (hi - lo) > 0.6
                            text, size, ink = f"{v:.3g}", 7, "black" if dark else "white"
                        else:
                            text, size, ink = "\u00d7", 11, "#606060"
                        ax.text(kx, ky, text, ha="center", va="center", fontsize=size, color=ink)
        else:
            kind = "scatter"
            keys = list(points)
            sx = np.array([k[0] for k in keys])
            sy = np.array([k[1] for k in keys])
            sv = np.array([points[k][0] for k in keys])
            good = sv > -math.inf
            sc = ax.scatter(sx[good], sy[good], c=sv[good] / scale, cmap=cmap, s=60, edgecolors="none")
            ax.scatter(sx[~good], sy[~good], marker="x", color="#808080", s=50)
            if good.any():
                fig.colorbar(sc, ax=ax, label=cbar_label)
    result = StudyPlotInfo(
        path=Path(path_png),
        figure=fig,
        axes=ax,
        kind=kind,
        x=x,
        y=y,
        points=len(points),
        failed_points=failed,
        scale_exponent=exponent,
        notes=notes,
    )
    title = f"study {info.get('name', '')}: {len(points)} points, {int(ok.sum())} of {table.num_rows} designs ok"
    if best_i is not None:
        bx = float(xs[best_i])
        by = None if ys is None else float(ys[best_i])
        mark_x, mark_y = bx, (objective[best_i] / scale if by is None else by)
        if kind == "heatmap" and by is not None:  # outline the cell, the star in its corner (the value stays legible)
            ex, ey = _edges(ux), _edges(uy)
            c, r = int(np.searchsorted(ux, bx)), int(np.searchsorted(uy, by))
            w, h = ex[c + 1] - ex[c], ey[r + 1] - ey[r]
            ax.add_patch(Rectangle((ex[c], ey[r]), w, h, fill=False, edgecolor=MARKER_COLOR, linewidth=2.5))
            mark_x, mark_y = ex[c] + 0.22 * w, ey[r] + 0.75 * h
        ax.plot([mark_x], [mark_y], marker="*", markersize=13, color=MARKER_COLOR, markeredgecolor="black", ls="none")
        shown = f"{x} = {_fmt(bx)} {x_units}".strip()
        if by is not None and y is not None:
            shown += f", {y} = {_fmt(by)} {by_name[y].get('units', '')}".rstrip()
        title += f"\nbest: design {int(design[best_i])}, {shown}: {symbol} = {objective[best_i]:.4e} {units}".rstrip()
        result.best_design = int(design[best_i])
        result.best_xy = (bx, by)
    if notes:
        title += "\n(" + "; ".join(notes) + ")"
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    study_files = [f for f in Path(out_dir).rglob("*") if f.is_file()]  # the study's table, summary, grasps
    save_figure(fig, Path(path_png), dpi, [*inputs, *study_files], force)
    if best_i is not None:
        height = fig.get_size_inches()[1] * dpi
        bx_px, by_px = ax.transData.transform((mark_x, mark_y))
        result.best_px = (float(bx_px), float(height - by_px))
    return result


def _edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges around sorted centres: midpoints inside, half a step beyond the ends."""
    c = np.asarray(centres, dtype=float)
    mid = (c[1:] + c[:-1]) / 2
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])
