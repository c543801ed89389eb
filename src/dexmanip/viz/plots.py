"""Surface plots of the directional metrics M_v, M_f and M_w over the direction angles (alpha, beta).

As in the seed paper, each metric is drawn as a 3-D surface M(alpha, beta), and here also as a heat map
with the exact optimum (Problem 1, from the eigen-decomposition, not the grid) marked. Directions are
p(alpha, beta) = (cos a cos b, cos a sin b, sin a) with alpha in [-90, 90] deg and beta in [0, 360) deg,
so every direction appears once; since M(p) = M(-p), the best *axis* is marked twice, at (alpha, beta) and at
its antipode (-alpha, beta + 180 deg).

Degenerate grasps: a metric reachable only on a subspace of directions is 0 everywhere else (the plot says
so and draws the reachable set); where a metric is infinite it is clipped at :data:`CLIP_FACTOR` times the
:data:`CLIP_PERCENTILE` percentile of its finite grid values (the plot says how many grid directions were
clipped). Figures use matplotlib's Agg
canvas directly, with no GUI backend.
"""

from __future__ import annotations

import io
import math
import os
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..analysis import GraspAnalysis
from ..directions import DirectionGrid, axis_angles, direction_grid
from ..errors import ConfigurationError, VisualizationError
from ..formatting import fmt_value

#: Order and labels of the plotted metrics.
PLOT_KINDS = ("velocity", "force", "angular")
LABELS = {
    "velocity": ("M_v", "m\u00b2", "linear velocity"),
    "force": ("M_f", "m\u207b\u00b2", "force"),
    "angular": ("M_\u03c9", "", "angular velocity"),
}
#: Superscript digits and minus sign, for powers of ten in labels.
SUPERSCRIPT = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079")
#: Colour of the optimum markers (RGB hex); the colour map (viridis) never reaches it.
MARKER_COLOR = "#ff1f1f"
#: Colour map of the surfaces and heat maps.
COLORMAP = "viridis"
#: When a metric is infinite somewhere, values are clipped at CLIP_FACTOR x this percentile of its finite
#: grid values (the finite values near an infinite direction are huge too).
CLIP_PERCENTILE = 95.0
CLIP_FACTOR = 1.2


@dataclass
class PlotInfo:
    """What :func:`plot_surfaces` drew, for checks and for adding to the figure.

    Attributes
    ----------
    path
        The PNG written.
    figure
        The matplotlib figure (Agg canvas).
    size_px
        (width, height) of the PNG [px].
    axes
        By metric: ``{"surface": 3-D axes, "heatmap": 2-D axes}``.
    optimum_deg
        By metric: (alpha, beta) [deg] of the exact best axis, as :func:`dexmanip.directions.axis_angles`.
    markers_deg
        By metric: the (alpha, beta) [deg] of each optimum marker drawn on the heat map (axis and antipode).
    markers_px
        By metric: the same markers in PNG pixel coordinates (x right, y down, origin top-left).
    clipped
        By metric: number of grid directions where the metric is infinite (drawn clipped, with any finite
        values above the cap).
    notes
        By metric: what the plot says about degenerate cases.
    grid
        The direction grid.
    """

    path: Path
    figure: Figure
    size_px: tuple[int, int]
    axes: dict[str, dict[str, Axes]] = field(default_factory=dict)
    optimum_deg: dict[str, tuple[float, float]] = field(default_factory=dict)
    markers_deg: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    markers_px: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    clipped: dict[str, int] = field(default_factory=dict)
    notes: dict[str, list[str]] = field(default_factory=dict)
    grid: DirectionGrid | None = None


def _antipode(alpha: float, beta: float) -> tuple[float, float]:
    return -alpha, (beta + 180.0) % 360.0


