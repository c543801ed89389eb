"""Comparison of contact sets: rank candidate grasps by a directional metric along a task direction.

The seed paper's planner "evaluates candidate grasps not by overall isotropy, but by M_Cv(p_task)" and
picks the best. :func:`compare` places and analyses each candidate grasp (inverse kinematics where the joints are
omitted) and returns one :class:`ComparisonRow` per set, ranked by M(p_task) when a task direction is given
(given order otherwise). Comparison files are read by :mod:`dexmanip.io.comparisons`; this module takes
grasps, never files.

A set that cannot be built (:class:`SetFailure`), reached or analysed never aborts the others: its row
says why. Row status:

- ``ok``: analysed, no link inside the object;
- ``singular``: analysed, but the chosen metric reaches only a subspace of directions (M = 0 elsewhere)
  or is unbounded along some direction;
- ``colliding``: analysed, but a finger's link centre line enters the object deeper than the
  penetration tolerance (:mod:`dexmanip.collision`); never ranked;
- ``unreachable``: inverse kinematics could not bring a contact to its point
  (:class:`~dexmanip.errors.UnreachableContact`); no metrics;
- ``invalid``: the merged grasp is invalid (unknown link, joints out of limits, an unreadable file, ...);
  no metrics;
- ``failed``: an unexpected error while placing or analysing the set (a linear-algebra failure, say);
  its type and message are the reason. It never aborts the other sets.

Ranking: with a task direction p, rows ``ok`` and ``singular`` are ranked by M(p), largest first (ties keep
file order); the other rows follow, unranked, in file order. The metric is the one the analysis defines
(:mod:`dexmanip.analysis`): M_v [m^2 per (rad/s)^2], M_w [1], M_f [m^-2].

Redundant fingers (e.g. the Allegro hand: 4 joints per finger for a 3-D contact point). Many joint
motions then produce the same object motion u; the metric is that of the *minimum-norm* one. With A the
stacked constraint rows (for M_v: the linear Jacobians J_iCv of points welded to each contact link at the
CoM) and S the stacked identities, q_dot = A^+ S u solves A q_dot = S u with the least ||q_dot||, and
||q_dot||^2 = u^T Q u, Q = S^T (A A^T)^{-1} S. So M_v(p) = 1 / ||q_dot||^2 for a unit CoM speed along p
[m/s]: the squared speed one unit of joint-speed norm buys. Adding any null-space motion (which moves the
fingers without moving the object) only adds cost. Likewise M_f uses the least torque norm.
tests/test_allegro.py checks this by finite differences of Pinocchio's forward kinematics.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ..analysis import GraspAnalysis, analyze
from ..collision import PENETRATION_TOLERANCE
from ..directions import axis_angles, normalize_directions
from ..errors import ConfigurationError, DexmanipError, UnreachableContact
from ..formatting import axis_text, csv_number, fmt_value, json_number, json_vector
from ..grasp import Grasp, PlacedGrasp
from ..present import markdown_table, render_records, text_cell, text_table
from ..vocabulary import Coupling, Metric, OutputFormat, Status


@dataclass(frozen=True)
class SetFailure:
    """A contact set that could not even be built (its file or fields are wrong): an ``invalid`` row.

    Attributes
    ----------
    name
        The set's name.
    reason
        The one-line error naming the file and field.
    """

    name: str
    reason: str


# ---------------------------------------------------------------------- results
@dataclass(frozen=True)
class ComparisonRow:
    """One contact set's result.

    Attributes
    ----------
    name
        Set name.
    status
        A :class:`~dexmanip.vocabulary.Status` (see the module docstring).
    reason
        Why the status is not ``ok`` (empty otherwise).
    metric
        ``velocity``, ``angular`` or ``force``.
    task_value
        M(p_task) (None without a task direction or without an analysis).
    maximum, max_axis
        Largest M and its unit axis (world frame); None without an analysis.
    minimum, min_axis
        Smallest M and its axis.
    isotropy
        M_min / M_max of the chosen metric, in [0, 1].
    reachable_dim
        Dimension of the subspace of directions the chosen metric can produce (3: all).
    ik_residuals
        IK distance [m] left at each contact (empty when the joints were given).
    penetration
        Deepest finger geometry inside the object or inside another finger [m] (0: none).
    force_closure, epsilon
        Grasp quality (:attr:`dexmanip.analysis.GraspAnalysis.quality`): force closure under friction 0.5 and
        the Ferrari-Canny epsilon.
    warnings
        Everything the analysis and the collision check had to say.
    rank
        1 for the best set; None when not ranked.
    analysis
        The full analysis (None when the set could not be analysed).
    """

    name: str
    status: Status
    reason: str = ""
    metric: Metric = Metric.VELOCITY
    task_value: float | None = None
    maximum: float | None = None
    max_axis: np.ndarray | None = None
    minimum: float | None = None
    min_axis: np.ndarray | None = None
    isotropy: float | None = None
    reachable_dim: int | None = None
    ik_residuals: dict[str, float] = field(default_factory=dict)
    penetration: float | None = None
    force_closure: bool | None = None
    epsilon: float | None = None
    warnings: tuple[str, ...] = ()
    rank: int | None = None
    analysis: GraspAnalysis | None = field(default=None, repr=False, compare=False)

    @property
    def analysed(self) -> bool:
        """True when the set has metrics (ok, singular or colliding)."""
        return self.analysis is not None

    @property
    def ik_residual(self) -> float | None:
        """Largest IK residual [m], None when the joints were given."""
        return max(self.ik_residuals.values()) if self.ik_residuals else None

    def to_dict(self) -> dict[str, object]:
        """Plain JSON-able data (``"inf"`` for unbounded values)."""
        out: dict[str, object] = {
            "rank": self.rank,
            "name": self.name,
            "status": str(self.status),
            "reason": self.reason,
            "metric": str(self.metric),
            "units": self.metric.units,
            "task_value": json_number(self.task_value),
            "max": json_number(self.maximum),
            "max_axis": json_vector(self.max_axis),
            "min": json_number(self.minimum),
            "min_axis": json_vector(self.min_axis),
            "isotropy": json_number(self.isotropy),
            "reachable_dim": self.reachable_dim,
            "ik_residuals_m": dict(self.ik_residuals),
            "penetration_m": self.penetration,
            "force_closure": self.force_closure,
            "epsilon": json_number(self.epsilon),
            "warnings": list(self.warnings),
        }
        if self.max_axis is not None:
            a, b = axis_angles(self.max_axis)
            out["max_alpha_deg"], out["max_beta_deg"] = a, b
        if self.analysis is not None:
            out["joints"] = self.analysis.grasp.joints_by_finger()
            out["maxima"] = {  # every metric's best axis, beside the chosen one
                str(kind): {
                    "max": json_number(self.analysis.summary(kind).extrema.max),
                    "max_axis": json_vector(self.analysis.summary(kind).extrema.max_axis),
                    "units": kind.units,
                }
                for kind in Metric
            }
        return out


@dataclass(frozen=True)
class ComparisonResult:
    """Rows of a comparison, ranked (see the module docstring); :meth:`render` prints them."""

    name: str
    metric: Metric
    task_direction: np.ndarray | None
    rows: tuple[ComparisonRow, ...]
    penetration_tolerance: float = PENETRATION_TOLERANCE
    coupling: Coupling = Coupling.PURE

    @property
    def best(self) -> ComparisonRow | None:
        """The rank-1 row (None when nothing is ranked)."""
        return next((r for r in self.rows if r.rank == 1), None)

    def row(self, name: str) -> ComparisonRow:
        """The row of set ``name``."""
        for r in self.rows:
            if r.name == name:
                return r
        raise KeyError(f"no set {name!r}; sets: {[r.name for r in self.rows]}")

    def to_dict(self) -> dict[str, object]:
        """Plain JSON-able data."""
        return {
            "name": self.name,
            "metric": str(self.metric),
            "units": self.metric.units,
            "task_direction": json_vector(self.task_direction),
            "penetration_tolerance_m": self.penetration_tolerance,
            "coupling": str(self.coupling),
            "frame": "world = hand palm frame",
            "rows": [r.to_dict() for r in self.rows],
        }

    def render(self, fmt: OutputFormat | str = OutputFormat.TABLE) -> str:
        """The comparison as ``table`` (aligned text), ``markdown``, ``csv`` or ``json``."""
        fmt = OutputFormat.parse(fmt, "format")
        if fmt is OutputFormat.JSON:
            return json.dumps(self.to_dict(), indent=2)
        if fmt is OutputFormat.CSV:
            return self._csv()
        return self._text(markdown=fmt is OutputFormat.MARKDOWN)

    # ------------------------------------------------------------------ formatting
    def _columns(self) -> list[str]:
        sym, unit = self.metric.symbol, self.metric.units
        cols = ["rank", "set", "status"]
        if self.task_direction is not None:
            cols.append(f"{sym}(p_task) [{unit}]")
        cols += [
            f"max {sym} [{unit}]",
            "max axis (world)",
            "alpha, beta [deg]",
            f"min {sym} [{unit}]",
            "isotropy",
            "closure, epsilon",
            "IK residual [m]",
            "notes",
        ]
        return cols

    def _cells(self, r: ComparisonRow, note: str) -> list[str]:
        cells = ["" if r.rank is None else str(r.rank), r.name, str(r.status)]
        if self.task_direction is not None:
            cells.append(fmt_value(r.task_value))
        if r.max_axis is not None:
            a, b = axis_angles(r.max_axis)
            ab = f"{a:.1f}, any" if abs(abs(a) - 90.0) < 1e-6 else f"{a:.1f}, {b:.1f}"
        else:
            ab = ""
        res = r.ik_residual
        cells += [
            fmt_value(r.maximum),
            axis_text(r.max_axis),
            ab,
            fmt_value(r.minimum),
            "" if r.isotropy is None else f"{r.isotropy:.4f}",
            "" if r.epsilon is None else f"{'yes' if r.force_closure else 'no'}, {r.epsilon:.3g}",
            ("given" if r.analysed else "") if res is None else f"{res:.1e}",
            note,
        ]
        return cells

    def _text(self, *, markdown: bool) -> str:
        sym = self.metric.symbol
        head = [f"Comparison {self.name!r}: metric {sym} ({self.metric}) [{self.metric.units}]"]
        if self.task_direction is not None:
            head.append(f"task direction p_task (world) = {axis_text(self.task_direction)}; ranked by {sym}(p_task)")
        else:
            head.append("no task direction: rows in file order")
        notes: list[str] = []
        body = []
        for r in self.rows:
            # a warning the status reason already says (a collision it names) is not a note of its own
            msgs = ([r.reason] if r.reason else []) + [w for w in r.warnings if not (r.reason and w in r.reason)]
            refs = []
            for m in msgs:
                if m not in notes:
                    notes.append(m)
                refs.append(str(notes.index(m) + 1))
            body.append(self._cells(r, ",".join(f"[{x}]" for x in refs)))
        cols = self._columns()
        if markdown:
            lines = ["; ".join(head), "", markdown_table(cols, body)]
        else:
            lines = [*head, "", text_table(cols, body)]
        if notes:
            lines.append("")
            lines += [f"[{i}] {text_cell(m)}" for i, m in enumerate(notes, 1)]
        return "\n".join(lines)

    def _csv(self) -> str:
        columns = [
            "rank",
            "name",
            "status",
            "metric",
            "units",
            "task_value",
            "max",
            "max_axis_x",
            "max_axis_y",
            "max_axis_z",
            "min",
            "min_axis_x",
            "min_axis_y",
            "min_axis_z",
            "isotropy",
            "reachable_dim",
            "ik_residual_max_m",
            "penetration_m",
            "force_closure",
            "epsilon",
            "reason",
            "warnings",
        ]
        rows = []
        for r in self.rows:
            ax = [] if r.max_axis is None else list(r.max_axis)
            mx = [] if r.min_axis is None else list(r.min_axis)
            cells = [
                r.rank,
                r.name,
                str(r.status),
                str(r.metric),
                r.metric.units,
                csv_number(r.task_value),
                csv_number(r.maximum),
                *(csv_number(x) for x in (ax or [None] * 3)),
                csv_number(r.minimum),
                *(csv_number(x) for x in (mx or [None] * 3)),
                csv_number(r.isotropy),
                r.reachable_dim,
                csv_number(r.ik_residual),
                csv_number(r.penetration),
                None if r.force_closure is None else str(r.force_closure).lower(),
                csv_number(r.epsilon),
                r.reason,
                " | ".join(r.warnings),
            ]
            rows.append(dict(zip(columns, cells, strict=True)))
        return render_records(rows, OutputFormat.CSV, columns=columns)


# ---------------------------------------------------------------------- solving
def compare(
    grasps: Iterable[Grasp | PlacedGrasp | GraspAnalysis | SetFailure],
    *,
    task_direction: Sequence[float] | np.ndarray | None = None,
    metric: Metric | str = Metric.VELOCITY,
    coupling: Coupling | str = Coupling.PURE,
    penetration_tolerance: float = PENETRATION_TOLERANCE,
    name: str = "comparison",
    names: Sequence[str] | None = None,
) -> ComparisonResult:
    """Rank contact sets by M(p_task): the paper's planner, on grasps already in memory.

    Each grasp is placed (IK where its joints are omitted) and analysed; a set that cannot be built,
    reached or analysed gets a row saying why and never aborts the others.

    Parameters
    ----------
    grasps
        The candidates: grasps, placed grasps, analyses, or :class:`SetFailure` for sets that could not
        be built.
    task_direction
        p_task in the world (palm) frame (normalised); None keeps the given order.
    metric
        ``velocity``, ``angular`` or ``force``.
    coupling
        ``pure`` or ``free`` (standard contact models).
    penetration_tolerance
        A finger whose link centre line enters the object deeper than this [m] makes its set colliding.
    name
        The comparison's name.
    names
        Row names (default: each grasp's name).
    """
    kind = Metric.parse(metric, "metric")
    coupling = Coupling.parse(coupling, "coupling")
    p_task = None if task_direction is None else normalize_directions(task_direction)
    grasps = list(grasps)
    for i, g in enumerate(grasps, 1):
        if not isinstance(g, Grasp | PlacedGrasp | GraspAnalysis | SetFailure):
            shown = " ".join(repr(g).split())[:60]
            raise ConfigurationError(
                f"compare: contact set {i} is {shown} (a {type(g).__name__}), not a grasp; give grasp files, "
                "Grasp, PlacedGrasp or GraspAnalysis objects"
            )
    if names is not None and len(names) != len(grasps):
        raise ConfigurationError(f"compare: {len(names)} names for {len(grasps)} contact sets")
    rows = []
    for i, g in enumerate(grasps):
        row_name = names[i] if names is not None else g.name
        if isinstance(g, SetFailure):
            rows.append(ComparisonRow(row_name, Status.INVALID, reason=g.reason, metric=kind))
            continue
        try:
            analysis = g if isinstance(g, GraspAnalysis) else analyze(g, coupling=coupling)
        except DexmanipError as exc:
            status = Status.UNREACHABLE if isinstance(exc, UnreachableContact) else Status.INVALID
            rows.append(ComparisonRow(row_name, status, reason=str(exc), metric=kind))
        except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:  # never abort the other sets
            reason = f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}"
            rows.append(ComparisonRow(row_name, Status.FAILED, reason=reason, metric=kind))
        else:
            rows.append(row_from_analysis(analysis, kind, p_task, penetration_tolerance, name=row_name))
    return ComparisonResult(
        name=name,
        metric=kind,
        task_direction=p_task,
        rows=tuple(rank_rows(rows, p_task is not None)),
        penetration_tolerance=penetration_tolerance,
        coupling=coupling,
    )


def row_from_analysis(
    analysis: GraspAnalysis,
    metric: Metric | str,
    task_direction: np.ndarray | None,
    penetration_tolerance: float = PENETRATION_TOLERANCE,
    *,
    name: str | None = None,
) -> ComparisonRow:
    """The row of one analysed grasp: metric along p_task, extrema, isotropy, IK residuals, collisions."""
    metric = Metric.parse(metric, "metric")
    placed = analysis.grasp
    summary = analysis.summary(metric)
    ex = summary.extrema
    task_value = None if task_direction is None else float(summary(np.asarray(task_direction)))
    residuals = {s.contact.name: float(s.ik_residual) for s in analysis.contacts if s.ik_residual is not None}
    warnings = list(analysis.warnings)  # the grasp warns of every link centre line inside the object
    report = placed.collisions
    deepest = max(report.depth, report.overlap)
    colliding = [
        d
        for d in (*report.closest_per_part(), *report.closest_per_finger_pair())
        if d.penetrates(penetration_tolerance)
    ]
    status, reason = Status.OK, ""
    if colliding:
        status = Status.COLLIDING
        reason = "; ".join(d.describe() for d in colliding) + (f" (tolerance {penetration_tolerance * 1e3:.3f} mm)")
    elif summary.form.reachable_dim < 3 or math.isinf(ex.max):
        status = Status.SINGULAR
        warnings = [w for w in warnings if not w.startswith(f"{metric} metric: ")]  # the reason says it
        reason = (
            f"{metric} metric reaches only a {summary.form.reachable_dim}-D subspace of directions"
            if summary.form.reachable_dim < 3
            else f"{metric} metric is unbounded along some direction"
        )
    return ComparisonRow(
        name=placed.name if name is None else name,
        status=status,
        reason=reason,
        metric=metric,
        task_value=task_value,
        maximum=float(ex.max),
        max_axis=np.array(ex.max_axis),
        minimum=float(ex.min),
        min_axis=np.array(ex.min_axis),
        isotropy=float(summary.ellipsoid.isotropy),
        reachable_dim=int(summary.form.reachable_dim),
        ik_residuals=residuals,
        penetration=deepest,
        force_closure=analysis.quality.force_closure,
        epsilon=float(analysis.quality.epsilon),
        warnings=tuple(w for w in warnings if w != reason),
        analysis=analysis,
    )


def rank_rows(rows: Sequence[ComparisonRow], by_task: bool) -> list[ComparisonRow]:
    """Rank ``ok``/``singular`` rows by task value (largest first, stable); the others follow unranked."""
    if not by_task:
        return list(rows)
    feasible = [r for r in rows if r.status in (Status.OK, Status.SINGULAR) and r.task_value is not None]
    rest = [r for r in rows if r not in feasible]
    feasible.sort(key=lambda r: -float(r.task_value))  # type: ignore[arg-type]
    return [replace(r, rank=i) for i, r in enumerate(feasible, 1)] + rest
