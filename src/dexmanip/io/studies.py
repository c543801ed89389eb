"""Study files and study outputs: design variables over a base sweep, and the designs table on disk.

A study file names a base (a sweep, see :mod:`dexmanip.io.sweeps`), the design variables and what to keep:

.. code-block:: yaml

    name: three_finger_links
    base: {sweep: ../sweeps/three_finger_design_base.yaml}   # a sweep file, or an inline sweep mapping
    task_direction: [1, 0, 0]     # optional: replaces the base sweep's (one direction or a list: a path)
    metric: velocity              # optional: replaces the base sweep's
    objective: best               # per design: the best candidate's score in the design's sweep
    seed: 0                       # seeds the sampled variables
    top_k: 5                      # designs whose best grasp files are written
    variables:                    # the designs are every combination, in this order, the last fastest
      l2: {grid: {start: 0.020, stop: 0.045, num: 8}, units: m}      # a xacro arg of the base's hand
      l3: {values: [0.020, 0.030, 0.045], units: m}
      radius: {samples: 16, range: [0.015, 0.025], targets: [object.radius, r_object], units: m}
      task_direction: {values: [[1, 0, 0], [[0, 0, 1], [1, 0, 0]]]}   # a direction, or a path of them

``base`` is a mapping with one key saying what each design solves: ``sweep`` today (an ``optimize`` key
can join it without changing the files that exist). A design variable's key is its column name in the
results; ``targets`` (default: the key) says what its value sets:

- ``hand_args.<arg>`` or a bare ``<arg>``: a xacro arg of the base grasp's hand (the hand is rebuilt per
  design, ``load_hand(..., xacro_args=...)``; the base's explicit ``joints`` become the IK start);
- ``object.radius``, ``object.length`` [m]; ``object.x``, ``object.y``, ``object.z``: the object's CoM
  in the world frame [m]. A changed object moves the candidate points (they are sampled on its surface per
  design) and the base's fixed contacts (along the same direction from the CoM);
- ``task_direction``: the task direction(s), world frame (``values`` only).

A variable takes exactly one of ``values: [...]``, ``grid: {start, stop, num}`` (evenly spaced, both ends
included) or ``samples: n`` with ``range: [lo, hi]`` (seeded, uniform). Sampled variables share one n and
are drawn together: the designs are every combination of the listed values and grids with the n sampled
points (sample index fastest). The number of designs is bounded by the caller (``--max-designs``).

Outputs (one folder, claimed by :class:`~dexmanip.io.outputs.OutputDir`):

- ``study.json``: the study (name, fingerprint, variables, objective, units), written first;
- ``designs/part-<n>.parquet``: the designs table in partitions, each written atomically as results
  arrive. Columns: ``design`` (index), one per variable (numbers, or text for text values and
  directions as JSON), ``objective`` [metric units; NaN unless ok or singular], ``status``, ``reason``,
  ``seconds`` and ``cpu_seconds`` (the design's wall and CPU time in its worker [s]), ``worker`` (its
  address; ``local`` in-process), ``candidates``, ``ok_candidates``, ``best_candidate`` (-1: none), per
  contact of the base ``<c>_azimuth_deg``, ``<c>_elevation_deg`` and ``<c>_{x,y,z}_m`` (the best
  candidate's point, object frame) and ``best_grasp`` (the best candidate's grasp file, YAML text).
  Each file's metadata carries the study's fingerprint; :func:`read_designs` returns them as one table
  sorted by design;
- ``<study>_top01.yaml`` ...: the best grasp of each of the ``top_k`` best designs (explicit joints);
- ``summary.json``: counts by status, timing and the ranked top designs, written last.

Every problem with a study file is a one-line :class:`~dexmanip.errors.GraspSpecError` naming the file,
the field and what was expected.
"""

from __future__ import annotations

import copy
import hashlib
import io
import itertools
import json
import math
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, Field, ValidationError, model_validator

from ..errors import ConfigurationError, DataFileError, GraspSpecError, InvalidDirection, ModelLoadError
from ..resources import BUILTIN_HANDS, builtin_path
from ..studies.study import ranked_rows
from ..studies.sweep import SweepProblem, surface_points, sweep_problem
from ..vocabulary import Coupling, Status
from .files import (
    grasp_from_data,
    read_data_file,
    read_data_with_overrides,
    refuse_other_kind,
    resolve_base,
    resolve_hand_source,
    resolve_path,
)
from .outputs import OutputDir, safe_name
from .schemas import (
    EXPECTED,
    Integer,
    MetricName,
    Number,
    StrictModel,
    SweepSpec,
    Vec3,
    _field_path,
    _short,
    validate,
)
from .sweeps import MAX_CANDIDATES, MAX_IK_RESTARTS, directions_array, regions_from_specs

if TYPE_CHECKING:
    import pyarrow as pa

    from ..studies.study import StudyProblem, Variable

