"""Optimisation files: a base grasp, a task, constraints and search settings, read into an optimisation problem.

The layout is the sweep file's (:mod:`dexmanip.io.sweeps`) with a task, constraints and search settings:

.. code-block:: yaml

    name: three_finger_push_x
    base: ../grasps/paper_s1.yaml      # grasp file (relative to this file) or an inline mapping
    metric: velocity                   # velocity | angular | force
    task_direction: [1.0, 0.0, 0.0]    # world frame; or task_directions: [[...], ...] (a path)
    objective: min                     # min | mean over the task directions
    coupling: pure                     # standard contact models: pure | free
    regions:                           # optional, by contact name; omitted: the whole surface
      c1: {azimuth_deg: [120, 240], elevation_deg: [-80, 30]}   # grid or samples optional
    constraints:                       # these are the defaults
      stability: force_closure         # force_closure | none
      friction: 0.5                    # Coulomb coefficient of the friction pyramids
      min_quality: 0.0                 # epsilon must exceed this
      finger_collisions: true          # link centre lines of different fingers 2 link_radius apart
      penetration_tolerance: 0.0       # [m] deepest link centre line inside the object
      link_radius: 0.0025              # [m]
      torque_length: null              # [m] torques / L in the wrenches; null: the object's radius
    seed: 0                            # seeds every sample and IK restart: same seed, same numbers
    starts: 12                         # local solves from the coarse stage (the base grasp is one more)
    samples_per_contact: 32            # coarse sampling density (regions without their own grid/samples)
    manifold_samples: 48               # per finger: random postures projected onto the surface
    ik_seeds: 1                        # coarse sweeps, each from its own IK start posture
    ik_restarts: 0                     # seeded IK restarts of the coarse sweeps
    recombinations: 4                  # second-round starts recombining optima finger by finger
    cone_edges: 8                      # edges of each friction pyramid
    max_iterations: 200                # of each local solve
    method: SLSQP                      # SLSQP | trust-constr

Instead of a task direction, a known object path (absolute poses of the object in the world frame, the
trajectory file's ``waypoints:`` or ``path:``): each start grasp is judged by following it
(:mod:`dexmanip.studies.optimize.path`), the objective is the min (or mean) of M along the path's tangents:

.. code-block:: yaml

    trajectory:
      path: {to: [0.010, 0.0, 0.0523], samples: 11}   # or waypoints: [{position: [...]}, ...]
      max_joint_step: 0.25             # [rad] more between waypoints: a branch jump (a failure)
      refine: 4                        # the judge follows 4 steps per segment (a dip between waypoints counts)
    trajectory_objective: min          # min | mean over the waypoints
    placement:                         # optional: move the workpiece (and its path) relative to the palm
      translation: [[-0.005, 0.005], [0, 0], [0, 0]]   # [m] lo, hi along the world x, y, z axes
      rotation_deg: [[0, 0], [0, 0], [-10, 10]]          # [deg] roll, pitch, yaw about the world axes


The file cannot raise its own budgets: ``starts``, the coarse combinations, the IK restarts and the work
(which counts the waypoints) are bounded
by the caller (``max_starts``, ``max_candidates``, ``max_ik_restarts``). Results are written by
:func:`write_optimization`: ``best.yaml`` (a grasp file with explicit joints that ``dexmanip analyze``,
``view`` and ``compare`` read) and ``result.json``, through an :class:`~dexmanip.io.outputs.OutputDir`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, model_validator

from ..errors import ConfigurationError, GraspSpecError, InvalidDirection
from ..studies.optimize import (
    Constraints,
    OptimizationProblem,
    OptimizationResult,
    SearchSettings,
    optimization_problem,
)
from ..studies.optimize.path import REFINE, PathTask, Placement
from ..trajectory.follow import MAX_JOINT_STEP
from .files import base_grasp, dump_grasp_text, files_read, read_data_file, refuse_other_kind
from .outputs import OutputDir
from .schemas import CouplingName, Integer, MetricName, Number, StrictModel, Vec3, check_patch, validate
from .sweeps import MAX_CANDIDATES, MAX_IK_RESTARTS, directions_array, regions_from_specs
from .trajectories import MAX_WAYPOINTS, PathSpec, WaypointSpec, path_poses
from .trajectories import _spec_error as trajectory_spec_error

__all__ = [
    "MAX_CANDIDATES",
    "MAX_IK_RESTARTS",
    "MAX_STARTS",
    "MAX_WORK",
    "ConstraintsSpec",
    "OptimizationRegionSpec",
    "OptimizationSpec",
    "load_optimization",
    "optimization_summary",
    "write_optimization",
]

#: Default budget of starts (raised by the caller, never by the file); the candidates' and IK restarts' are
#: a sweep's (:data:`dexmanip.io.sweeps.MAX_CANDIDATES`, :data:`dexmanip.io.sweeps.MAX_IK_RESTARTS`).
MAX_STARTS = 64
#: Default budget of the run's work estimate (see :func:`work_estimate`): about a minute on 2 cores.
MAX_WORK = 2_000_000

_EXPECTED = {
    "objective": "min or mean",
    "task_directions": "a non-empty list of [x, y, z] (world frame)",
    "stability": "force_closure or none",
    "friction": "a number >= 0 (Coulomb coefficient)",
    "min_quality": "a number (lower bound on epsilon)",
    "finger_collisions": "true or false",
    "link_radius": "a length >= 0 [m]",
    "torque_length": "a positive length [m] or null",
    "starts": "an integer >= 0",
    "samples_per_contact": "an integer from 1 to 100000",
    "manifold_samples": "an integer from 0 to 100000",
    "ik_seeds": "an integer from 1 to 64",
    "recombinations": "an integer from 0 to 1000",
    "cone_edges": "an integer from 3 to 64",
    "max_iterations": "an integer from 1 to 100000",
    "method": "SLSQP or trust-constr",
    "constraints": "a mapping of stability, friction, min_quality, finger_collisions, penetration_tolerance, ...",
    "trajectory": "a mapping {waypoints: [...] or path: {to, to_rpy, samples}, max_joint_step}",
    "trajectory_objective": "min or mean",
    "placement": "a mapping {translation: [[lo, hi] x 3] [m], rotation_deg: [[lo, hi] x 3] [deg]}",
    "translation": "3 pairs [lo, hi] of finite lengths [m], lo <= hi",
    "rotation_deg": "3 pairs [lo, hi] of finite angles [deg], lo <= hi",
    "max_joint_step": "a positive angle [rad]",
    "refine": "an integer from 1 to 100 (poses per segment the judge follows)",
}

_Bounds = Annotated[list[Annotated[list[Number], Field(min_length=2, max_length=2)]], Field(min_length=3, max_length=3)]


class TrajectoryTaskSpec(StrictModel):
    """The ``trajectory`` field: the trajectory file's ``waypoints`` or ``path``, and ``max_joint_step``."""

    waypoints: Annotated[list[WaypointSpec], Field(min_length=2)] | None = None
    path: PathSpec | None = None
    max_joint_step: Number = Field(default=MAX_JOINT_STEP, gt=0, le=10.0)
    refine: Integer = Field(default=REFINE, ge=1, le=100)


