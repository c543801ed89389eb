"""Grasp files: reading them into :class:`~dexmanip.grasp.Grasp` objects and writing grasps back.

.. code-block:: yaml

    name: paper_s1                  # optional, defaults to the file's stem
    hand: three_finger              # built-in name or a path (.urdf, .xacro, .xml), relative to this file
    hand_args: {}                   # xacro args
    package_dirs: []                # folders holding ROS packages, for package:// paths (relative to this file)
    object: {shape: sphere, radius: 0.020, position: [0, 0, 0.0523205081], orientation_rpy: [0, 0, 0]}
    contacts:                       # one entry per contact, in order
      - {name: c1, link: f1_tip, point: [-0.020, 0, 0]}   # point on the object, object frame [m]
    joints:                         # optional: by finger (a list) or by joint name (a number) [rad]
      f1: [0, 0.5235988, 1.5707963]
    ik_start: {}                    # optional: where IK starts when joints are omitted
    model: paper                    # paper | hard_finger | soft_finger | complete
    reference_point: com            # or [x, y, z] in the object frame [m]

This module is the only place that reads or writes grasp files: comparisons, sweeps and optimisations
read their bases through :func:`grasp_from_data` and write their results through :func:`grasp_to_data`
and :func:`dump_grasp`. Every problem is a one-line :class:`~dexmanip.errors.GraspSpecError` naming the
file, the field and what was expected.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..contacts import Contact
from ..errors import ConfigurationError, FrameNotFound, GraspSpecError, ModelLoadError
from ..grasp import Grasp, PlacedGrasp
from ..hand import Hand, load_hand
from ..hand.policy import check_confined
from ..objects import GraspedObject
from ..resources import BUILTIN_HANDS
from ..untrusted import load_yaml_file
from .schemas import EXPECTED, GraspSpec, validate


def not_a_file(path: Path) -> str | None:
    """Why ``path`` names no regular file (``"not found"``, ``"File name too long"``, ...), or None if it does.

    ``Path.is_file`` answers False for a missing file but raises for a name the system refuses (longer than
    ``NAME_MAX``, a NUL byte): the caller turns the reason into its one-line error naming the field.
    """
    try:
        return None if path.is_file() else "not found"
    except OSError as exc:  # ENAMETOOLONG, ELOOP of a path, EACCES on a folder on the way
        return exc.strerror or type(exc).__name__
    except ValueError:  # os.stat refuses an embedded NUL byte
        return "the path holds a NUL byte"


def read_data_file(path: str | Path) -> Any:
    """Read a YAML data file (grasp, comparison, sweep), naming the file in every error."""
    p = Path(path)
    if (reason := not_a_file(p)) is not None:
        raise GraspSpecError(str(path), "(file)", "file not found" if reason == "not found" else reason)
    return load_yaml_file(p, what="data file")


def read_data_with_overrides(path: str | Path, overrides: Mapping[str, Any]) -> Any:
    """A data file's top-level mapping with ``overrides`` in place of its fields (None values are ignored)."""
    data = read_data_file(path)
    if isinstance(data, dict):
        data = {**data, **{k: v for k, v in overrides.items() if v is not None}}
    return data


def base_grasp(
    value: str | Mapping[str, Any], path: str, *, package_dirs: tuple[str, ...] = ()
) -> tuple[Grasp, str, str]:
    """The ``base:`` grasp of a sweep, optimisation or study file: a grasp file or an inline mapping.

    Returns the grasp, the label of the file its fields came from and the field prefix (``"base"`` inline).
    An error in an inline base names the field inside ``base``.
    """
    here = Path(path).resolve().parent
    data, base_dir, label, prefix = resolve_base(value, here, path)
    try:
        return grasp_from_data(data, label, base_dir=base_dir, package_dirs=package_dirs), label, prefix
    except GraspSpecError as exc:
        if not prefix:
            raise
        raise GraspSpecError(path, f"{prefix}.{exc.field}", exc.reason) from None


def files_read(path: str | Path, grasp_label: str, inline: bool, grasp: Grasp) -> tuple[str, ...]:
    """The files a sweep, optimisation or study file was read from: itself, its base grasp file, the hand."""
    files = [str(Path(path).resolve())]
    if not inline:
        files.append(str(Path(grasp_label).resolve()))
    hand = Path(grasp.hand.source)
    if grasp.hand.source not in BUILTIN_HANDS and hand.is_file():
        files.append(str(hand.resolve()))
    return tuple(dict.fromkeys(files))