#: Default budget of designs per study (raised on the command line, never by the file).
MAX_DESIGNS = 100_000
#: Columns every designs table has besides the variables and the per-contact columns.
FIXED_COLUMNS = (
    "design",
    "objective",
    "status",
    "reason",
    "seconds",
    "cpu_seconds",
    "worker",
    "candidates",
    "ok_candidates",
    "best_candidate",
    "best_grasp",
)
PARTS_DIR = "designs"
_PART = re.compile(r"^designs/part-(\d{5,})\.parquet$")
_OBJECT_TARGETS = {"object.radius": "m", "object.length": "m", "object.x": "m", "object.y": "m", "object.z": "m"}
_FORMAT = "dexmanip-study"

STUDY_EXPECTED = {
    **{k: EXPECTED[k] for k in ("name", "description", "metric", "task_direction", "seed", "top_k")},
    "base": "a mapping {sweep: <sweep file path, relative to this file, or an inline sweep mapping>}",
    "sweep": "a sweep file path (relative to the study file) or a mapping of sweep fields",
    "objective": "best (the best candidate's score of each design's sweep)",
    "variables": "a mapping of variable names to {values | grid | samples + range, targets, units}",
    "values": "a non-empty list of values",
    "grid": "a mapping {start, stop, num}",
    "start": "a number",
    "stop": "a number",
    "num": "an integer >= 1",
    "samples": "an integer >= 1 (every sampled variable of a study has the same)",
    "range": "[low, high], numbers with low <= high",
    "targets": "a non-empty list of what the value sets: <xacro arg>, object.radius, object.z, task_direction ...",
    "units": "a string, e.g. m or rad (for plot labels)",
}


# ---------------------------------------------------------------------- schemas
class GridSpec(StrictModel):
    """``grid: {start, stop, num}``: evenly spaced values, both ends included."""

    start: Number
    stop: Number
    num: Integer = Field(ge=1)


class VariableSpec(StrictModel):
    """One design variable: exactly one of ``values``, ``grid``, ``samples`` (with ``range``)."""

    values: Annotated[list[Any], Field(min_length=1)] | None = None
    grid: dict[str, Any] | None = None
    samples: Integer | None = Field(default=None, ge=1)
    range: Annotated[list[Number], Field(min_length=2, max_length=2)] | None = None
    targets: Annotated[list[str], Field(min_length=1)] | None = None
    units: str | None = None

    @model_validator(mode="after")
    def _check(self) -> VariableSpec:
        given = [k for k in ("values", "grid", "samples") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "give exactly one of values: [...], grid: {start, stop, num} or samples: n with range: [lo, hi]"
                + (f" (got {', '.join(given)})" if given else "")
            )
        if (self.samples is None) != (self.range is None):
            raise ValueError("samples: n and range: [lo, hi] go together")
        if self.range is not None and self.range[0] > self.range[1]:
            raise ValueError(f"range must be [low, high] with low <= high, got {self.range}")
        return self


class StudyBaseSpec(StrictModel):
    """``base``: what each design solves, one key (``sweep`` today; an ``optimize`` key can join it)."""

    sweep: str | dict[str, Any] | None = None

    @model_validator(mode="after")
    def _one(self) -> StudyBaseSpec:
        if self.sweep is None:
            raise ValueError("say what each design solves: sweep: <sweep file> or an inline sweep mapping")
        return self


class StudySpec(StrictModel):
    """A whole study file (``base`` and each variable are validated one by one, for exact field names)."""

    name: str | None = None
    description: str | None = None
    base: dict[str, Any]
    metric: MetricName | None = None
    task_direction: Vec3 | Annotated[list[Vec3], Field(min_length=1)] | None = None
    objective: Literal["best"] = "best"
    seed: Integer = Field(default=0, ge=0)
    top_k: Integer = Field(default=5, ge=0, le=1_000)
    variables: dict[str, Any] = Field(min_length=1)


def _validate(model: type[BaseModel], data: object, path: str, prefix: str = "") -> Any:
    """``model.model_validate(data)`` with the first error as one :class:`GraspSpecError` (study wording)."""
    if not isinstance(data, Mapping):
        raise GraspSpecError(path, prefix or "(top level)", f"expected a mapping of fields, got {type(data).__name__}")
    try:
        return model.model_validate(dict(data))
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = tuple(err["loc"])
        fld = _field_path(loc)
        field = ".".join(p for p in (prefix, fld) if p) or "(top level)"
        named = [p for p in (*prefix.split("."), *loc) if isinstance(p, str) and p in STUDY_EXPECTED]
        want = STUDY_EXPECTED.get(named[-1]) if named else None
        if err["type"] == "extra_forbidden":
            reason = f"unknown key; expected one of: {', '.join(model.model_fields)}"
        elif err["type"] == "missing":
            reason = "required field is missing" + (f"; expected {want}" if want else "")
        else:
            msg = str(err["msg"]).removeprefix("Value error, ")
            reason = f"{msg} (got {_short(err.get('input'))})" + (f"; expected {want}" if want else "")
        raise GraspSpecError(path, field, reason) from None