class PlacementSpec(StrictModel):
    """The ``placement`` field: bounds [m] and [deg] of the workpiece's move relative to the palm."""

    translation: _Bounds = Field(default_factory=lambda: [[0.0, 0.0]] * 3)
    rotation_deg: _Bounds = Field(default_factory=lambda: [[0.0, 0.0]] * 3)


class ConstraintsSpec(StrictModel):
    """The ``constraints`` field."""

    stability: Literal["force_closure", "none"] = "force_closure"
    friction: Number = Field(default=0.5, ge=0)
    min_quality: Number = 0.0
    finger_collisions: bool = True
    penetration_tolerance: Number = Field(default=0.0, ge=0)
    link_radius: Number = Field(default=0.0025, ge=0)
    torque_length: Number | None = Field(default=None, gt=0)


class OptimizationRegionSpec(StrictModel):
    """A region of one contact: a patch of directions from the CoM, and optionally its own coarse sampling."""

    azimuth_deg: Annotated[list[Number], Field(min_length=2, max_length=2)]
    elevation_deg: Annotated[list[Number], Field(min_length=2, max_length=2)]
    grid: Annotated[list[Integer], Field(min_length=2, max_length=2)] | None = None
    samples: Integer | None = Field(default=None, ge=1)

    @model_validator(mode="after")
    def _check(self) -> OptimizationRegionSpec:
        if self.grid is not None and self.samples is not None:
            raise ValueError("give at most one of grid: [n_azimuth, n_elevation] and samples: n")
        check_patch(self.azimuth_deg, self.elevation_deg, self.grid)
        return self


