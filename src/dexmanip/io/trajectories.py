"""Trajectory files: a base grasp, a metric and the object's path, read into a trajectory problem.

.. code-block:: yaml

    name: push_x
    base: ../grasps/paper_s1.yaml       # grasp file (relative to this file) or an inline mapping
    metric: velocity                    # velocity | angular | force; omitted: angular for a pure rotation
    waypoints:                          # object poses in the world frame, in order (>= 2)
      - {position: [0.0, 0.0, 0.0523], orientation_rpy: [0, 0, 0]}   # orientation omitted: the base's
      - {position: [0.001, 0.0, 0.0523]}
    # or a straight line / constant-axis turn from the base grasp's object pose:
    # path: {to: [x, y, z], to_rpy: [r, p, y], samples: N}           # to / to_rpy omitted: the base's
    max_joint_step: 0.25                # [rad] largest joint change between waypoints (more: a branch jump)
    min_limit_margin: 0.0               # [rad] smallest accepted distance of a joint to its limits
    penetration_tolerance: 2.0e-4       # [m] deepest accepted finger-object / finger-finger overlap
    stability: force_closure            # force_closure | none
    singular_rtol: 1.0e-6               # s_min / s_max of the metric's constraint Jacobian below this: singular
    coupling: pure                      # standard contact models: pure | free

Every problem is a one-line :class:`~dexmanip.errors.GraspSpecError` naming the file and the field.
Results are written by :func:`write_trajectory`: ``trajectory.json`` (and the plot, ``trajectory.png``,
when given) through an :class:`~dexmanip.io.outputs.OutputDir` (atomic, never over an input).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field

from ..errors import ConfigurationError, GraspSpecError
from ..manipulability.assembly import NEAR_SINGULAR_RTOL
from ..objects import GraspedObject
from ..trajectory.follow import MAX_JOINT_STEP, TrajectoryProblem, TrajectoryResult, trajectory_problem
from ..trajectory.path import straight_path
from .files import base_grasp, files_read, read_data_with_overrides, refuse_other_kind
from .outputs import OutputDir
from .schemas import CouplingName, Integer, MetricName, Number, Point3, StrictModel, Vec3, validate

__all__ = [
    "MAX_WAYPOINTS",
    "PathSpec",
    "TrajectorySpec",
    "WaypointSpec",
    "load_trajectory",
    "path_poses",
    "write_trajectory",
]

#: The most waypoints a file may ask for (raised by the caller, never by the file).
MAX_WAYPOINTS = 10_000

_EXPECTED = {
    "waypoints": "a list of at least 2 {position: [x, y, z], orientation_rpy: [r, p, y]} (world frame)",
    "path": "a mapping {to: [x, y, z], to_rpy: [r, p, y], samples: N}",
    "to": "3 numbers: the object's final CoM in the world frame [m]",
    "to_rpy": "3 numbers: the object's final roll, pitch, yaw [rad]",
    "samples": "an integer >= 2 (waypoints, both ends included)",
    "max_joint_step": "a positive angle [rad]",
    "min_limit_margin": "an angle >= 0 [rad]",
    "stability": "force_closure or none",
    "singular_rtol": "a number from 0 to 1 (s_min / s_max below it is singular)",
}


class WaypointSpec(StrictModel):
    """One entry of ``waypoints``: the object's pose in the world frame."""

    position: Point3
    orientation_rpy: Vec3 | None = None


class PathSpec(StrictModel):
    """The ``path`` field: a straight line and a constant-axis turn from the base grasp's object pose."""

    to: Point3 | None = None
    to_rpy: Vec3 | None = None
    samples: Integer = Field(ge=2)


class TrajectorySpec(StrictModel):
    """A whole trajectory file."""

    name: str | None = None
    description: str | None = None
    base: str | dict[str, Any]
    metric: MetricName | None = None
    waypoints: Annotated[list[WaypointSpec], Field(min_length=2)] | None = None
    path: PathSpec | None = None
    max_joint_step: Number = Field(default=MAX_JOINT_STEP, gt=0, le=10.0)
    min_limit_margin: Number = Field(default=0.0, ge=0, le=10.0)
    penetration_tolerance: Number = Field(default=2e-4, ge=0, le=1.0)
    stability: Literal["force_closure", "none"] = "force_closure"
    singular_rtol: Number = Field(default=NEAR_SINGULAR_RTOL, ge=0, lt=1)
    coupling: CouplingName = "pure"