# ---------------------------------------------------------------------- reading a study file
def load_study(
    path: str | Path,
    *,
    max_designs: int = MAX_DESIGNS,
    max_candidates: int = MAX_CANDIDATES,
    max_ik_restarts: int = MAX_IK_RESTARTS,
    package_dirs: tuple[str, ...] = (),
    **overrides: Any,
) -> StudyProblem:
    """Read a study file into a :class:`~dexmanip.studies.study.StudyProblem`.

    The base sweep is built once here (its hand, grasp and regions checked, its candidate count against
    ``max_candidates``), so that a bad base is one error now rather than one failed row per design. Design
    variables are checked against the base: a xacro arg must be one of the hand's ``xacro:arg`` names, an
    object variable must suit the object's shape. ``overrides`` replace top-level fields (``top_k=3``).

    Raises
    ------
    GraspSpecError
        Naming the file, the field and what was expected (also when a budget is exceeded).
    """
    from ..studies.study import Design, StudyProblem, Variable

    label = str(path)
    data = read_data_with_overrides(path, overrides)
    refuse_other_kind(data, label, "study")
    spec: StudySpec = _validate(StudySpec, data, label)
    here = Path(path).resolve().parent
    base_spec: StudyBaseSpec = _validate(StudyBaseSpec, spec.base, label, prefix="base")

    # ---- the base sweep (a file, or inline), then its base grasp
    if isinstance(base_spec.sweep, str):
        sweep_file = resolve_path(base_spec.sweep, here)
        if not sweep_file.is_file():
            raise GraspSpecError(label, "base.sweep", f"sweep file {base_spec.sweep!r} not found (relative to {label})")
        sweep_label, sweep_here, sweep_prefix = str(sweep_file), sweep_file.resolve().parent, ""
        sweep_raw = read_data_file(sweep_file)
        inputs = [str(Path(path).resolve()), str(sweep_file.resolve())]
    else:
        sweep_label, sweep_here, sweep_prefix = label, here, "base.sweep"
        sweep_raw = base_spec.sweep
        inputs = [str(Path(path).resolve())]
    sweep_spec: SweepSpec = validate(SweepSpec, sweep_raw, sweep_label, prefix=sweep_prefix)
    if sweep_spec.ik_restarts > max_ik_restarts:
        raise GraspSpecError(
            sweep_label,
            ".".join(p for p in (sweep_prefix, "ik_restarts") if p),
            f"{sweep_spec.ik_restarts} exceeds the budget of {max_ik_restarts}; raise --max-ik-restarts",
        )
    grasp_data, grasp_dir, grasp_label, grasp_prefix = resolve_base(sweep_spec.base, sweep_here, sweep_label)
    if not grasp_prefix:
        inputs.append(str(Path(grasp_label).resolve()))
    elif sweep_prefix:
        grasp_prefix = f"{sweep_prefix}.{grasp_prefix}"
    sweep_data = sweep_spec.model_dump()
    sweep_data["name"] = spec.name or Path(path).stem
    sweep_dir_field = ".".join(p for p in (sweep_prefix, "task_direction") if p)
    checks = ((label, "task_direction", spec.task_direction), (sweep_label, sweep_dir_field, sweep_spec.task_direction))
    for where, field, value in checks:
        if value is not None:
            try:
                directions_array(value)
            except InvalidDirection as exc:
                raise GraspSpecError(where, field, str(exc)) from None
    if spec.task_direction is not None:
        sweep_data["task_direction"] = spec.task_direction
    if spec.metric is not None:
        sweep_data["metric"] = spec.metric
    sweep_data["base"] = grasp_data
    common = {
        "study": spec.name or Path(path).stem,
        "label": label,
        "grasp_label": grasp_label,
        "grasp_prefix": grasp_prefix,
        "sweep": sweep_data,
        "grasp_dir": str(Path(grasp_dir).resolve()),
        "package_dirs": list(package_dirs),
        "max_candidates": int(max_candidates),
        "targets": {},
    }
    try:
        base_problem = design_sweep(common, {})
    except GraspSpecError:
        raise
    except (ConfigurationError, InvalidDirection) as exc:
        raise GraspSpecError(sweep_label, ".".join(p for p in (sweep_prefix, "regions") if p), str(exc)) from None

    # ---- variables
    variables: list[Variable] = []
    set_by: dict[str, str] = {}
    for name, raw in spec.variables.items():
        v = _variable(name, raw, label, base_problem, grasp_data, grasp_dir, Variable)
        for t in v.targets:  # two variables setting one target: the second would silently win
            where = f"variables.{name}.targets"
            key = f"hand_args.{t.removeprefix('hand_args.')}" if _target_kind(t, label, where) == "xacro" else t
            if key in set_by:  # l2 and hand_args.l2 are one xacro arg
                raise GraspSpecError(label, where, f"{t!r} is set by variable {set_by[key]!r} already")
            set_by[key] = name
        variables.append(v)
    sampled = [v for v in variables if v.kind == "samples"]
    counts = {int(v.samples or 0) for v in sampled}
    if len(counts) > 1:
        raise GraspSpecError(
            label,
            f"variables.{sampled[-1].name}.samples",
            f"every sampled variable of a study has the same samples: n (sampled together), got {sorted(counts)}",
        )
    n_samples = counts.pop() if counts else None
    listed = [v for v in variables if v.kind != "samples"]
    total = math.prod(len(v.values) for v in listed) * (n_samples or 1)
    if total > max_designs:
        raise GraspSpecError(
            label,
            "variables",
            f"{total} designs exceed the budget of {max_designs}; shrink the grids or raise --max-designs",
        )
    rng = np.random.default_rng(spec.seed)
    draws = {v.name: rng.uniform(v.range[0], v.range[1], n_samples) for v in sampled if v.range is not None}
    designs: list[Design] = []
    for combo in itertools.product(*(v.values for v in listed), range(n_samples or 1)):
        values: dict[str, Any] = {v.name: x for v, x in zip(listed, combo[:-1], strict=True)}
        for v in sampled:
            values[v.name] = float(draws[v.name][combo[-1]])
        ordered = {v.name: values[v.name] for v in variables}
        designs.append(Design(index=len(designs), variables=ordered))

    targets = {v.name: list(v.targets) for v in variables}
    common["targets"] = targets
    hand_digest = _hand_digest(grasp_data, grasp_dir)
    from .. import __version__

    fingerprint_data = {
        "format": _FORMAT,
        "version": 1,
        "dexmanip": __version__,
        "sweep": sweep_data,
        "grasp_dir": common["grasp_dir"],
        "package_dirs": list(package_dirs),
        "hand": hand_digest,
        "variables": [[v.name, list(v.targets)] for v in variables],
        "designs": [[_plain(x) for x in d.variables.values()] for d in designs],
        "objective": spec.objective,
    }
    fingerprint = hashlib.sha256(json.dumps(fingerprint_data, sort_keys=True, default=str).encode()).hexdigest()
    return StudyProblem(
        name=str(common["study"]),
        designs=tuple(designs),
        variables=tuple(variables),
        sweep=sweep_data,
        grasp_dir=str(common["grasp_dir"]),
        grasp_label=grasp_label,
        grasp_prefix=grasp_prefix,
        contacts=tuple(c.name for c in base_problem.contacts),
        metric=base_problem.metric,
        task_directions=None if base_problem.task_directions is None else base_problem.task_directions.tolist(),
        objective=spec.objective,
        top_k=spec.top_k,
        seed=spec.seed,
        package_dirs=tuple(package_dirs),
        max_candidates=int(max_candidates),
        source=label,
        inputs=tuple(dict.fromkeys(inputs)),
        fingerprint=fingerprint,
        description=spec.description or "",
    )