class OptimizationSpec(StrictModel):
    """A whole optimisation file (``regions`` entries and ``constraints`` are validated on their own)."""

    name: str | None = None
    description: str | None = None
    base: str | dict[str, Any]
    metric: MetricName = "velocity"
    task_direction: Vec3 | Annotated[list[Vec3], Field(min_length=1)] | None = None
    task_directions: Annotated[list[Vec3], Field(min_length=1)] | None = None
    objective: Literal["min", "mean"] = "min"
    coupling: CouplingName = "pure"
    regions: dict[str, Any] = Field(default_factory=dict)
    constraints: dict[str, Any] = Field(default_factory=dict)
    seed: Integer = Field(default=0, ge=0)
    starts: Integer = Field(default=12, ge=0)
    samples_per_contact: Integer = Field(default=32, ge=1, le=100_000)
    manifold_samples: Integer = Field(default=48, ge=0, le=100_000)
    ik_seeds: Integer = Field(default=1, ge=1, le=64)
    ik_restarts: Integer = Field(default=0, ge=0)
    recombinations: Integer = Field(default=4, ge=0, le=1_000)
    cone_edges: Integer = Field(default=8, ge=3, le=64)
    max_iterations: Integer = Field(default=200, ge=1, le=100_000)
    method: Literal["SLSQP", "trust-constr"] = "SLSQP"
    trajectory: dict[str, Any] | None = None
    trajectory_objective: Literal["min", "mean"] = "min"
    placement: dict[str, Any] | None = None

    @model_validator(mode="after")
    def _one_task(self) -> OptimizationSpec:
        if self.trajectory is None and (self.task_direction is None) == (self.task_directions is None):
            raise ValueError(
                "give exactly one of task_direction: [x, y, z], task_directions: [[x, y, z], ...] and trajectory:"
            )
        return self


def _spec_error(exc: GraspSpecError) -> GraspSpecError:
    """Add what was expected to a message about a field this module introduced."""
    if exc.field.startswith("trajectory.") and trajectory_spec_error(exc) is not exc:  # a trajectory file's field
        return trajectory_spec_error(exc)
    last = exc.field.split(".")[-1].split("[")[0]
    if last in _EXPECTED and f"expected {_EXPECTED[last]}" not in exc.reason:
        return GraspSpecError(exc.path, exc.field, f"{exc.reason.split('; expected ')[0]}; expected {_EXPECTED[last]}")
    return exc


