"""Comparison of contact sets: rank candidate grasps by a directional metric along a task direction.

The seed paper's planner "evaluates candidate grasps not by overall isotropy, but by M_Cv(p_task)" and
picks the best. A *comparison file* names the candidates; :func:`run_comparison` analyses each one
(inverse kinematics where the joints are omitted) and returns one :class:`ComparisonRow` per set, ranked
by M(p_task) when a task direction is given (file order otherwise).

.. code-block:: yaml

    name: s1_heights                 # optional, defaults to the file's stem
    base: ../grasps/paper_s1.yaml    # a grasp file (relative to this file) or an inline mapping of
                                     # grasp fields (hand, object, model, ...); optional if every set is a file
    metric: velocity                 # velocity | angular | force
    task_direction: [0, 0, 1]        # optional, world (palm) frame, normalised
    coupling: pure                   # standard contact models only (see dexmanip.analysis)
    penetration_tolerance: 2.0e-4    # [m], see dexmanip.collision
    sets:
      - ../grasps/paper_s2.yaml      # a grasp file, as it is
      - {file: ../grasps/paper_s1.yaml, name: s1_hard, model: hard_finger}   # a file with overrides
      - name: lower                  # the base with other contacts (IK finds the joints)
        contacts:
          - {name: c1, link: f1_tip, point: [-0.0173205, 0.0, -0.010]}
          - ...
        ik_start: {f1: [0, 0.3, 1.8]}        # optional

A set's fields replace the base's (``contacts``, ``joints``, ``ik_start``, ``object``, ``model``,
``reference_point``, ``surface_tolerance``, ``ik_tolerance``; ``null`` removes a field). Joint angles
belong to their contacts: a set that gives ``contacts`` without ``joints`` drops the base's ``joints`` and
solves IK, starting from its own ``ik_start``, else the base's ``ik_start``, else the base's joints.
Each merged set is validated as a grasp file by :func:`dexmanip.spec.parse_grasp_spec`.

The structure of the comparison file itself (unknown keys, wrong types) raises
:class:`~dexmanip.errors.GraspSpecError` naming the file, the field and what was expected. A set that
cannot be built or reached never aborts the others: its row says why. Row status:

- ``ok``: analysed, no link inside the object;
- ``singular``: analysed, but the chosen metric reaches only a subspace of directions (M = 0 elsewhere)
  or is unbounded along some direction;
- ``colliding``: analysed, but a finger's link centre line enters the object deeper than the
  penetration tolerance (:mod:`dexmanip.collision`); never ranked;
- ``unreachable``: inverse kinematics could not bring a contact to its point
  (:class:`~dexmanip.errors.UnreachableContact`); no metrics;
- ``invalid``: the merged grasp is invalid (unknown link, joints out of limits, ...); no metrics.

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

import csv
import io
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, Field, ValidationError

from .analysis import GraspAnalysis
from .collision import PENETRATION_TOLERANCE
from .directions import axis_angles, normalize_directions
from .errors import (
    DexmanipError,
    FrameNotFound,
    GraspSpecError,
    InvalidDirection,
    ModelLoadError,
    SingularGrasp,
    UnreachableContact,
)
from .formatting import csv_number, fmt_value, json_number, json_vector
from .grasp import Grasp
from .hand import Hand, load_hand
from .spec import (
    GraspSpec,
    StrictModel,
    _resolve_hand_source,
    grasp_from_spec,
    parse_grasp_spec,
    read_yaml,
    validation_error,
)
from .vocabulary import Metric

STATUSES = ("ok", "singular", "colliding", "unreachable", "invalid")
FORMATS = ("table", "markdown", "csv", "json")
SYMBOLS = {"velocity": "M_v", "angular": "M_w", "force": "M_f"}
#: Grasp fields a set may override.
SET_FIELDS = (
    "contacts",
    "joints",
    "ik_start",
    "object",
    "model",
    "reference_point",
    "surface_tolerance",
    "ik_tolerance",
)

_EXPECTED = {
    "name": "a string",
    "description": "a string",
    "base": "a grasp file path (relative to this file) or a mapping of grasp fields",
    "metric": f"one of {', '.join(Metric.choices())}",
    "task_direction": "3 numbers, not all zero (world frame)",
    "coupling": "pure or free",
    "penetration_tolerance": "a distance >= 0 [m]",
    "sets": "a non-empty list of grasp file paths or mappings {name, file, contacts, joints, ...}",
    "file": "a grasp file path, relative to the comparison file",
}


class SetSpec(StrictModel):
    """One entry of ``sets``: a grasp file and/or grasp fields replacing the base's."""

    name: str | None = None
    file: str | None = None
    contacts: list[Any] | None = None
    joints: Any = None
    ik_start: Any = None
    object: Any = None
    model: Any = None
    reference_point: Any = None
    surface_tolerance: Any = None
    ik_tolerance: Any = None


