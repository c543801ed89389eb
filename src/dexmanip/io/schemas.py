"""Schemas of every file kind (grasp, comparison, sweep, study), validated with pydantic, and one error translator.

Every schema derives from :class:`StrictModel`: unknown keys are errors, NaN and inf are rejected, and a
number field takes a number only (``radius: true`` is an error, not 1 m). :func:`validation_error` turns
pydantic's first error into a one-line :class:`~dexmanip.errors.GraspSpecError` naming the file, the
field and what was expected.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, field_validator, model_validator

from ..collision import PENETRATION_TOLERANCE
from ..errors import GraspSpecError
from ..resources import BUILTIN_HANDS
from ..vocabulary import ContactModel, Coupling, Metric, Shape


def _number(value: Any) -> Any:
    """Refuse booleans where a number is wanted (YAML's ``true`` would otherwise read as 1)."""
    if isinstance(value, bool):
        raise ValueError("expected a number, got a boolean")
    return value


def _integer(value: Any) -> Any:
    """Refuse booleans and non-integral numbers where an integer is wanted."""
    if isinstance(value, bool):
        raise ValueError("expected an integer, got a boolean")
    if isinstance(value, float) and not value.is_integer():
        raise ValueError(f"expected an integer, got {value}")
    return value


Number = Annotated[float, BeforeValidator(_number)]
#: A length or coordinate [m] within physical bounds for a hand: |x| <= 1000 m (1e300 would overflow).
Length = Annotated[float, BeforeValidator(_number), Field(ge=-1e3, le=1e3)]
Integer = Annotated[int, BeforeValidator(_integer)]
Vec3 = Annotated[list[Number], Field(min_length=3, max_length=3)]
Point3 = Annotated[list[Length], Field(min_length=3, max_length=3)]
JointValues = dict[str, list[Number] | Number]
MetricName = Literal["velocity", "angular", "force"]
ModelName = Literal["paper", "hard_finger", "soft_finger", "complete"]
CouplingName = Literal["pure", "free"]
ShapeName = Literal["sphere", "box", "cylinder"]

EXPECTED = {
    "name": "a string",
    "description": "a string",
    "hand": f"a built-in hand ({', '.join(BUILTIN_HANDS)}) or a path to .urdf/.xacro/.xml",
    "hand_args": "a mapping of xacro arg names to values",
    "fingers": "a mapping of finger names to tip frames",
    "package_dirs": "a list of folders holding ROS packages (for package:// paths)",
    "root": "the hand's root frame inside a bigger model (joints above it are locked)",
    "locked_joints": "a mapping of joint names to values [rad or m]",
    "object": "a mapping with shape, radius/size/length, position, orientation_rpy",
    "shape": f"one of {', '.join(Shape.choices())}",
    "radius": "a positive length [m]",
    "length": "a positive length [m]",
    "size": "3 positive edge lengths [m]",
    "position": "3 numbers: the object's CoM in the world frame [m]",
    "orientation_rpy": "3 numbers: roll, pitch, yaw [rad]",
    "contacts": "a non-empty list of {name, link, point, offset}",
    "link": "the name of a hand frame (link or tip)",
    "point": "3 numbers: the contact point in the object frame [m]",
    "offset": "3 numbers: the touching point in the link's frame [m]",
    "joints": "a mapping of finger names to lists of angles, or joint names to angles [rad]",
    "ik_start": "a mapping of finger names to lists of angles, or joint names to angles [rad]",
    "model": f"one of {', '.join(ContactModel.choices())}",
    "reference_point": "'com' or 3 numbers in the object frame [m]",
    "surface_tolerance": "a positive distance [m]",
    "ik_tolerance": "a positive distance [m]",
    "base": "a grasp file path (relative to this file) or a mapping of grasp fields",
    "metric": f"one of {', '.join(Metric.choices())}",
    "task_direction": "3 numbers, not all zero (world frame), or a list of them",
    "coupling": f"one of {', '.join(Coupling.choices())}",
    "penetration_tolerance": "a distance >= 0 [m]",
    "sets": "a non-empty list of grasp file paths or mappings {name, file, contacts, joints, ...}",
    "file": "a grasp file path, relative to the comparison file",
    "regions": "a mapping of contact names to {azimuth_deg, elevation_deg, grid | samples}",
    "azimuth_deg": "[low, high] in degrees, high - low <= 360",
    "elevation_deg": "[low, high] in degrees within [-90, 90]",
    "grid": "[n_azimuth, n_elevation], integers >= 1",
    "samples": "an integer >= 1",
    "seed": "an integer >= 0",
    "top_k": "an integer from 0 to 1000 (grasp files written)",
    "ik_restarts": "an integer >= 0 (at most the --max-ik-restarts budget)",
    "limits": "a mapping {effort: {coordinate: N m or [lower, upper]}, velocity: {joint: rad/s}} (or one number each)",
    "effort": "a limit > 0 [N m] or [lower, upper], or a mapping of independent coordinates to them",
    "velocity": "a speed > 0 [rad/s], or a mapping of joint names to speeds",
}


class StrictModel(BaseModel):
    """Base of every file schema: unknown keys are errors, NaN and inf are rejected."""

    model_config = ConfigDict(extra="forbid", strict=False, allow_inf_nan=False, defer_build=True)


# ---------------------------------------------------------------------- grasp files
class ObjectSpec(StrictModel):
    """The ``object`` field."""

    shape: ShapeName
    position: Point3
    orientation_rpy: Vec3 = [0.0, 0.0, 0.0]
    radius: Number | None = Field(default=None, gt=0, le=1e3)
    size: Annotated[list[Annotated[Number, Field(gt=0, le=1e3)]], Field(min_length=3, max_length=3)] | None = None
    length: Number | None = Field(default=None, gt=0, le=1e3)


class ContactSpec(StrictModel):
    """One entry of ``contacts``."""

    name: str
    link: str
    point: Point3
    offset: Point3 | None = None


#: An effort limit [N m]: a bound > 0 (symmetric) or [lower, upper].
Effort = (
    Annotated[float, BeforeValidator(_number), Field(gt=0, le=1e9)]
    | Annotated[
        list[Annotated[float, BeforeValidator(_number), Field(ge=-1e9, le=1e9)]], Field(min_length=2, max_length=2)
    ]
)
Speed = Annotated[float, BeforeValidator(_number), Field(gt=0, le=1e9)]


class LimitsSpec(StrictModel):
    """The ``limits`` field: effort per independent coordinate, speed per joint (or one value for all)."""

    effort: dict[str, Effort] | Effort | None = None
    velocity: dict[str, Speed] | Speed | None = None


class GraspSpec(StrictModel):
    """A whole grasp file."""

    name: str | None = None
    description: str | None = None
    hand: str
    hand_args: dict[str, Length | str] = {}
    fingers: dict[str, str] | None = None
    root: str | None = None
    locked_joints: dict[str, Number] = {}
    package_dirs: list[str] = []
    object: ObjectSpec
    contacts: Annotated[list[ContactSpec], Field(min_length=1)]
    joints: JointValues | None = None
    ik_start: JointValues | None = None
    model: ModelName = "paper"
    reference_point: Literal["com"] | Point3 = "com"
    surface_tolerance: Number = Field(default=1e-4, gt=0, le=1.0)
    ik_tolerance: Number = Field(default=1e-6, gt=0, le=1.0)
    limits: LimitsSpec | None = None

    @field_validator("contacts")
    @classmethod
    def _unique_names(cls, v: list[ContactSpec]) -> list[ContactSpec]:
        names = [c.name for c in v]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"contact names must be unique, repeated: {dup}")
        return v