def load_optimization(
    path: str | Path,
    *,
    max_starts: int = MAX_STARTS,
    max_candidates: int = MAX_CANDIDATES,
    max_ik_restarts: int = MAX_IK_RESTARTS,
    max_work: int = MAX_WORK,
    max_waypoints: int = MAX_WAYPOINTS,
    package_dirs: tuple[str, ...] = (),
    **overrides: Any,
) -> OptimizationProblem:
    """Read an optimisation file into an :class:`~dexmanip.studies.optimize.OptimizationProblem`.

    ``overrides`` replace top-level fields before validation (None values are ignored), e.g.
    ``task_direction=[1, 0, 0]`` (which also replaces the file's ``task_directions``), ``metric="force"``,
    ``seed=3``, ``starts=4``.

    Raises
    ------
    GraspSpecError
        One line naming the file, the field and what was expected (also when a budget is exceeded).
    """
    label = str(path)
    data = read_data_file(path)
    refuse_other_kind(data, label, "optimisation")
    if isinstance(data, dict):
        given = {k: v for k, v in overrides.items() if v is not None}
        if "task_direction" in given:
            data = {k: v for k, v in data.items() if k != "task_directions"}
        if "task_directions" in given:
            data = {k: v for k, v in data.items() if k != "task_direction"}
        if "task_direction" in given or "task_directions" in given:  # a direction given replaces the path
            data = {k: v for k, v in data.items() if k not in ("trajectory", "trajectory_objective")}
        data = {**data, **given}
    try:
        spec: OptimizationSpec = validate(OptimizationSpec, data, label)
        cspec: ConstraintsSpec = validate(ConstraintsSpec, spec.constraints, label, prefix="constraints")
        rspecs: dict[str, OptimizationRegionSpec] = {
            name: validate(OptimizationRegionSpec, r, label, prefix=f"regions.{name}")
            for name, r in spec.regions.items()
        }
        tspec: TrajectoryTaskSpec | None = (
            None
            if spec.trajectory is None
            else validate(TrajectoryTaskSpec, spec.trajectory, label, prefix="trajectory")
        )
        pspec: PlacementSpec | None = (
            None if spec.placement is None else validate(PlacementSpec, spec.placement, label, prefix="placement")
        )
    except GraspSpecError as exc:
        raise _spec_error(exc) from None
    n_waypoints = _check_trajectory(label, spec, tspec, max_waypoints)
    if pspec is not None and tspec is None:
        raise GraspSpecError(
            label, "placement", "needs trajectory: (a workpiece placement for a task direction is not supported yet)"
        )
    placement = None if pspec is None else _placement(label, pspec)
    for fld, value, budget, flag in (
        ("starts", spec.starts, max_starts, "--max-starts"),
        ("ik_restarts", spec.ik_restarts, max_ik_restarts, "--max-ik-restarts"),
    ):
        if value > budget:
            given_here = isinstance(data, dict) and fld in overrides and overrides[fld] is not None
            where = f"--{fld.replace('_', '-')} {value} (given on the command line)" if given_here else f"{value}"
            raise GraspSpecError(label, fld, f"{where} exceeds the budget of {budget}; raise {flag}")
    dirs = None
    if tspec is None:
        raw = spec.task_direction if spec.task_direction is not None else spec.task_directions
        field = "task_direction" if spec.task_direction is not None else "task_directions"
        try:
            dirs = directions_array(raw)
        except InvalidDirection as exc:
            raise GraspSpecError(label, field, str(exc)) from None
    base, grasp_label, prefix = base_grasp(spec.base, label, package_dirs=package_dirs)
    task = None
    if tspec is not None:
        try:
            positions, rotations = path_poses(tspec.waypoints, tspec.path, base.obj)
            task = PathTask(
                positions, rotations, spec.trajectory_objective, float(tspec.max_joint_step), int(tspec.refine)
            )
            task.tangents()  # a waypoint where the CoM does not move has no direction: an error now
        except ConfigurationError as exc:
            where = "trajectory.waypoints" if tspec.waypoints is not None else "trajectory.path"
            raise GraspSpecError(label, where, str(exc)) from None
    regions = regions_from_specs(rspecs)
    counts = []
    for c in base.contacts:
        r = regions.get(c.name)
        own = None if r is None else (r.count if (r.grid is not None or r.samples is not None) else None)
        counts.append(own if own is not None else spec.samples_per_contact)
    work = work_estimate(spec, len(base.contacts), base.hand.nv, n_waypoints)
    if work > max_work:
        if spec.manifold_samples * len(base.contacts) * base.hand.nv > max_work:
            culprit = "manifold_samples"
        elif n_waypoints > 1 and work_estimate(spec, len(base.contacts), base.hand.nv) <= max_work:
            culprit = "trajectory"
        else:
            culprit = "max_iterations"
        per = " x waypoints" if n_waypoints > 1 else ""
        raise GraspSpecError(
            label,
            culprit,
            f"the run's work estimate {work:,} (manifold_samples x contacts x joints + (starts + recombinations + 1) "
            f"x max_iterations{per} x joints{'' if n_waypoints <= 1 else f', {n_waypoints} waypoints'}) exceeds "
            f"the budget of {max_work:,}; ask for less or raise --max-work",
        )
    total = math.prod(counts)
    if total > max_candidates:
        raise GraspSpecError(
            label,
            "samples_per_contact" if not regions else "regions",
            f"{total} coarse candidates exceed the budget of {max_candidates}; sample fewer points or raise "
            "--max-candidates",
        )
    try:
        constraints = Constraints(
            stability=cspec.stability,
            friction=cspec.friction,
            min_quality=cspec.min_quality,
            finger_collisions=cspec.finger_collisions,
            penetration_tolerance=cspec.penetration_tolerance,
            link_radius=cspec.link_radius,
            cone_edges=spec.cone_edges,
            torque_length=cspec.torque_length,
        )
        search = SearchSettings(
            seed=spec.seed,
            starts=spec.starts,
            samples_per_contact=spec.samples_per_contact,
            manifold_samples=spec.manifold_samples,
            ik_seeds=spec.ik_seeds,
            ik_restarts=spec.ik_restarts,
            recombinations=spec.recombinations,
            max_iterations=spec.max_iterations,
            method=spec.method,
            max_candidates=max_candidates,
        )
    except ConfigurationError as exc:
        raise GraspSpecError(label, "constraints", str(exc)) from None
    try:
        return optimization_problem(
            base,
            dirs,
            trajectory=task,
            placement=placement,
            metric=spec.metric,
            objective=spec.objective,
            regions=regions,
            constraints=constraints,
            search=search,
            coupling=spec.coupling,
            name=spec.name or Path(path).stem,
            source=label,
            inputs=files_read(path, grasp_label, bool(prefix), base),
        )
    except ConfigurationError as exc:
        where = "regions" if str(exc).startswith("regions.") else "base"
        raise GraspSpecError(label, where, str(exc)) from None