class ComparisonSpec(StrictModel):
    """A whole comparison file (``sets`` entries are validated one by one into :class:`SetSpec`)."""

    name: str | None = None
    description: str | None = None
    base: str | dict[str, Any] | None = None
    metric: Literal["velocity", "angular", "force"] = "velocity"
    task_direction: list[float] | None = Field(default=None, min_length=3, max_length=3)
    coupling: Literal["pure", "free"] = "pure"
    penetration_tolerance: float = Field(default=PENETRATION_TOLERANCE, ge=0)
    sets: list[Any] = Field(min_length=1)


def pydantic_error(path: str, exc: ValidationError, prefix: str, model: type[BaseModel]) -> GraspSpecError:
    """A :class:`GraspSpecError` from the first pydantic error of a comparison or sweep file."""
    return validation_error(path, exc, expected=_EXPECTED, models={"": model}, prefix=prefix)


# ---------------------------------------------------------------------- the problem
@dataclass(frozen=True)
class SetRecipe:
    """How to build one contact set: merged grasp data, where relative paths start, who to blame.

    Attributes
    ----------
    name
        The set's name (its row's name).
    data
        Grasp-file data after merging the set into its base (validated later, per set).
    base_dir
        Folder that relative hand paths in ``data`` start from.
    source
        File the non-overridden fields came from (for error messages).
    overrides
        Names of the fields the set itself gave.
    field_prefix
        Field path of the set in the comparison file, e.g. ``"sets[2]"``.
    base_prefix
        Field path prefix of fields inherited from an inline base (``"base"``), or ``""``.
    """

    name: str
    data: dict[str, Any]
    base_dir: Path
    source: str
    overrides: frozenset[str]
    field_prefix: str
    base_prefix: str = ""
    load_error: str = ""


@dataclass(frozen=True)
class Comparison:
    """A validated comparison: the sets to build, the metric and the task direction.

    Build one with :func:`load_comparison` (from a file) or :meth:`from_grasps` (from grasp files).
    """

    name: str
    path: str
    recipes: tuple[SetRecipe, ...]
    metric: str = "velocity"
    task_direction: np.ndarray | None = None
    coupling: str = "pure"
    penetration_tolerance: float = PENETRATION_TOLERANCE
    description: str = ""

    @classmethod
    def from_grasps(cls, paths: Sequence[str | Path], *, name: str = "comparison", **options: Any) -> Comparison:
        """A comparison of grasp files, each as it is (``options``: metric, task_direction, ...)."""
        recipes = []
        for i, p in enumerate(paths):
            data = read_yaml(p)
            if not isinstance(data, dict):
                raise GraspSpecError(str(p), "(top level)", "expected a mapping of grasp fields")
            recipes.append(
                SetRecipe(
                    name=str(data.get("name") or Path(p).stem),
                    data=dict(data),
                    base_dir=Path(p).resolve().parent,
                    source=str(p),
                    overrides=frozenset(),
                    field_prefix=f"sets[{i}]",
                )
            )
        if "task_direction" in options and options["task_direction"] is not None:
            options["task_direction"] = normalize_directions(options["task_direction"])
        return cls(name=name, path="", recipes=tuple(recipes), **options)


