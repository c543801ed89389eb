"""Problem 2: the hand posture and contact points that maximise directional manipulability along a task.

The problem. Given a base grasp (hand, object, which links touch, contact model, reference point A), a
metric M (velocity M_v [m^2], angular M_w [1] or force M_f [m^-2]) and task directions p_1..p_m (unit,
world frame), find the joints q [rad] that maximise

    F(q) = min_j M(p_j; q)     (``objective="min"``: the bottleneck along a path of directions)
    F(q) = mean_j M(p_j; q)    (``objective="mean"``)

where contact i is the point c_i(q) of its link (``Contact.offset`` in the link frame, else the finger's pad
point, else the link frame's origin: :func:`dexmanip.grasp.contact_offset`), world frame, subject to

- surface: sdf(c_i(q)) = 0 (the object's signed distance, > 0 outside), and c_i inside its region
  (a patch of (azimuth, elevation) seen from the CoM, object frame; omitted: the whole surface);
- limits: q_lower <= q <= q_upper;
- object: no finger enters the object deeper than ``penetration_tolerance``: the hand's collision geometry
  (:mod:`dexmanip.geometry_collision`, coal; the touching pads excused) when it has some, else the link
  centre lines (the segments between consecutive joint origins of each finger and its tip, as in
  :mod:`dexmanip.collision`); and a link that ends at a contact leaves it outwards;
- fingers (``finger_collisions``): the collision geometry of different fingers apart, or without geometry
  their centre-line segments at least 2 ``link_radius`` apart;
- stability (``stability="force_closure"``): force closure with Ferrari-Canny epsilon > ``min_quality``
  (friction pyramid of ``cone_edges`` edges, coefficient ``friction``; :mod:`dexmanip.quality`).

Every metric value comes from the one assembly, :mod:`dexmanip.manipulability.assembly` (``assemble``), with
the base grasp's contact model and the problem's coupling: the value reported for the best grasp is
``analyze``'s value of the grasp file written for it.

How it searches (build, then solve: :func:`optimization_problem`, then :func:`optimize`):

1. Global, coarse. Candidate solutions per finger group (contacts that share joints: a finger each without a
   wrist) come from two sources: the sweep's machinery (:mod:`dexmanip.studies.sweep`: each contact's region
   sampled, seeded and uniform in solid angle, ``samples_per_contact`` points or the region's own grid, each
   point solved by IK per group from the base posture; ``ik_seeds`` sweeps from more IK start postures), and
   contact-manifold samples (``manifold_samples`` seeded random postures per group, projected onto the
   surface by a short IK, which keeps every IK branch: a finger reaching over or under the object). Every
   combination of one solution per group is ranked by F in batches through the assembly (the constraint
   matrix is block-diagonal over groups: the unreduced cost is the sum of the groups' costs). Starts: a third
   down the overall ranking, then each group in turn offers its solution farthest in joint space from those
   already started from (among its better half, by the best combination it appears in), then the ranking
   again; a candidate near one taken or refused (``min_separation_deg``) is skipped, and one violating a
   constraint is refused (used only when too few satisfy them). The base grasp is one more start.
2. Local, continuous: SLSQP (or trust-constr) over q, from each start. The contact point is the link point
   c_i(q) itself, held on the surface by the equality sdf(c_i(q)) = 0, whose Jacobian is n_i^T J_iv (n_i the
   outward normal, J_iv the contact point's linear Jacobian). This is the (azimuth, elevation) + q
   parameterisation with the angles eliminated (they are the direction of c_i from the CoM): it has no
   chart singularity at the poles (where the azimuth is undefined), n instead of n + 2k variables and k
   instead of 3k equalities. The objective's gradient is exact (see :func:`metric_gradient`). With
   ``objective="min"`` over several axes the epigraph form is solved (maximise s subject to M(p_j) >= s).
   Each solve keeps its best feasible iterate and a failed solve is run once more from its best point.
   Then ``recombinations`` second-round starts: the groups' joints recombined across the first round's
   optima (ranked in one batched assembly), which finds the combination of each finger's best basin.
3. Final: each optimum's contact points are put exactly on the surface (the surface point along the
   direction of c_i from the CoM, :func:`~dexmanip.studies.sweep.surface_points`), IK polishes q onto them,
   and the grasp is placed (:func:`dexmanip.grasp.place`) and checked: epsilon by
   :func:`dexmanip.quality.grasp_quality`, the placed grasp's collision report (what ``compare`` checks),
   link centre lines by :func:`dexmanip.collision.finger_clearances`, joint limits, IK residual, regions.
   The best grasp is the best start that passes every check; its value is evaluated with all starts' in
   one assembly, as :func:`dexmanip.analysis.analyze` evaluates it.

Constraint functions of the local solve (each with its exact Jacobian, lengths divided by the object's
characteristic length L: the radius of a sphere or cylinder, half the longest edge of a box):

- a link segment [a, b] that ends at a contact T (its other end P): n_T . (P - T) >= 0, the segment leaves
  the contact into the outer half-space of the tangent plane, which keeps it out of a convex object;
- collision geometry: every finger shape against the object, (d + penetration_tolerance) / L >= 0, and every
  pair of shapes of different fingers, d / L >= 0, d the signed distance from coal; gradient by the envelope
  theorem, n . (J_v(p_a) - J_v(p_b)) at the witness points, n = sign(d) (p_a - p_b) / |p_a - p_b|;
- without collision geometry, every other finger segment: its distance to the object >= -penetration_tolerance
  (sphere: the closed-form distance from the centre to the segment; box, cylinder: the signed distance at
  samples every ``SEGMENT_SPACING``, the deepest one), gradient by the envelope theorem, and the closed-form
  distance between two segments of different fingers (Ericson's clamped solution) minus 2 ``link_radius``
  >= 0;
- stability: g = min_f d_f, the smallest offset of the facets of conv(W) (qhull; W the primitive wrenches
  of :func:`dexmanip.quality.primitive_wrenches`), required >= min_quality + ``FORCE_CLOSURE_MARGIN``. It is
  epsilon when the origin is inside conv(W), negative when it is outside, and continuous but not smooth
  (the minimising facet changes; a soft minimum over qhull's triangulated facets is not even continuous,
  since a plane is split into a varying number of simplices). Its gradient is the minimising facet's: the
  offset of a facet with vertices v_j moves by beta_j a_f . dv_j (beta: barycentric coordinates of the foot
  of the perpendicular from the origin, a_f its unit normal), averaged over tied facet planes; dv_j / dc_i
  by central differences of the wrench formula (step 1e-7 m), times J_iv. Non-smooth as it is, it is used as
  an SLSQP inequality from starts chosen to satisfy it (a start violating it is used only when too few do),
  each local solve keeps its best feasible iterate, and the final grasp is verified by
  :func:`dexmanip.quality.grasp_quality` (the margin keeps it strictly force closure).
"""

from __future__ import annotations

import itertools
import math
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Any

import numpy as np
import pinocchio as pin

from ..collision import SEGMENT_SPACING, finger_clearances
from ..errors import ConfigurationError, DexmanipError
from ..formatting import json_number
from ..grasp import Grasp, PlacedGrasp, contact_offset, place
from ..hand import LOCAL_WORLD_ALIGNED, Hand
from ..ik import solve_position_ik
from ..manipulability.assembly import assemble, metric_constraints, shift_jacobian, skew_batch
from ..objects import GraspedObject
from ..quality import epsilon_quality, grasp_quality, primitive_wrenches
from ..vocabulary import ContactModel, Coupling, Metric, Status
from .sweep import Region, SweepResult, contact_groups, solve_sweep, surface_points, sweep_problem

__all__ = [
    "FORCE_CLOSURE_MARGIN",
    "OBJECTIVES",
    "STABILITY",
    "ConstraintReport",
    "Constraints",
    "OptimizationProblem",
    "OptimizationResult",
    "SearchSettings",
    "StartResult",
    "characteristic_length",
    "metric_gradient",
    "optimization_problem",
    "optimize",
    "task_gradient",
    "task_values",
]

#: Stability choices: force closure with epsilon > min_quality, or no stability constraint.
STABILITY = ("force_closure", "none")
#: Objective choices over the task directions.
OBJECTIVES = ("min", "mean")
#: The local solve asks for epsilon's surrogate >= min_quality + this margin (dimensionless), so that the
#: final grasp is strictly force closure for both the qhull and the LP test.
FORCE_CLOSURE_MARGIN = 1e-3
#: Facet offsets within this of the smallest count as tied (their gradients are averaged), units of epsilon.
STABILITY_TIE = 1e-9
#: Central-difference step in q [rad] where the metric takes the assembly's exact path.
FD_STEP_Q = 1e-6
#: The most combinations of pooled coarse IK solutions ranked (one entry per finger group).
COARSE_COMBINATIONS = 500_000
_CHUNK = 65536
_FD_STEP_P = 1e-7  # [m], wrench derivatives with respect to a contact point
_FEASIBLE = 1e-6  # largest scaled constraint violation of an iterate counted as feasible (polished later)
_WHOLE_SURFACE = Region(azimuth_deg=(-180.0, 180.0), elevation_deg=(-90.0, 90.0))