def optimization_summary(result: OptimizationResult, *, best_grasp: str = "best.yaml") -> dict[str, Any]:
    """``result.json``'s data: :meth:`OptimizationResult.to_dict` naming the best grasp's file."""
    return result.to_dict(best_grasp=best_grasp)


def write_optimization(
    result: OptimizationResult,
    out_dir: str | Path,
    *,
    inputs: tuple[str | Path, ...] = (),
    force: bool = False,
) -> list[Path]:
    """Write ``best.yaml`` (the best grasp, explicit joints) and ``result.json`` into ``out_dir`` (claimed).

    With a trajectory also ``best_trajectory.yaml`` (:func:`trajectory_file_text`), which
    ``dexmanip trajectory`` follows from ``best.yaml``.

    ``best.yaml`` is a grasp file: ``dexmanip analyze best.yaml`` reproduces ``value``. Files go through an
    :class:`~dexmanip.io.outputs.OutputDir` (atomic, recorded in the folder's manifest, never over an input).
    """
    p = result.problem
    dirs = "; ".join("[" + ", ".join(f"{x:.6g}" for x in d) + "]" for d in p.directions)
    header = (
        f"dexmanip optimize {p.name!r}: the best grasp of {len(result.starts)} starts "
        f"({'feasible' if result.is_feasible() else 'NO START FEASIBLE'}).\n"
        f"{p.objective} over task direction(s) {dirs} of the {p.metric} metric = {result.value:.10e} "
        f"{p.metric.units}; base grasp {'n/a' if result.base_value is None else f'{result.base_value:.10e}'}.\n"
        f"Constraints: {p.constraints.describe(p.torque_length, result.report.geometry_method == 'geometry')}.\n"
        "Joints are explicit: `dexmanip analyze` reproduces the value."
    )
    names = ["best.yaml", "result.json"] + ([] if p.trajectory is None else ["best_trajectory.yaml"])
    with OutputDir(out_dir, inputs=inputs, force=force, run=f"optimize {p.name}") as out:
        out.check_writable(names)
        text = dump_grasp_text(result.best, out_dir=out.root, header=header)
        paths = [out.write("best.yaml", text)]
        paths.append(out.write("result.json", json.dumps(optimization_summary(result), indent=2) + "\n"))
        if p.trajectory is not None:
            paths.append(out.write("best_trajectory.yaml", trajectory_file_text(result)))
    return paths


def trajectory_file_text(result: OptimizationResult, best_grasp: str = "best.yaml") -> str:
    """``best_trajectory.yaml``: a trajectory file following the (placed) path from ``best_grasp``.

    Its waypoints are the path's poses (world frame; the placement found applied), its settings the
    optimisation's: ``dexmanip trajectory best_trajectory.yaml`` follows the best grasp as the optimiser judged it.
    """
    import yaml

    from ..studies.optimize.path import SLACK

    p = result.problem
    task = p.trajectory
    assert task is not None
    x = result.path.placement if result.path is not None else np.zeros(6)
    positions, rotations = task.judged_poses(x)
    import pinocchio as pin

    waypoints = [
        {"position": [float(v) for v in pos], "orientation_rpy": [float(v) for v in pin.rpy.matrixToRpy(R)]}
        for pos, R in zip(positions, rotations, strict=True)
    ]
    c = p.constraints
    data = {
        "name": f"{p.name}_best",
        "base": best_grasp,
        "metric": str(p.metric),
        "waypoints": waypoints,
        "max_joint_step": float(task.max_joint_step),
        "penetration_tolerance": float(c.penetration_tolerance + SLACK),
        "stability": "force_closure" if c.stable else "none",
    }
    header = (
        f"# The path of optimisation {p.name!r} from its best start grasp ({best_grasp}), as the optimiser "
        "followed it:\n"
        f"# dexmanip trajectory best_trajectory.yaml reproduces its per-waypoint values ({task.objective} "
        f"{result.value:.6e} {p.metric.units}).\n# Waypoints: the object's poses in the world (palm) frame, the "
        f"placement found applied, the path refined as judged: waypoint k is row k x {task.refine}.\n"
    )
    return header + yaml.safe_dump(data, sort_keys=False, default_flow_style=None)