def load_comparison(path: str | Path) -> Comparison:
    """Read and validate a comparison file (see the module docstring).

    Raises
    ------
    GraspSpecError
        Naming the file, the field (e.g. ``sets[1].file``) and what was expected.
    """
    path = Path(path)
    label = str(path)
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise GraspSpecError(label, "(top level)", f"expected a mapping of fields, got {type(data).__name__}")
    try:
        spec = ComparisonSpec.model_validate(data)
    except ValidationError as exc:
        raise pydantic_error(label, exc, "", ComparisonSpec) from None
    here = path.resolve().parent
    p_task = None
    if spec.task_direction is not None:
        try:
            p_task = normalize_directions(spec.task_direction)
        except InvalidDirection as exc:
            raise GraspSpecError(label, "task_direction", str(exc)) from None

    base_data: dict[str, Any] | None = None
    base_dir, base_source, base_prefix = here, label, ""
    if isinstance(spec.base, str):
        base_file = here / spec.base
        if not base_file.is_file():
            raise GraspSpecError(label, "base", f"grasp file {spec.base!r} not found (relative to {label})")
        loaded = read_yaml(base_file)
        if not isinstance(loaded, dict):
            raise GraspSpecError(str(base_file), "(top level)", "expected a mapping of grasp fields")
        base_data, base_dir, base_source = dict(loaded), base_file.resolve().parent, str(base_file)
    elif isinstance(spec.base, dict):
        base_data, base_prefix = dict(spec.base), "base"

    recipes = []
    names_seen: set[str] = set()
    for i, raw in enumerate(spec.sets):
        prefix = f"sets[{i}]"
        if isinstance(raw, str):
            raw = {"file": raw}
        if not isinstance(raw, dict):
            raise GraspSpecError(
                label, prefix, f"expected a grasp file path or a mapping (got {raw!r}); {_EXPECTED['sets']}"
            )
        try:
            entry = SetSpec.model_validate(raw)
        except ValidationError as exc:
            raise pydantic_error(label, exc, prefix, SetSpec) from None
        overrides = entry.model_dump(exclude_unset=True, exclude={"name", "file"})
        if entry.file is not None:
            set_file = here / entry.file
            if not set_file.is_file():
                raise GraspSpecError(
                    label, f"{prefix}.file", f"grasp file {entry.file!r} not found (relative to {label})"
                )
            try:  # a set file that cannot be read becomes an "invalid" row, not an abort
                loaded = read_yaml(set_file)
                if not isinstance(loaded, dict):
                    raise GraspSpecError(str(set_file), "(top level)", "expected a mapping of grasp fields")
            except GraspSpecError as exc:
                name = entry.name or set_file.stem
                recipes.append(SetRecipe(name, {}, here, str(set_file), frozenset(), prefix, load_error=str(exc)))
                names_seen.add(name)
                continue
            data_i, dir_i, source_i, bprefix = dict(loaded), set_file.resolve().parent, str(set_file), ""
            default_name = str(loaded.get("name") or set_file.stem)
        elif base_data is not None:
            data_i, dir_i, source_i, bprefix = dict(base_data), base_dir, base_source, base_prefix
            default_name = f"set{i + 1}"
        else:
            raise GraspSpecError(label, prefix, "a set needs `file`, or the comparison file needs a `base` grasp")
        merged = _merge(data_i, overrides)
        name = entry.name or default_name
        if name in names_seen:
            raise GraspSpecError(label, f"{prefix}.name", f"set name {name!r} is used twice; names must be unique")
        names_seen.add(name)
        merged["name"] = name
        recipes.append(
            SetRecipe(
                name=name,
                data=merged,
                base_dir=dir_i,
                source=source_i,
                overrides=frozenset(overrides),
                field_prefix=prefix,
                base_prefix=bprefix,
            )
        )
    return Comparison(
        name=spec.name or path.stem,
        path=label,
        recipes=tuple(recipes),
        metric=spec.metric,
        task_direction=p_task,
        coupling=spec.coupling,
        penetration_tolerance=spec.penetration_tolerance,
        description=spec.description or "",
    )


def _merge(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """The set's fields over the base's; a set's new contacts drop the base's joints (see the docstring)."""
    merged = {**data, **overrides}
    if "contacts" in overrides and "joints" not in overrides:
        base_joints = merged.pop("joints", None)
        if "ik_start" not in overrides and data.get("ik_start") is None and base_joints is not None:
            merged["ik_start"] = base_joints
    return {k: v for k, v in merged.items() if v is not None}


# ---------------------------------------------------------------------- results
@dataclass(frozen=True)
class ComparisonRow:
    """One contact set's result.

    Attributes
    ----------
    name
        Set name.
    status
        ``ok``, ``singular``, ``colliding``, ``unreachable`` or ``invalid`` (see the module docstring).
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
        Deepest link centre line inside the object [m] (0: none).
    warnings
        Everything the analysis and the collision check had to say.
    rank
        1 for the best set; None when not ranked.
    analysis
        The full analysis (None when the set could not be analysed).
    """

    name: str
    status: str
    reason: str = ""
    metric: str = "velocity"
    task_value: float | None = None
    maximum: float | None = None
    max_axis: np.ndarray | None = None
    minimum: float | None = None
    min_axis: np.ndarray | None = None
    isotropy: float | None = None
    reachable_dim: int | None = None
    ik_residuals: dict[str, float] = field(default_factory=dict)
    penetration: float | None = None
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
            "status": self.status,
            "reason": self.reason,
            "metric": self.metric,
            "units": Metric(self.metric).units,
            "task_value": json_number(self.task_value),
            "max": json_number(self.maximum),
            "max_axis": json_vector(self.max_axis),
            "min": json_number(self.minimum),
            "min_axis": json_vector(self.min_axis),
            "isotropy": json_number(self.isotropy),
            "reachable_dim": self.reachable_dim,
            "ik_residuals_m": dict(self.ik_residuals),
            "penetration_m": self.penetration,
            "warnings": list(self.warnings),
        }
        if self.max_axis is not None:
            a, b = axis_angles(self.max_axis)
            out["max_alpha_deg"], out["max_beta_deg"] = a, b
        if self.analysis is not None:
            out["joints"] = self.analysis.grasp.joints_by_finger()
            out["maxima"] = {  # every metric's best axis, beside the chosen one
                kind: {
                    "max": json_number(self.analysis.summary(kind).extrema.max),
                    "max_axis": json_vector(self.analysis.summary(kind).extrema.max_axis),
                    "units": Metric(kind).units,
                }
                for kind in Metric.choices()
            }
        return out