# ---------------------------------------------------------------------- the problem
@dataclass(frozen=True)
class Constraints:
    """The constraints of an optimisation (see the module docstring).

    Attributes
    ----------
    stability
        ``"force_closure"`` (epsilon > ``min_quality``) or ``"none"``.
    friction
        Coulomb coefficient mu >= 0 of the friction pyramids.
    min_quality
        Lower bound on epsilon (dimensionless: per unit total normal force, torques divided by
        ``torque_length``).
    finger_collisions
        Keep the link centre lines of different fingers 2 ``link_radius`` apart.
    penetration_tolerance
        Deepest accepted link centre line inside the object [m].
    link_radius
        Radius of every link for the finger-finger distances [m].
    cone_edges
        Edges of each friction pyramid (an inner approximation of the cone: epsilon depends on it).
    torque_length
        L [m] dividing the torques in the wrenches; None: the object's characteristic length
        (:func:`characteristic_length`).
    """

    stability: str = "force_closure"
    friction: float = 0.5
    min_quality: float = 0.0
    finger_collisions: bool = True
    penetration_tolerance: float = 0.0
    link_radius: float = 0.0025
    cone_edges: int = 8
    torque_length: float | None = None

    def __post_init__(self) -> None:
        if self.stability not in STABILITY:
            raise ConfigurationError(f"stability {self.stability!r} unknown; expected one of {', '.join(STABILITY)}")
        for name, low in (("friction", 0.0), ("penetration_tolerance", 0.0), ("link_radius", 0.0)):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value >= low):
                raise ConfigurationError(f"constraints.{name} must be a finite number >= {low}, got {value!r}")
        if not math.isfinite(float(self.min_quality)):
            raise ConfigurationError(f"constraints.min_quality must be finite, got {self.min_quality!r}")
        if isinstance(self.cone_edges, bool) or int(self.cone_edges) != self.cone_edges or self.cone_edges < 3:
            raise ConfigurationError(f"cone_edges must be an integer >= 3, got {self.cone_edges!r}")
        if self.torque_length is not None and not (math.isfinite(self.torque_length) and self.torque_length > 0):
            raise ConfigurationError(f"constraints.torque_length must be > 0 [m], got {self.torque_length!r}")

    @property
    def stable(self) -> bool:
        """True when force closure is required."""
        return self.stability == "force_closure"

    def describe(self, length: float, geometry: bool = False) -> str:
        """One line naming every constraint.

        ``length``: the torque length used [m]; ``geometry``: the hand has collision geometry, which then
        replaces the centre lines and the link radius.
        """
        tol = f"{self.penetration_tolerance * 1e3:.3f} mm"
        parts = ["contacts on the surface", "joint limits"]
        if geometry:
            parts.append(f"collision geometry at most {tol} inside the object (touching pads excused)")
            parts.append("each last link leaving its contact outwards")
            if self.finger_collisions:
                parts.append("fingers' collision geometry apart")
        else:
            parts.append(f"link centre lines at most {tol} inside the object")
            if self.finger_collisions:
                parts.append(f"fingers apart (centre lines, link radius {self.link_radius * 1e3:.2f} mm)")
        if self.stable:
            parts.append(
                f"force closure with epsilon > {self.min_quality:g} (mu {self.friction:g}, {self.cone_edges} cone "
                f"edges, torques / {length * 1e3:.1f} mm)"
            )
        return "; ".join(parts)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data."""
        return {
            "stability": self.stability,
            "friction": float(self.friction),
            "min_quality": float(self.min_quality),
            "finger_collisions": bool(self.finger_collisions),
            "penetration_tolerance": float(self.penetration_tolerance),
            "link_radius": float(self.link_radius),
            "cone_edges": int(self.cone_edges),
            "torque_length": None if self.torque_length is None else float(self.torque_length),
        }


@dataclass(frozen=True)
class SearchSettings:
    """How the optimum is searched for (see the module docstring).

    Attributes
    ----------
    seed
        Seeds the coarse samples and the IK restarts: same seed, same numbers.
    starts
        Local solves started from the coarse sampling (the base grasp is one more).
    samples_per_contact
        Coarse sampling density: seeded random points per contact (regions without their own grid or samples).
    ik_restarts
        Seeded random IK restarts of the coarse stage after the first start fails.
    ik_seeds
        Coarse sweeps, each from its own IK start posture (the base grasp's, then seeded random postures
        within the limits) and with its own samples: IK finds the branch nearest its start, so several
        starts reach several branches (a finger reaching over or under the object).
    manifold_samples
        Per finger group, seeded random postures within the limits whose contact points lie near the surface,
        projected onto it by a short IK: samples of the contact manifold in joint space, every IK branch
        included (the sweep's IK finds the branch nearest its one start).
    recombinations
        Second-round starts made by recombining the first round's optima finger group by finger group.
    max_iterations
        Iterations of each local solve.
    ftol
        The local solver's tolerance on the (normalised) objective.
    min_separation_deg
        Two candidates whose contacts are all closer than this (angle seen from the CoM) [deg] are near.
    max_checks
        The most coarse candidates checked for finger collisions and stability when choosing starts.
    method
        ``"SLSQP"`` (default) or ``"trust-constr"`` (scipy).
    max_candidates
        Budget of coarse combinations (the product of the per-contact counts).
    """

    seed: int = 0
    starts: int = 12
    samples_per_contact: int = 32
    ik_restarts: int = 0
    ik_seeds: int = 1
    manifold_samples: int = 48
    recombinations: int = 4
    max_iterations: int = 200
    ftol: float = 1e-10
    min_separation_deg: float = 20.0
    max_checks: int = 400
    method: str = "SLSQP"
    max_candidates: int = 2_000_000

    def __post_init__(self) -> None:
        for name, low in (
            ("seed", 0),
            ("starts", 0),
            ("samples_per_contact", 1),
            ("ik_restarts", 0),
            ("ik_seeds", 1),
            ("manifold_samples", 0),
            ("recombinations", 0),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < low:
                raise ConfigurationError(f"{name} must be an integer >= {low}, got {value!r}")
        if self.max_iterations < 1 or self.max_checks < 1 or self.max_candidates < 1:
            raise ConfigurationError("max_iterations, max_checks and max_candidates must be >= 1")
        if not (self.ftol > 0 and math.isfinite(self.ftol)):
            raise ConfigurationError(f"ftol must be > 0, got {self.ftol!r}")
        if not (0.0 <= self.min_separation_deg <= 180.0):
            raise ConfigurationError(f"min_separation_deg must be in [0, 180], got {self.min_separation_deg!r}")
        if self.method not in ("SLSQP", "trust-constr"):
            raise ConfigurationError(f"method {self.method!r} unknown; expected SLSQP or trust-constr")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data."""
        return {
            "seed": int(self.seed),
            "starts": int(self.starts),
            "samples_per_contact": int(self.samples_per_contact),
            "ik_restarts": int(self.ik_restarts),
            "ik_seeds": int(self.ik_seeds),
            "manifold_samples": int(self.manifold_samples),
            "recombinations": int(self.recombinations),
            "max_iterations": int(self.max_iterations),
            "ftol": float(self.ftol),
            "min_separation_deg": float(self.min_separation_deg),
            "max_checks": int(self.max_checks),
            "method": self.method,
        }


def characteristic_length(obj: GraspedObject) -> float:
    """L [m]: the radius of a sphere or cylinder, half the longest edge of a box (torques / L, scaling)."""
    if obj.shape == "box":
        assert obj.size is not None
        return float(np.max(obj.size)) / 2.0
    return float(obj.radius)


@dataclass(frozen=True)
class OptimizationProblem:
    """An optimisation, built: what to maximise, over which contacts, under which constraints.

    Build one with :func:`optimization_problem` (or read an optimisation file with
    :func:`dexmanip.io.optimizations.load_optimization`); solve it with :func:`optimize`.

    Attributes
    ----------
    name
        Name of the optimisation (the best grasp is called ``<name>_best``).
    base
        The base grasp: hand, object, contact links (and offsets), contact model, reference point, tolerances;
        its joints (or its IK) start one local solve and every coarse IK.
    metric
        The metric maximised.
    directions
        Unit task directions p_j (m, 3), world frame.
    objective
        ``"min"`` or ``"mean"`` over the directions.
    regions
        Per contact name, the patch its point may lie in (every contact has one; the whole surface by default).
    constraints, search
        Constraints and search settings.
    coupling
        ``pure`` or ``free`` (standard contact models).
    source
        The file it was read from, if any.
    """

    name: str
    base: Grasp
    metric: Metric
    directions: np.ndarray
    objective: str
    regions: Mapping[str, Region]
    constraints: Constraints
    search: SearchSettings
    coupling: Coupling = Coupling.PURE
    source: str = ""

    @property
    def hand(self) -> Hand:
        """The hand."""
        return self.base.hand

    @property
    def obj(self) -> GraspedObject:
        """The object."""
        return self.base.obj

    @property
    def contacts(self) -> tuple:
        """The base grasp's contacts (links and offsets; their points are optimised)."""
        return tuple(self.base.contacts)

    @property
    def model(self) -> ContactModel:
        """The contact model."""
        return ContactModel.parse(self.base.model)  # type: ignore[return-value]

    @property
    def torque_length(self) -> float:
        """L [m] dividing the torques of the wrenches (the constraint's, or the object's length)."""
        t = self.constraints.torque_length
        return characteristic_length(self.obj) if t is None else float(t)

    def describe_objective(self) -> str:
        """E.g. ``min over 3 directions of M_v(p)``."""
        sym = f"{self.metric.symbol}({self.metric.argument})"
        if len(self.directions) == 1:
            d = self.directions[0]
            return f"{sym} along [{' '.join(f'{x:+.3f}' for x in d)}]"
        return f"{self.objective} over {len(self.directions)} directions of {sym}"


def optimization_problem(
    base: Grasp,
    task_directions: np.ndarray | Sequence[float] | Sequence[Sequence[float]],
    *,
    metric: Metric | str = Metric.VELOCITY,
    objective: str = "min",
    regions: Mapping[str, Region] | None = None,
    constraints: Constraints | None = None,
    search: SearchSettings | None = None,
    coupling: Coupling | str = Coupling.PURE,
    name: str = "optimization",
    source: str = "",
) -> OptimizationProblem:
    """Build an optimisation problem (nothing is solved).

    Parameters
    ----------
    base
        The base grasp (its contacts' points are only the base's; every contact's point is optimised).
    task_directions
        One direction (3,) or several (m, 3), world frame (normalised here).
    metric, objective, regions, constraints, search, coupling, name, source
        See :class:`OptimizationProblem`. ``regions`` omitted for a contact: the whole surface.

    Raises
    ------
    ConfigurationError
        A region for an unknown contact, two contacts on one link, a hand with n_q != n_v, bad settings.
    """
    from ..directions import normalize_directions

    hand = base.hand
    if hand.nq != hand.nv:
        raise ConfigurationError(f"optimize needs n_q == n_v (revolute/prismatic joints); {hand.source} has not")
    names = [c.name for c in base.contacts]
    regions = dict(regions or {})
    unknown = sorted(set(regions) - set(names))
    if unknown:
        raise ConfigurationError(
            f"regions.{unknown[0]}: the base grasp has no contact {unknown[0]!r}; contacts: {names}"
        )
    links = [c.link for c in base.contacts]
    if len(set(links)) != len(links):
        raise ConfigurationError(f"two contacts on one link ({links}): each contact needs its own link")
    if objective not in OBJECTIVES:
        raise ConfigurationError(f"objective {objective!r} unknown; expected one of {', '.join(OBJECTIVES)}")
    dirs = normalize_directions(np.atleast_2d(np.asarray(task_directions, dtype=float)))
    if dirs.ndim != 2 or dirs.shape[0] == 0:
        raise ConfigurationError("give at least one task direction [x, y, z]")
    full = {c.name: regions.get(c.name, _WHOLE_SURFACE) for c in base.contacts}
    return OptimizationProblem(
        name=name,
        base=base,
        metric=Metric.parse(metric, "metric"),  # type: ignore[arg-type]
        directions=dirs,
        objective=objective,
        regions=full,
        constraints=constraints or Constraints(),
        search=search or SearchSettings(),
        coupling=Coupling.parse(coupling, "coupling"),  # type: ignore[arg-type]
        source=source,
    )


# ---------------------------------------------------------------------- results
@dataclass(frozen=True)
class ConstraintReport:
    """Where a grasp stands against every constraint.

    Attributes
    ----------
    epsilon
        Ferrari-Canny epsilon (signed, dimensionless) and ``force_closure`` (epsilon > 1e-9), from
        :func:`dexmanip.quality.grasp_quality`.
    finger_object_clearance
        Smallest signed distance [m] of a link centre line to the object (< 0: inside), and ``finger_object``
        the finger and segment where it occurs (:func:`dexmanip.collision.finger_clearances`).
    finger_finger_distance
        Smallest distance [m] between the centre lines of two fingers minus 2 link radii (< 0: they
        overlap), and ``finger_finger`` the two segments; None for a hand of one finger.
    ik_residual
        Largest distance [m] between a contact's link point and its point on the surface.
    surface_distance
        Largest distance [m] of a written contact point from the object's surface.
    joint_limit_margin
        Smallest distance [rad] of a joint to one of its limits (< 0: outside) and ``joint_limit_joint`` which.
    region_violation_deg
        Largest angle [deg] by which a contact lies outside its region (0: inside).
    geometry_method, geometry_finger_object, geometry_finger_finger
        The placed grasp's collision report (:mod:`dexmanip.geometry_collision`: the hand's collision
        geometry through coal, touching pads excused, or link centre lines without geometry): the smallest
        finger-object and finger-finger signed distances [m] and where (None when not measured). Checked as
        ``compare`` checks them, at ``penetration_tolerance`` (finger-finger only with ``finger_collisions``).
    """

    epsilon: float
    force_closure: bool
    finger_object_clearance: float
    finger_object: str
    finger_finger_distance: float | None
    finger_finger: str
    ik_residual: float
    surface_distance: float
    joint_limit_margin: float
    joint_limit_joint: str
    region_violation_deg: float
    geometry_method: str = ""
    geometry_finger_object: float | None = None
    geometry_finger_object_where: str = ""
    geometry_finger_finger: float | None = None
    geometry_finger_finger_where: str = ""

    def problems(self, constraints: Constraints, tol: float = 1e-6) -> list[tuple[Status, str]]:
        """Every constraint violated by more than ``tol`` [m]: (status, what), unreachable first."""
        out: list[tuple[Status, str]] = []
        if self.ik_residual > tol or self.surface_distance > tol:
            far = max(self.ik_residual, self.surface_distance)
            out.append((Status.UNREACHABLE, f"a contact is {far:.2e} m from its point on the surface"))
        if self.finger_object_clearance < -(constraints.penetration_tolerance + tol):
            depth = -self.finger_object_clearance * 1e3
            out.append((Status.COLLIDING, f"{self.finger_object} is {depth:.3f} mm inside the object"))
        if (
            constraints.finger_collisions
            and self.finger_finger_distance is not None
            and self.geometry_method != "geometry"
        ):
            if self.finger_finger_distance < -tol:
                out.append(
                    (
                        Status.COLLIDING,
                        f"{self.finger_finger} overlap by {-self.finger_finger_distance * 1e3:.3f} mm "
                        f"(link radius {constraints.link_radius * 1e3:.2f} mm)",
                    )
                )
        if self.geometry_finger_object is not None and self.geometry_finger_object < -(
            constraints.penetration_tolerance + tol
        ):
            out.append((Status.COLLIDING, f"{self.geometry_finger_object_where} ({self.geometry_method})"))
        if (
            constraints.finger_collisions
            and self.geometry_finger_finger is not None
            and self.geometry_finger_finger < -(constraints.penetration_tolerance + tol)
        ):
            out.append((Status.COLLIDING, f"{self.geometry_finger_finger_where} ({self.geometry_method})"))
        if self.joint_limit_margin < -1e-9:
            out.append(
                (
                    Status.FAILED,
                    f"joint {self.joint_limit_joint} is {-self.joint_limit_margin:.2e} rad outside its limits",
                )
            )
        if self.region_violation_deg > 1e-6:
            out.append((Status.FAILED, f"a contact is {self.region_violation_deg:.4f} deg outside its region"))
        if constraints.stable and not (self.force_closure and self.epsilon > constraints.min_quality):
            out.append(
                (
                    Status.FAILED,
                    f"not force closure with epsilon > {constraints.min_quality:g} (epsilon {self.epsilon:.4g})",
                )
            )
        return out

    def violations(self, constraints: Constraints, tol: float = 1e-6) -> list[str]:
        """Every constraint violated by more than ``tol`` [m] (regions: by more than 1e-6 deg), as text."""
        return [text for _, text in self.problems(constraints, tol)]

    def status(self, constraints: Constraints, tol: float = 1e-6) -> Status:
        """``ok``, else the first problem's status: ``unreachable``, ``colliding`` or ``failed``."""
        found = self.problems(constraints, tol)
        return found[0][0] if found else Status.OK

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data (lengths in m, angles in rad unless the key says deg)."""
        return {
            "epsilon": float(self.epsilon),
            "force_closure": bool(self.force_closure),
            "finger_object_clearance_m": float(self.finger_object_clearance),
            "finger_object_where": self.finger_object,
            "finger_finger_distance_m": json_number(self.finger_finger_distance),
            "finger_finger_where": self.finger_finger,
            "ik_residual_m": float(self.ik_residual),
            "surface_distance_m": float(self.surface_distance),
            "joint_limit_margin_rad": float(self.joint_limit_margin),
            "joint_limit_joint": self.joint_limit_joint,
            "region_violation_deg": float(self.region_violation_deg),
            "geometry_method": self.geometry_method,
            "geometry_finger_object_m": json_number(self.geometry_finger_object),
            "geometry_finger_object_where": self.geometry_finger_object_where,
            "geometry_finger_finger_m": json_number(self.geometry_finger_finger),
            "geometry_finger_finger_where": self.geometry_finger_finger_where,
        }


@dataclass(frozen=True)
class StartResult:
    """One local solve.

    Attributes
    ----------
    index
        Start number (0 is the base grasp when it could be placed).
    origin
        ``"base"`` or ``"coarse candidate <i>"``.
    start_value, value
        Objective at the start and at the final, polished grasp (metric units).
    status, reason
        :class:`~dexmanip.vocabulary.Status` of the final grasp and why (empty when ok).
    converged
        The local solver reported success.
    grasp
        The final grasp with explicit joints.
    report
        Its constraint report.
    raw
        The scipy ``OptimizeResult`` of the local solve (None if it raised).
    evaluations
        Metric evaluations of this solve (postures assembled).
    seconds
        Time of this solve [s].
    """

    index: int
    origin: str
    start_value: float
    value: float
    status: Status
    reason: str
    converged: bool
    grasp: Grasp
    report: ConstraintReport
    raw: Any = field(repr=False, default=None)
    evaluations: int = 0
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """True when the final grasp satisfies every constraint."""
        return self.status is Status.OK


@dataclass(frozen=True)
class OptimizationResult:
    """The result of :func:`optimize` (frozen): the best grasp, its value, every start, the constraint report.

    Attributes
    ----------
    problem
        The problem solved.
    best
        The best grasp found (explicit joints, contact points on the surface): the best feasible start, or the
        best start of all when none is feasible (then :meth:`is_feasible` is False).
    value
        Objective at ``best`` (metric units), as :func:`dexmanip.analysis.analyze` computes it.
    values
        M(p_j) at ``best`` for every task direction, (m,).
    base_value
        Objective at the base grasp, or None when it cannot be placed (IK fails).
    base_report
        The base grasp's constraint report (None when it cannot be placed).
    best_start
        Index into ``starts`` of ``best``.
    starts
        Every local solve.
    report
        Constraint report of ``best``.
    evaluations
        Metric evaluations in all (coarse candidates plus local postures).
    seconds, seconds_coarse
        Total and coarse-stage time [s].
    coarse
        The coarse sweeps' results (one per IK seed).
    """

    problem: OptimizationProblem
    best: Grasp
    value: float
    values: np.ndarray
    base_value: float | None
    base_report: ConstraintReport | None
    best_start: int
    starts: tuple[StartResult, ...]
    report: ConstraintReport
    evaluations: int
    seconds: float
    seconds_coarse: float
    coarse: tuple[SweepResult, ...] = field(default=(), repr=False)

    @property
    def raw(self) -> tuple[Any, ...]:
        """The scipy ``OptimizeResult`` of every start."""
        return tuple(s.raw for s in self.starts)

    @property
    def start_values(self) -> np.ndarray:
        """Final objective of every start, (n_starts,)."""
        return np.array([s.value for s in self.starts])

    @property
    def n_converged(self) -> int:
        """Starts whose local solve converged to a feasible grasp."""
        return sum(1 for s in self.starts if s.converged and s.ok)

    @property
    def improvement(self) -> float | None:
        """Value / base_value (None without a base value; inf when the base value is 0)."""
        if self.base_value is None:
            return None
        return math.inf if self.base_value == 0 else self.value / self.base_value

    def is_feasible(self, tol: float = 1e-6) -> bool:
        """True when ``best`` satisfies every constraint, distances within ``tol`` [m]."""
        return not self.report.violations(self.problem.constraints, tol)

    def optimum_distances(self) -> np.ndarray:
        """Per start, the largest distance [m] between one of its contacts and the best grasp's, (n_starts,)."""
        best = _points(self.best)
        return np.array([float(np.max(np.linalg.norm(_points(s.grasp) - best, axis=1))) for s in self.starts])

    def describe(self) -> str:
        """A few lines for the terminal: the value, the improvement over the base grasp, the starts."""
        p = self.problem
        units = p.metric.units
        lines = [
            f"Optimisation {p.name!r}: {p.describe_objective()}, {p.metric} metric, {p.model} model, "
            f"hand {p.hand.source}",
            f"constraints: {p.constraints.describe(p.torque_length, self.report.geometry_method == 'geometry')}",
        ]
        feasible = self.is_feasible()
        best = f"best: {self.value:.4e} {units} (start {self.best_start}, {self.starts[self.best_start].origin})"
        if not feasible:
            best += " -- NO START SATISFIES THE CONSTRAINTS: " + "; ".join(self.report.violations(p.constraints))
        lines.append(best)
        if self.base_value is None:
            lines.append("base grasp: cannot be placed (IK fails), no comparison")
        else:
            ratio = self.improvement
            times = "inf" if ratio is None or math.isinf(ratio) else f"{ratio:.2f}"
            base_ok = (
                ""
                if self.base_report is None or not self.base_report.violations(p.constraints)
                else (" (the base violates: " + "; ".join(self.base_report.violations(p.constraints)) + ")")
            )
            lines.append(f"base grasp: {self.base_value:.4e} {units}; improvement {times}x the base{base_ok}")
        r = self.report
        ff = "n/a" if r.finger_finger_distance is None else f"{r.finger_finger_distance * 1e3:.3f} mm"
        lines.append(
            f"at the best: epsilon {r.epsilon:.4f} ({'force closure' if r.force_closure else 'not force closure'}), "
            f"link-object clearance {r.finger_object_clearance * 1e3:.4f} mm, finger-finger {ff}, "
            f"IK residual {r.ik_residual:.1e} m, joint-limit margin {r.joint_limit_margin:.3f} rad"
        )
        if r.geometry_method:
            fo = "n/a" if r.geometry_finger_object is None else f"{r.geometry_finger_object * 1e3:.3f} mm"
            gg = "n/a" if r.geometry_finger_finger is None else f"{r.geometry_finger_finger * 1e3:.3f} mm"
            lines.append(f"collision check ({r.geometry_method}): finger-object {fo}, finger-finger {gg}")
        ok = [s for s in self.starts if s.ok]
        dist = self.optimum_distances()
        lines.append(
            f"starts: {len(self.starts)}; {self.n_converged} converged to a feasible grasp, {len(ok)} feasible in all"
        )
        if ok:
            vals = np.array([s.value for s in ok])
            near = sum(1 for s in ok if abs(s.value - self.value) <= 1e-3 * abs(self.value))
            lines.append(
                f"feasible optima: {vals.min():.4e} .. {vals.max():.4e} {units}; {near} within 0.1% of the best; "
                f"contacts up to {max(float(dist[s.index]) for s in ok) * 1e3:.1f} mm from the best's"
            )
        for s in self.starts:
            tag = "ok" if s.ok else f"{s.status}: {s.reason}"
            lines.append(
                f"  start {s.index:2d} ({s.origin}): {s.start_value:.4e} -> {s.value:.4e} {units}, "
                f"{'converged' if s.converged else 'not converged'}, {dist[s.index] * 1e3:.1f} mm from the best; {tag}"
            )
        local = self.seconds - self.seconds_coarse
        rate = self.evaluations / self.seconds if self.seconds > 0 else math.inf
        lines.append(
            f"time: {self.seconds:.2f} s (coarse {self.seconds_coarse:.2f} s, local {local:.2f} s); "
            f"{self.evaluations} metric evaluations, {rate:.0f}/s"
        )
        return "\n".join(lines)

    def to_dict(self, *, best_grasp: str | None = "best.yaml") -> dict[str, Any]:
        """Plain JSON data: value, base value, the best grasp's file name, the constraint report, every start."""
        p = self.problem
        dist = self.optimum_distances()
        best_placed_contacts = [
            {
                "name": c.name,
                "link": c.link,
                "point_object": [float(x) for x in c.p_object],
                "azimuth_elevation_deg": [float(x) for x in _angles_deg(np.asarray(c.p_object, float))],
            }
            for c in self.best.contacts
        ]
        assert self.best.q is not None
        return {
            "name": p.name,
            "source": p.source,
            "metric": str(p.metric),
            "units": p.metric.units,
            "model": str(p.model),
            "coupling": str(p.coupling) if p.model is not ContactModel.PAPER else None,
            "objective": p.objective,
            "task_directions": [[float(x) for x in d] for d in p.directions],
            "value": json_number(self.value),
            "values": [json_number(v) for v in self.values],
            "base_value": json_number(self.base_value),
            "improvement": json_number(self.improvement),
            "feasible": self.is_feasible(),
            "best_grasp": best_grasp,
            "best_start": self.best_start,
            "joints": {f.name: [float(self.best.q[i]) for i in f.idx_q] for f in p.hand.fingers},
            "contacts": best_placed_contacts,
            "constraints": {**p.constraints.to_dict(), "torque_length_used": p.torque_length},
            "constraint_report": self.report.to_dict(),
            "base_constraint_report": None if self.base_report is None else self.base_report.to_dict(),
            "search": p.search.to_dict(),
            "n_starts": len(self.starts),
            "n_converged": self.n_converged,
            "start_values": [json_number(s.value) for s in self.starts],
            "starts": [
                {
                    "index": s.index,
                    "origin": s.origin,
                    "start_value": json_number(s.start_value),
                    "value": json_number(s.value),
                    "status": str(s.status),
                    "reason": s.reason,
                    "converged": s.converged,
                    "iterations": None if s.raw is None else int(getattr(s.raw, "nit", 0) or 0),
                    "message": None if s.raw is None else str(getattr(s.raw, "message", "")),
                    "distance_to_best_m": float(dist[s.index]),
                    "evaluations": s.evaluations,
                    "seconds": s.seconds,
                }
                for s in self.starts
            ],
            "evaluations": self.evaluations,
            "seconds": self.seconds,
            "seconds_coarse": self.seconds_coarse,
        }


def _points(grasp: Grasp) -> np.ndarray:
    return np.stack([np.asarray(c.p_object, float) for c in grasp.contacts])


def _angles_deg(p_object: np.ndarray) -> tuple[float, float]:
    """(azimuth, elevation) [deg] of an object-frame point seen from the CoM."""
    x, y, z = p_object
    return math.degrees(math.atan2(y, x)), math.degrees(math.atan2(z, math.hypot(x, y)))


# ---------------------------------------------------------------------- geometry (vectorised)
def _segment_segment(
    p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Closest points of segments [p1, q1] and [p2, q2] (..., 3): (distance, s, t, unit c1 - c2).

    Ericson, Real-Time Collision Detection, 5.1.9 (the clamped solution, degenerate segments included).
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("...i,...i", d1, d1)
    e = np.einsum("...i,...i", d2, d2)
    f = np.einsum("...i,...i", d2, r)
    c = np.einsum("...i,...i", d1, r)
    b = np.einsum("...i,...i", d1, d2)
    tiny = 1e-18
    a_ok, e_ok = a > tiny, e > tiny
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > tiny * np.maximum(a * e, tiny), np.clip((b * f - c * e) / denom, 0.0, 1.0), 0.0)
        t = np.where(e_ok, (b * s + f) / np.where(e_ok, e, 1.0), 0.0)
        s_lo = np.clip(-c / np.where(a_ok, a, 1.0), 0.0, 1.0)
        s_hi = np.clip((b - c) / np.where(a_ok, a, 1.0), 0.0, 1.0)
    s = np.where(t < 0.0, s_lo, np.where(t > 1.0, s_hi, s))
    t = np.clip(t, 0.0, 1.0)
    # degenerate segments
    s = np.where(~a_ok, 0.0, np.where(~e_ok, s_lo, s))
    t = np.where(~e_ok, 0.0, np.where(~a_ok, np.clip(f / np.where(e_ok, e, 1.0), 0.0, 1.0), t))
    c1 = p1 + d1 * s[..., None]
    c2 = p2 + d2 * t[..., None]
    diff = c1 - c2
    dist = np.linalg.norm(diff, axis=-1)
    u = np.divide(diff, dist[..., None], out=np.zeros_like(diff), where=dist[..., None] > 1e-15)
    return dist, s, t, u


def _point_segment(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance from point c (3,) to segments [a, b] (..., 3): (distance, t, unit x* - c)."""
    ab = b - a
    L2 = np.einsum("...i,...i", ab, ab)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(L2 > 1e-18, np.clip(np.einsum("...i,...i", c - a, ab) / np.where(L2 > 0, L2, 1.0), 0, 1), 0.0)
    x = a + ab * t[..., None]
    diff = x - c
    dist = np.linalg.norm(diff, axis=-1)
    u = np.divide(diff, dist[..., None], out=np.zeros_like(diff), where=dist[..., None] > 1e-15)
    return dist, t, u


# ---------------------------------------------------------------------- Pinocchio's kinematic Hessian
@lru_cache(maxsize=1)
def _hessian_order() -> str:
    """How to read ``getFrameKinematicHessian``'s array as H[a, j, k] = dJ[a, j] / dq_k ('C' or 'F').

    Some eigenpy versions hand the (6, n, n) tensor over with its column-major buffer read in C order; this
    is decided once per process against central differences on Pinocchio's sample manipulator.
    """
    model = pin.buildSampleModelManipulator()
    data, work = model.createData(), model.createData()
    n = model.nv
    q = np.linspace(0.2, 0.7, model.nq)
    jid = model.njoints - 1
    pin.computeJointJacobians(model, data, q)
    pin.computeJointKinematicHessians(model, data, q)
    raw = np.array(pin.getJointKinematicHessian(model, data, jid, LOCAL_WORLD_ALIGNED))

    def jac(qq: np.ndarray) -> np.ndarray:
        pin.computeJointJacobians(model, work, qq)
        return np.array(pin.getJointJacobian(model, work, jid, LOCAL_WORLD_ALIGNED))

    h = 1e-6
    fd = np.stack([(jac(q + h * e) - jac(q - h * e)) / (2 * h) for e in np.eye(n)], axis=-1)
    for order in ("C", "F"):
        H = raw.reshape(-1, order="C").reshape((6, n, n), order=order)  # type: ignore[call-overload]
        if np.allclose(H, fd, atol=1e-6):
            return order
    raise RuntimeError("dexmanip cannot read Pinocchio's kinematic Hessian layout (checked against differences)")


# ---------------------------------------------------------------------- the evaluator
@dataclass
class _Kin:
    """Kinematics at one q: contact points, their Jacobians, finger chain points and their linear Jacobians."""

    q: np.ndarray
    p: np.ndarray  # (k, 3) contact points, world
    J: np.ndarray  # (k, 6, n) LOCAL_WORLD_ALIGNED at the contact points
    X: np.ndarray  # (P, 3) chain points
    JX: np.ndarray  # (P, 3, n) their linear Jacobians
    normals: np.ndarray  # (k, 3)


class _Evaluator:
    """Metric, gradients and constraint functions of one problem (its own Pinocchio data)."""

    def __init__(self, problem: OptimizationProblem) -> None:
        self.problem = p = problem
        self.hand = hand = p.hand
        self.model = hand.model
        self.data = hand.model.createData()
        self.n = hand.nv
        self.obj = p.obj
        self.L = p.torque_length
        self.kmodel = p.model
        self.metric = p.metric
        self.coupling = p.coupling
        self.p_ref = p.base.p_world_reference()
        self.fids = [hand.frame_id(c.link) for c in p.contacts]
        pads = [contact_offset(hand, c) for c in p.contacts]  # Contact.offset, else the finger's pad point
        self.offsets = np.array([np.zeros(3) if o is None else np.asarray(o, float) for o in pads]).reshape(-1, 3)
        mdl = self.model
        self.has_offsets = bool(np.any(self.offsets != 0.0))
        self.jids = [int(mdl.frames[f].parentJoint) for f in self.fids]
        self.placements = [
            mdl.frames[f].placement * pin.SE3(np.eye(3), off) for f, off in zip(self.fids, self.offsets, strict=True)
        ]
        # unique axes of the task directions (M(p) = M(-p)), with their weights in the mean
        axes: list[np.ndarray] = []
        weights: list[float] = []
        for d in p.directions:
            for i, a in enumerate(axes):
                if abs(abs(float(a @ d)) - 1.0) < 1e-12:
                    weights[i] += 1.0
                    break
            else:
                axes.append(np.array(d))
                weights.append(1.0)
        self.axes = np.array(axes)
        self.weights = np.array(weights) / float(np.sum(weights))
        from ..geometry_collision import CollisionChecker

        # its own checker: a shared one's answers were seen to depend on the queries other callers made before
        # (NaN witness points), and a run must depend on its problem alone
        self.checker = CollisionChecker(hand, p.obj)
        self.geometry = bool(self.checker.uses_geometry)
        self.links = [c.link for c in p.contacts]
        self._chain_setup()
        self._region_setup()
        self.evaluations = 0
        self._cache: tuple[bytes, _Kin] | None = None

    # ------------------------------------------------------------ set-up
    def _chain_setup(self) -> None:
        hand, mdl = self.hand, self.model
        specs: list[tuple[str, int, str]] = []  # (kind, id, name), unique
        index: dict[str, int] = {}
        fingers: list[list[int]] = []
        for f in hand.fingers:
            pts = []
            for jn in f.joint_names:
                key = f"joint:{jn}"
                if key not in index:
                    index[key] = len(specs)
                    specs.append(("joint", int(mdl.getJointId(jn)), jn))
                pts.append(index[key])
            key = f"frame:{f.tip_frame}"
            if key not in index:
                index[key] = len(specs)
                specs.append(("frame", hand.frame_id(f.tip_frame), f.tip_frame))
            pts.append(index[key])
            fingers.append(pts)
        self.point_specs = specs
        seg_index: dict[tuple[int, int], int] = {}
        segments: list[tuple[int, int]] = []
        seg_finger: list[set[int]] = []
        for fi, pts in enumerate(fingers):
            for a, b in itertools.pairwise(pts):
                if (a, b) not in seg_index:
                    seg_index[(a, b)] = len(segments)
                    segments.append((a, b))
                    seg_finger.append(set())
                seg_finger[seg_index[(a, b)]].add(fi)
        self.segments = np.array(segments, dtype=int).reshape(-1, 2)
        self.segment_fingers = seg_finger
        self.finger_names = [f.name for f in hand.fingers]
        # where a contact point is a chain point (structural: checked at two postures)
        q0 = self._start_q()
        q1 = np.clip(q0 + 0.1, hand.lower_limits, hand.upper_limits)
        k0, k1 = self._kinematics(q0, chain=True), self._kinematics(q1, chain=True)
        self.contact_at_point: dict[int, int] = {}
        for i in range(len(self.fids)):
            d0 = np.linalg.norm(k0.X - k0.p[i], axis=1)
            d1 = np.linalg.norm(k1.X - k1.p[i], axis=1)
            hit = np.flatnonzero((d0 < 1e-9) & (d1 < 1e-9))
            if hit.size:
                self.contact_at_point[int(hit[0])] = i
        # segments that no joint moves are left out of the constraints (they cannot change)
        moving = np.array([np.abs(k0.JX[i]).max() > 1e-12 for i in range(len(specs))])
        seg_moves = moving[self.segments[:, 0]] | moving[self.segments[:, 1]] if len(segments) else np.zeros(0, bool)
        self.object_segments = np.flatnonzero(seg_moves)
        pairs = []
        for s1 in range(len(segments)):
            for s2 in range(s1 + 1, len(segments)):
                if seg_finger[s1] & seg_finger[s2]:
                    continue  # same finger (or a shared chain)
                if set(segments[s1]) & set(segments[s2]):
                    continue  # adjacent through a shared joint
                if not (seg_moves[s1] or seg_moves[s2]):
                    continue
                pairs.append((s1, s2))
        self.pairs = np.array(pairs, dtype=int).reshape(-1, 2)

    def _start_q(self) -> np.ndarray:
        base = self.problem.base
        if base.q is not None:
            return np.array(base.q, dtype=float)
        if base.ik_start is not None:
            return np.array(base.ik_start, dtype=float)
        return self.hand.neutral()

    def _region_setup(self) -> None:
        rows = []  # (contact, kind, bound): kind 0 az, 1 el; bound handled in _regions
        for i, c in enumerate(self.problem.contacts):
            reg = self.problem.regions[c.name]
            a0, a1 = reg.azimuth_deg
            e0, e1 = reg.elevation_deg
            if a1 - a0 < 360.0 - 1e-9:
                rows.append((i, 0, math.radians((a0 + a1) / 2), math.radians((a1 - a0) / 2)))
            if e0 > -90.0 + 1e-9 or e1 < 90.0 - 1e-9:
                rows.append((i, 1, math.radians(e0), math.radians(e1)))
        self.region_rows = rows

    # ------------------------------------------------------------ kinematics
    def _kinematics(self, q: np.ndarray, chain: bool = True, normals: bool = True) -> _Kin:
        mdl, data, n = self.model, self.data, self.n
        pin.computeJointJacobians(mdl, data, q)
        pin.updateFramePlacements(mdl, data)
        k = len(self.fids)
        p = np.empty((k, 3))
        J = np.empty((k, 6, n))
        for i, (fid, off) in enumerate(zip(self.fids, self.offsets, strict=True)):
            oMf = data.oMf[fid]
            J[i] = np.array(pin.getFrameJacobian(mdl, data, fid, LOCAL_WORLD_ALIGNED)).reshape(6, n)
            r = oMf.rotation @ off
            p[i] = oMf.translation + r
        if self.has_offsets:  # J_point = [J_v - [r x] J_w; J_w] with r from the frame origin to the point
            r = p - np.stack([data.oMf[f].translation for f in self.fids])
            J[:, :3, :] -= skew_batch(r) @ J[:, 3:, :]
        if chain:
            P = len(self.point_specs)
            X = np.empty((P, 3))
            JX = np.empty((P, 3, n))
            for j, (kind, idx, _) in enumerate(self.point_specs):
                if kind == "joint":
                    X[j] = data.oMi[idx].translation
                    JX[j] = np.array(pin.getJointJacobian(mdl, data, idx, LOCAL_WORLD_ALIGNED)).reshape(6, n)[:3]
                else:
                    X[j] = data.oMf[idx].translation
                    JX[j] = np.array(pin.getFrameJacobian(mdl, data, idx, LOCAL_WORLD_ALIGNED)).reshape(6, n)[:3]
        else:
            X, JX = np.zeros((0, 3)), np.zeros((0, 3, n))
        nrm = self.obj.normals(p) if normals else np.zeros_like(p)
        return _Kin(q=np.array(q), p=p, J=J, X=X, JX=JX, normals=nrm)

    def kin(self, q: np.ndarray) -> _Kin:
        """Kinematics at q (cached for the last q)."""
        key = np.asarray(q, float).tobytes()
        if self._cache is None or self._cache[0] != key:
            self._cache = (key, self._kinematics(np.asarray(q, float)))
        return self._cache[1]

    def hessians(self, q: np.ndarray) -> np.ndarray:
        """dJ_i / dq_k of every contact point, H[i, a, j, k], shape (k, 6, n, n), ``LOCAL_WORLD_ALIGNED``."""
        mdl, data, n = self.model, self.data, self.n
        pin.computeJointJacobians(mdl, data, q)
        pin.computeJointKinematicHessians(mdl, data, q)
        order = _hessian_order()
        out = np.empty((len(self.fids), 6, n, n))
        for i, (jid, M) in enumerate(zip(self.jids, self.placements, strict=True)):
            raw = np.array(pin.getFrameKinematicHessian(mdl, data, jid, M, LOCAL_WORLD_ALIGNED))
            out[i] = raw.reshape(-1, order="C").reshape((6, n, n), order=order)  # type: ignore[call-overload]
        self._cache = None  # the data now hold q's kinematics; the cache key stays valid but be safe
        return out

    def contact_kinematics_many(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Contact Jacobians (N, k, 6, n), points (N, k, 3) and normals (N, k, 3) at postures Q (N, n)."""
        N = Q.shape[0]
        k = len(self.fids)
        J = np.empty((N, k, 6, self.n))
        P = np.empty((N, k, 3))
        for a in range(N):
            kin = self._kinematics(Q[a], chain=False, normals=False)
            J[a], P[a] = kin.J, kin.p
        return J, P, self.obj.normals(P)

    def positions_many(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Contact points (N, k, 3) and finger chain points (N, P, 3) [m], world frame, at postures Q (N, n).

        Forward kinematics only (no Jacobians).
        """
        mdl, data = self.model, self.data
        P = np.empty((Q.shape[0], len(self.fids), 3))
        X = np.empty((Q.shape[0], len(self.point_specs), 3))
        for a in range(Q.shape[0]):
            pin.framesForwardKinematics(mdl, data, Q[a])
            for i, (fid, off) in enumerate(zip(self.fids, self.offsets, strict=True)):
                P[a, i] = data.oMf[fid].act(off)
            for j, (kind, idx, _) in enumerate(self.point_specs):
                X[a, j] = data.oMi[idx].translation if kind == "joint" else data.oMf[idx].translation
        return P, X

    # ------------------------------------------------------------ the metric
    def values_at(self, J: np.ndarray, p: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """M along the unique task axes at N postures (N, m_u), and where the assembly took its fast path (N,)."""
        asm = assemble(J, p - self.p_ref, normals, model=self.kmodel, coupling=self.coupling, metrics=(self.metric,))
        batch = asm[self.metric]
        self.evaluations += len(batch)
        return np.atleast_2d(batch.values(self.axes)), np.asarray(batch.batched)

    def objective(self, values: np.ndarray) -> np.ndarray:
        """F over the last axis of M values (..., m_u): min or weighted mean over the directions."""
        if self.problem.objective == "min":
            return np.min(values, axis=-1)
        return values @ self.weights

    def gradient(self, kin: _Kin, values: np.ndarray, fast: bool) -> np.ndarray:
        """dM_j / dq (m_u, n): exact on the fast path, central differences in one assembly otherwise."""
        if fast:
            H = self.hessians(kin.q)
            return metric_gradient(
                self.metric,
                self.kmodel,
                self.coupling,
                kin.J,
                H,
                kin.p - self.p_ref,
                kin.normals,
                self._normal_derivatives(kin),
                self.axes,
                values,
            )
        n = self.n
        Q = np.concatenate([kin.q + FD_STEP_Q * np.eye(n), kin.q - FD_STEP_Q * np.eye(n)])
        J, P, N = self.contact_kinematics_many(Q)
        v, _ = self.values_at(J, P, N)
        return ((v[:n] - v[n:]) / (2 * FD_STEP_Q)).T

    def _normal_derivatives(self, kin: _Kin) -> np.ndarray:
        """dn_i / dq_k (n, k, 3): sphere exact, (I - n n^T) / |c - C| J_iv; other shapes by differences."""
        Jv = kin.J[:, :3, :]  # (k, 3, n)
        if self.obj.shape == "sphere":
            d = np.linalg.norm(kin.p - self.obj.position, axis=1)
            P = np.eye(3) - np.einsum("ki,kj->kij", kin.normals, kin.normals)
            return np.moveaxis(np.einsum("kij,kjn->kin", P / d[:, None, None], Jv), -1, 0)
        h = 1e-6
        step = np.moveaxis(Jv, -1, 0) * h  # (n, k, 3)
        return (self.obj.normals(kin.p + step) - self.obj.normals(kin.p - step)) / (2 * h)

    # ------------------------------------------------------------ constraints (values, Jacobians in q)
    def surface(self, kin: _Kin) -> tuple[np.ndarray, np.ndarray]:
        """sdf(c_i) / L = 0: values (k,), Jacobian (k, n) = n_i^T J_iv / L."""
        sd = np.asarray(self.obj.signed_distance(kin.p)) / self.L
        grad = np.einsum("ki,kin->kn", kin.normals, kin.J[:, :3, :]) / self.L
        return sd, grad

    def regions(self, kin: _Kin) -> tuple[np.ndarray, np.ndarray]:
        """Azimuth and elevation bounds of the restricted regions [rad] (>= 0 inside)."""
        vals, grads = [], []
        R = self.obj.rotation
        for i, kind, lo, hi in self.region_rows:
            d = R.T @ (kin.p[i] - self.obj.position)
            x, y, z = d
            rho2 = x * x + y * y
            rho = math.sqrt(rho2)
            Jv = kin.J[i, :3, :]
            if kind == 0:
                mid, half = lo, hi
                delta = (math.atan2(y, x) - mid + math.pi) % (2 * math.pi) - math.pi
                g = (R @ np.array([-y, x, 0.0]) / max(rho2, 1e-30)) @ Jv
                vals += [half - delta, half + delta]
                grads += [-g, g]
            else:
                el = math.atan2(z, rho)
                r2 = rho2 + z * z
                g = (R @ (np.array([-x * z / max(rho, 1e-15), -y * z / max(rho, 1e-15), rho]) / r2)) @ Jv
                vals += [el - lo, hi - el]
                grads += [g, -g]
        return np.array(vals), np.array(grads).reshape(-1, self.n)

    def object_clearance(
        self, kin: _Kin, gradient: bool = True, all_segments: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """Link segments against the object (see the module docstring), >= 0 when satisfied, lengths / L."""
        tol = self.problem.constraints.penetration_tolerance
        vals, grads = [], []
        for s in self.object_segments:
            a, b = self.segments[s]
            end = [(pt, other) for pt, other in ((a, b), (b, a)) if pt in self.contact_at_point]
            if not end and self.geometry and not all_segments:
                continue  # the link's collision geometry holds its centre line: geometry_constraints()
            if end:
                pt, other = end[0]
                i = self.contact_at_point[pt]
                n_i = kin.normals[i]
                d = kin.X[other] - kin.X[pt]
                vals.append(float(n_i @ d) / self.L)
                if gradient:
                    dn = self._normal_derivative_one(kin, i)  # (3, n)
                    grads.append((d @ dn + n_i @ (kin.JX[other] - kin.JX[pt])) / self.L)
                continue
            xa, xb = kin.X[a], kin.X[b]
            if self.obj.shape == "sphere":
                dist, t, u = _point_segment(xa, xb, self.obj.position)
                vals.append((float(dist) - self.obj.radius + tol) / self.L)
                if gradient:
                    grads.append(u @ ((1 - t) * kin.JX[a] + t * kin.JX[b]) / self.L)
            else:
                length = float(np.linalg.norm(xb - xa))
                ts = np.linspace(0.0, 1.0, int(max(2, math.ceil(length / SEGMENT_SPACING) + 1)))
                samples = xa + np.outer(ts, xb - xa)
                sd = np.asarray(self.obj.signed_distance(samples))
                j = int(np.argmin(sd))
                vals.append((float(sd[j]) + tol) / self.L)
                if gradient:
                    nrm = self.obj.normals(samples[j])
                    t = ts[j]
                    grads.append(nrm @ ((1 - t) * kin.JX[a] + t * kin.JX[b]) / self.L)
        return np.array(vals), np.array(grads).reshape(-1, self.n)

    def _normal_derivative_one(self, kin: _Kin, i: int) -> np.ndarray:
        Jv = kin.J[i, :3, :]
        n_i = kin.normals[i]
        if self.obj.shape == "sphere":
            d = float(np.linalg.norm(kin.p[i] - self.obj.position))
            return (np.eye(3) - np.outer(n_i, n_i)) @ Jv / d
        h = 1e-6
        steps = Jv.T * h  # (n, 3)
        return ((self.obj.normals(kin.p[i] + steps) - self.obj.normals(kin.p[i] - steps)) / (2 * h)).T

    def finger_distances(self, kin: _Kin, gradient: bool = True, always: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(distance - 2 link radius) / L of every segment pair of different fingers, and its Jacobian.

        Without collision geometry only, unless ``always`` (with it, :meth:`geometry_constraints` measures the
        fingers' real shapes).
        """
        if not len(self.pairs) or (self.geometry and not always):
            return np.zeros(0), np.zeros((0, self.n))
        seg = self.segments
        s1, s2 = self.pairs[:, 0], self.pairs[:, 1]
        a1, b1 = seg[s1, 0], seg[s1, 1]
        a2, b2 = seg[s2, 0], seg[s2, 1]
        X = kin.X
        dist, s, t, u = _segment_segment(X[a1], X[b1], X[a2], X[b2])
        vals = (dist - 2.0 * self.problem.constraints.link_radius) / self.L
        if not gradient:
            return vals, np.zeros((0, self.n))
        JX = kin.JX
        Jc = (
            (1 - s)[:, None, None] * JX[a1]
            + s[:, None, None] * JX[b1]
            - (1 - t)[:, None, None] * JX[a2]
            - t[:, None, None] * JX[b2]
        )
        return vals, np.einsum("pi,pin->pn", u, Jc) / self.L

    def finger_distance_report(self, kin: _Kin) -> tuple[float | None, str]:
        """Smallest centre-line distance minus 2 link radii [m] over finger pairs, and where."""
        if not len(self.pairs):
            return None, ""
        vals, _ = self.finger_distances(kin, gradient=False, always=True)
        j = int(np.argmin(vals))
        s1, s2 = self.pairs[j]
        names = [
            f"{self.point_specs[a][2]} -> {self.point_specs[b][2]}" for a, b in (self.segments[s1], self.segments[s2])
        ]
        return float(vals[j]) * self.L, f"segments {names[0]} and {names[1]}"

    def geometry_constraints(self, kin: _Kin, gradient: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """The hand's collision geometry (coal, :mod:`dexmanip.geometry_collision`), >= 0 when satisfied, / L.

        Every finger shape against the object, (d + penetration_tolerance) / L, touching pads excused, and with
        ``finger_collisions`` every pair of shapes of different fingers, d / L; d the signed distance [m]. Its
        gradient by the envelope theorem: n . (J_v(p_a) - J_v(p_b)) with p_a, p_b the witness points (each
        moving with its link; the object does not move) and n = sign(d) (p_a - p_b) / |p_a - p_b| (the object's
        normal when the shapes touch). A pair coal fails to measure (EPA can return -DBL_MAX for an overlap, or
        NaN witness points) counts as -L (violated) with no gradient. Empty without collision geometry.
        """
        if not self.geometry:
            return np.zeros(0), np.zeros((0, self.n))
        c = self.problem.constraints
        conf = self.hand.configuration(kin.q)
        rep = self.checker.report(
            conf, contact_links=self.links, contact_points_world=kin.p, finger_pairs=None if c.finger_collisions else ()
        )
        pairs = list(rep.finger_object) + list(rep.finger_finger)
        n_obj = len(rep.finger_object)
        dist = np.array([d.distance for d in pairs])
        pa = np.stack([d.p_world_a for d in pairs]) if pairs else np.zeros((0, 3))
        pb = np.stack([d.p_world_b for d in pairs]) if pairs else np.zeros((0, 3))
        # coal's EPA can return -DBL_MAX for an overlap, or NaN witness points: such a pair is not measured
        failed = ~np.isfinite(dist) | (np.abs(dist) > 1e3) | ~np.isfinite(pa).all(axis=1) | ~np.isfinite(pb).all(axis=1)
        pa, pb = np.where(failed[:, None], 0.0, pa), np.where(failed[:, None], 0.0, pb)
        dist = np.where(failed, -self.L, dist)
        vals = (dist + np.where(np.arange(len(pairs)) < n_obj, c.penetration_tolerance, 0.0)) / self.L
        if not gradient or not pairs:
            return vals, np.zeros((len(pairs), self.n))
        # one frame Jacobian per link, shifted to every witness point (v_p = v_o + w x (p - o))
        names = sorted({d.link_a for d in pairs} | {d.link_b for d in pairs[n_obj:]})
        frames = {name: (conf.jacobian(name), conf.position(name)) for name in names}
        Ja = np.stack([frames[d.link_a][0] for d in pairs])
        oa = np.stack([frames[d.link_a][1] for d in pairs])
        J = shift_jacobian(Ja, pa - oa)[:, :3, :]
        if len(pairs) > n_obj:
            other = pairs[n_obj:]
            Jb = np.stack([frames[d.link_b][0] for d in other])
            ob = np.stack([frames[d.link_b][1] for d in other])
            J[n_obj:] -= shift_jacobian(Jb, pb[n_obj:] - ob)[:, :3, :]
        diff = pa - pb
        norm = np.linalg.norm(diff, axis=1)
        u = np.where(dist[:, None] < 0, -1.0, 1.0) * diff / np.where(norm > 1e-12, norm, 1.0)[:, None]
        touching = (norm <= 1e-12) & ~failed  # shapes in contact: the object's normal, or no direction between fingers
        if touching.any():
            at = np.flatnonzero(touching)
            u[at] = np.where((at < n_obj)[:, None], self.obj.normals(pb[at]), 0.0)
        u[failed] = 0.0  # no distance, no direction: the violation stays until another constraint moves it
        return vals, np.einsum("pi,pin->pn", u, J) / self.L

    # ------------------------------------------------------------ stability
    def wrenches(self, p: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """Primitive wrenches (k m, 6) of contacts at p (k, 3) (:func:`dexmanip.quality.primitive_wrenches`)."""
        c = self.problem.constraints
        return primitive_wrenches(
            p, normals, self.p_ref, friction=c.friction, cone_edges=c.cone_edges, torque_length=self.L
        )

    def stability(self, kin: _Kin, gradient: bool = True, hull: Any = None) -> tuple[float, np.ndarray, Any]:
        """The smallest facet offset g of conv(W) (epsilon when positive), dg/dq (n,) and the hull (reuse).

        ``hull``: the (W, ConvexHull) of this posture from an earlier call, to compute only the gradient.
        """
        from scipy.spatial import ConvexHull, QhullError

        if hull is None:
            W = self.wrenches(kin.p, kin.normals)
            try:
                hull = (W, ConvexHull(W))
            except (QhullError, ValueError):
                hull = (W, None)
        W, ch = hull
        if ch is None:
            return float(epsilon_quality(W)), np.zeros(self.n), hull
        d = -ch.equations[:, -1]
        a = ch.equations[:, :-1]
        g = float(d.min())
        if not gradient:
            return g, np.zeros(self.n), hull
        # the facet planes at the minimum (coplanar simplices of qhull's triangulation are one plane), each
        # plane's derivative averaged over its simplices, and the tied planes averaged
        tied = np.flatnonzero(d <= g + STABILITY_TIE)
        planes, which = np.unique(np.round(ch.equations[tied], 9), axis=0, return_inverse=True)
        which = which.reshape(-1)
        per_plane = np.bincount(which, minlength=len(planes)).astype(float)
        w = 1.0 / (per_plane[which] * len(planes))
        simp = ch.simplices[tied]  # (F, 6)
        V = W[simp]  # (F, 6 vertices, 6)
        rhs = d[tied, None] * a[tied]  # (F, 6)
        beta = (np.linalg.pinv(np.swapaxes(V, 1, 2)) @ rhs[..., None])[..., 0]  # V^T beta = d a (least squares)
        G_W = np.zeros_like(W)
        np.add.at(G_W, simp.reshape(-1), (w[:, None, None] * beta[..., None] * a[tied, None, :]).reshape(-1, 6))
        # dW / dc_i by central differences of the wrench formula (one contact at a time), then times J_iv
        k = kin.p.shape[0]
        m = W.shape[0] // k
        grad = np.zeros(self.n)
        steps = _FD_STEP_P * np.eye(3)
        for i in range(k):
            rows = G_W[i * m : (i + 1) * m]
            if not np.any(rows):
                continue
            pts = np.concatenate([kin.p[i] + steps, kin.p[i] - steps])  # (6, 3)
            nrm = self.obj.normals(pts)
            dW = [self.wrenches(pts[j : j + 1], nrm[j : j + 1]) for j in range(6)]
            gp = np.array([float(np.sum(rows * (dW[ax] - dW[ax + 3]))) for ax in range(3)]) / (2 * _FD_STEP_P)
            grad += gp @ kin.J[i, :3, :]
        return g, grad, hull


def metric_gradient(
    metric: Metric,
    model: ContactModel,
    coupling: Coupling,
    J: np.ndarray,
    H: np.ndarray,
    r: np.ndarray,
    normals: np.ndarray,
    dnormals: np.ndarray,
    directions: np.ndarray,
    values: np.ndarray,
) -> np.ndarray:
    """Exact dM(p_j)/dq of one posture on the assembly's fast path, shape (m, n).

    With the constraint ``A q_dot = S u`` of :func:`~dexmanip.manipulability.assembly.metric_constraints`
    (A (c, n) of full row rank, S (c, d)) and K = (A A^T)^{-1}, Q = S^T K S and, for every joint k,

        dQ_k = dS_k^T Y + Y^T dS_k - Y^T dA_k Z - Z^T dA_k^T Y,   Y = K S,  Z = A^T Y.

    dA_k and dS_k come from ``metric_constraints`` itself, which is linear in the Jacobians and affine in
    r: dA_k = A(dJ_k, r) + A(J, r + dr_k) - A(J, r), with dJ_k = H[..., k] (the contact points' kinematic
    Hessians, ``LOCAL_WORLD_ALIGNED``) and dr_k = J_v[:, k] (r_i moves with its contact point); the soft
    finger's normal rows by central differences along dn_k. The metric's reduction follows
    :func:`~dexmanip.manipulability.assembly.finish`: paper C = Q; pure the block C = Q_kk (k: v, or w for the
    angular metric); free the Schur complement, dC = dQ_kk - dQ_ko X - X^T dQ_ok + X^T dQ_oo X with
    X = Q_oo^{-1} Q_ok; force the dual C_f = C^{-1}, dC_f = -C_f dC C_f. Finally M = 1 / (p^T C p) gives
    dM = -M^2 p^T dC p.

    Parameters
    ----------
    metric, model, coupling
        The metric, contact model and coupling.
    J
        Contact-point Jacobians (k, 6, n), ``LOCAL_WORLD_ALIGNED``.
    H
        Their derivatives H[i, a, j, l] = dJ_i[a, j] / dq_l, (k, 6, n, n).
    r
        From the reference point to the contacts [m], (k, 3), world axes.
    normals, dnormals
        Outward normals (k, 3) and their derivatives dn_i / dq_l as (n, k, 3).
    directions
        Unit directions p_j (m, 3).
    values
        M(p_j) at the posture (m,), as the assembly computed them.
    """
    n = J.shape[-1]
    mc = metric if model is ContactModel.PAPER else Metric.VELOCITY
    A, S = metric_constraints(mc, model, J, r, normals)
    S = np.asarray(S)
    dJ = np.moveaxis(H, -1, 0)  # (n, k, 6, n)
    rb = np.broadcast_to(r, (n, *r.shape))
    nb = np.broadcast_to(normals, (n, *normals.shape))
    Jb = np.broadcast_to(J, (n, *J.shape))
    dr = np.moveaxis(J[:, :3, :], -1, 0)  # (n, k, 3)
    A_J, _ = metric_constraints(mc, model, dJ, rb, nb)
    A_r, S_r = metric_constraints(mc, model, Jb, rb + dr, nb)
    dA = A_J + (A_r - A)
    dS = np.zeros((n, *S.shape)) if S_r.ndim == 2 else S_r - S
    if model is ContactModel.SOFT_FINGER:
        h = 1e-6
        A_p, S_p = metric_constraints(mc, model, Jb, rb, nb + h * dnormals)
        A_m, S_m = metric_constraints(mc, model, Jb, rb, nb - h * dnormals)
        dA = dA + (A_p - A_m) / (2 * h)
        dS = dS + (S_p - S_m) / (2 * h)
    Y = np.linalg.solve(A @ A.T, S)  # (c, d)
    Q = S.T @ Y
    Z = A.T @ Y  # (n, d)
    T1 = np.einsum("kcd,ce->kde", dS, Y)
    T2 = np.einsum("cd,kcn,ne->kde", Y, dA, Z)
    dQ = T1 + np.swapaxes(T1, 1, 2) - T2 - np.swapaxes(T2, 1, 2)
    if model is ContactModel.PAPER:
        C, dC = Q, dQ
    else:
        keep, other = (slice(3, 6), slice(0, 3)) if metric is Metric.ANGULAR else (slice(0, 3), slice(3, 6))
        C, dC = Q[keep, keep], dQ[:, keep, keep]
        if coupling is Coupling.FREE:
            X = np.linalg.solve(Q[other, other], Q[other, keep])
            C = C - Q[keep, other] @ X
            XT = X.T
            dC = dC - dQ[:, keep, other] @ X - XT @ dQ[:, other, keep] + XT @ dQ[:, other, other] @ X
    if metric is Metric.FORCE:
        Cf = np.linalg.inv(C)
        dC = -Cf @ dC @ Cf
    quad = np.einsum("ji,kil,jl->jk", directions, dC, directions)  # (m, n)
    return -(np.asarray(values)[:, None] ** 2) * quad


def task_values(problem: OptimizationProblem, q: np.ndarray) -> np.ndarray:
    """M(p_j) at joints q with each contact at its link point (not placed on the surface), (m,).

    Every direction of the problem, in order (through the one assembly).
    """
    ev = _Evaluator(problem)
    kin = ev.kin(np.asarray(q, float))
    vals, _ = ev.values_at(kin.J[None], kin.p[None], kin.normals[None])
    return _expand(ev, problem, vals[0])


def task_gradient(problem: OptimizationProblem, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """M(p_j) (m,) and dM(p_j)/dq (m, n) at joints q [rad], each contact at its link point.

    Exact (:func:`metric_gradient`, Pinocchio's kinematic Hessians) where the assembly takes its fast path;
    central differences (step ``FD_STEP_Q``) through one batched assembly elsewhere. Units: the metric's per
    radian.
    """
    ev = _Evaluator(problem)
    kin = ev.kin(np.asarray(q, float))
    vals, fast = ev.values_at(kin.J[None], kin.p[None], kin.normals[None])
    grad = ev.gradient(kin, vals[0], bool(fast[0]))
    rows = [int(np.argmax(np.abs(ev.axes @ d))) for d in problem.directions]
    return vals[0][rows], grad[rows]


def _expand(ev: _Evaluator, problem: OptimizationProblem, axis_values: np.ndarray) -> np.ndarray:
    """Values on the unique axes -> values on every direction of the problem."""
    out = np.empty(len(problem.directions))
    for j, d in enumerate(problem.directions):
        out[j] = axis_values[int(np.argmax(np.abs(ev.axes @ d)))]
    return out


# ---------------------------------------------------------------------- the local solve
class _Local:
    """One local solve's functions of x = q (or (q, s) in the epigraph form), cached per x."""

    def __init__(self, ev: _Evaluator, scale: float, epigraph: bool) -> None:
        self.ev = ev
        self.scale = scale
        self.epigraph = epigraph
        self.n = ev.n
        c = ev.problem.constraints
        self.stable = c.stable
        self.fingers = c.finger_collisions
        self._v: tuple[bytes, dict[str, Any]] | None = None
        self._g: tuple[bytes, dict[str, Any]] | None = None
        self.best_value = -math.inf
        self.best_q: np.ndarray | None = None

    def _q(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x[: self.n], dtype=float)

    def values(self, x: np.ndarray) -> dict[str, Any]:
        key = np.asarray(x, float).tobytes()
        if self._v is not None and self._v[0] == key:
            return self._v[1]
        ev = self.ev
        kin = ev._kinematics(self._q(x))
        m, fast = ev.values_at(kin.J[None], kin.p[None], kin.normals[None])
        out: dict[str, Any] = {"kin": kin, "m": m[0], "fast": bool(fast[0])}
        out["eq"] = ev.surface(kin)[0]
        ineq = [ev.regions(kin)[0], ev.object_clearance(kin, gradient=False)[0]]
        if self.fingers:
            ineq.append(ev.finger_distances(kin, gradient=False)[0])
        ineq.append(ev.geometry_constraints(kin, gradient=False)[0])
        if self.stable:
            g, _, out["hull"] = ev.stability(kin, gradient=False)
            ineq.append(np.array([(g - ev.problem.constraints.min_quality - FORCE_CLOSURE_MARGIN)]))
        plain = np.concatenate(ineq) if ineq else np.zeros(0)
        violation = max(float(np.max(np.abs(out["eq"]), initial=0.0)), -float(np.min(plain, initial=0.0)))
        value = float(ev.objective(m[0]))
        if violation <= _FEASIBLE and value > self.best_value:  # the best feasible iterate seen
            self.best_value, self.best_q = value, np.array(self._q(x))
        if self.epigraph:
            ineq.append(m[0] / self.scale - x[-1])
        out["ineq"] = np.concatenate(ineq) if ineq else np.zeros(0)
        out["violation"], out["value"] = violation, value
        self._v = (key, out)
        return out

    def gradients(self, x: np.ndarray) -> dict[str, Any]:
        key = np.asarray(x, float).tobytes()
        if self._g is not None and self._g[0] == key:
            return self._g[1]
        ev = self.ev
        v = self.values(x)
        kin = v["kin"]
        n = self.n
        nx = len(x)
        G = ev.gradient(kin, v["m"], v["fast"])  # (m_u, n)
        pad = (lambda M: np.hstack([M, np.zeros((M.shape[0], 1))])) if self.epigraph else (lambda M: M)
        out: dict[str, Any] = {"m": G}
        out["eq"] = pad(ev.surface(kin)[1])
        rows = [pad(ev.regions(kin)[1]), pad(ev.object_clearance(kin)[1])]
        if self.fingers:
            rows.append(pad(ev.finger_distances(kin)[1]))
        rows.append(pad(ev.geometry_constraints(kin)[1]))
        if self.stable:
            _, g, _ = ev.stability(kin, hull=v["hull"])
            rows.append(pad(g[None, :]))
        if self.epigraph:
            E = np.hstack([G / self.scale, -np.ones((G.shape[0], 1))])
            rows.append(E)
        out["ineq"] = np.vstack(rows) if rows else np.zeros((0, nx))
        assert out["ineq"].shape[1] == nx and out["eq"].shape[1] == nx and n <= nx
        self._g = (key, out)
        return out

    # scipy callbacks
    def fun(self, x: np.ndarray) -> float:
        if self.epigraph:
            return -float(x[-1])
        return -float(self.ev.objective(self.values(x)["m"])) / self.scale

    def jac(self, x: np.ndarray) -> np.ndarray:
        if self.epigraph:
            g = np.zeros(len(x))
            g[-1] = -1.0
            return g
        G = self.gradients(x)["m"]
        ev = self.ev
        if ev.problem.objective == "min":  # one axis (the epigraph handles several)
            return -G[0] / self.scale
        return -(ev.weights @ G) / self.scale


def _solve_local(ev: _Evaluator, q0: np.ndarray, scale: float) -> tuple[np.ndarray, Any]:
    """Run the local solver from q0 (objective divided by ``scale``); return the final q and scipy's result.

    The best feasible iterate seen is kept when the solver ends infeasible or below it, and a solve that
    fails (SLSQP's line search, iteration limit) is run once more from its best point, rescaled to its value.
    """
    q, res, value = _solve_once(ev, q0, scale)
    if not res.success and value > 0:
        q2, res2, value2 = _solve_once(ev, q, value)
        if value2 >= value:
            return q2, res2
    return q, res


def _solve_once(ev: _Evaluator, q0: np.ndarray, scale: float) -> tuple[np.ndarray, Any, float]:
    from scipy.optimize import minimize

    p = ev.problem
    epigraph = p.objective == "min" and len(ev.axes) > 1
    local = _Local(ev, scale, epigraph)
    lo, hi = ev.hand.lower_limits, ev.hand.upper_limits
    q0 = np.clip(q0, lo, hi)
    bounds = [
        (float(a) if np.isfinite(a) else None, float(b) if np.isfinite(b) else None)
        for a, b in zip(lo, hi, strict=True)
    ]
    x0 = q0
    if epigraph:
        m0 = local.values(q0)["m"]
        x0 = np.append(q0, float(np.min(m0)) / scale)
        bounds.append((None, None))
    cons: list[dict[str, Any]] = [
        {"type": "eq", "fun": lambda x: local.values(x)["eq"], "jac": lambda x: local.gradients(x)["eq"]}
    ]
    if len(local.values(x0)["ineq"]):
        cons.append(
            {"type": "ineq", "fun": lambda x: local.values(x)["ineq"], "jac": lambda x: local.gradients(x)["ineq"]}
        )
    s = p.search
    if s.method == "SLSQP":
        options: dict[str, Any] = {"maxiter": s.max_iterations, "ftol": s.ftol}
    else:
        options = {"maxiter": s.max_iterations, "gtol": s.ftol, "xtol": 1e-12, "verbose": 0}
    res = minimize(local.fun, x0, jac=local.jac, bounds=bounds, constraints=cons, method=s.method, options=options)
    q = np.clip(np.asarray(res.x[: ev.n], float), lo, hi)
    final = local.values(np.concatenate([q, res.x[ev.n :]]))
    value = final["value"] if final["violation"] <= _FEASIBLE else -math.inf
    if local.best_q is not None and local.best_value > value:
        q, value = local.best_q, local.best_value  # the solver ended infeasible or below an iterate it visited
    return q, res, value


# ---------------------------------------------------------------------- starts
@dataclass(frozen=True)
class _Start:
    origin: str
    q: np.ndarray
    value: float


def _violation(ev: _Evaluator, kin: _Kin) -> float:
    """Largest constraint violation at a posture (scaled by L; stability in units of epsilon), >= 0."""
    c = ev.problem.constraints
    worst = float(np.max(np.abs(ev.surface(kin)[0]), initial=0.0))
    for vals in (ev.regions(kin)[0], ev.object_clearance(kin, gradient=False)[0]):
        worst = max(worst, -float(np.min(vals, initial=0.0)))
    if c.finger_collisions:
        worst = max(worst, -float(np.min(ev.finger_distances(kin, gradient=False)[0], initial=0.0)))
    worst = max(worst, -float(np.min(ev.geometry_constraints(kin, gradient=False)[0], initial=0.0)))
    if c.stable:
        g, _, _ = ev.stability(kin, gradient=False)
        worst = max(worst, c.min_quality + FORCE_CLOSURE_MARGIN - g)
    return worst


class _Picker:
    """Greedy choice of diverse starts down a ranking.

    A candidate near a start taken or a candidate refused (every contact within ``min_separation_deg`` and
    every joint within as many radians) is skipped.
    """

    def __init__(self, ev: _Evaluator, count: int, taken: Sequence[tuple[np.ndarray, np.ndarray]] = ()) -> None:
        self.ev = ev
        self.count = count
        self.sep = math.radians(ev.problem.search.min_separation_deg)
        self.cos_sep = math.cos(self.sep)
        self.seen: list[tuple[np.ndarray, np.ndarray]] = list(taken)
        self.chosen: list[_Start] = []
        self.fallback: list[tuple[float, _Start]] = []
        self.checks = 0

    def directions(self, p_world: np.ndarray) -> np.ndarray:
        d = self.ev.obj.to_object(p_world)
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def near(self, dirs: np.ndarray, q: np.ndarray) -> bool:
        return any(
            np.all(np.einsum("ki,ki->k", dirs, d) > self.cos_sep) and np.max(np.abs(q - qq)) < self.sep
            for d, qq in self.seen
        )

    def full(self) -> bool:
        return len(self.chosen) >= self.count

    def offer(self, origin: str, q: np.ndarray, value: float) -> None:
        """Check a candidate (unless near one seen) and keep it if it violates nothing."""
        kin = self.ev._kinematics(q)
        dirs = self.directions(kin.p)
        if self.near(dirs, q):
            return
        self.checks += 1
        self.seen.append((dirs, np.array(q)))
        violation = _violation(self.ev, kin)
        start = _Start(origin, np.array(q), float(value))
        if violation <= 1e-4:
            self.chosen.append(start)
        else:
            self.fallback.append((violation, start))

    def result(self) -> list[_Start]:
        """The starts chosen, topped up with the least violating of the others."""
        extra = sorted(self.fallback, key=lambda t: (t[0], -t[1].value))
        return self.chosen + [st for _, st in extra[: max(0, self.count - len(self.chosen))]]


def _sampling_region(region: Region, samples: int) -> Region:
    if region.grid is None and region.samples is None:
        return replace(region, samples=samples)
    return region


def _coarse(
    problem: OptimizationProblem, ev: _Evaluator, progress: bool | None
) -> tuple[list[SweepResult], list[_Start]]:
    """The coarse sweeps (one per IK seed) and the starts chosen from their pooled combinations.

    Each sweep solves IK once per finger group and point tuple from its own IK start. The groups' solutions of
    every sweep are pooled (each group's pool ordered by the best candidate it appears in, cut so that the
    combinations stay within ``COARSE_COMBINATIONS``), and every combination of one entry per group is ranked
    in batches through the assembly: the constraint matrix is block-diagonal over groups, so the unreduced
    cost is the sum of the groups' costs (``constraint_cost``), reduced by ``finish`` (as in the sweep).
    """
    from ..manipulability.assembly import constraint_cost, finish

    p, s = problem, problem.search
    regions = {c.name: _sampling_region(p.regions[c.name], s.samples_per_contact) for c in p.contacts}
    rng = np.random.default_rng(s.seed)
    lo, hi = ev.hand.lower_limits, ev.hand.upper_limits
    lo_f, hi_f = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    pools: list[SweepResult] = []
    for k in range(s.ik_seeds):
        q_ik = ev._start_q() if k == 0 else rng.uniform(lo_f, hi_f)
        sweep = sweep_problem(
            replace(p.base, ik_start=q_ik),
            regions,
            name=p.name,
            metric=p.metric,
            task_directions=ev.axes,
            seed=s.seed + k,
            top_k=0,
            ik_restarts=s.ik_restarts,
            penetration_tolerance=p.constraints.penetration_tolerance + 1e-6,
            coupling=p.coupling,
            max_candidates=s.max_candidates,
            source=p.source,
        )
        pools.append(solve_sweep(sweep, progress=progress))
    if s.starts == 0:
        return pools, []

    # ---- each group's pool of IK solutions over all sweeps
    groups = contact_groups(ev.hand, p.contacts)
    idx_q = _groups(ev)
    entries: list[list[tuple[float, np.ndarray, np.ndarray]]] = [[] for _ in groups]
    for res in pools:
        ok = np.flatnonzero(res.status_code == 0)
        ev.evaluations += len(ok)
        if not len(ok):
            continue
        vals = ev.objective(res.task_values[ok])
        Qall = res.joint_configurations(ok)
        for g, members in enumerate(groups):
            keys = res.point_indices[ok][:, members]
            uniq, first, inv = np.unique(keys, axis=0, return_index=True, return_inverse=True)
            best = np.full(len(uniq), -np.inf)
            np.maximum.at(best, inv.reshape(-1), vals)
            for u in range(len(uniq)):
                pts = np.stack([res.problem.candidates[c][uniq[u, j]] for j, c in enumerate(members)])
                entries[g].append((float(best[u]), Qall[first[u]][idx_q[g]], pts))
    for g, pool in enumerate(_manifold_entries(ev, groups, idx_q, rng)):
        entries[g] += pool
    if any(not e for e in entries):
        return pools, []
    per_group = max(1, int(COARSE_COMBINATIONS ** (1.0 / len(groups))))
    entries = [sorted(e, key=lambda t: -t[0])[:per_group] for e in entries]

    # ---- each entry's cost block (its contacts' rows, its joints' columns)
    q_base = ev._start_q()
    blocks = []
    for g, members in enumerate(groups):
        Qg = np.tile(q_base, (len(entries[g]), 1))
        Qg[:, idx_q[g]] = np.stack([q for _, q, _ in entries[g]])
        J, P, N = ev.contact_kinematics_many(Qg)
        idx_v = idx_q[g]  # n_q == n_v (checked by optimization_problem): the same indices
        A, S = metric_constraints(p.metric, p.model, J[:, members], P[:, members] - ev.p_ref, N[:, members])
        A = A[:, :, idx_v]
        S = np.broadcast_to(S, (A.shape[0], *S.shape[-2:])) if S.ndim == 2 else S
        Qc, fast = constraint_cost(A, S)
        blocks.append((A, S, Qc, fast, Qg))
    shape = tuple(len(e) for e in entries)
    total = math.prod(shape)
    scores = np.empty(total)
    n_contacts = len(p.contacts)
    for start in range(0, total, _CHUNK):
        flat = np.arange(start, min(start + _CHUNK, total))
        gi = np.stack(np.unravel_index(flat, shape), axis=1)
        Qsum = sum(blocks[g][2][gi[:, g]] for g in range(len(groups)))
        fast = np.logical_and.reduce([blocks[g][3][gi[:, g]] for g in range(len(groups))])

        def stacked(i: int, gi: np.ndarray = gi) -> tuple[np.ndarray, np.ndarray]:
            rows: dict[int, tuple[np.ndarray, np.ndarray]] = {}
            for g, members in enumerate(groups):
                A_g, S_g = blocks[g][0][gi[i, g]], blocks[g][1][gi[i, g]]
                m_c = A_g.shape[0] // len(members)
                for j, c in enumerate(members):
                    A_c = np.zeros((m_c, ev.n))
                    A_c[:, idx_q[g]] = A_g[j * m_c : (j + 1) * m_c]
                    rows[c] = (A_c, S_g[j * m_c : (j + 1) * m_c])
            return np.vstack([rows[c][0] for c in range(n_contacts)]), np.vstack(
                [rows[c][1] for c in range(n_contacts)]
            )

        batch = finish(p.metric, p.model, p.coupling, np.asarray(Qsum), fast, stacked)
        scores[flat] = ev.objective(np.atleast_2d(batch.values(ev.axes)))
        ev.evaluations += len(flat)

    # ---- starts: half down the overall ranking, then each group's best distinct solutions in turn
    order = np.lexsort((np.arange(total), -scores))
    order = order[np.isfinite(scores[order])]
    picker = _Picker(ev, s.starts)

    def posture(flat: int) -> np.ndarray:
        gi = np.unravel_index(int(flat), shape)
        q = q_base.copy()
        for g in range(len(groups)):
            q[idx_q[g]] = blocks[g][4][gi[g]][idx_q[g]]
        return q

    head = max(1, s.starts // 3)
    for flat in order:
        if len(picker.chosen) >= head or picker.checks >= s.max_checks // 2:
            break
        picker.offer(f"coarse combination {int(flat)}", posture(flat), float(scores[flat]))
    # per group: its solutions by the best combination they appear in (that combination is their start);
    # each group in turn offers the one farthest in joint space from its solutions already started from
    # (among the better half), so that distinct branches and basins get a start
    gi_all = np.stack(np.unravel_index(order, shape))  # (G, n_ranked)
    sep = 2.0 * math.radians(s.min_separation_deg)
    queues, covered = [], []
    for g in range(len(groups)):
        _, first = np.unique(gi_all[g], return_index=True)
        first = np.sort(first)  # positions in `order`, best first
        queues.append(first[: max(1, (len(first) + 1) // 2)])
        covered.append([st.q[idx_q[g]] for st in picker.chosen])
    active = [True] * len(groups)
    while not picker.full() and picker.checks < s.max_checks and any(active):
        for g in range(len(groups)):
            if not active[g] or picker.full():
                continue
            qs = np.stack([entries[g][int(gi_all[g, at])][1] for at in queues[g]])
            if covered[g]:
                dmin = np.min(np.max(np.abs(qs[:, None, :] - np.stack(covered[g])[None]), axis=2), axis=1)
            else:
                dmin = np.full(len(qs), np.inf)
            j = int(np.argmax(dmin))  # ties: the first, i.e. the best ranked
            if dmin[j] < sep:
                active[g] = False
                continue
            covered[g].append(qs[j])
            at = int(order[queues[g][j]])
            picker.offer(f"coarse combination {at} (group {g})", posture(at), float(scores[at]))
    for flat in order:  # every group's solutions spread out: fill up down the overall ranking
        if picker.full() or picker.checks >= s.max_checks:
            break
        picker.offer(f"coarse combination {int(flat)}", posture(flat), float(scores[flat]))
    return pools, picker.result()


def _manifold_entries(
    ev: _Evaluator, groups: Sequence[Sequence[int]], idx_q: Sequence[np.ndarray], rng: np.random.Generator
) -> list[list[tuple[float, np.ndarray, np.ndarray]]]:
    """Per group, up to ``manifold_samples`` contact-manifold samples: (-inf, q_g, points in the object frame).

    Random postures of the group's joints (uniform within the limits, seeded) whose contact points lie within
    L / 2 of the surface and whose links are not deep in the object (the local constraints, 0.1 L slack) are
    projected onto the surface by IK from that posture (so its branch is kept), towards the surface point along
    the ray from the CoM (:func:`~dexmanip.studies.sweep.surface_points`); samples outside their regions,
    unreachable or with a link centre line in the object (:func:`~dexmanip.collision.finger_clearances`) are
    dropped. At most 60 postures are drawn per sample wanted.
    """
    p = ev.problem
    count = p.search.manifold_samples
    out: list[list[tuple[float, np.ndarray, np.ndarray]]] = [[] for _ in groups]
    if count == 0:
        return out
    hand, obj = ev.hand, ev.obj
    lo, hi = hand.lower_limits, hand.upper_limits
    lo_f, hi_f = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    q_base = ev._start_q()
    tol = p.constraints.penetration_tolerance + 1e-6
    for g, members in enumerate(groups):
        idx = idx_q[g]
        fingers = [f.name for f in hand.fingers if set(f.idx_q) & set(idx.tolist())]
        finger_ids = {i for i, f in enumerate(hand.fingers) if f.name in fingers}
        segs = [j for j, s in enumerate(ev.object_segments) if ev.segment_fingers[s] & finger_ids]
        tries = 60 * count
        Q = np.tile(q_base, (tries, 1))
        Q[:, idx] = rng.uniform(lo_f[idx], hi_f[idx], size=(tries, len(idx)))
        P, X = ev.positions_many(Q)
        sd = np.abs(np.asarray(obj.signed_distance(P[:, members])))
        for a in np.flatnonzero(np.max(sd, axis=1) < 0.5 * ev.L):
            if len(out[g]) >= count:
                break
            if segs:
                kin = _Kin(
                    Q[a], P[a], np.zeros((len(ev.fids), 6, ev.n)), X[a], np.zeros((0, 3, ev.n)), obj.normals(P[a])
                )
                if np.min(ev.object_clearance(kin, gradient=False, all_segments=True)[0][segs]) < -0.1:
                    continue
            pts = obj.to_object(P[a, members])
            az = np.arctan2(pts[:, 1], pts[:, 0])
            el = np.arctan2(pts[:, 2], np.hypot(pts[:, 0], pts[:, 1]))
            if not all(_in_region(p.regions[p.contacts[c].name], az[j], el[j]) for j, c in enumerate(members)):
                continue
            surf = surface_points(obj, az, el)
            targets = {p.contacts[c].link: obj.to_world(surf[j]) for j, c in enumerate(members)}
            points = {p.contacts[c].link: ev.offsets[c] for c in members}
            ik = solve_position_ik(
                hand, targets, Q[a], points=points, tolerance=p.base.ik_tolerance, restarts=0, raise_on_failure=False
            )
            if not ik.is_feasible():
                continue
            q = np.clip(ik.q, lo, hi)
            conf = hand.configuration(q)
            if any(fc.penetrates(tol) for fc in finger_clearances(conf, obj, fingers=fingers)):
                continue
            if ev.geometry:
                rep = ev.checker.report(
                    conf,
                    contact_links=[p.contacts[c].link for c in members],
                    contact_points_world=obj.to_world(surf),
                    fingers=fingers,
                    finger_pairs=(),
                    closest_only=True,
                )
                if rep.penetrates(tol):
                    continue
            out[g].append((-math.inf, q[idx], np.array(surf)))
    return out


def _in_region(region: Region, az: float, el: float) -> bool:
    """Whether (azimuth, elevation) [rad] lies in a region (degrees)."""
    a0, a1 = region.azimuth_deg
    e0, e1 = region.elevation_deg
    el_d = math.degrees(el)
    if not (e0 - 1e-9 <= el_d <= e1 + 1e-9):
        return False
    if a1 - a0 >= 360.0 - 1e-9:
        return True
    mid, half = (a0 + a1) / 2, (a1 - a0) / 2
    return abs((math.degrees(az) - mid + 180.0) % 360.0 - 180.0) <= half + 1e-9


def _groups(ev: _Evaluator) -> list[np.ndarray]:
    """The q indices of each group of contacts that share joints (a finger each, without a wrist)."""
    hand, mdl = ev.hand, ev.model
    out = []
    for members in contact_groups(hand, ev.problem.contacts):
        jids = {
            int(j)
            for c in members
            for j in mdl.supports[mdl.frames[ev.fids[c]].parentJoint]
            if j > 0 and mdl.nvs[j] > 0
        }
        out.append(np.array(sorted(int(mdl.idx_qs[j]) for j in jids), dtype=int))
    return out


def _recombine(
    ev: _Evaluator, optima: Sequence[tuple[np.ndarray, float]], solved: Sequence[np.ndarray], count: int
) -> list[_Start]:
    """Second-round starts: each group's joints taken from any first-round optimum, ranked in one assembly."""
    groups = _groups(ev)
    if count == 0 or len(groups) < 2 or len(optima) < 2:
        return []
    n_opt = len(optima)
    total = n_opt ** len(groups)
    rng = np.random.default_rng(ev.problem.search.seed)
    if total <= 20000:
        combos = np.array(list(itertools.product(range(n_opt), repeat=len(groups))), dtype=int)
    else:
        combos = rng.integers(0, n_opt, size=(20000, len(groups)))
    combos = combos[~np.all(combos == combos[:, :1], axis=1)]  # not one optimum itself
    if not len(combos):
        return []
    best = max(range(n_opt), key=lambda i: optima[i][1])
    Q = np.tile(optima[best][0], (len(combos), 1))
    for g, idx in enumerate(groups):
        Q[:, idx] = np.stack([optima[int(c)][0][idx] for c in combos[:, g]])
    J, P, N = ev.contact_kinematics_many(Q)
    values = ev.objective(ev.values_at(J, P, N)[0])
    picker = _Picker(ev, count)
    picker.seen = [(picker.directions(ev._kinematics(q, chain=False).p), np.array(q)) for q in solved]
    for i in np.lexsort((np.arange(len(values)), -values)):
        if picker.full() or picker.checks >= ev.problem.search.max_checks:
            break
        picker.offer("recombined " + "+".join(str(int(c)) for c in combos[i]), Q[i], float(values[i]))
    return picker.chosen


# ---------------------------------------------------------------------- final grasps
def _surface_grasp(problem: OptimizationProblem, ev: _Evaluator, q: np.ndarray, name: str) -> tuple[Grasp, float]:
    """The grasp at q with its contacts on the surface (and q polished by IK onto them); its IK residual."""
    obj, hand = problem.obj, problem.hand
    kin = ev._kinematics(q, chain=False)
    pts_obj = obj.to_object(kin.p)
    az = np.arctan2(pts_obj[:, 1], pts_obj[:, 0])
    el = np.arctan2(pts_obj[:, 2], np.hypot(pts_obj[:, 0], pts_obj[:, 1]))
    surf = surface_points(obj, az, el)  # (k, 3) object frame, exactly on the surface
    targets = {c.link: obj.to_world(sp) for c, sp in zip(problem.contacts, surf, strict=True)}
    points = {c.link: ev.offsets[i] for i, c in enumerate(problem.contacts)}
    before = float(np.max(np.linalg.norm(kin.p - obj.to_world(surf), axis=1)))
    q_out = np.array(q)
    if before > 0.0:
        ik = solve_position_ik(
            hand, targets, q, points=points, tolerance=problem.base.ik_tolerance, restarts=0, raise_on_failure=False
        )
        if ik.max_residual < before:
            q_out, before = np.array(ik.q), ik.max_residual
    q_out = np.clip(q_out, hand.lower_limits, hand.upper_limits)
    after = ev._kinematics(q_out, chain=False)
    residual = float(np.max(np.linalg.norm(after.p - obj.to_world(surf), axis=1)))
    contacts = [replace(c, p_object=np.array(sp)) for c, sp in zip(problem.contacts, surf, strict=True)]
    grasp = replace(problem.base, contacts=contacts, q=q_out, ik_start=None, name=name)
    return grasp, residual


def _report(problem: OptimizationProblem, ev: _Evaluator, placed: PlacedGrasp, ik_residual: float) -> ConstraintReport:
    """The constraint report of a placed grasp."""
    c = problem.constraints
    states = placed.contact_states
    P = np.stack([s.p_world for s in states])
    N = np.stack([s.normal_world for s in states])
    quality = grasp_quality(
        P,
        N,
        placed.p_world_reference(),
        friction=c.friction,
        cone_edges=c.cone_edges,
        torque_length=problem.torque_length,
    )
    worst = min(finger_clearances(placed.configuration, problem.obj), key=lambda fc: fc.clearance)
    kin = ev._kinematics(placed.q)
    ff, ff_where = ev.finger_distance_report(kin)
    q = placed.q
    lo, hi = problem.hand.lower_limits, problem.hand.upper_limits
    margins = np.minimum(q - lo, hi - q)
    j = int(np.argmin(margins))
    names = problem.hand._q_index_names()
    region = 0.0
    for cont, st in zip(problem.contacts, states, strict=True):
        reg = problem.regions[cont.name]
        az, el = _angles_deg(problem.obj.to_object(st.p_world))
        a0, a1 = reg.azimuth_deg
        if a1 - a0 < 360.0 - 1e-9:
            mid, half = (a0 + a1) / 2, (a1 - a0) / 2
            delta = (az - mid + 180.0) % 360.0 - 180.0
            region = max(region, abs(delta) - half)
        e0, e1 = reg.elevation_deg
        region = max(region, e0 - el, el - e1)
    # the collision report place() makes (compare's check), from this run's own checker
    geo = ev.checker.report(placed.configuration, contact_links=ev.links, contact_points_world=P)
    g_fo, g_ff = geo.min_finger_object(), geo.min_finger_finger()
    return ConstraintReport(
        geometry_method=str(geo.method),
        geometry_finger_object=None if g_fo is None else float(g_fo.distance),
        geometry_finger_object_where="" if g_fo is None else g_fo.describe(),
        geometry_finger_finger=None if g_ff is None else float(g_ff.distance),
        geometry_finger_finger_where="" if g_ff is None else g_ff.describe(),
        epsilon=float(quality.epsilon),
        force_closure=bool(quality.force_closure),
        finger_object_clearance=float(worst.clearance),
        finger_object=f"finger {worst.finger!r} segment {worst.segment[0]} -> {worst.segment[1]}",
        finger_finger_distance=ff,
        finger_finger=ff_where,
        ik_residual=ik_residual,
        surface_distance=float(max(abs(s.surface_distance) for s in states)),
        joint_limit_margin=float(margins[j]),
        joint_limit_joint=names[j],
        region_violation_deg=max(0.0, float(region)),
    )


def _placed_values(problem: OptimizationProblem, placed: Sequence[PlacedGrasp]) -> np.ndarray:
    """M(p_j) of placed grasps (N, m) in ONE assembly, exactly as :func:`dexmanip.analysis.analyze` has them."""
    J = np.stack([g.contact_jacobians() for g in placed])
    r = np.stack([np.stack([s.p_world for s in g.contact_states]) - g.p_world_reference() for g in placed])
    N = np.stack([np.stack([s.normal_world for s in g.contact_states]) for g in placed])
    asm = assemble(J, r, N, model=problem.model, coupling=problem.coupling, metrics=(problem.metric,))
    return np.atleast_2d(asm[problem.metric].values(problem.directions))


def _objective(problem: OptimizationProblem, values: np.ndarray) -> np.ndarray:
    if problem.objective == "min":
        return np.min(values, axis=-1)
    return np.mean(values, axis=-1)


# ---------------------------------------------------------------------- solving
def optimize(problem: OptimizationProblem, *, progress: bool | None = False) -> OptimizationResult:
    """Solve Problem 2: coarse seeded multi-start, local constrained refinement, checked final grasps.

    Parameters
    ----------
    problem
        The optimisation (:func:`optimization_problem`).
    progress
        tqdm progress bars on stderr: True, False, or None (only on a terminal).

    Returns
    -------
    OptimizationResult
        The best grasp (explicit joints), its value, the base grasp's value, every start, the constraint
        report. Same problem and seed, same numbers.
    """
    from tqdm import tqdm

    t0 = time.perf_counter()
    p = problem
    ev = _Evaluator(p)
    disable = None if progress is None else not progress

    # ---- the base grasp
    base_placed: PlacedGrasp | None
    try:
        base_placed = place(p.base)
    except DexmanipError:
        base_placed = None
    base_value = base_report = None
    if base_placed is not None:
        base_value = float(_objective(p, _placed_values(p, [base_placed]))[0])
        res = base_placed.ik.max_residual if base_placed.ik is not None else 0.0
        base_report = _report(p, ev, base_placed, res)

    # ---- coarse: the sweep's machinery, one sweep per IK seed
    coarse, chosen = _coarse(p, ev, progress)
    t1 = time.perf_counter()
    starts: list[_Start] = []
    if base_placed is not None:
        kin = ev._kinematics(base_placed.q)
        v, _ = ev.values_at(kin.J[None], kin.p[None], kin.normals[None])
        starts.append(_Start("base", base_placed.q, float(ev.objective(v[0]))))
    starts += chosen
    if not starts:
        raise ConfigurationError(
            f"optimisation {p.name!r}: no start: the base grasp cannot be placed and no coarse candidate is "
            "reachable without collision; widen the regions or raise samples_per_contact"
        )
    top = max((abs(st.value) for st in starts if math.isfinite(st.value) and st.value > 0), default=1.0)

    # ---- local refinement: round 1 from the starts, round 2 from recombined optima
    finals: list[tuple[Grasp, float, Any, bool, int, float]] = []
    bar = tqdm(
        total=len(starts) + p.search.recombinations, desc="optimize", unit="start", file=sys.stderr, disable=disable
    )

    def solve(st: _Start) -> None:
        ts = time.perf_counter()
        e0 = ev.evaluations
        try:
            scale = st.value if math.isfinite(st.value) and st.value > 1e-6 * top else top
            q, raw = _solve_local(ev, st.q, scale)
            converged = bool(raw.success)
        except (np.linalg.LinAlgError, ValueError, DexmanipError):
            q, raw, converged = np.array(st.q), None, False
        grasp, residual = _surface_grasp(p, ev, q, f"{p.name}_start{len(finals)}")
        finals.append((grasp, residual, raw, converged, ev.evaluations - e0, time.perf_counter() - ts))
        bar.update(1)

    for st in starts:
        solve(st)
    optima = []
    for grasp, *_ in finals:
        assert grasp.q is not None
        kin = ev._kinematics(grasp.q)
        value = float(ev.objective(ev.values_at(kin.J[None], kin.p[None], kin.normals[None])[0][0]))
        optima.append((np.array(grasp.q), value if _violation(ev, kin) <= 1e-4 else -math.inf))
    extra = _recombine(ev, optima, [st.q for st in starts] + [q for q, _ in optima], p.search.recombinations)
    for st in extra:
        solve(st)
    bar.close()
    starts += extra

    # ---- final grasps: placed, checked, evaluated in one assembly
    placed = [place(g) for g, *_ in finals]
    values = _placed_values(p, placed)
    ev.evaluations += len(placed)
    objective = _objective(p, values)
    results = []
    for idx, ((grasp, residual, raw, converged, n_eval, secs), pg) in enumerate(zip(finals, placed, strict=True)):
        rep = _report(p, ev, pg, residual)
        results.append(
            StartResult(
                index=idx,
                origin=starts[idx].origin,
                start_value=float(starts[idx].value),
                value=float(objective[idx]),
                status=rep.status(p.constraints),
                reason="; ".join(rep.violations(p.constraints)),
                converged=converged,
                grasp=grasp,
                report=rep,
                raw=raw,
                evaluations=n_eval,
                seconds=secs,
            )
        )
    feasible = [r for r in results if r.ok]
    best = max(feasible or results, key=lambda r: (r.value, -r.index))
    return OptimizationResult(
        problem=p,
        best=replace(best.grasp, name=f"{p.name}_best"),
        value=best.value,
        values=values[best.index],
        base_value=base_value,
        base_report=base_report,
        best_start=best.index,
        starts=tuple(results),
        report=best.report,
        evaluations=ev.evaluations,
        seconds=time.perf_counter() - t0,
        seconds_coarse=t1 - t0,
        coarse=tuple(coarse),
    )
