"""Grasp files (YAML): the user's description of a grasp, validated field by field.

.. code-block:: yaml

    name: paper_s1                  # optional, defaults to the file's stem
    hand: three_finger              # built-in name or a path (.urdf, .xacro, .xml), relative to this file
    hand_args: {}                   # xacro args
    object: {shape: sphere, radius: 0.020, position: [0, 0, 0.0523205081], orientation_rpy: [0, 0, 0]}
    contacts:                       # one entry per contact, in order
      - {name: c1, link: f1_tip, point: [-0.020, 0, 0]}   # point on the object, object frame [m]
    joints:                         # optional: by finger (a list) or by joint name (a number) [rad]
      f1: [0, 0.5235988, 1.5707963]
    ik_start: {}                    # optional: where IK starts when joints are omitted
    model: paper                    # paper | hard_finger | soft_finger | complete
    reference_point: com            # or [x, y, z] in the object frame [m]

Every problem is reported as :class:`~dexmanip.errors.GraspSpecError` naming the file, the field and
what was expected.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from .contacts import Contact
from .errors import ConfigurationError, FrameNotFound, GraspSpecError, ModelLoadError
from .grasp import Grasp
from .hand import Hand, load_hand
from .objects import GraspedObject
from .resources import BUILTIN_HANDS

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
JointValues = dict[str, list[float] | float]

EXPECTED = {
    "name": "a string",
    "hand": f"a built-in hand ({', '.join(BUILTIN_HANDS)}) or a path to .urdf/.xacro/.xml",
    "hand_args": "a mapping of xacro arg names to values",
    "fingers": "a mapping of finger names to tip frames",
    "object": "a mapping with shape, radius/size/length, position, orientation_rpy",
    "shape": "one of sphere, box, cylinder",
    "radius": "a positive length [m]",
    "length": "a positive length [m]",
    "size": "3 positive edge lengths [m]",
    "position": "3 numbers: the object's CoM in the world frame [m]",
    "orientation_rpy": "3 numbers: roll, pitch, yaw [rad]",
    "contacts": "a non-empty list of {name, link, point}",
    "link": "the name of a hand frame (link or tip)",
    "point": "3 numbers: the contact point in the object frame [m]",
    "joints": "a mapping of finger names to lists of angles, or joint names to angles [rad]",
    "ik_start": "a mapping of finger names to lists of angles, or joint names to angles [rad]",
    "model": "one of paper, hard_finger, soft_finger, complete",
    "reference_point": "'com' or 3 numbers in the object frame [m]",
    "surface_tolerance": "a positive distance [m]",
    "ik_tolerance": "a positive distance [m]",
}


class StrictModel(BaseModel):
    """Base of every file schema: unknown keys are errors, NaN and inf are rejected."""

    model_config = ConfigDict(extra="forbid", strict=False, allow_inf_nan=False)


class ObjectSpec(StrictModel):
    """The ``object`` field."""

    shape: Literal["sphere", "box", "cylinder"]
    position: Vec3
    orientation_rpy: Vec3 = [0.0, 0.0, 0.0]
    radius: float | None = Field(default=None, gt=0)
    size: Annotated[list[Annotated[float, Field(gt=0)]], Field(min_length=3, max_length=3)] | None = None
    length: float | None = Field(default=None, gt=0)


class ContactSpec(StrictModel):
    """One entry of ``contacts``."""

    name: str
    link: str
    point: Vec3


class GraspSpec(StrictModel):
    """A whole grasp file."""

    name: str | None = None
    hand: str
    hand_args: dict[str, float | int | str] = {}
    fingers: dict[str, str] | None = None
    object: ObjectSpec
    contacts: Annotated[list[ContactSpec], Field(min_length=1)]
    joints: JointValues | None = None
    ik_start: JointValues | None = None
    model: Literal["paper", "hard_finger", "soft_finger", "complete"] = "paper"
    reference_point: Literal["com"] | Vec3 = "com"
    surface_tolerance: float = Field(default=1e-4, gt=0)
    ik_tolerance: float = Field(default=1e-6, gt=0)

    @field_validator("contacts")
    @classmethod
    def _unique_names(cls, v: list[ContactSpec]) -> list[ContactSpec]:
        names = [c.name for c in v]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"contact names must be unique, repeated: {dup}")
        return v


_TYPE_TAGS = {"str", "float", "int", "bool"}


def _field_path(loc: tuple[Any, ...]) -> str:
    """'contacts[0].point' from a pydantic location, skipping pydantic's type tags."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in _TYPE_TAGS or "[" in str(part):  # list[float], literal['com'], function-after[...]
            continue
        else:
            out += ("." if out else "") + str(part)
    return out