def path_poses(
    waypoints: list[WaypointSpec] | None, path: PathSpec | None, obj: GraspedObject
) -> tuple[np.ndarray, np.ndarray]:
    """The poses of ``waypoints`` (absolute, world frame; an orientation omitted is ``obj``'s), or of ``path``.

    ``path`` is a straight line and constant-axis turn from ``obj``'s pose
    (:func:`~dexmanip.trajectory.path.straight_path`); ``to`` / ``to_rpy`` omitted: ``obj``'s. Returns
    positions (N, 3) [m] and rotations (N, 3, 3), world frame. Exactly one of the two must be given (the
    callers check).
    """
    R_base = obj.rotation
    if waypoints is not None:
        positions = np.array([w.position for w in waypoints], dtype=float)
        rotations = np.stack(
            [
                R_base if w.orientation_rpy is None else GraspedObject.rotation_from_rpy(np.array(w.orientation_rpy))
                for w in waypoints
            ]
        )
        return positions, rotations
    if path is None:
        raise ConfigurationError("give waypoints: [...] or path: {to, to_rpy, samples}")
    end = obj.position if path.to is None else np.array(path.to, dtype=float)
    R_end = R_base if path.to_rpy is None else GraspedObject.rotation_from_rpy(np.array(path.to_rpy))
    return straight_path(obj.position, R_base, end, R_end, path.samples)


def _spec_error(exc: GraspSpecError) -> GraspSpecError:
    """Say what was expected of a field this module introduced (``samples`` here is not a sweep region's)."""
    last = exc.field.split(".")[-1].split("[")[0]
    if last in _EXPECTED and f"expected {_EXPECTED[last]}" not in exc.reason:  # ours, not the grasp files' word
        return GraspSpecError(exc.path, exc.field, f"{exc.reason.split('; expected ')[0]}; expected {_EXPECTED[last]}")
    return exc


def load_trajectory(
    source: str | Path,
    /,
    *,
    max_waypoints: int = MAX_WAYPOINTS,
    package_dirs: tuple[str, ...] = (),
    **overrides: Any,
) -> TrajectoryProblem:
    """Read a trajectory file into a :class:`~dexmanip.trajectory.TrajectoryProblem`.

    ``overrides`` replace top-level fields before validation (None values are ignored), e.g.
    ``metric="force"``, ``penetration_tolerance=1e-3``, ``path={"to": [...], "samples": 21}`` (which also
    drops the file's ``waypoints``, and ``waypoints=[...]`` its ``path``).

    Raises
    ------
    GraspSpecError
        One line naming the file, the field and what was expected (also past the ``max_waypoints`` budget).
    """
    label = str(source)
    given = {k: v for k, v in overrides.items() if v is not None}
    data = read_data_with_overrides(source, given)
    if isinstance(data, dict):  # a path given replaces the file's waypoints, and waypoints its path
        for key, other in (("path", "waypoints"), ("waypoints", "path")):
            if key in given and other not in given:
                data.pop(other, None)
    refuse_other_kind(data, label, "trajectory")
    try:
        spec: TrajectorySpec = validate(TrajectorySpec, data, label)
    except GraspSpecError as exc:
        raise _spec_error(exc) from None
    if spec.waypoints is not None and spec.path is not None:
        raise GraspSpecError(label, "path", "give waypoints: [...] or path: {to, to_rpy, samples}, not both")
    if spec.waypoints is not None:
        count, where = len(spec.waypoints), "waypoints"
    elif spec.path is not None:
        count, where = spec.path.samples, "path.samples"
    else:
        raise GraspSpecError(
            label, "waypoints", f"required field is missing; expected {_EXPECTED['waypoints']} or path"
        )
    if count > max_waypoints:
        raise GraspSpecError(
            label, where, f"{count} waypoints exceed the budget of {max_waypoints}; raise --max-waypoints"
        )
    base, grasp_label, prefix = base_grasp(spec.base, label, package_dirs=package_dirs)
    try:
        positions, rotations = path_poses(spec.waypoints, spec.path, base.obj)
    except ConfigurationError as exc:
        raise GraspSpecError(label, "waypoints" if spec.waypoints is not None else "path", str(exc)) from None
    try:
        return trajectory_problem(
            base,
            positions,
            rotations,
            metric=spec.metric,
            name=spec.name or Path(source).stem,
            max_joint_step=spec.max_joint_step,
            min_limit_margin=spec.min_limit_margin,
            penetration_tolerance=spec.penetration_tolerance,
            require_force_closure=spec.stability == "force_closure",
            singular_rtol=spec.singular_rtol,
            coupling=spec.coupling,
            source=label,
            inputs=files_read(source, grasp_label, bool(prefix), base),
        )
    except ConfigurationError as exc:
        raise GraspSpecError(label, "waypoints" if spec.waypoints is not None else "path", str(exc)) from None


def write_trajectory(
    result: TrajectoryResult,
    out_dir: str | Path,
    *,
    png: bytes | None = None,
    inputs: tuple[str | Path, ...] = (),
    force: bool = False,
) -> list[Path]:
    """Write ``trajectory.json`` (and ``trajectory.png`` when ``png`` is given) into ``out_dir`` (claimed).

    Files go through an :class:`~dexmanip.io.outputs.OutputDir` (atomic, recorded in the folder's manifest,
    never over an input). Returns the paths written, JSON first.
    """
    names = ["trajectory.json"] + ([] if png is None else ["trajectory.png"])
    with OutputDir(out_dir, inputs=inputs, force=force, run=f"trajectory {result.problem.name}") as out:
        out.check_writable(names)
        paths = [out.write("trajectory.json", json.dumps(result.to_dict(), indent=2) + "\n")]
        if png is not None:
            paths.append(out.write("trajectory.png", png))
    return paths
