"""Problem 2: the hand posture and contact points that maximise directional manipulability along a task.

The problem. Given a base grasp (hand, object, which links touch, contact model, reference point A), a
metric M (velocity M_v [m^2], angular M_w [1] or force M_f [m^-2]) and task directions p_1..p_m (unit,
world frame), find the joints q [rad] that maximise

    F(q) = min_j M(p_j; q)     (``objective="min"``: the bottleneck along a path of directions)
    F(q) = mean_j M(p_j; q)    (``objective="mean"``)

where contact i is, world frame,

- on a link with a touching shape (a real hand's fingertip, :meth:`~dexmanip.hand.model.Hand.touch_shape`,
  and no ``Contact.offset``): a *rolling* contact, the shape's point closest to the object, c_i(q), and
  d_i(q) the shape's signed distance to the object (coal, the collision check's own shapes); the contact
  moves over the shape as q changes, as a real fingertip's does;
- else the point c_i(q) fixed in its link (``Contact.offset`` in the link frame, else the finger's pad point,
  else the link frame's origin: :func:`dexmanip.grasp.contact_offset`), with d_i(q) = sdf(c_i(q)),

subject to

- surface: d_i(q) = 0 (the object's signed distance is > 0 outside; a rolling contact's shape is then
  tangent to the object at c_i), and c_i inside its region (a patch of (azimuth, elevation) seen from the
  CoM, object frame; omitted: the whole surface);
- limits: q_lower <= q <= q_upper, and the hand's couplings and locks (q = q0 + B z) as linear equations;
- object: no shape of the hand enters the object deeper than ``penetration_tolerance``: one collision model,
  the hand's collision geometry (:mod:`dexmanip.geometry_collision`, coal; every shape, the touching tips
  included, measured as the collision check measures it) when it has some, else the link centre lines (the
  segments between consecutive joint origins of each finger and its tip, as in :mod:`dexmanip.collision`);
  and a link that ends at a fixed-point contact leaves it outwards;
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
   Each solve keeps its best feasible iterate, stops when it stalls (:mod:`~dexmanip.studies.optimize.local`)
   and a failed solve is run once more from its best point. A rolling contact's metric gradient and dc_i/dq
   are central differences (the contact point moves over its shape); a fixed point's are exact.
   Then ``recombinations`` second-round starts: the groups' joints recombined across the first round's
   optima (ranked in one batched assembly), which finds the combination of each finger's best basin.
3. Final: each optimum's contact points are put exactly on the surface (the surface point along the
   direction of c_i from the CoM, :func:`~dexmanip.studies.sweep.surface_points`), IK polishes q onto them,
   and the grasp is placed (:func:`dexmanip.grasp.place`) and checked: epsilon by
   :func:`dexmanip.quality.grasp_quality`, the placed grasp's collision report (what ``compare`` checks),
   link centre lines by :func:`dexmanip.collision.finger_clearances`, joint limits, IK residual, regions.
   The best grasp is the best start that passes every check; its value is evaluated with all starts' in
   one assembly, as :func:`dexmanip.analysis.analyze` evaluates it.

Along a known object path (``OptimizationProblem.trajectory``, :mod:`~dexmanip.studies.optimize.path`): the
optimiser chooses the start grasp (q_0 and the contacts at the first waypoint), and F is the min (or mean) over
the waypoints of M(t_k; q_k), t_k the path's tangent and q_k the posture :func:`dexmanip.trajectory.follow`
finds at waypoint k (the contacts fixed on the object and the links). A start whose path fails at a waypoint
is infeasible. The coarse stage ranks each finger group's candidates followed along the path
(:mod:`~.path_starts`), the local solve carries every waypoint's rows (:mod:`~.path_local`) and every result is
judged by following the path (:mod:`~.path_solve`); ``placement`` bounds let it move the workpiece and its path
relative to the palm.

Time budget: ``optimize(problem, max_seconds=S)`` (``dexmanip optimize --max-seconds S``) checks the time
before the coarse stage, before every local solve and at every iteration, skips what is left when it runs
out and returns the best feasible grasp found so far (``OptimizationResult.budget_exhausted``); S = 0 runs
no stage and returns the base grasp, checked.

Constraint functions of the local solve (each with its exact Jacobian, lengths divided by the object's
characteristic length L: the radius of a sphere or cylinder, half the longest edge of a box):

- a link segment [a, b] that ends at a contact T (its other end P): n_T . (P - T) >= 0, the segment leaves
  the contact into the outer half-space of the tangent plane, which keeps it out of a convex object;
- collision geometry: every shape against the object (a rolling contact's touching shape has its surface
  equation instead), (d + penetration_tolerance) / L >= 0, and every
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

from .constraints import FORCE_CLOSURE_MARGIN
from .functions import LocalFunctions, task_gradient, task_values
from .gradient import metric_gradient
from .path import PathOutcome, PathTask, Placement
from .problem import (
    OBJECTIVES,
    STABILITY,
    Constraints,
    OptimizationProblem,
    SearchSettings,
    characteristic_length,
    optimization_problem,
)
from .results import ConstraintReport, OptimizationResult, StartResult
from .solve import optimize

__all__ = [
    "FORCE_CLOSURE_MARGIN",
    "OBJECTIVES",
    "STABILITY",
    "ConstraintReport",
    "Constraints",
    "LocalFunctions",
    "OptimizationProblem",
    "OptimizationResult",
    "PathOutcome",
    "PathTask",
    "Placement",
    "SearchSettings",
    "StartResult",
    "characteristic_length",
    "metric_gradient",
    "optimization_problem",
    "optimize",
    "task_gradient",
    "task_values",
]
