"""Readable text reports of a grasp analysis (the CLI prints these)."""

from __future__ import annotations

import numpy as np

from .analysis import GraspAnalysis
from .directions import axis_angles
from .formatting import fmt_value, shown_path
from .vocabulary import ContactModel, Metric


def fmt_axis(axis: np.ndarray) -> str:
    """An axis as its angles: 'alpha = a / a+180 deg, beta = b deg' (beta omitted on the vertical)."""
    a, b = axis_angles(axis)
    if abs(abs(a) - 90.0) < 1e-6:
        return f"alpha = {a:.1f} / {a + 180:.1f} deg (vertical, any beta)"
    return f"alpha = {a:.1f} / {a + 180:.1f} deg, beta = {b:.1f} deg"


def fmt_span(span: np.ndarray, axis: np.ndarray) -> str:
    """Describe the set of directions sharing an optimum (one axis, a plane, or every direction)."""
    m = span.shape[1]
    if m <= 1:
        return fmt_axis(axis)
    if m >= 3:
        return "every direction (isotropic)"
    n = np.cross(span[:, 0], span[:, 1])
    n = n / np.linalg.norm(n)
    if abs(abs(n[2]) - 1.0) < 1e-9:
        return "every horizontal axis (alpha = 0 deg, any beta)"
    return f"every axis perpendicular to {fmt_vec(n)}"


def fmt_vec(v: np.ndarray, scale: float = 1.0, digits: int = 4) -> str:
    """A vector as '[x, y, z]' after multiplying by ``scale``."""
    vals = np.asarray(v, float).reshape(-1) * scale
    vals = np.where(np.abs(vals) < 0.5 * 10.0**-digits, 0.0, vals)  # no "-0.0000"
    return "[" + ", ".join(f"{x: .{digits}f}" for x in vals) + "]"


def analysis_report(result: GraspAnalysis) -> str:
    """Multi-line human-readable report of an analysis."""
    g = result.grasp
    lines = [
        f"Grasp {g.name!r}: hand {shown_path(g.hand.source)}, contact model {result.model}"
        + (f" (coupling: {result.coupling})" if result.model is not ContactModel.PAPER else ""),
        "  world frame = palm frame {B}; units SI; twists [v; w], wrenches [f; m] at the reference point",
        f"  object: {g.obj.describe()}",
        f"  reference point A (world) [mm]: {fmt_vec(result.p_world_reference, 1e3)}"
        + ("  (the CoM)" if np.allclose(result.p_world_reference, g.obj.position) else ""),
        "",
        "Joints [rad]:",
    ]
    for finger, values in g.joints_by_finger().items():
        lines.append(f"  {finger:<8} " + " ".join(f"{v: .6f}" for v in values))
    lines += ["", "Contacts (world frame):"]
    for s in result.contacts:
        ik = "joints given" if s.ik_residual is None else f"IK residual {s.ik_residual:.2e} m"
        lines.append(
            f"  {s.contact.name:<6} on {s.contact.link:<14} at {fmt_vec(s.p_world, 1e3)} mm, "
            f"off surface {s.surface_distance * 1e3:+.4f} mm, {ik}"
        )
    lines += ["", "Matrices (M(p) = 1 / p^T X p on the reachable subspace):"]
    for kind in Metric:
        name, unit = kind.matrix_name, kind.matrix_units
        mat = result.summary(kind).matrix
        mat = np.where(np.abs(mat) <= 1e-12 * np.abs(mat).max(initial=0.0), 0.0, mat) + 0.0  # round-off noise
        rows = [" ".join(f"{x: .6e}" for x in row) for row in mat]
        lines.append(f"  {name} [{unit}] = [{rows[0]}]")
        lines += [f"  {'':<{len(name) + len(unit) + 5}}  [{r}]" for r in rows[1:]]
    lines += ["", "Directional manipulability, Problem 1 (exact, eigen-decomposition):"]
    for kind in Metric:
        ex = result.summary(kind).extrema
        lines.append(f"  {kind.symbol} [{kind.units_text}]  reachable subspace: {ex.reachable_dim}-D")
        if ex.reachable_dim == 0:
            lines.append("    M = 0 in every direction (no direction is reachable)")
            continue
        best = fmt_span(ex.max_span, ex.max_axis)
        lines.append(f"    best  {fmt_value(ex.max):>11}  on axis {fmt_vec(ex.max_axis)}  {best}")
        if ex.reachable_dim < ex.dim:
            worst = "every direction off the reachable subspace"
        else:
            worst = fmt_span(ex.min_span, ex.min_axis)
        lines.append(f"    worst {fmt_value(ex.min):>11}  on axis {fmt_vec(ex.min_axis)}  {worst}")
    lines += ["", "Ellipsoids and global measures:"]
    for kind in Metric:
        el = result.summary(kind).ellipsoid
        unit = kind.semi_axis_units
        axes = ", ".join(fmt_value(x) for x in el.semi_axes)
        lines.append(
            f"  {kind.value:<9} semi-axes [{unit}]: {axes}; volume {fmt_value(el.volume)}, "
            f"isotropy {el.isotropy:.4f}, min semi-axis {fmt_value(el.min_semi_axis)}"
        )
    if result.twist is not None:
        free = result.twist.free_dim
        unconstrained = f", unconstrained by the contacts {free}-D (M = inf)" if free else ""
        lines.append(f"  6-D twist form: reachable subspace {result.twist.reachable_dim}-D{unconstrained}")
    qual = result.quality
    lines += [
        "",
        f"Grasp quality (friction mu = {qual.friction:g}, pyramids of {qual.cone_edges} edges, torques / "
        f"{qual.torque_length * 1e3:.3f} mm):",
        f"  force closure: {'yes' if qual.force_closure else 'no'}; epsilon (Ferrari-Canny) = {qual.epsilon:.4g}; "
        f"sigma_min(G) = {qual.sigma_min_G:.4g}",
    ]
    lines += ["", "Collision check (every geometry of the hand, signed distances):"]
    lines += [f"  {result.grasp.collisions.summary()}"]
    lines += ["", "Warnings:" if result.warnings else "Warnings: none"]
    lines += [f"  - {w}" for w in result.warnings]
    return "\n".join(lines)