@dataclass(frozen=True)
class ComparisonResult:
    """Rows of a comparison, ranked (see the module docstring); :meth:`render` prints them."""

    name: str
    metric: str
    task_direction: np.ndarray | None
    rows: tuple[ComparisonRow, ...]
    penetration_tolerance: float = PENETRATION_TOLERANCE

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
            "metric": self.metric,
            "units": Metric(self.metric).units,
            "task_direction": json_vector(self.task_direction),
            "penetration_tolerance_m": self.penetration_tolerance,
            "frame": "world = hand palm frame",
            "rows": [r.to_dict() for r in self.rows],
        }

    def render(self, fmt: str = "table") -> str:
        """The comparison as ``table`` (aligned text), ``markdown``, ``csv`` or ``json``."""
        if fmt == "json":
            return json.dumps(self.to_dict(), indent=2)
        if fmt == "csv":
            return self._csv()
        if fmt in ("table", "markdown"):
            return self._text(markdown=fmt == "markdown")
        raise DexmanipError(f"unknown format {fmt!r}; expected one of {', '.join(FORMATS)}")

    # ------------------------------------------------------------------ formatting
    def _columns(self) -> list[str]:
        sym, unit = SYMBOLS[self.metric], Metric(self.metric).units
        cols = ["rank", "set", "status"]
        if self.task_direction is not None:
            cols.append(f"{sym}(p_task) [{unit}]")
        cols += [
            f"max {sym} [{unit}]",
            "max axis (world)",
            "alpha, beta [deg]",
            f"min {sym} [{unit}]",
            "isotropy",
            "IK residual [m]",
            "notes",
        ]
        return cols

    def _cells(self, r: ComparisonRow, note: str) -> list[str]:
        cells = ["" if r.rank is None else str(r.rank), r.name, r.status]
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
            _fmt_axis(r.max_axis),
            ab,
            fmt_value(r.minimum),
            "" if r.isotropy is None else f"{r.isotropy:.4f}",
            ("given" if r.analysed else "") if res is None else f"{res:.1e}",
            note,
        ]
        return cells

    def _text(self, *, markdown: bool) -> str:
        sym = SYMBOLS[self.metric]
        head = [f"Comparison {self.name!r}: metric {sym} ({self.metric}) [{Metric(self.metric).units}]"]
        if self.task_direction is not None:
            head.append(f"task direction p_task (world) = {_fmt_axis(self.task_direction)}; ranked by {sym}(p_task)")
        else:
            head.append("no task direction: rows in file order")
        notes: list[str] = []
        body = []
        for r in self.rows:
            msgs = ([r.reason] if r.reason else []) + list(r.warnings)
            refs = []
            for m in msgs:
                if m not in notes:
                    notes.append(m)
                refs.append(str(notes.index(m) + 1))
            body.append(self._cells(r, ",".join(f"[{x}]" for x in refs)))
        cols = self._columns()
        if markdown:
            lines = ["; ".join(head), "", "| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
            lines += ["| " + " | ".join(c.replace("|", "/") for c in row) + " |" for row in body]
        else:
            widths = [max(len(c), *(len(row[i]) for row in body)) for i, c in enumerate(cols)]
            lines = [*head, ""]
            lines.append("  ".join(c.ljust(w) for c, w in zip(cols, widths, strict=True)).rstrip())
            lines.append("  ".join("-" * w for w in widths))
            lines += ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip() for row in body]
        if notes:
            lines.append("")
            lines += [f"[{i}] {m}" for i, m in enumerate(notes, 1)]
        return "\n".join(lines)

    def _csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(
            [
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
                "reason",
                "warnings",
            ]
        )
        for r in self.rows:
            ax = [] if r.max_axis is None else list(r.max_axis)
            mx = [] if r.min_axis is None else list(r.min_axis)
            w.writerow(
                [
                    r.rank if r.rank is not None else "",
                    r.name,
                    r.status,
                    r.metric,
                    Metric(r.metric).units,
                    csv_number(r.task_value),
                    csv_number(r.maximum),
                    *(csv_number(x) for x in (ax or [None] * 3)),
                    csv_number(r.minimum),
                    *(csv_number(x) for x in (mx or [None] * 3)),
                    csv_number(r.isotropy),
                    "" if r.reachable_dim is None else r.reachable_dim,
                    csv_number(r.ik_residual),
                    csv_number(r.penetration),
                    r.reason,
                    " | ".join(r.warnings),
                ]
            )
        return buf.getvalue()