def _plain(value: Any) -> Any:
    """A design value as JSON data (numbers, strings, lists)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def _variable(
    name: str,
    raw: object,
    label: str,
    base: SweepProblem,
    grasp_data: Mapping[str, Any],
    grasp_dir: Path,
    cls: type[Variable],
) -> Variable:
    """Validate one ``variables`` entry against the base sweep and make its :class:`Variable`."""
    where = f"variables.{name}"
    if name in FIXED_COLUMNS or any(name == f"{c.name}_{s}" for c in base.contacts for s in _CONTACT_SUFFIXES):
        raise GraspSpecError(label, where, f"{name!r} is a column of the designs table; choose another name")
    spec: VariableSpec = _validate(VariableSpec, raw, label, prefix=where)
    targets = tuple(spec.targets or [name])
    kinds = {_target_kind(t, label, f"{where}.targets" if spec.targets else where) for t in targets}
    if "direction" in kinds and len(targets) > 1:
        raise GraspSpecError(label, f"{where}.targets", "task_direction cannot share a variable with other targets")
    xacro = [t.removeprefix("hand_args.") for t in targets if _target_kind(t, label, where) == "xacro"]
    if xacro:
        _check_xacro_args(xacro, label, f"{where}.targets" if spec.targets else where, grasp_data, grasp_dir)
    shape = str(base.obj.shape)
    for t in targets:
        if t == "object.radius" and shape not in ("sphere", "cylinder"):
            raise GraspSpecError(label, where, f"the base's object is a {shape}: it has no radius (size is fixed)")
        if t == "object.length" and shape != "cylinder":
            raise GraspSpecError(label, where, f"the base's object is a {shape}: only a cylinder has a length")
    positive = any(t in ("object.radius", "object.length") for t in targets)
    units = spec.units if spec.units is not None else ("m" if all(t in _OBJECT_TARGETS for t in targets) else "")
    if spec.grid is not None:
        grid: GridSpec = _validate(GridSpec, spec.grid, label, prefix=f"{where}.grid")
        if "direction" in kinds:
            raise GraspSpecError(label, f"{where}.grid", "task_direction takes values: [[x, y, z], ...] only")
        _check_bound(grid.start, label, f"{where}.grid.start")
        _check_bound(grid.stop, label, f"{where}.grid.stop")
        values: tuple[Any, ...] = tuple(float(x) for x in np.linspace(grid.start, grid.stop, grid.num))
        kind: Literal["values", "grid", "samples"] = "grid"
    elif spec.values is not None:
        kind = "values"
        values = tuple(_value(x, i, kinds, label, where) for i, x in enumerate(spec.values))
    else:
        if "direction" in kinds:
            raise GraspSpecError(label, f"{where}.samples", "task_direction takes values: [[x, y, z], ...] only")
        kind, values = "samples", ()
    lows = [x for x in values if isinstance(x, float)]
    if spec.range is not None:
        for k, end in enumerate(spec.range):
            _check_bound(end, label, f"{where}.range[{k}]")
        lows.append(spec.range[0])
    if positive and lows and min(lows) <= 0:
        raise GraspSpecError(label, where, f"{targets[0]} must be positive [m], got {min(lows)}")
    numeric = "direction" not in kinds and all(isinstance(x, float) for x in values)
    return cls(
        name=name,
        targets=targets,
        kind=kind,
        values=values,
        units=units,
        numeric=numeric,
        samples=spec.samples,
        range=None if spec.range is None else (float(spec.range[0]), float(spec.range[1])),
    )


_CONTACT_SUFFIXES = ("azimuth_deg", "elevation_deg", "x_m", "y_m", "z_m")


def _target_kind(target: str, label: str, where: str) -> str:
    """``xacro``, ``object`` or ``direction``; a GraspSpecError for anything else."""
    if target == "task_direction":
        return "direction"
    if target in _OBJECT_TARGETS:
        return "object"
    arg = target.removeprefix("hand_args.")
    if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", arg):
        return "xacro"
    raise GraspSpecError(
        label,
        where,
        f"cannot set {target!r}; a variable sets a xacro arg (l2 or hand_args.l2), "
        f"{', '.join(_OBJECT_TARGETS)} or task_direction",
    )


def _value(x: Any, i: int, kinds: set[str], label: str, where: str) -> Any:
    """One entry of ``values``: a number (a string too for xacro args), or a direction / path."""
    if "direction" in kinds:
        try:
            return directions_array(x).tolist() if np.ndim(x) == 2 else directions_array(x)[0].tolist()
        except (InvalidDirection, ValueError, TypeError) as exc:
            raise GraspSpecError(
                label, f"{where}.values[{i}]", f"{exc}; expected [x, y, z] or a list of them"
            ) from None
    if isinstance(x, bool) or not isinstance(x, int | float | str):
        raise GraspSpecError(label, f"{where}.values[{i}]", f"expected a number, got {_short(x)}")
    if isinstance(x, str):
        if "object" in kinds:
            raise GraspSpecError(label, f"{where}.values[{i}]", f"expected a number [m], got {x!r}")
        return x
    if not math.isfinite(x):
        raise GraspSpecError(label, f"{where}.values[{i}]", f"expected a finite number, got {x}")
    _check_bound(x, label, f"{where}.values[{i}]")
    return float(x)


#: Largest magnitude of a numeric design value: what a grasp file's lengths and ``hand_args`` accept (1000).
VALUE_BOUND = 1e3


def _check_bound(x: float, label: str, field: str) -> None:
    """Refuse a design value that is not finite or beyond :data:`VALUE_BOUND`, naming the study's field.

    Checked here, when the study is read: such a value would overflow a grid's spacing or a sampled range
    (``high - low``), or fail every design against the base grasp file's bounds instead.
    """
    if not (math.isfinite(x) and abs(x) <= VALUE_BOUND):
        raise GraspSpecError(
            label,
            field,
            f"expected a finite number from {-VALUE_BOUND:g} to {VALUE_BOUND:g} (a length [m] or a "
            f"xacro arg, as the base grasp file accepts), got {x:g}",
        )


def _hand_file(grasp_data: Mapping[str, Any], grasp_dir: Path) -> Path | None:
    hand = grasp_data.get("hand")
    if not isinstance(hand, str):
        return None
    if hand in BUILTIN_HANDS:
        try:
            return builtin_path(hand)[0]
        except ModelLoadError:
            return None
    return Path(resolve_hand_source(hand, grasp_dir))


def _check_xacro_args(
    args: Sequence[str], label: str, where: str, grasp_data: Mapping[str, Any], grasp_dir: Path
) -> None:
    """Refuse a xacro arg the hand's xacro file does not declare (xacro itself ignores unknown args)."""
    from ..untrusted import parse_xml_file

    path = _hand_file(grasp_data, grasp_dir)
    if path is None or not path.name.endswith(".xacro"):
        raise GraspSpecError(
            label,
            where,
            f"{args[0]!r} would be a xacro arg, but the base's hand {grasp_data.get('hand')!r} is not a xacro",
        )
    root = parse_xml_file(path, what="xacro")
    tags = [(el.tag.rsplit("}", 1)[-1].removeprefix("xacro:"), el) for el in root.iter() if isinstance(el.tag, str)]
    if any(t == "include" for t, _ in tags):
        return  # args may come from included files: xacro decides
    declared = [el.get("name", "") for t, el in tags if t == "arg"]
    for a in args:
        if a not in declared:
            raise GraspSpecError(
                label, where, f"the hand's xacro {path.name} has no arg {a!r}; its args: {', '.join(declared)}"
            )