def metric_report(result: GraspAnalysis, direction: np.ndarray) -> str:
    """M_v, M_w, M_f along one direction (normalised)."""
    p = np.asarray(direction, float) / np.linalg.norm(direction)
    lines = [f"Grasp {result.name!r}, direction p = {fmt_vec(p)} (world frame, normalised), {fmt_axis(p)}"]
    for kind in Metric:
        m = float(result.metric(kind, p))
        best = result.summary(kind).extrema.max
        frac = "" if not np.isfinite(best) or best == 0 else f"  ({m / best:.1%} of the best axis)"
        lines.append(f"  {kind.symbol}({kind.argument}) = {fmt_value(m)} {kind.units_text}{frac}")
    return "\n".join(lines)


def metric_values(result: GraspAnalysis, direction: np.ndarray) -> list[dict[str, object]]:
    """M_v, M_w, M_f along one direction as records (for CSV, Markdown and JSON output)."""
    from .formatting import json_number

    p = np.asarray(direction, float) / np.linalg.norm(direction)
    rows: list[dict[str, object]] = []
    for kind in Metric:
        m = float(result.metric(kind, p))
        best = result.summary(kind).extrema.max
        rows.append(
            {
                "metric": str(kind),
                "symbol": f"{kind.symbol}({kind.argument})",
                "value": json_number(m),
                "units": kind.units,
                "best": json_number(best),
                "fraction_of_best": None if not np.isfinite(best) or best == 0 else m / best,
                **{f"direction_{c}": float(x) for c, x in zip("xyz", p, strict=True)},
            }
        )
    return rows


def analysis_values(result: GraspAnalysis) -> list[dict[str, object]]:
    """The three metrics' Problem 1 and global measures as records, one per metric (CSV, Markdown).

    Full-precision numbers; ``"inf"`` for an unbounded value; axes in the world frame, one column each (empty
    when no direction is reachable).
    """
    from .formatting import json_number

    rows: list[dict[str, object]] = []
    for kind in Metric:
        s = result.summary(kind)
        ex, el = s.extrema, s.ellipsoid
        row: dict[str, object] = {
            "metric": str(kind),
            "symbol": kind.symbol,
            "units": kind.units,
            "reachable_dim": ex.reachable_dim,
            "max": json_number(ex.max),
        }
        none = ex.reachable_dim == 0  # no direction is reachable: no axis to name (M = 0 everywhere)
        row.update({f"max_axis_{c}": None if none else float(v) for c, v in zip("xyz", ex.max_axis, strict=True)})
        row["min"] = json_number(ex.min)
        row.update({f"min_axis_{c}": None if none else float(v) for c, v in zip("xyz", ex.min_axis, strict=True)})
        row["isotropy"] = json_number(el.isotropy)
        row["volume"] = json_number(el.volume)
        rows.append(row)
    return rows


def analysis_markdown(result: GraspAnalysis) -> str:
    """The analysis as Markdown: a title, the metrics table (4 significant digits), quality and warnings."""
    from .present import render_records

    g = result.grasp
    shown = []
    for row in analysis_values(result):
        cells: dict[str, object] = {k: row[k] for k in ("metric", "symbol", "units", "reachable_dim")}
        for end in ("max", "min"):
            cells[end] = _shown_number(row[end])
            axis = [row[f"{end}_axis_{c}"] for c in "xyz"]
            cells[f"{end} axis (world)"] = "" if None in axis else fmt_vec(np.array(axis, dtype=float))
        for key in ("isotropy", "volume"):
            cells[key] = _shown_number(row[key])
        shown.append(cells)
    qual = result.quality
    lines = [
        f"**Grasp {g.name!r}**: hand `{shown_path(g.hand.source)}`, contact model {result.model}; SI units, "
        "world frame = palm frame",
        "",
        render_records(shown, "markdown"),
        "",
        f"Grasp quality (mu = {qual.friction:g}, {qual.cone_edges}-edge pyramids): force closure "
        f"{'yes' if qual.force_closure else 'no'}, epsilon {qual.epsilon:.4g}, sigma_min(G) {qual.sigma_min_G:.4g}",
    ]
    if result.warnings:
        lines += ["", "Warnings:", ""] + [f"- {w}" for w in result.warnings]
    return "\n".join(lines)


def _shown_number(value: object) -> object:
    """A record's number with 4 significant digits (``"inf"`` and the like as they are)."""
    return fmt_value(value) if isinstance(value, float) else value