# ---------------------------------------------------------------------- solving
def run_comparison(
    comparison: Comparison | str | Path,
    *,
    task_direction: Sequence[float] | np.ndarray | None = None,
    metric: str | None = None,
) -> ComparisonResult:
    """Analyse every set of a comparison and rank them.

    Parameters
    ----------
    comparison
        A :class:`Comparison` or the path of a comparison file.
    task_direction
        Overrides the file's task direction (world frame; normalised).
    metric
        Overrides the file's metric: ``velocity``, ``angular`` or ``force``.

    Returns
    -------
    ComparisonResult
        One row per set, ranked by M(p_task) when there is a task direction.
    """
    cmp = comparison if isinstance(comparison, Comparison) else load_comparison(comparison)
    kind = cmp.metric if metric is None else metric
    if kind not in Metric.choices():
        raise DexmanipError(f"unknown metric {kind!r}; expected one of {', '.join(Metric.choices())}")
    p_task = cmp.task_direction if task_direction is None else normalize_directions(task_direction)
    hands: dict[tuple[Any, ...], Hand] = {}
    rows = []
    for recipe in cmp.recipes:
        try:
            grasp = _build(cmp, recipe, hands)
            analysis = grasp.analyze(coupling=cmp.coupling)
        except UnreachableContact as exc:
            rows.append(ComparisonRow(recipe.name, "unreachable", reason=str(exc), metric=kind))
            continue
        except SingularGrasp as exc:
            rows.append(ComparisonRow(recipe.name, "singular", reason=str(exc), metric=kind))
            continue
        except DexmanipError as exc:
            rows.append(ComparisonRow(recipe.name, "invalid", reason=str(exc), metric=kind))
            continue
        rows.append(row_from_analysis(analysis, kind, p_task, cmp.penetration_tolerance, name=recipe.name))
    return ComparisonResult(
        name=cmp.name,
        metric=kind,
        task_direction=p_task,
        rows=tuple(rank_rows(rows, p_task is not None)),
        penetration_tolerance=cmp.penetration_tolerance,
    )


def compare_grasps(
    grasps: Iterable[Grasp | GraspAnalysis],
    *,
    task_direction: Sequence[float] | np.ndarray | None = None,
    metric: str = "velocity",
    penetration_tolerance: float = PENETRATION_TOLERANCE,
    name: str = "comparison",
) -> ComparisonResult:
    """Rank grasps (or analyses) already in memory by M(p_task); the one-line planner of the paper."""
    if metric not in Metric.choices():
        raise DexmanipError(f"unknown metric {metric!r}; expected one of {', '.join(Metric.choices())}")
    p_task = None if task_direction is None else normalize_directions(task_direction)
    rows = []
    for g in grasps:
        analysis = g if isinstance(g, GraspAnalysis) else g.analyze()
        rows.append(row_from_analysis(analysis, metric, p_task, penetration_tolerance))
    return ComparisonResult(name, metric, p_task, tuple(rank_rows(rows, p_task is not None)), penetration_tolerance)


