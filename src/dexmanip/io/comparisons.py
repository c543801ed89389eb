"""Comparison files: the contact sets to rank, read into grasps for :func:`dexmanip.studies.compare.compare`.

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

The structure of the comparison file itself (unknown keys, wrong types, a set ``file`` that does not exist:
a typo in the comparison file) raises :class:`~dexmanip.errors.GraspSpecError` naming the file, the field
and what was expected. A set file that exists but cannot be read or built becomes a
:class:`~dexmanip.studies.compare.SetFailure` (an ``invalid`` row): it never aborts the others.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..collision import PENETRATION_TOLERANCE
from ..directions import normalize_directions
from ..errors import DexmanipError, GraspSpecError, InvalidDirection
from ..grasp import Grasp
from ..studies.compare import SetFailure
from ..vocabulary import Coupling, Metric
from .files import (
    grasp_from_spec,
    hand_for,
    not_a_file,
    read_data_file,
    refuse_other_kind,
    resolve_base,
    resolve_path,
)
from .schemas import EXPECTED, ComparisonSpec, GraspSpec, SetSpec, validate


@dataclass(frozen=True)
class SetRecipe:
    """How to build one contact set: merged grasp data, where relative paths start, who to blame.

    Attributes
    ----------
    name
        The set's name (its row's name).
    data
        Grasp-file data after merging the set into its base (validated when the set is built).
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
    load_error
        Why the set's file could not be read (the set becomes an ``invalid`` row).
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
class ComparisonFile:
    """A validated comparison file: the sets to build, the metric and the task direction."""

    name: str
    path: str
    recipes: tuple[SetRecipe, ...]
    metric: Metric = Metric.VELOCITY
    task_direction: np.ndarray | None = None
    coupling: Coupling = Coupling.PURE
    penetration_tolerance: float = PENETRATION_TOLERANCE
    description: str = ""

    def build(self, package_dirs: tuple[str, ...] = ()) -> list[Grasp | SetFailure]:
        """Each set as a :class:`Grasp` (nothing solved), or a :class:`SetFailure` saying why it is invalid."""
        out: list[Grasp | SetFailure] = []
        for recipe in self.recipes:
            try:
                out.append(_build(self, recipe, package_dirs))
            except DexmanipError as exc:
                out.append(SetFailure(recipe.name, str(exc)))
        return out


def load_comparison(path: str | Path) -> ComparisonFile:
    """Read and validate a comparison file (see the module docstring).

    Raises
    ------
    GraspSpecError
        Naming the file, the field (e.g. ``sets[1].file``) and what was expected.
    """
    path = Path(path)
    label = str(path)
    data = read_data_file(path)
    refuse_other_kind(data, label, "comparison")
    spec: ComparisonSpec = validate(ComparisonSpec, data, label)
    here = path.resolve().parent
    p_task = None
    if spec.task_direction is not None:
        try:
            p_task = normalize_directions(spec.task_direction)
        except InvalidDirection as exc:
            raise GraspSpecError(label, "task_direction", str(exc)) from None
    base_data: dict[str, Any] | None = None
    base_dir, base_source, base_prefix = here, label, ""
    if spec.base is not None:
        base_data, base_dir, base_source, base_prefix = resolve_base(spec.base, here, label)

    recipes = []
    names_seen: set[str] = set()
    for i, raw in enumerate(spec.sets):
        prefix = f"sets[{i}]"
        if isinstance(raw, str):
            raw = {"file": raw}
        if not isinstance(raw, dict):
            raise GraspSpecError(label, prefix, f"expected a grasp file path or a mapping; {EXPECTED['sets']}")
        entry: SetSpec = validate(SetSpec, raw, label, prefix=prefix)
        overrides = entry.model_dump(exclude_unset=True, exclude={"name", "file"})
        if entry.file is not None:
            set_file = resolve_path(entry.file, here)
            if (reason := not_a_file(set_file)) is not None:
                raise GraspSpecError(
                    label, f"{prefix}.file", f"grasp file {entry.file!r} {reason} (relative to {label})"
                )
            try:  # a set file that cannot be read becomes an "invalid" row, not an abort
                loaded = read_data_file(set_file)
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
    return ComparisonFile(
        name=spec.name or path.stem,
        path=label,
        recipes=tuple(recipes),
        metric=Metric(spec.metric),
        task_direction=p_task,
        coupling=Coupling(spec.coupling),
        penetration_tolerance=spec.penetration_tolerance,
        description=spec.description or "",
    )


def comparison_of_files(paths: Sequence[str | Path], *, name: str = "comparison") -> ComparisonFile:
    """A comparison of grasp files, each as it is."""
    recipes = []
    for i, p in enumerate(paths):
        try:
            data = read_data_file(p)
            if not isinstance(data, dict):
                raise GraspSpecError(str(p), "(top level)", "expected a mapping of grasp fields")
        except GraspSpecError as exc:
            recipes.append(SetRecipe(Path(p).stem, {}, Path.cwd(), str(p), frozenset(), f"sets[{i}]", "", str(exc)))
            continue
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
    return ComparisonFile(name=name, path="", recipes=tuple(recipes))


def _merge(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """The set's fields over the base's; a set's new contacts drop the base's joints (see the docstring)."""
    merged = {**data, **overrides}
    if "contacts" in overrides and "joints" not in overrides:
        base_joints = merged.pop("joints", None)
        if "ik_start" not in overrides and data.get("ik_start") is None and base_joints is not None:
            merged["ik_start"] = base_joints
    return {k: v for k, v in merged.items() if v is not None}


def _build(cmp: ComparisonFile, recipe: SetRecipe, package_dirs: tuple[str, ...]) -> Grasp:
    """Validate a set's merged data as a grasp file and build the grasp (hands are cached)."""
    if recipe.load_error:
        raise DexmanipError(recipe.load_error)
    try:
        spec: GraspSpec = validate(GraspSpec, recipe.data, recipe.source)
        hand = hand_for(spec, recipe.source, recipe.base_dir, package_dirs)
        return grasp_from_spec(spec, recipe.source, base_dir=recipe.base_dir, hand=hand)
    except GraspSpecError as exc:
        raise _blame(cmp, recipe, exc) from None


def _blame(cmp: ComparisonFile, recipe: SetRecipe, exc: GraspSpecError) -> GraspSpecError:
    """Re-address a grasp-field error to the file and field where the user wrote the culprit."""
    top = exc.field.split(".")[0].split("[")[0]
    if top in recipe.overrides or top not in recipe.data or top == "name":
        return GraspSpecError(cmp.path or recipe.source, f"{recipe.field_prefix}.{exc.field}", exc.reason)
    if recipe.base_prefix:
        return GraspSpecError(cmp.path, f"{recipe.base_prefix}.{exc.field}", exc.reason)
    return GraspSpecError(recipe.source, exc.field, exc.reason)