def _check_trajectory(label: str, spec: OptimizationSpec, tspec: TrajectoryTaskSpec | None, budget: int) -> int:
    """The waypoints of the file's path (1 without one), after the one-line checks of its fields."""
    if tspec is None:
        if "trajectory_objective" in spec.model_fields_set:
            raise GraspSpecError(label, "trajectory_objective", "only with trajectory: (a task direction has none)")
        return 1
    if spec.metric == "angular":
        raise GraspSpecError(label, "metric", "a trajectory is judged along the CoM's motion: velocity or force")
    if spec.task_direction is not None or spec.task_directions is not None:
        which = "task_direction" if spec.task_direction is not None else "task_directions"
        raise GraspSpecError(label, "trajectory", f"give trajectory: or {which}:, not both")
    if (tspec.waypoints is None) == (tspec.path is None):
        raise GraspSpecError(
            label, "trajectory", "give exactly one of waypoints: [...] and path: {to, to_rpy, samples}"
        )
    count = len(tspec.waypoints) if tspec.waypoints is not None else tspec.path.samples  # type: ignore[union-attr]
    if count > budget:
        where = "trajectory.waypoints" if tspec.waypoints is not None else "trajectory.path.samples"
        raise GraspSpecError(label, where, f"{count} waypoints exceed the budget of {budget}; raise --max-waypoints")
    return int(count)


def _placement(label: str, pspec: PlacementSpec) -> Placement:
    """The placement bounds (metres; degrees read, radians kept), one-line errors naming the pair."""
    for name, bounds in (("translation", pspec.translation), ("rotation_deg", pspec.rotation_deg)):
        for i, (lo, hi) in enumerate(bounds):
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise GraspSpecError(label, f"placement.{name}[{i}]", f"bounds must be finite, got [{lo}, {hi}]")
            if lo > hi:
                raise GraspSpecError(label, f"placement.{name}[{i}]", f"empty bounds: lo {lo:g} > hi {hi:g}")
    if all(lo == hi for lo, hi in (*pspec.translation, *pspec.rotation_deg)):
        raise GraspSpecError(
            label, "placement", "every bound is a single value: nothing to search (give lo < hi somewhere, or drop it)"
        )
    return Placement(np.array(pspec.translation, float), np.radians(np.array(pspec.rotation_deg, float)))


def work_estimate(spec: OptimizationSpec, n_contacts: int, n_joints: int, n_waypoints: int = 1) -> int:
    """The run's work before it starts: W = m k n + (s + r + 1) i N n.

    m ``manifold_samples`` (each a projection of a random posture onto the surface, per contact k), s
    ``starts``, r ``recombinations`` (the base grasp is one more local solve), i ``max_iterations`` of each
    local solve, n the hand's joints (each iteration's Jacobians and gradients are n columns). It is an upper
    bound of the projections and local iterations, in joint-columns: the default files are about 1e4 to 1e5
    (Shadow: 48 x 5 x 24 + 17 x 200 x 24 = 87,360); ``manifold_samples: 100000`` on the built-in hand (2.7e6)
    ran 14 minutes and 3.3 GB. With a trajectory each iteration follows N waypoints (N = 1 without one):
    the built-in hand's 11-waypoint push, 12 starts, is 17 x 200 x 11 x 9 = 336,600 (+ 1,296).
    """
    local = (spec.starts + spec.recombinations + 1) * spec.max_iterations * n_waypoints
    return int((spec.manifold_samples * n_contacts + local) * n_joints)
