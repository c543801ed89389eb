"""Study files: design variables over a base sweep, read into a study problem, and one design's sweep.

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

The outputs (the designs table on disk, ``study.json``, the top grasp files) are :mod:`dexmanip.io.designs`;
running a study is :mod:`dexmanip.studies.study_run`.

Every problem with a study file is a one-line :class:`~dexmanip.errors.GraspSpecError` naming the file,
the field and what was expected.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ..errors import ConfigurationError, GraspSpecError, InvalidDirection, ModelLoadError
from ..resources import BUILTIN_HANDS, builtin_path
from ..studies.sweep import MAX_CANDIDATES, SweepProblem, surface_points, sweep_problem
from ..vocabulary import Coupling
from .designs import CONTACT_SUFFIXES, FIXED_COLUMNS, STUDY_FORMAT, plain_value, read_designs, read_study_info
from .files import (
    grasp_from_data,
    not_a_file,
    read_data_file,
    read_data_with_overrides,
    refuse_other_kind,
    resolve_base,
    resolve_hand_source,
    resolve_path,
)
from .schemas import (
    STUDY_EXPECTED,
    GridSpec,
    StudyBaseSpec,
    StudySpec,
    SweepSpec,
    VariableSpec,
    _short,
    validate,
)
from .sweeps import MAX_IK_RESTARTS, directions_array, read_sweep_spec, regions_from_specs, task_directions

if TYPE_CHECKING:
    from ..studies.study import StudyProblem, Variable

__all__ = ["MAX_DESIGNS", "design_sweep", "load_study", "read_designs", "read_study_info"]

#: Default budget of designs per study (raised on the command line, never by the file).
MAX_DESIGNS = 100_000
_OBJECT_TARGETS = {"object.radius": "m", "object.length": "m", "object.x": "m", "object.y": "m", "object.z": "m"}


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
    spec: StudySpec = validate(StudySpec, data, label, expected=STUDY_EXPECTED)
    here = Path(path).resolve().parent
    base_spec: StudyBaseSpec = validate(StudyBaseSpec, spec.base, label, prefix="base", expected=STUDY_EXPECTED)

    # ---- the base sweep (a file, or inline), then its base grasp
    if isinstance(base_spec.sweep, str):
        sweep_file = resolve_path(base_spec.sweep, here)
        if (reason := not_a_file(sweep_file)) is not None:
            raise GraspSpecError(label, "base.sweep", f"sweep file {base_spec.sweep!r} {reason} (relative to {label})")
        sweep_label, sweep_here, sweep_prefix = str(sweep_file), sweep_file.resolve().parent, ""
        sweep_raw = read_data_file(sweep_file)
        inputs = [str(Path(path).resolve()), str(sweep_file.resolve())]
    else:
        sweep_label, sweep_here, sweep_prefix = label, here, "base.sweep"
        sweep_raw = base_spec.sweep
        inputs = [str(Path(path).resolve())]
    sweep_spec, _ = read_sweep_spec(sweep_raw, sweep_label, prefix=sweep_prefix, max_ik_restarts=max_ik_restarts)
    if spec.task_direction is not None:
        task_directions(spec.task_direction, label, "task_direction")
    grasp_data, grasp_dir, grasp_label, grasp_prefix = resolve_base(sweep_spec.base, sweep_here, sweep_label)
    if not grasp_prefix:
        inputs.append(str(Path(grasp_label).resolve()))
    elif sweep_prefix:
        grasp_prefix = f"{sweep_prefix}.{grasp_prefix}"
    sweep_data = sweep_spec.model_dump()
    sweep_data["name"] = spec.name or Path(path).stem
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
        v = _variable(name, raw, label, base_problem, grasp_data, grasp_dir, Variable, max_designs)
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
        "format": STUDY_FORMAT,
        "version": 1,
        "dexmanip": __version__,
        "sweep": sweep_data,
        "grasp_dir": common["grasp_dir"],
        "package_dirs": list(package_dirs),
        "hand": hand_digest,
        "variables": [[v.name, list(v.targets)] for v in variables],
        "designs": [[plain_value(x) for x in d.variables.values()] for d in designs],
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


def _variable(
    name: str,
    raw: object,
    label: str,
    base: SweepProblem,
    grasp_data: Mapping[str, Any],
    grasp_dir: Path,
    cls: type[Variable],
    max_designs: int = MAX_DESIGNS,
) -> Variable:
    """Validate one ``variables`` entry against the base sweep and make its :class:`Variable`.

    A grid of more points than ``max_designs`` is refused before its values are made (the product of the
    variables is checked against the budget once they are all read).
    """
    where = f"variables.{name}"
    if name in FIXED_COLUMNS or any(name == f"{c.name}_{s}" for c in base.contacts for s in CONTACT_SUFFIXES):
        raise GraspSpecError(label, where, f"{name!r} is a column of the designs table; choose another name")
    spec: VariableSpec = validate(VariableSpec, raw, label, prefix=where, expected=STUDY_EXPECTED)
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
        grid: GridSpec = validate(GridSpec, spec.grid, label, prefix=f"{where}.grid", expected=STUDY_EXPECTED)
        if "direction" in kinds:
            raise GraspSpecError(label, f"{where}.grid", "task_direction takes values: [[x, y, z], ...] only")
        _check_bound(grid.start, label, f"{where}.grid.start")
        _check_bound(grid.stop, label, f"{where}.grid.stop")
        if grid.num > max_designs:  # 10**400 points: numpy's linspace raises ValueError, 10**9 fill memory
            raise GraspSpecError(
                label,
                f"{where}.grid.num",
                f"{_short(grid.num)} points exceed the budget of {max_designs} designs; shrink the grid or raise "
                "--max-designs",
            )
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