def resolve_path(value: str, base_dir: Path) -> Path:
    """A path from a file, relative to that file's folder (``~`` expanded)."""
    p = Path(value).expanduser()
    return p if p.is_absolute() else base_dir / p


def resolve_hand_source(hand: str, base_dir: Path | None) -> str:
    """A grasp file's ``hand`` field as :func:`~dexmanip.hand.load_hand` takes it (built-in or a path)."""
    if hand in BUILTIN_HANDS or base_dir is None:
        return hand
    return str(resolve_path(hand, base_dir))


def resolve_base(value: str | Mapping[str, Any], here: Path, path: str) -> tuple[dict[str, Any], Path, str, str]:
    """A ``base:`` field, a grasp file or an inline mapping: (data, its folder, its label, field prefix)."""
    if isinstance(value, str):
        base_file = resolve_path(value, here)
        if (reason := not_a_file(base_file)) is not None:
            raise GraspSpecError(path, "base", f"grasp file {value!r} {reason} (relative to {path})")
        data = read_data_file(base_file)
        if not isinstance(data, dict):
            raise GraspSpecError(str(base_file), "(top level)", "expected a mapping of grasp fields")
        return dict(data), base_file.resolve().parent, str(base_file), ""
    return dict(value), here, path, "base"


def hand_for(spec: GraspSpec, path: str, base_dir: Path | None, package_dirs: tuple[str, ...] = ()) -> Hand:
    """The hand of a grasp spec, loaded once (cached) without visual meshes."""
    here = base_dir or Path.cwd()
    declared = [resolve_path(d, here) for d in spec.package_dirs]
    for i, d in enumerate(declared):  # a shared grasp file may not widen what its model may read
        try:
            check_confined(d, [here.resolve(), here.resolve().parent], path, "package folder")
        except ModelLoadError as exc:
            raise GraspSpecError(path, f"package_dirs[{i}]", str(exc).split(": ", 1)[-1]) from None
    dirs = [str(d) for d in declared] + list(package_dirs)
    try:
        return load_hand(
            resolve_hand_source(spec.hand, base_dir),
            fingers=spec.fingers,
            xacro_args=spec.hand_args,
            package_dirs=dirs,
            locked_joints=spec.locked_joints or None,
            root=spec.root,
        )
    except (ModelLoadError, FrameNotFound) as exc:
        raise GraspSpecError(path, "hand", str(exc)) from exc


def grasp_from_data(
    data: object,
    path: str = "",
    *,
    base_dir: Path | None = None,
    hand: Hand | None = None,
    package_dirs: tuple[str, ...] = (),
) -> Grasp:
    """Validate grasp-file data and build the :class:`Grasp` (``hand`` reuses a loaded hand)."""
    spec: GraspSpec = validate(GraspSpec, data, path)
    return grasp_from_spec(spec, path, base_dir=base_dir, hand=hand, package_dirs=package_dirs)