def _hand_digest(grasp_data: Mapping[str, Any], grasp_dir: Path) -> str:
    path = _hand_file(grasp_data, grasp_dir)
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest() if path is not None else ""
    except OSError:
        return ""


# ---------------------------------------------------------------------- one design's sweep (in a worker)
def design_sweep(common: Mapping[str, Any], values: Mapping[str, Any]) -> SweepProblem:
    """The sweep of one design: the base sweep with the design's values set, built from plain data.

    ``common`` is :meth:`~dexmanip.studies.study.StudyProblem.task_data` (the base sweep's data with its
    grasp data, the folders to resolve paths against, the budgets, each variable's targets); ``values``
    maps variable names to the design's values. A xacro arg reloads the hand (cached per process); the
    base's explicit ``joints`` become ``ik_start`` (an existing ``ik_start`` is kept), so IK starts where
    the base grasp sits. A changed object moves the base's contact points onto its surface along their
    directions from the CoM; :func:`~dexmanip.studies.sweep.sweep_problem` samples the swept contacts' points
    on it.

    Raises
    ------
    GraspSpecError
        The base grasp with these values cannot be built (e.g. a xacro arg value xacro rejects).
    ConfigurationError
        The sweep cannot be built (an unknown contact, the candidate budget).
    """
    sweep = copy.deepcopy(dict(common["sweep"]))
    grasp = dict(sweep.pop("base"))
    targets: Mapping[str, Sequence[str]] = common["targets"]
    object_changed = False
    for name, value in values.items():
        for target in targets[name]:
            if target == "task_direction":
                sweep["task_direction"] = value
            elif target in _OBJECT_TARGETS:
                obj = dict(grasp["object"])
                key = target.removeprefix("object.")
                if key in ("x", "y", "z"):
                    pos = list(obj["position"])
                    pos["xyz".index(key)] = value
                    obj["position"] = pos
                else:
                    obj[key] = value
                grasp["object"] = obj
                object_changed = True
            else:
                grasp["hand_args"] = {**dict(grasp.get("hand_args") or {}), target.removeprefix("hand_args."): value}
    if grasp.get("joints") is not None:
        if grasp.get("ik_start") is None:
            grasp["ik_start"] = grasp["joints"]
        grasp.pop("joints")
    label, prefix = str(common["grasp_label"]), str(common["grasp_prefix"])
    try:
        base = grasp_from_data(
            grasp,
            label,
            base_dir=Path(common["grasp_dir"]),
            package_dirs=tuple(common["package_dirs"]),
        )
    except GraspSpecError as exc:
        if not prefix:
            raise
        raise GraspSpecError(label, f"{prefix}.{exc.field}", exc.reason) from None
    if object_changed:
        contacts = []
        for c in base.contacts:
            p = np.asarray(c.p_object, dtype=float)
            n = float(np.linalg.norm(p))
            if n > 0:
                az, el = math.atan2(p[1], p[0]), math.asin(max(-1.0, min(1.0, p[2] / n)))
                p = surface_points(base.obj, np.array(az), np.array(el)).reshape(3)
            contacts.append(replace(c, p_object=p))
        base = replace(base, contacts=contacts)
    spec = SweepSpec.model_validate({**sweep, "base": {}})  # the grasp is built: only the sweep's own fields
    dirs = None if spec.task_direction is None else directions_array(spec.task_direction)
    regions = regions_from_specs(spec.regions)
    return sweep_problem(
        base,
        regions,
        name=spec.name or str(common["study"]),
        metric=spec.metric,
        task_directions=dirs,
        seed=spec.seed,
        top_k=1,
        ik_restarts=spec.ik_restarts,
        penetration_tolerance=spec.penetration_tolerance,
        coupling=Coupling.PURE,
        max_candidates=int(common["max_candidates"]),
        source=str(common["label"]),
    )