def validation_error(
    path: str,
    exc: ValidationError,
    *,
    expected: Mapping[str, str],
    models: Mapping[str, type[BaseModel]],
    prefix: str = "",
) -> GraspSpecError:
    """A :class:`GraspSpecError` naming the file, the field and what was expected, from pydantic's first error.

    Parameters
    ----------
    path
        The file, for the message.
    exc
        pydantic's error.
    expected
        Field name -> what it should be (the last known name in the location is used).
    models
        Field name -> schema of that sub-mapping (key ``""``: the top level), to list the valid keys
        when a key is unknown.
    prefix
        Field path of the validated mapping inside the file (e.g. ``"sets[1]"``).
    """
    err = exc.errors()[0]
    loc = tuple(err["loc"])
    fld = _field_path(loc)
    field = f"{prefix}.{fld}" if prefix and fld else (prefix or fld or "(top level)")
    names = [p for p in loc if isinstance(p, str) and p in expected]
    want = expected.get(names[-1]) if names else None
    if err["type"] == "extra_forbidden":
        parents = [p for p in loc[:-1] if isinstance(p, str) and p not in _TYPE_TAGS and "[" not in p]
        schema = models.get(parents[-1] if parents else "", models[""])
        reason = f"unknown key; expected one of: {', '.join(schema.model_fields)}"
    elif err["type"] == "missing":
        reason = "required field is missing" + (f"; expected {want}" if want else "")
    else:
        got = err.get("input")
        got_text = "a mapping" if isinstance(got, dict) else repr(got)
        reason = f"{err['msg']} (got {got_text})" + (f"; expected {want}" if want else "")
    return GraspSpecError(path, field, reason)


def parse_grasp_spec(data: object, path: str = "") -> GraspSpec:
    """Validate already-loaded YAML data into a :class:`GraspSpec`."""
    if not isinstance(data, dict):
        raise GraspSpecError(path, "(top level)", f"expected a mapping of fields, got {type(data).__name__}")
    try:
        return GraspSpec.model_validate(data)
    except ValidationError as exc:
        models: dict[str, type[BaseModel]] = {"": GraspSpec, "object": ObjectSpec, "contacts": ContactSpec}
        raise validation_error(path, exc, expected=EXPECTED, models=models) from None


def read_yaml(path: str | Path) -> object:
    """Read a YAML file, naming the file in every error."""
    p = Path(path)
    if not p.is_file():
        raise GraspSpecError(str(path), "(file)", "file not found")
    try:
        return yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise GraspSpecError(str(path), "(file)", f"not valid YAML: {exc}") from exc


def load_grasp_file(path: str | Path, **overrides: object) -> Grasp:
    """Build a :class:`Grasp` from a YAML grasp file.

    ``overrides`` replace top-level fields before validation (e.g. ``model="hard_finger"``).
    """
    data = read_yaml(path)
    if isinstance(data, dict):
        data = {**data, **overrides}
    spec = parse_grasp_spec(data, str(path))
    return grasp_from_spec(spec, str(path), base_dir=Path(path).resolve().parent)


def _resolve_hand_source(hand: str, base_dir: Path | None) -> str:
    if hand in BUILTIN_HANDS or base_dir is None:
        return hand
    p = Path(hand).expanduser()
    return str(p if p.is_absolute() else base_dir / p)


def grasp_from_spec(
    spec: GraspSpec,
    path: str = "",
    *,
    base_dir: Path | None = None,
    hand: Hand | None = None,
) -> Grasp:
    """Build a :class:`Grasp` from a validated spec (``hand`` reuses an already loaded hand)."""
    if hand is None:
        try:
            hand = load_hand(
                _resolve_hand_source(spec.hand, base_dir),
                fingers=spec.fingers,
                xacro_args=spec.hand_args,
            )
        except (ModelLoadError, FrameNotFound) as exc:
            raise GraspSpecError(path, "hand", str(exc)) from exc
    o = spec.object
    needs = {"sphere": ("radius",), "cylinder": ("radius", "length"), "box": ("size",)}[o.shape]
    for key in needs:
        if getattr(o, key) is None:
            raise GraspSpecError(path, f"object.{key}", f"a {o.shape} needs {key}: {EXPECTED[key]}")
    obj = GraspedObject(
        shape=o.shape,
        position=np.array(o.position),
        rotation=GraspedObject.rotation_from_rpy(np.array(o.orientation_rpy)),
        radius=o.radius or 0.0,
        size=None if o.size is None else np.array(o.size),
        length=o.length or 0.0,
    )
    contacts = []
    for i, c in enumerate(spec.contacts):
        if not hand.model.existFrame(c.link):
            bodies = [f.tip_frame for f in hand.fingers]
            raise GraspSpecError(
                path,
                f"contacts[{i}].link",
                f"the hand has no frame {c.link!r}; fingertips: {', '.join(bodies)} "
                f"(`dexmanip info {spec.hand}` lists every frame)",
            )
        contacts.append(Contact(name=c.name, link=c.link, p_object=np.array(c.point)))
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
    if q is not None:
        try:
            hand.check_q(q, enforce_limits=True)
        except ConfigurationError as exc:
            raise GraspSpecError(path, "joints", str(exc)) from exc
    ref: str | np.ndarray = "com" if isinstance(spec.reference_point, str) else np.array(spec.reference_point)
    name = spec.name or (Path(path).stem if path else "grasp")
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
    )