def row_from_analysis(
    analysis: GraspAnalysis,
    metric: str,
    task_direction: np.ndarray | None,
    penetration_tolerance: float = PENETRATION_TOLERANCE,
    *,
    name: str | None = None,
) -> ComparisonRow:
    """The row of one analysed grasp: metric along p_task, extrema, isotropy, IK residuals, collisions."""
    grasp = analysis.grasp
    summary = analysis.summary(metric)
    ex = summary.extrema
    task_value = None if task_direction is None else float(summary(np.asarray(task_direction)))
    residuals = {s.contact.name: float(s.ik_residual) for s in analysis.contacts if s.ik_residual is not None}
    warnings = list(analysis.warnings)  # the grasp warns of every link centre line inside the object
    clearances = grasp.clearances
    deepest = max((c.depth for c in clearances), default=0.0)
    colliding = [c for c in clearances if c.penetrates(penetration_tolerance)]
    status, reason = "ok", ""
    if colliding:
        status = "colliding"
        reason = "; ".join(c.describe() for c in colliding) + (f" (tolerance {penetration_tolerance * 1e3:.3f} mm)")
    elif summary.form.reachable_dim < 3 or math.isinf(ex.max):
        status = "singular"
        warnings = [w for w in warnings if not w.startswith(f"{metric} metric: ")]  # the reason says it
        reason = (
            f"{metric} metric reaches only a {summary.form.reachable_dim}-D subspace of directions"
            if summary.form.reachable_dim < 3
            else f"{metric} metric is unbounded along some direction"
        )
    return ComparisonRow(
        name=grasp.name if name is None else name,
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
        warnings=tuple(w for w in warnings if w != reason),
        analysis=analysis,
    )


def rank_rows(rows: Sequence[ComparisonRow], by_task: bool) -> list[ComparisonRow]:
    """Rank ``ok``/``singular`` rows by task value (largest first, stable); the others follow unranked."""
    if not by_task:
        return list(rows)
    feasible = [r for r in rows if r.status in ("ok", "singular") and r.task_value is not None]
    rest = [r for r in rows if r not in feasible]
    feasible.sort(key=lambda r: -float(r.task_value))  # type: ignore[arg-type]
    return [replace(r, rank=i) for i, r in enumerate(feasible, 1)] + rest


def _build(cmp: Comparison, recipe: SetRecipe, hands: dict[tuple[Any, ...], Hand]) -> Grasp:
    """Validate a set's merged data as a grasp file and build the grasp (hands are loaded once)."""
    if recipe.load_error:
        raise DexmanipError(recipe.load_error)
    try:
        spec = parse_grasp_spec(recipe.data, recipe.source)
    except GraspSpecError as exc:
        raise _blame(cmp, recipe, exc) from None
    hand = _hand_for(spec, recipe, hands)
    try:
        return grasp_from_spec(spec, recipe.source, base_dir=recipe.base_dir, hand=hand)
    except GraspSpecError as exc:
        raise _blame(cmp, recipe, exc) from None


def _blame(cmp: Comparison, recipe: SetRecipe, exc: GraspSpecError) -> GraspSpecError:
    """Re-address a grasp-field error to the file and field where the user wrote the culprit."""
    top = exc.field.split(".")[0].split("[")[0]
    if top in recipe.overrides or top not in recipe.data or top == "name":
        return GraspSpecError(cmp.path or recipe.source, f"{recipe.field_prefix}.{exc.field}", exc.reason)
    if recipe.base_prefix:
        return GraspSpecError(cmp.path, f"{recipe.base_prefix}.{exc.field}", exc.reason)
    return GraspSpecError(recipe.source, exc.field, exc.reason)


def _hand_for(spec: GraspSpec, recipe: SetRecipe, hands: dict[tuple[Any, ...], Hand]) -> Hand:
    source = _resolve_hand_source(spec.hand, recipe.base_dir)
    key = (
        source,
        tuple(sorted((k, str(v)) for k, v in spec.hand_args.items())),
        None if spec.fingers is None else tuple(sorted(spec.fingers.items())),
    )
    if key not in hands:
        try:
            hands[key] = load_hand(source, fingers=spec.fingers, xacro_args=spec.hand_args, load_visuals=False)
        except (ModelLoadError, FrameNotFound) as exc:
            raise GraspSpecError(recipe.source, "hand", str(exc)) from exc
    return hands[key]


# ---------------------------------------------------------------------- small formatters
def _fmt_axis(v: np.ndarray | None) -> str:
    if v is None:
        return ""
    vals = np.where(np.abs(np.asarray(v, float)) < 5e-4, 0.0, np.asarray(v, float))
    return "[" + " ".join(f"{x:+.3f}" for x in vals) + "]"