# ---------------------------------------------------------------------- the designs table
def design_schema(problem: StudyProblem) -> pa.Schema:
    """The designs table's schema (columns in the module docstring), with the study in its metadata."""
    import pyarrow as pa

    fields = [pa.field("design", pa.int64())]
    for v in problem.variables:
        fields.append(pa.field(v.name, pa.float64() if v.numeric else pa.string()))
    fields += [
        pa.field("objective", pa.float64()),
        pa.field("status", pa.string()),
        pa.field("reason", pa.string()),
        pa.field("seconds", pa.float64()),
        pa.field("cpu_seconds", pa.float64()),
        pa.field("worker", pa.string()),
        pa.field("candidates", pa.int64()),
        pa.field("ok_candidates", pa.int64()),
        pa.field("best_candidate", pa.int64()),
    ]
    for c in problem.contacts:
        fields += [pa.field(f"{c}_{s}", pa.float64()) for s in _CONTACT_SUFFIXES]
    fields.append(pa.field("best_grasp", pa.string()))
    meta = {
        b"dexmanip.study": problem.name.encode(),
        b"dexmanip.fingerprint": problem.fingerprint.encode(),
        b"dexmanip.objective": problem.objective.encode(),
        b"dexmanip.metric": str(problem.metric).encode(),
        b"dexmanip.units": problem.metric.units.encode(),
    }
    return pa.schema(fields, metadata=meta)