def grasp_from_spec(
    spec: GraspSpec,
    path: str = "",
    *,
    base_dir: Path | None = None,
    hand: Hand | None = None,
    package_dirs: tuple[str, ...] = (),
) -> Grasp:
    """Build a :class:`Grasp` from a validated spec (``hand`` reuses an already loaded hand)."""
    if hand is None:
        hand = hand_for(spec, path, base_dir, package_dirs)
    o = spec.object
    needs = {"sphere": ("radius",), "cylinder": ("radius", "length"), "box": ("size",)}[o.shape]
    for key in needs:
        if getattr(o, key) is None:
            raise GraspSpecError(path, f"object.{key}", f"a {o.shape} needs {key}: {EXPECTED[key]}")
    try:
        obj = GraspedObject(
            shape=o.shape,
            position=np.array(o.position),
            rotation=GraspedObject.rotation_from_rpy(np.array(o.orientation_rpy)),
            radius=o.radius or 0.0,
            size=None if o.size is None else np.array(o.size),
            length=o.length or 0.0,
        )
    except ConfigurationError as exc:
        raise GraspSpecError(path, "object", str(exc)) from None
    contacts = []
    for i, c in enumerate(spec.contacts):
        if not hand.model.existFrame(c.link):
            tips = [f.tip_frame for f in hand.fingers]
            raise GraspSpecError(
                path,
                f"contacts[{i}].link",
                f"the hand has no frame {c.link!r}; fingertips: {', '.join(tips)} "
                f"(`dexmanip info {spec.hand}` lists every frame)",
            )
        offset = None if c.offset is None else np.array(c.offset)
        contacts.append(Contact(name=c.name, link=c.link, p_object=np.array(c.point), offset=offset))
    q = ik_start = None
    for key in ("joints", "ik_start"):
        value = getattr(spec, key)
        if value is None:
            continue
        try:
            qq = hand.q_from_fingers(value)
        except (FrameNotFound, ConfigurationError) as exc:
            raise GraspSpecError(path, key, str(exc)) from exc
        if key == "joints":
            q = qq
        else:
            ik_start = qq
    ref: str | np.ndarray = "com" if isinstance(spec.reference_point, str) else np.array(spec.reference_point)
    limits = None
    if spec.limits is not None:
        from ..capacity.limits import LimitOverrides

        try:
            limits = LimitOverrides.from_data(spec.limits.model_dump())
            if limits is not None:
                limits.check(hand)
        except ConfigurationError as exc:
            raise GraspSpecError(path, "limits", str(exc)) from None
    name = spec.name or (Path(path).stem if path else "grasp")
    try:
        return Grasp(
            hand=hand,
            obj=obj,
            contacts=contacts,
            q=q,
            model=spec.model,
            reference_point=ref,
            name=name,
            ik_start=ik_start,
            surface_tolerance=spec.surface_tolerance,
            ik_tolerance=spec.ik_tolerance,
            limits=limits,
        )
    except ConfigurationError as exc:
        raise GraspSpecError(
            path, "joints" if q is not None and str(exc).startswith("joint") else "contacts", str(exc)
        ) from None


def load_grasp(path: str | Path, *, package_dirs: tuple[str, ...] = (), **overrides: object) -> Grasp:
    """Read a grasp file into a :class:`Grasp` (nothing is solved yet: see :func:`dexmanip.place`).

    ``overrides`` replace top-level fields before validation (e.g. ``model="hard_finger"``).
    """
    data = read_data_with_overrides(path, overrides)
    refuse_other_kind(data, str(path), "grasp")
    return grasp_from_data(data, str(path), base_dir=Path(path).resolve().parent, package_dirs=package_dirs)


#: The other files dexmanip reads, each told by a field of its own: (field, kind, the command that reads it).
FILE_KINDS = (
    ("sets", "comparison", "compare"),
    ("variables", "study", "study"),
    ("constraints", "optimisation", "optimize"),
    ("starts", "optimisation", "optimize"),
    ("objective", "optimisation", "optimize"),
    ("regions", "sweep", "sweep"),
    ("waypoints", "trajectory", "trajectory"),
    ("path", "trajectory", "trajectory"),
)


def _a(word: str) -> str:
    return ("an " if word[0] in "aeiou" else "a ") + word


def refuse_other_kind(data: object, path: str, expected: str) -> None:
    """A file of another kind than ``expected`` is one clear error naming the command that reads it.

    Told by the fields: a grasp file has ``hand``; comparison, sweep, optimisation and study files have a
    ``base`` and a field of their own (:data:`FILE_KINDS`). A grasp file given as another kind, and another
    kind given as a grasp file, are caught here; between the other kinds the schema's unknown fields say it.
    """
    if not isinstance(data, Mapping):
        return
    if "hand" in data:
        if expected != "grasp" and "base" not in data:
            raise GraspSpecError(
                path,
                "(top level)",
                f"this is a grasp file (it has `hand`), not {_a(expected)} file; run `dexmanip analyze {path}`, "
                f"or name it as the {expected} file's `base`",
            )
        return
    if expected != "grasp":
        return  # a sweep, optimisation, study or comparison file of the wrong kind: its schema says which field
    for key, kind, command in FILE_KINDS:
        if key in data:
            if key == "regions":  # an optimisation file may give regions and take the defaults for the rest
                kind, command = "sweep or optimisation", f"sweep {path}` or `dexmanip optimize"
            raise GraspSpecError(
                path,
                "(top level)",
                f"this is {_a(kind)} file (it has `{key}` and no `hand`), not {_a(expected)} file; run "
                f"`dexmanip {command} {path}`",
            )
    if "base" in data:
        raise GraspSpecError(
            path,
            "(top level)",
            f"this file has a `base` and no `hand`: a comparison, sweep, optimisation, study or trajectory file, not "
            f"{_a(expected)} file",
        )