# Every command and script that reads this module reads grasp files: their validator is compiled here, once,
# not on the first file (the other schemas stay deferred to their first use).
GraspSpec.model_rebuild(force=True)


# ---------------------------------------------------------------------- comparison files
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
    metric: MetricName = "velocity"
    task_direction: Vec3 | None = None
    coupling: CouplingName = "pure"
    penetration_tolerance: Number = Field(default=PENETRATION_TOLERANCE, ge=0)
    sets: list[Any] = Field(min_length=1)


# ---------------------------------------------------------------------- sweep files
class RegionSpec(StrictModel):
    """A patch of directions from the object's CoM (object frame, degrees) and how to sample it."""

    azimuth_deg: Annotated[list[Number], Field(min_length=2, max_length=2)]
    elevation_deg: Annotated[list[Number], Field(min_length=2, max_length=2)]
    grid: Annotated[list[Integer], Field(min_length=2, max_length=2)] | None = None
    samples: Integer | None = Field(default=None, ge=1)

    @model_validator(mode="after")
    def _check(self) -> RegionSpec:
        if (self.grid is None) == (self.samples is None):
            raise ValueError("give exactly one of grid: [n_azimuth, n_elevation] or samples: n")
        check_patch(self.azimuth_deg, self.elevation_deg, self.grid)
        return self