def column_value(variable: Variable, value: Any) -> Any:
    """A design value as its column holds it: a float, or text (directions as JSON)."""
    if variable.numeric:
        return float(value)
    return value if isinstance(value, str) else json.dumps(_plain(value))


def rows_table(problem: StudyProblem, rows: Sequence[Mapping[str, Any]]) -> pa.Table:
    """Result rows (dicts from :func:`~dexmanip.distributed.evaluate_design`) as a designs table."""
    import pyarrow as pa

    schema = design_schema(problem)
    by_name = {v.name: v for v in problem.variables}
    cols: dict[str, list[Any]] = {f.name: [] for f in schema}
    for row in rows:
        for name in cols:
            if name in by_name:
                cols[name].append(column_value(by_name[name], row["variables"][name]))
            else:
                cols[name].append(row.get(name))
    return pa.Table.from_pydict(cols, schema=schema)


def partition_name(number: int) -> str:
    """``designs/part-<n>.parquet`` (five digits at least, so that names sort in order)."""
    return f"{PARTS_DIR}/part-{number:05d}.parquet"


def table_bytes(table: pa.Table) -> bytes:
    """A table as Parquet bytes (zstd)."""
    import pyarrow.parquet as pq

    buf = io.BytesIO()
    pq.write_table(table, buf, compression="zstd")
    return buf.getvalue()


class PartitionWriter:
    """Collects result rows and writes them as numbered partitions, each atomically and recorded.

    A partition is written when it holds ``rows`` rows or ``seconds`` have passed since the last one
    (checked when a row arrives), and by :meth:`flush`.
    """

    def __init__(self, out: OutputDir, problem: StudyProblem, *, start: int, rows: int, seconds: float) -> None:
        self.out = out
        self.problem = problem
        self.number = start
        self.rows = max(1, int(rows))
        self.seconds = float(seconds)
        self.pending: list[Mapping[str, Any]] = []
        self.paths: list[Path] = []
        self._last = time.monotonic()

    def add(self, row: Mapping[str, Any]) -> None:
        """Keep a row; write the partition when it is full or due."""
        self.pending.append(row)
        if len(self.pending) >= self.rows or time.monotonic() - self._last >= self.seconds:
            self.flush()

    def flush(self) -> Path | None:
        """Write the pending rows as the next partition (nothing when there are none)."""
        if not self.pending:
            return None
        table = rows_table(self.problem, self.pending)
        path = self.out.write(partition_name(self.number), table_bytes(table))
        self.pending = []
        self.number += 1
        self.paths.append(path)
        self._last = time.monotonic()
        return path