# ---------------------------------------------------------------------- writing
def grasp_to_data(grasp: Grasp | PlacedGrasp, *, out_dir: Path | None = None, name: str | None = None) -> dict:
    """Grasp-file data of a grasp; a placed grasp is written with its explicit joints.

    Hand paths are written relative to ``out_dir`` (the folder the file goes to), so the file reads back
    to the same grasp from there.
    """
    placed = grasp if isinstance(grasp, PlacedGrasp) else None
    g = grasp.grasp if isinstance(grasp, PlacedGrasp) else grasp
    hand = g.hand
    origin = hand.origin
    hand_field = origin.source
    if not origin.is_builtin:
        src = Path(origin.source).resolve()
        here = None if out_dir is None else Path(out_dir).resolve()
        # relative to the file's folder (the pair moves together), unless they share no folder but the root
        shared = None if here is None else os.path.commonpath([src, here])
        hand_field = str(src) if here is None or shared == here.anchor else os.path.relpath(src, here)
    data: dict[str, Any] = {"name": name or g.name, "hand": hand_field}
    if origin.xacro_args:
        data["hand_args"] = {k: _yaml_scalar(v) for k, v in origin.xacro_args}
    if origin.fingers is not None:
        data["fingers"] = dict(origin.fingers)
    if origin.root is not None:
        data["root"] = origin.root
    if origin.locked_joints:
        data["locked_joints"] = dict(origin.locked_joints)
    obj = g.obj
    o: dict[str, Any] = {"shape": str(obj.shape), "position": [float(x) for x in obj.position]}
    rpy = _rpy(obj.rotation)
    if np.any(rpy != 0):
        o["orientation_rpy"] = [float(x) for x in rpy]
    if obj.shape in ("sphere", "cylinder"):
        o["radius"] = float(obj.radius)
    if obj.shape == "cylinder":
        o["length"] = float(obj.length)
    if obj.shape == "box" and obj.size is not None:
        o["size"] = [float(x) for x in obj.size]
    data["object"] = o
    contacts = []
    for c in g.contacts:
        entry: dict[str, Any] = {"name": c.name, "link": c.link, "point": [float(x) for x in c.p_object]}
        if c.offset is not None:
            entry["offset"] = [float(x) for x in c.offset]
        contacts.append(entry)
    data["contacts"] = contacts
    q = placed.q if placed is not None else g.q
    if q is not None:
        data["joints"] = _joints(hand, q)
    elif g.ik_start is not None:
        data["ik_start"] = _joints(hand, g.ik_start)
    data["model"] = str(g.model)
    ref = g.reference_point
    data["reference_point"] = "com" if isinstance(ref, str) else [float(x) for x in np.asarray(ref).reshape(3)]
    data["surface_tolerance"] = float(g.surface_tolerance)
    data["ik_tolerance"] = float(g.ik_tolerance)
    if g.limits is not None:
        data["limits"] = g.limits.to_data()
    return data


def dump_grasp_text(grasp: Grasp | PlacedGrasp, *, out_dir: Path | None = None, header: str = "", **kw: Any) -> str:
    """A grasp file's text (YAML, with an optional ``#`` comment header)."""
    import yaml

    lines = "".join(f"# {ln}\n" if ln else "#\n" for ln in header.splitlines())
    body = yaml.safe_dump(grasp_to_data(grasp, out_dir=out_dir, **kw), sort_keys=False, default_flow_style=None)
    return lines + body


def _joints(hand: Hand, q: np.ndarray) -> dict[str, Any]:
    """Joints by finger (lists) plus joints of no finger by name."""
    joints: dict[str, Any] = {f.name: [float(q[j]) for j in f.idx_q] for f in hand.fingers}
    covered = {j for f in hand.fingers for j in f.idx_q}
    for jname in hand.joint_names:
        jid = hand.model.getJointId(jname)
        iq = int(hand.model.idx_qs[jid])
        if hand.model.nqs[jid] == 1 and iq not in covered:
            joints[jname] = float(q[iq])
    return joints


def _rpy(R: np.ndarray) -> np.ndarray:
    import pinocchio as pin

    rpy = np.array(pin.rpy.matrixToRpy(np.asarray(R, dtype=float)))
    return np.where(np.abs(rpy) < 1e-15, 0.0, rpy)


def _yaml_scalar(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text
