"""M along a known object trajectory, with the grasp quality and the margins, the first failure marked.

Three panels share the path's arc length s (mm of the CoM's path, or deg of turn for the angular metric):
M(t_k) along the tangent (log scale, in the metric's units; a waypoint with M = 0 or inf is left out), the
Ferrari-Canny epsilon, and the margins: the smallest joint-limit margin [deg] and the deepest collision's
signed distance [mm] (< 0: overlapping). The first failing waypoint is a red vertical line with its status.
Figures use matplotlib's Agg canvas directly, with no GUI backend; :func:`plot_trajectory` returns the PNG
bytes (the output layer writes them).
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..trajectory.follow import TrajectoryResult

__all__ = ["FAILURE_COLOR", "TrajectoryPlotInfo", "plot_trajectory"]

#: Colour of the failure marker (as the other plots' optimum markers).
FAILURE_COLOR = "#ff1f1f"
LINE_COLOR = "#3b528b"
QUALITY_COLOR = "#21918c"
MARGIN_COLOR = "#5ec962"
COLLISION_COLOR = "#b5a300"


@dataclass
class TrajectoryPlotInfo:
    """What :func:`plot_trajectory` drew.

    Attributes
    ----------
    png
        The image (PNG bytes).
    figure, axes
        The matplotlib figure (Agg canvas) and its panels (M, quality, margins).
    s_scale
        Factor from the path's s (m or rad) to the plotted x axis (mm or deg).
    failure_x
        x of the failure marker (None when the run completed).
    """

    png: bytes
    figure: Figure
    axes: list[Axes] = field(default_factory=list)
    s_scale: float = 1.0
    failure_x: float | None = None


def plot_trajectory(result: TrajectoryResult, *, dpi: int = 110) -> TrajectoryPlotInfo:
    """Draw M along the tangent, the quality and the margins over the path; see the module docstring."""
    p = result.problem
    turning = p.turning
    scale = 180.0 / np.pi if turning else 1e3
    ok = [w for w in result.waypoints if w.M_tangent is not None]
    x = np.array([w.s * scale for w in ok])
    M = np.array([w.M_tangent for w in ok], dtype=float)
    eps = np.array([np.nan if w.epsilon is None else w.epsilon for w in ok])
    margin = np.degrees([np.nan if w.limit_margin is None else w.limit_margin for w in ok])
    deepest = np.array([np.nan if w.deepest_distance is None else w.deepest_distance * 1e3 for w in ok])
    fig = Figure(figsize=(7.6, 7.2), dpi=dpi)
    FigureCanvasAgg(fig)
    ax_m, ax_q, ax_g = fig.subplots(3, 1, sharex=True)
    positive = np.isfinite(M) & (M > 0)
    if positive.any():
        ax_m.semilogy(x[positive], M[positive], "o-", color=LINE_COLOR, ms=4)
    ax_m.set_ylabel(f"{p.metric.symbol}(t) [{p.metric.units_text}]")
    ax_q.plot(x, eps, "o-", color=QUALITY_COLOR, ms=4)
    ax_q.axhline(0.0, color="#808080", lw=0.8)
    ax_q.set_ylabel("epsilon (mu 0.5)")
    ax_g.plot(x, margin, "o-", color=MARGIN_COLOR, ms=4, label="joint-limit margin [deg]")
    ax_c = ax_g.twinx()
    ax_c.plot(x, deepest, "s--", color=COLLISION_COLOR, ms=3, label="deepest pair [mm]")
    ax_c.axhline(-p.penetration_tolerance * 1e3, color=COLLISION_COLOR, lw=0.8, ls=":")
    ax_g.set_ylabel("joint-limit margin [deg]", color=MARGIN_COLOR)
    ax_c.set_ylabel("deepest pair distance [mm]", color=COLLISION_COLOR)
    ax_g.set_xlabel("turn about the tangent axis [deg]" if turning else "CoM path length s [mm]")
    total = float(p.s[-1]) * scale  # the whole path, also the part not reached
    ax_g.set_xlim(-0.03 * total, 1.03 * total)
    fail = result.first_failure
    failure_x = None
    if fail is not None:
        failure_x = float(fail.s * scale)
        for ax in (ax_m, ax_q, ax_g):
            ax.axvline(failure_x, color=FAILURE_COLOR, lw=1.5, ls="--")
        ax_m.annotate(
            f"waypoint {fail.index}: {fail.status}",
            xy=(failure_x, 0.95),
            xycoords=("data", "axes fraction"),
            ha="right",
            va="top",
            color=FAILURE_COLOR,
            fontsize=8,
        )
    end = "completed" if fail is None else f"stopped at waypoint {fail.index} ({fail.status})"
    low = "" if result.min_M_tangent is None else f"; min {p.metric.symbol}(t) = {result.min_M_tangent:.4e}"
    ax_m.set_title(f"trajectory {p.name} of {p.base.name}: {len(p)} waypoints, {end}{low}", fontsize=9)
    for ax in (ax_m, ax_q, ax_g):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, dpi=dpi, format="png")
    return TrajectoryPlotInfo(
        png=buf.getvalue(), figure=fig, axes=[ax_m, ax_q, ax_g], s_scale=scale, failure_x=failure_x
    )