def read_partition(path: Path, fingerprint: str | None = None) -> pa.Table:
    """One partition, checked to belong to the study with ``fingerprint`` (when given).

    Raises
    ------
    DataFileError
        The file is not a readable Parquet table, or it belongs to another study.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise DataFileError(path, f"not a readable Parquet partition: {exc}", what="designs partition") from None
    meta = table.schema.metadata or {}
    got = meta.get(b"dexmanip.fingerprint", b"").decode()
    if fingerprint is not None and got != fingerprint:
        raise DataFileError(
            path,
            f"a partition of another study (fingerprint {got[:12] or 'none'}, expected {fingerprint[:12]})",
            what="designs partition",
        )
    return table


def read_designs(out_dir: str | Path) -> pa.Table:
    """The designs table of a study's output folder: every partition, one row per design, sorted by design.

    Raises
    ------
    DataFileError
        No ``study.json`` or no partition in the folder, an unreadable partition, or partitions of another
        study than ``study.json`` names.
    """
    import pyarrow as pa

    root = Path(out_dir)
    info = read_study_info(root)
    parts = sorted((root / PARTS_DIR).glob("part-*.parquet"))
    if not parts:
        raise DataFileError(
            root / PARTS_DIR, "no designs partition (part-*.parquet): run the study first", what="study"
        )
    tables = [read_partition(p, info["fingerprint"]) for p in parts]
    return _dedupe(pa.concat_tables(tables).sort_by("design"))


def _dedupe(table: pa.Table) -> pa.Table:
    """Keep the first row of each design (the table is sorted by design)."""
    design = table.column("design").to_numpy()
    if len(design) < 2 or np.all(design[1:] != design[:-1]):
        return table
    keep = np.concatenate([[True], design[1:] != design[:-1]])
    return table.filter(keep)


def read_study_info(out_dir: str | Path) -> dict[str, Any]:
    """``study.json`` of an output folder (the study's name, fingerprint, variables, units)."""
    path = Path(out_dir) / "study.json"
    if not path.is_file():
        raise DataFileError(path, "not found: this folder holds no study output", what="study")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise DataFileError(path, f"cannot be read: {exc}", what="study") from None
    if not isinstance(data, dict) or data.get("format") != _FORMAT or not isinstance(data.get("fingerprint"), str):
        raise DataFileError(path, "not a dexmanip study description", what="study")
    return data


def study_info(problem: StudyProblem) -> dict[str, Any]:
    """``study.json``: what the folder holds, for readers, plots and resuming."""
    return {
        "format": _FORMAT,
        "version": 1,
        "name": problem.name,
        "description": problem.description,
        "source": problem.source,
        "fingerprint": problem.fingerprint,
        "base": "sweep",
        "objective": problem.objective,
        "metric": str(problem.metric),
        "metric_symbol": problem.metric.symbol,
        "units": problem.metric.units,
        "task_directions": problem.task_directions,
        "designs": len(problem.designs),
        "contacts": list(problem.contacts),
        "variables": [
            {
                "name": v.name,
                "targets": list(v.targets),
                "kind": v.kind,
                "units": v.units,
                "numeric": v.numeric,
                **({"values": [_plain(x) for x in v.values]} if v.kind != "samples" else {}),
                **({"samples": v.samples, "range": list(v.range)} if v.range is not None else {}),
            }
            for v in problem.variables
        ],
    }


def previous_partitions(out: OutputDir, problem: StudyProblem, *, force: bool) -> tuple[pa.Table | None, int]:
    """The designs an earlier run into this claimed folder completed, adopted by this run.

    Partitions the previous run's manifest lists (written or inherited by it) and that are still dexmanip's
    (:meth:`~dexmanip.io.outputs.OutputDir.owns`: unchanged since written, inside the folder; never a name
    listed without a digest) are read and written again under the same names, so that this run owns them and
    they survive its clean finish; an unreadable one is removed (its designs run again). With ``force`` the
    listed ones are all removed (the study starts over), never through a symlink out of the folder. Returns the
    earlier rows (or None) and the next partition number.

    Raises
    ------
    OutputError
        The folder holds partitions of another study (the study file, its sweep, grasp or hand changed), and
        ``force`` is not given.
    """
    import pyarrow as pa

    from ..errors import OutputError

    prev = out.previous
    listed = () if prev is None else (*prev.files, *prev.stale)  # stale: an earlier run's, not yet adopted again
    names = sorted({n for n in listed if _PART.match(n)})
    if force:
        for n in names:
            out.remove(n)  # a regular file inside the folder; never through a symlink out of it
        return None, 0
    tables, numbers = [], []
    for n in names:
        if not out.owns(n):
            continue  # changed since, listed without a digest, or outside the folder: the user's, never read

        try:
            table = read_partition(out.root / n, problem.fingerprint)
        except DataFileError as exc:
            if "another study" in exc.reason:
                raise OutputError(
                    out.root,
                    f"it holds results of another study ({n}: {exc.reason}; the study file, its sweep, grasp or "
                    "hand changed); pass --force (force=True) to discard them, or choose another folder",
                ) from None
            out.remove(n)  # unreadable though unchanged since written: its designs run again
            continue
        out.write(n, (out.root / n).read_bytes())
        tables.append(table)
        m = _PART.match(n)
        if m is not None:
            numbers.append(int(m.group(1)))
    if not tables:
        return None, 0
    return _dedupe(pa.concat_tables(tables).sort_by("design")), max(numbers) + 1


def write_top_designs(out: OutputDir, problem: StudyProblem, table: pa.Table) -> list[Path]:
    """Write the best grasp of each of the ``top_k`` best ``ok`` designs as ``<study>_top01.yaml`` ..."""
    paths = []
    for rank, i in enumerate(ranked_rows(table)[: problem.top_k], start=1):
        text = table.column("best_grasp")[i].as_py()
        if not text:
            continue
        paths.append(out.write(f"{safe_name(problem.name)}_top{rank:02d}.yaml", text))
    return paths


def study_summary(problem: StudyProblem, table: pa.Table, **run: Any) -> dict[str, Any]:
    """``summary.json``: counts by status, the run's facts (``run``) and the ranked top designs."""
    from ..formatting import json_number

    status = table.column("status").to_pylist()
    counts = {str(s): status.count(str(s)) for s in Status if status.count(str(s))}
    top = []
    for rank, i in enumerate(ranked_rows(table)[: max(problem.top_k, 1)], start=1):
        row = {name: table.column(name)[i].as_py() for name in ("design", "objective", "best_candidate")}
        top.append(
            {
                "rank": rank,
                "design": row["design"],
                "variables": {v.name: table.column(v.name)[i].as_py() for v in problem.variables},
                "objective": json_number(row["objective"]),
                "best_candidate": row["best_candidate"],
                "grasp_file": f"{safe_name(problem.name)}_top{rank:02d}.yaml" if rank <= problem.top_k else None,
            }
        )
    return {
        "name": problem.name,
        "source": problem.source,
        "fingerprint": problem.fingerprint,
        "objective": problem.objective,
        "metric": str(problem.metric),
        "units": problem.metric.units,
        "task_directions": problem.task_directions,
        "designs": len(problem.designs),
        "evaluated": table.num_rows,
        "complete": table.num_rows == len(problem.designs),
        "by_status": counts,
        **run,
        "best": top[0] if top else None,
        "top": top[: problem.top_k],
    }


def write_study_json(out: OutputDir, name: str, data: Mapping[str, Any]) -> Path:
    """Write a JSON file of the study's folder atomically (recorded in the manifest)."""
    return out.write(name, json.dumps(data, indent=2) + "\n")