def check_patch(azimuth_deg: list[float], elevation_deg: list[float], grid: list[int] | None) -> None:
    """Refuse a surface patch that is not [low, high] in azimuth (at most a full turn) and elevation."""
    if grid is not None and min(grid) < 1:
        raise ValueError(f"grid counts must be >= 1, got {grid}")
    lo, hi = elevation_deg
    if not (-90.0 <= lo <= hi <= 90.0):
        raise ValueError(f"elevation_deg must be [low, high] within [-90, 90], got {elevation_deg}")
    a, b = azimuth_deg
    if not (a <= b <= a + 360.0):
        raise ValueError(f"azimuth_deg must be [low, high] with low <= high <= low + 360, got {azimuth_deg}")


class SweepSpec(StrictModel):
    """A whole sweep file. Its size is bounded by the command line's budget, not by the file."""

    name: str | None = None
    description: str | None = None
    base: str | dict[str, Any]
    metric: MetricName = "velocity"
    task_direction: Vec3 | Annotated[list[Vec3], Field(min_length=1)] | None = None
    regions: dict[str, RegionSpec] = Field(min_length=1)
    seed: Integer = Field(default=0, ge=0)
    top_k: Integer = Field(default=5, ge=0, le=1_000)
    ik_restarts: Integer = Field(default=4, ge=0)
    penetration_tolerance: Number = Field(default=PENETRATION_TOLERANCE, ge=0)


# ---------------------------------------------------------------------- study files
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


# ---------------------------------------------------------------------- errors
_TYPE_TAGS = {"str", "float", "int", "bool"}


def _field_path(loc: tuple[Any, ...]) -> str:
    """'contacts[0].point' from a pydantic location, skipping pydantic's type tags."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in _TYPE_TAGS or "[" in str(part) or "function-" in str(part):
            continue
        else:
            out += ("." if out else "") + str(part)
    return out


def _short(value: Any) -> str:
    """A value for a message: at most 60 characters, one line."""
    text = "a mapping" if isinstance(value, dict) else repr(value)
    text = " ".join(text.split())
    return text if len(text) <= 60 else text[:57] + "..."


SCHEMAS: dict[str, type[BaseModel]] = {
    "": GraspSpec,
    "object": ObjectSpec,
    "contacts": ContactSpec,
    "regions": RegionSpec,
}


def validation_error(
    path: str,
    exc: ValidationError,
    model: type[BaseModel],
    *,
    prefix: str = "",
    expected: Mapping[str, str] = EXPECTED,
) -> GraspSpecError:
    """A :class:`GraspSpecError` naming the file, the field and what was expected, from pydantic's first error.

    Parameters
    ----------
    path
        The file, for the message.
    exc
        pydantic's error.
    model
        The schema that was validated (its keys are listed when a key is unknown at its top level).
    prefix
        Field path of the validated mapping inside the file (e.g. ``"sets[1]"``).
    expected
        What each field expects, by field name (:data:`EXPECTED`; a study file's :data:`STUDY_EXPECTED`).
    """
    err = exc.errors()[0]
    loc = tuple(err["loc"])
    fld = _field_path(loc)
    field = f"{prefix}.{fld}" if prefix and fld else (prefix or fld or "(top level)")
    names = [p for p in loc if isinstance(p, str) and p in expected]
    want = expected.get(names[-1]) if names else None
    if err["type"] == "extra_forbidden":
        parents = [p for p in loc[:-1] if isinstance(p, str) and p not in _TYPE_TAGS and "[" not in p]
        schema = SCHEMAS.get(parents[-1], model) if parents else model
        reason = f"unknown key; expected one of: {', '.join(schema.model_fields)}"
    elif err["type"] == "missing":
        reason = "required field is missing" + (f"; expected {want}" if want else "")
    elif err["type"] == "value_error" and ", got " in str(err["msg"]):  # our own check: it says both already
        reason = str(err["msg"]).removeprefix("Value error, ")
    else:
        msg = str(err["msg"]).removeprefix("Value error, ")
        reason = f"{msg} (got {_short(err.get('input'))})" + (f"; expected {want}" if want else "")
    return GraspSpecError(path, field, reason)


def validate(
    model: type[BaseModel], data: object, path: str, *, prefix: str = "", expected: Mapping[str, str] = EXPECTED
) -> Any:
    """``model.model_validate(data)`` with every error as one :class:`GraspSpecError` (:func:`validation_error`)."""
    if not isinstance(data, Mapping):
        where = prefix or "(top level)"
        raise GraspSpecError(path, where, f"expected a mapping of fields, got {type(data).__name__}")
    try:
        return model.model_validate(dict(data))
    except ValidationError as exc:
        raise validation_error(path, exc, model, prefix=prefix, expected=expected) from None