def _reachable_curve(basis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(alpha, beta) [deg] along the great circle spanned by a (3, 2) orthonormal basis, NaN at wraps."""
    t = np.linspace(0.0, 2.0 * np.pi, 721)
    p = basis @ np.vstack([np.cos(t), np.sin(t)])
    alpha = np.degrees(np.arcsin(np.clip(p[2], -1.0, 1.0)))
    beta = np.degrees(np.arctan2(p[1], p[0])) % 360.0
    jump = np.abs(np.diff(beta)) > 180.0
    alpha = np.insert(alpha, np.flatnonzero(jump) + 1, np.nan)
    beta = np.insert(beta, np.flatnonzero(jump) + 1, np.nan)
    return alpha, beta


def _unit_label(unit: str, exponent: int) -> str:
    """``[10^e m^2]`` style label for values divided by 10^e."""
    power = f"10{str(exponent).translate(SUPERSCRIPT)}" if exponent else ""
    inner = " ".join(x for x in (power, unit) if x)
    return f"[{inner}]" if inner else "[dimensionless]"


def plot_surfaces(
    result: GraspAnalysis,
    path: str | os.PathLike[str],
    *,
    step_deg: float = 2.0,
    kinds: tuple[str, ...] = PLOT_KINDS,
    dpi: int = 100,
    figsize: tuple[float, float] | None = None,
    inputs: Sequence[str | os.PathLike[str]] = (),
    force: bool = False,
) -> PlotInfo:
    """Plot M(alpha, beta) of each metric as a 3-D surface and a heat map, and save a PNG.

    Parameters
    ----------
    result
        An analysed grasp.
    path
        Output PNG.
    step_deg
        Grid step [deg] (:func:`dexmanip.directions.direction_grid`, alpha in [-90, 90], beta in [0, 360)).
    kinds
        Metrics to plot, among ``velocity``, ``force``, ``angular`` (one column each).
    dpi
        Resolution; the PNG is ``figsize * dpi`` pixels.
    figsize
        Figure size [in]; default 5.2 x 9.6 per metric.

    Returns
    -------
    PlotInfo
        Axes, exact optima, marker positions in data and pixel coordinates, clipping counts.
    """
    if not kinds or any(k not in PLOT_KINDS for k in kinds):
        raise ConfigurationError(f"kinds must be a non-empty subset of {PLOT_KINDS}, got {kinds!r}")
    if not 10 <= dpi <= 1200:
        raise ConfigurationError(f"dpi must be between 10 and 1200, got {dpi}")
    grid = direction_grid(step_deg, paper_range=False)
    n = len(kinds)
    size = figsize or (5.2 * n, 9.6)
    fig = Figure(figsize=size, dpi=dpi)
    FigureCanvasAgg(fig)
    fig.suptitle(
        f"{result.name}: directional manipulability ({result.model} model)\n"
        "direction p(\u03b1, \u03b2) = (cos\u03b1 cos\u03b2, cos\u03b1 sin\u03b2, sin\u03b1), world (palm) frame; "
        "\u2605 = exact best axis (\u00b1p)",
        fontsize=12,
    )
    gs = fig.add_gridspec(
        2, n, height_ratios=[1.1, 1.0], left=0.055, right=0.965, top=0.89, bottom=0.15, hspace=0.3, wspace=0.38
    )
    px_w, px_h = round(size[0] * dpi), round(size[1] * dpi)
    info = PlotInfo(path=Path(path), figure=fig, size_px=(px_w, px_h), grid=grid)
    B, A = np.meshgrid(grid.beta_deg, grid.alpha_deg)
    Bc, Ac = np.meshgrid(np.append(grid.beta_deg, 360.0), grid.alpha_deg)
    for col, kind in enumerate(kinds):
        summary = result.summary(kind)
        ex = summary.extrema
        _, raw = result.surface(kind, grid)
        values = np.array(raw, dtype=float)
        notes: list[str] = []
        infinite = np.isinf(values)
        if infinite.any():
            # near an infinite direction the finite values blow up too: cap at a high percentile so that
            # the colour scale still shows the rest
            finite = values[~infinite & (values > 0)]
            cap = CLIP_FACTOR * float(np.percentile(finite, CLIP_PERCENTILE)) if finite.size else 1.0
            above = int(np.sum(~infinite & (values > cap)))
            values = np.minimum(values, cap)
            more = f" (and M > cap on {above} more)" if above else ""
            notes.append(f"M = inf on {int(infinite.sum())} grid directions{more}: clipped at {cap:.4g}")
        vmax = float(values.max())
        if math.isfinite(ex.max) and ex.max > vmax:
            vmax = ex.max  # the exact optimum may fall between grid points (a reachable axis or circle)
        if vmax <= 0:
            vmax = 1.0
        if ex.reachable_dim == 0:
            notes.append("no direction is reachable (reachable_dim = 0): M = 0 everywhere")
        elif ex.reachable_dim < 3:
            what = {1: "a single axis is", 2: "one plane (a great circle) is"}
            notes.append(
                f"only {what[ex.reachable_dim]} reachable (reachable_dim = {ex.reachable_dim}): M = 0 elsewhere"
            )
        symbol, unit, title = LABELS[kind]
        exponent = math.floor(math.log10(vmax)) if vmax > 0 else 0
        exponent = exponent if abs(exponent) >= 3 else 0
        factor = 10.0**exponent
        label = f"{symbol} {_unit_label(unit, exponent)}"
        a_opt, b_opt = axis_angles(ex.max_axis)
        markers = [(a_opt, b_opt), _antipode(a_opt, b_opt)]
        info.optimum_deg[kind] = (a_opt, b_opt)
        info.markers_deg[kind] = markers
        info.clipped[kind] = int(infinite.sum())
        info.notes[kind] = notes

        colours: dict[str, Any] = {"cmap": COLORMAP, "vmin": 0.0, "vmax": vmax / factor}
        # the optimum's markers, at (beta, alpha)
        star: dict[str, Any] = {"color": MARKER_COLOR, "marker": "*", "zorder": 10}
        star_xy = ([m[1] for m in markers], [m[0] for m in markers])

        # 3-D surface, as in the paper
        ax3 = fig.add_subplot(gs[0, col], projection="3d")
        closed = np.hstack([values, values[:, :1]]) / factor
        if ex.reachable_dim == 3:
            ax3.plot_surface(Bc, Ac, closed, **colours, rstride=1, cstride=2, linewidth=0, antialiased=False)
        else:  # a wireframe, so that walls at the reachable directions do not hide the zero floor
            ax3.plot_wireframe(Bc, Ac, closed, rstride=3, cstride=6, color="#3b528b", linewidth=0.5)
        m_opt = (min(ex.max, vmax) if math.isfinite(ex.max) else vmax) / factor
        ax3.scatter(*star_xy, [m_opt, m_opt], s=140, depthshade=False, edgecolors="white", linewidths=0.6, **star)
        ax3.set(xlabel="\u03b2 [deg]", ylabel="\u03b1 [deg]", xlim=(0, 360), ylim=(-90, 90))
        ax3.set(xticks=[0, 90, 180, 270, 360], yticks=[-90, -45, 0, 45, 90], zlim=(0, vmax / factor * 1.02))
        ax3.set_zlabel(label, labelpad=6)
        ax3.set_title(f"{title} {symbol}(\u03b1, \u03b2)", fontsize=12)
        ax3.view_init(elev=28, azim=-58)

        # heat map with the exact optimum
        ax = fig.add_subplot(gs[1, col])
        mesh = ax.pcolormesh(B, A, values / factor, **colours, shading="nearest", rasterized=True)
        cbar = fig.colorbar(mesh, ax=ax, fraction=0.06, pad=0.03)
        cbar.set_label(label)
        if ex.reachable_dim == 2:
            ca, cb = _reachable_curve(summary.form.basis)
            ax.plot(cb, ca, color="white", linestyle="--", linewidth=1.2)
        ax.plot(*star_xy, linestyle="none", markersize=16, mec="white", mew=0.8, clip_on=False, **star)
        ax.set(xlabel="\u03b2 [deg]", ylabel="\u03b1 [deg]", xlim=(0, 360), ylim=(-90, 90))
        ax.set(xticks=range(0, 361, 60), yticks=range(-90, 91, 30))
        ax.set_title(f"{symbol}(\u03b1, \u03b2), heat map", fontsize=11)
        lines = [
            f"max {symbol} = {fmt_value(ex.max, '.4g')}{' ' + unit if unit else ''} at (\u03b1, \u03b2) = "
            f"({a_opt:.1f}\u00b0, {b_opt:.1f}\u00b0) \u2261 ({markers[1][0]:.1f}\u00b0, {markers[1][1]:.1f}\u00b0)"
        ]
        lines += [textwrap.fill(n, 62) for n in notes]
        ink = "#8a0000" if notes else "#202020"
        ax.text(0.5, -0.2, "\n".join(lines), transform=ax.transAxes, ha="center", va="top", fontsize=9, color=ink)
        info.axes[kind] = {"surface": ax3, "heatmap": ax}
    save_figure(fig, Path(path), dpi, inputs, force)
    for kind in kinds:
        xy = info.axes[kind]["heatmap"].transData.transform([(b, a) for a, b in info.markers_deg[kind]])
        info.markers_px[kind] = [(float(x), float(px_h - y)) for x, y in xy]
    return info


def save_figure(fig: Figure, path: Path, dpi: int, inputs: Sequence[str | os.PathLike[str]], force: bool) -> None:
    """Write ``fig`` to ``path`` atomically (never over one of ``inputs``), in the format its suffix names.

    Raises
    ------
    VisualizationError
        The file cannot be written, or matplotlib knows no such format.
    """
    from ..io.outputs import atomic_write

    try:
        buf = io.BytesIO()
        fig.savefig(buf, dpi=dpi, format=path.suffix.lstrip(".").lower() or "png")
        atomic_write(path, buf.getvalue(), inputs=inputs, force=force)
    except OSError as exc:
        raise VisualizationError(f"cannot write {path}: {exc.strerror or exc}") from exc
    except ValueError as exc:  # matplotlib: unknown file extension
        raise VisualizationError(f"cannot write {path}: {exc}") from exc
