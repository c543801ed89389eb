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

The file cannot raise its own budgets: ``starts``, the coarse combinations and the IK restarts are bounded
by the caller (``max_starts``, ``max_candidates``, ``max_ik_restarts``). Results are written by
:func:`write_optimization`: ``best.yaml`` (a grasp file with explicit joints that ``dexmanip analyze``,
``view`` and ``compare`` read) and ``result.json``, through an :class:`~dexmanip.io.outputs.OutputDir`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from ..errors import ConfigurationError, GraspSpecError, InvalidDirection
from ..studies.optimize import (
    Constraints,
    OptimizationProblem,
    OptimizationResult,
    SearchSettings,
    optimization_problem,
)
from .files import base_grasp, dump_grasp_text, files_read, read_data_file, refuse_other_kind
from .outputs import OutputDir
from .schemas import CouplingName, Integer, MetricName, Number, StrictModel, Vec3, check_patch, validate
from .sweeps import MAX_CANDIDATES, MAX_IK_RESTARTS, directions_array, regions_from_specs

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
}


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

    @model_validator(mode="after")
    def _one_task(self) -> OptimizationSpec:
        if (self.task_direction is None) == (self.task_directions is None):
            raise ValueError("give exactly one of task_direction: [x, y, z] and task_directions: [[x, y, z], ...]")
        return self


def _spec_error(exc: GraspSpecError) -> GraspSpecError:
    """Add what was expected to a message about a field this module introduced."""
    last = exc.field.split(".")[-1].split("[")[0]
    if last in _EXPECTED and "expected" not in exc.reason:
        return GraspSpecError(exc.path, exc.field, f"{exc.reason}; expected {_EXPECTED[last]}")
    return exc


def load_optimization(
    path: str | Path,
    *,
    max_starts: int = MAX_STARTS,
    max_candidates: int = MAX_CANDIDATES,
    max_ik_restarts: int = MAX_IK_RESTARTS,
    max_work: int = MAX_WORK,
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
        data = {**data, **given}
    try:
        spec: OptimizationSpec = validate(OptimizationSpec, data, label)
        cspec: ConstraintsSpec = validate(ConstraintsSpec, spec.constraints, label, prefix="constraints")
        rspecs: dict[str, OptimizationRegionSpec] = {
            name: validate(OptimizationRegionSpec, r, label, prefix=f"regions.{name}")
            for name, r in spec.regions.items()
        }
    except GraspSpecError as exc:
        raise _spec_error(exc) from None
    for fld, value, budget, flag in (
        ("starts", spec.starts, max_starts, "--max-starts"),
        ("ik_restarts", spec.ik_restarts, max_ik_restarts, "--max-ik-restarts"),
    ):
        if value > budget:
            given_here = isinstance(data, dict) and fld in overrides and overrides[fld] is not None
            where = f"--{fld.replace('_', '-')} {value} (given on the command line)" if given_here else f"{value}"
            raise GraspSpecError(label, fld, f"{where} exceeds the budget of {budget}; raise {flag}")
    raw = spec.task_direction if spec.task_direction is not None else spec.task_directions
    field = "task_direction" if spec.task_direction is not None else "task_directions"
    try:
        dirs = directions_array(raw)
    except InvalidDirection as exc:
        raise GraspSpecError(label, field, str(exc)) from None
    base, grasp_label, prefix = base_grasp(spec.base, label, package_dirs=package_dirs)
    regions = regions_from_specs(rspecs)
    counts = []
    for c in base.contacts:
        r = regions.get(c.name)
        own = None if r is None else (r.count if (r.grid is not None or r.samples is not None) else None)
        counts.append(own if own is not None else spec.samples_per_contact)
    work = work_estimate(spec, len(base.contacts), base.hand.nv)
    if work > max_work:
        raise GraspSpecError(
            label,
            "manifold_samples"
            if spec.manifold_samples * len(base.contacts) * base.hand.nv > max_work
            else "max_iterations",
            f"the run's work estimate {work:,} (manifold_samples x contacts x joints + (starts + recombinations + 1) "
            f"x max_iterations x joints) exceeds the budget of {max_work:,}; ask for less or raise --max-work",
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
    with OutputDir(out_dir, inputs=inputs, force=force, run=f"optimize {p.name}") as out:
        out.check_writable(["best.yaml", "result.json"])
        text = dump_grasp_text(result.best, out_dir=out.root, header=header)
        paths = [out.write("best.yaml", text)]
        paths.append(out.write("result.json", json.dumps(optimization_summary(result), indent=2) + "\n"))
    return paths


def work_estimate(spec: OptimizationSpec, n_contacts: int, n_joints: int) -> int:
    """The run's work before it starts: W = m k n + (s + r + 1) i n.

    m ``manifold_samples`` (each a projection of a random posture onto the surface, per contact k), s
    ``starts``, r ``recombinations`` (the base grasp is one more local solve), i ``max_iterations`` of each
    local solve, n the hand's joints (each iteration's Jacobians and gradients are n columns). It is an upper
    bound of the projections and local iterations, in joint-columns: the default files are about 1e4 to 1e5
    (Shadow: 48 x 5 x 24 + 17 x 200 x 24 = 87,360); ``manifold_samples: 100000`` on the built-in hand (2.7e6)
    ran 14 minutes and 3.3 GB.
    """
    local = (spec.starts + spec.recombinations + 1) * spec.max_iterations
    return int((spec.manifold_samples * n_contacts + local) * n_joints)
