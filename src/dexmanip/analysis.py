"""Grasp analysis: directional velocity, angular-velocity and force manipulability of a grasp.

Under the seed paper's model (``model="paper"``), with J_iCv, J_iCw from :mod:`dexmanip.grasp`:

- linear velocity:  A = [J_1Cv; ...; J_kCv], S = [I; ...; I] -> J_Cv = sum_i (J_iCv J_iCv^T)^{-1}
  (independent fingers), M_v(p) = 1 / (p^T J_Cv p) [m^2 per (rad/s)^2];
- angular velocity: A = [J_1Cw; ...], S = [I; ...]  -> J_Cw, M_w(k) [dimensionless];
- force: the dual of A = [J_1v; ...; J_kv], S = [I; ...] (each contact force adds to the resultant,
  G_if = I): J_Cf = [sum_i (J_iv J_iv^T)^{-1}]^{-1}, M_f(p) = 1 / (p^T J_Cf p) [m^-2 = N^2 per (N m)^2];
- the 6-D twist form of A = [J_1C; ...], S = [I_6; ...] is reported too.

Under a standard contact model (``hard_finger``, ``soft_finger``, ``complete``) the twist form is
Q = G (J J^T)^{-1} G^T (A = J, S = G^T). ``coupling="pure"`` (default) takes the linear-velocity metric for
pure translation (the slice w = 0: the linear block Q_vv) and the angular one for pure rotation about A;
``coupling="free"`` lets the other part move freely (projection: the Schur complement). The force metric is
in both cases the exact dual of the velocity metric (the force with free moment is dual to pure
translation; pure force to free rotation).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .directions import DirectionGrid, axis_angles, direction_grid
from .errors import ConfigurationError
from .formatting import json_matrix, json_number, json_vector, resolved_path
from .grasp import ContactState, Grasp, PlacedGrasp, place
from .manipulability import Ellipsoid, Extrema, Form, canonical_signs, extrema
from .manipulability.assembly import Assembly, assemble, constraint_rows, grasp_matrix, shift_jacobian
from .vocabulary import ContactModel, Coupling, Metric

if TYPE_CHECKING:
    from .quality import GraspQuality

#: Friction coefficient and pyramid edges of the grasp quality reported beside the metrics.
QUALITY_FRICTION = 0.5
QUALITY_CONE_EDGES = 8


@dataclass(frozen=True)
class MetricSummary:
    """One directional metric of a grasp: its form, exact optimum (Problem 1) and ellipsoid.

    ``extrema`` and ``ellipsoid`` are computed from the form on first use, once.
    """

    kind: Metric
    form: Form

    @cached_property
    def extrema(self) -> Extrema:
        """Problem 1 solved exactly: the best and worst axes (:func:`~dexmanip.manipulability.extrema`)."""
        return extrema(self.form)

    @cached_property
    def ellipsoid(self) -> Ellipsoid:
        """Principal axes and semi-axes of the metric's ellipsoid."""
        return self.form.ellipsoid()

    @property
    def units(self) -> str:
        """Units of the metric."""
        return self.kind.units

    @property
    def matrix(self) -> np.ndarray:
        """The 3 x 3 matrix of the metric (J_Cv, J_Cw or J_Cf): M(p) = 1 / (p^T matrix p) on R."""
        return self.form.cost_matrix

    def __call__(self, directions: np.ndarray) -> np.ndarray:
        """M along directions of shape (..., 3) (normalised first)."""
        return self.form.metric(directions)

    def to_dict(self) -> dict[str, object]:
        """Plain JSON-able summary (``"inf"`` stands for an unbounded value)."""
        ex = self.extrema
        a_max, b_max = axis_angles(ex.max_axis)
        a_min, b_min = axis_angles(ex.min_axis)
        el = self.ellipsoid
        return {
            "units": self.units,
            "description": self.kind.description,
            "max": json_number(ex.max),
            "max_axis": json_vector(ex.max_axis),
            "max_alpha_deg": a_max,
            "max_beta_deg": b_max,
            "max_axis_angles_deg": [[a_max, b_max], [a_max + 180.0, b_max]],
            "max_multiplicity": ex.max_multiplicity,
            "min": json_number(ex.min),
            "min_axis": json_vector(ex.min_axis),
            "min_alpha_deg": a_min,
            "min_beta_deg": b_min,
            "min_multiplicity": ex.min_multiplicity,
            "reachable_dim": ex.reachable_dim,
            "reachable_basis": json_matrix(self.form.basis.T),
            "ellipsoid": {
                "axes": json_matrix(el.axes.T),
                "semi_axes": [json_number(x) for x in el.semi_axes],
                "semi_axes_units": self.kind.semi_axis_units,
            },
            "volume": json_number(el.volume),
            "isotropy": json_number(el.isotropy),
            "min_semi_axis": json_number(el.min_semi_axis),
        }


@dataclass(frozen=True)
class GraspAnalysis:
    """Everything dexmanip computes about a grasp (frozen). ``to_dict()`` gives plain JSON-able data.

    Attributes
    ----------
    grasp
        The analysed grasp, placed (hand, object, contacts, posture).
    model
        Contact model used.
    coupling
        ``"pure"`` or ``"free"`` (standard models only; see the module docstring).
    p_world_reference
        The reference point A in the world frame [m].
    contact_jacobians
        J_i, shape (k, 6, n_z), ``LOCAL_WORLD_ALIGNED`` at each contact, in the hand's independent
        coordinates (n_z = n_v for a hand without couplings).
    velocity, angular, force
        The three directional metrics.
    twist
        The 6-D twist form at A ([v; w], cost per unit joint speed squared) of a standard model; None
        under the paper model (which has no single twist form).
    G, J, Q
        Grasp matrix (6 x c), stacked contact Jacobian (c x n_v) and twist form matrix
        G (J J^T)^{-1} G^T (6 x 6) of a standard model; None under the paper model.
    warnings
        Everything the user should know (contacts off the surface, unreachable directions, ...).
    """

    grasp: PlacedGrasp
    model: ContactModel
    coupling: Coupling
    p_world_reference: np.ndarray
    contact_jacobians: np.ndarray
    velocity: MetricSummary
    angular: MetricSummary
    force: MetricSummary
    twist: Form | None
    G: np.ndarray | None
    J: np.ndarray | None
    Q: np.ndarray | None
    warnings: tuple[str, ...]

    # ------------------------------------------------------------------ access
    @property
    def name(self) -> str:
        """Grasp name."""
        return self.grasp.name

    @property
    def q(self) -> np.ndarray:
        """Joint configuration [rad], shape (n_q,)."""
        return self.grasp.q

    @property
    def contacts(self) -> tuple[ContactState, ...]:
        """Contacts at the grasp's posture."""
        return self.grasp.contact_states

    @cached_property
    def quality(self) -> GraspQuality:
        """Grasp quality (:mod:`dexmanip.quality`): force closure and the Ferrari-Canny epsilon.

        Coulomb friction mu = 0.5, friction cones as pyramids of 8 edges (an inner approximation), unit normal
        force per contact, torques divided by the object's characteristic length (a sphere's radius), wrenches
        at the reference point; and the smallest singular value of the hard-finger grasp matrix.
        """
        from .quality import grasp_quality

        states = self.contacts
        return grasp_quality(
            np.stack([s.p_world for s in states]),
            np.stack([s.normal_world for s in states]),
            self.p_world_reference,
            friction=QUALITY_FRICTION,
            cone_edges=QUALITY_CONE_EDGES,
            torque_length=self.grasp.obj.characteristic_length,
        )

    @property
    def object_jacobians(self) -> np.ndarray:
        """J_iC = G_i^{-1} J_i, shape (k, 6, n_z): the twist at A of a body welded to each contact link."""
        r = np.stack([s.p_world for s in self.contacts]) - self.p_world_reference
        return shift_jacobian(self.contact_jacobians, -r)

    @property
    def J_Cv(self) -> np.ndarray:
        """Linear-velocity matrix (3 x 3) [m^-2]."""
        return self.velocity.matrix

    @property
    def J_Cw(self) -> np.ndarray:
        """Angular-velocity matrix (3 x 3) [dimensionless]."""
        return self.angular.matrix

    @property
    def J_Cf(self) -> np.ndarray:
        """Force matrix (3 x 3) [m^2]."""
        return self.force.matrix

    def summary(self, kind: Metric | str) -> MetricSummary:
        """The metric ``velocity``, ``angular`` or ``force``."""
        metric = Metric.parse(kind, "metric")
        return {Metric.VELOCITY: self.velocity, Metric.ANGULAR: self.angular, Metric.FORCE: self.force}[metric]

    def metric(self, kind: Metric | str, directions: np.ndarray) -> np.ndarray:
        """Directional metric ``kind`` along directions of shape (..., 3) (vectorised)."""
        return self.summary(kind)(directions)

    def surface(self, kind: Metric | str, grid: DirectionGrid | None = None) -> tuple[DirectionGrid, np.ndarray]:
        """M(alpha, beta) of ``kind`` on a grid (default: 2 deg, each direction once)."""
        grid = direction_grid() if grid is None else grid
        return grid, self.metric(kind, grid.directions)

    # ------------------------------------------------------------------ export
    def to_dict(self) -> dict[str, object]:
        """Plain JSON-able data: matrices, metrics, optima, joints, contacts, warnings."""
        g = self.grasp
        out: dict[str, object] = {
            "name": g.name,
            "hand": resolved_path(g.hand.source),
            "world_frame": "the hand model's world frame (for a fixed-base hand, its root link: the palm)",
            "model": str(self.model),
            "coupling": str(self.coupling) if self.model is not ContactModel.PAPER else None,
            "units": {"length": "m", "angle": "rad (deg where the key says so)", **{str(m): m.units for m in Metric}},
            "frame": "world = hand palm frame; twists [v; w], wrenches [f; m] at the reference point",
            "object": {
                "shape": g.obj.shape,
                "position": json_vector(g.obj.position),
                "rotation": json_matrix(g.obj.rotation),
                "radius": g.obj.radius,
                "size": None if g.obj.size is None else json_vector(g.obj.size),
                "length": g.obj.length,
            },
            "reference_point": json_vector(self.p_world_reference),
            "joints": g.joints_by_finger(),
            "q": json_vector(self.q),
            "contacts": [
                {
                    "name": s.contact.name,
                    "link": s.contact.link,
                    "point_object": json_vector(s.contact.p_object),
                    "position": json_vector(s.p_world),
                    "normal": json_vector(s.normal_world),
                    "surface_distance": s.surface_distance,
                    "ik_residual": s.ik_residual,
                }
                for s in self.contacts
            ],
            "J_Cv": json_matrix(self.J_Cv),
            "J_Cw": json_matrix(self.J_Cw),
            "J_Cf": json_matrix(self.J_Cf),
            "velocity": self.velocity.to_dict(),
            "angular": self.angular.to_dict(),
            "force": self.force.to_dict(),
            "twist_reachable_dim": None if self.twist is None else self.twist.reachable_dim,
            "twist_unconstrained_dim": None if self.twist is None else self.twist.free_dim,
            "quality": self.quality.to_dict(),
            "collision": self.grasp.collisions.to_dict(),
            "warnings": list(self.warnings),
        }
        if self.G is not None and self.J is not None and self.Q is not None:
            out["G"] = json_matrix(self.G)
            out["J"] = json_matrix(self.J)
            out["Q"] = json_matrix(self.Q)
        return out

    def __repr__(self) -> str:
        return (
            f"GraspAnalysis({self.name!r}, model={str(self.model)!r}, "
            f"M_v max={self.velocity.extrema.max:.4e} m^2, "
            f"M_w max={self.angular.extrema.max:.4g}, M_f max={self.force.extrema.max:.4g} m^-2)"
        )


def analyze(
    grasp: Grasp | PlacedGrasp,
    *,
    reference_point: str | Sequence[float] | np.ndarray | None = None,
    coupling: Coupling | str = Coupling.PURE,
) -> GraspAnalysis:
    """Analyse a grasp at its posture: the three directional metrics, Problem 1 and the ellipsoids.

    The metrics come from the one assembly, :func:`dexmanip.manipulability.assembly.assemble` (N = 1).

    Parameters
    ----------
    grasp
        The grasp; a :class:`~dexmanip.grasp.Grasp` is placed first (:func:`~dexmanip.grasp.place`).
    reference_point
        Override the grasp's reference point A: ``"com"`` or a point in the object frame [m].
    coupling
        ``"pure"`` or ``"free"``; standard contact models only (see the module docstring).
    """
    coupling = Coupling.parse(coupling, "coupling")  # type: ignore[assignment]
    if isinstance(grasp, Grasp):
        grasp = place(grasp)
    elif not isinstance(grasp, PlacedGrasp):
        hint = "; read a grasp file with dexmanip.load_grasp(path)" if isinstance(grasp, str | Path) else ""
        raise ConfigurationError(f"analyze takes a Grasp or a PlacedGrasp, got {type(grasp).__name__}{hint}")
    model = grasp.model
    p_ref = grasp.p_world_reference(reference_point)
    Js = grasp.contact_jacobians()
    r = grasp.p_world_contacts - p_ref
    normals = grasp.normals_world
    asm = assemble(Js, r, normals, model=model, coupling=coupling)
    warnings = list(grasp.warnings)
    G = J = Q = None
    twist = asm.twist_form(0)
    if model is not ContactModel.PAPER:
        G = grasp_matrix(r, normals, model)
        J = (constraint_rows(model, normals) @ Js).reshape(-1, Js.shape[-1])
        Q = twist.cost_matrix if twist is not None else None
    summaries = {}
    for kind in Metric:
        form = asm.metrics[kind].form(0)
        summaries[kind] = MetricSummary(kind=kind, form=form)
        if form.reachable_dim == 0:
            warnings.append(f"{kind.value} metric: no direction is reachable; M = 0 in every direction")
        elif form.reachable_dim < 3:
            warnings.append(
                f"{kind.value} metric: only a {form.reachable_dim}-D subspace of directions is reachable; "
                "every other direction has M = 0"
            )
        why = (
            "the hand resists {} with no torque"
            if kind is Metric.FORCE
            else "the contacts do not constrain the object along {}: M = inf, it moves with no joint motion"
        )
        if form.free_dim >= 3:  # every direction produced at no cost
            warnings.append(f"{kind.value} metric: unbounded in every direction ({why.format('any')})")
        elif form.free_dim > 0:  # directions produced at no cost: max M = inf
            axes = " and ".join("[" + ", ".join(f"{x:.4f}" for x in v) + "]" for v in canonical_signs(form.free.T))
            warnings.append(f"{kind.value} metric: unbounded along {axes} ({why.format('it')})")
    near = asm.near_singular(0)
    if near:
        worst = min(near.values())
        which = ", ".join(str(k.value) for k in near)
        warnings.append(
            f"near a kinematic singularity ({which} metric{'s' if len(near) > 1 else ''}): the constraint "
            f"Jacobian's smallest singular value is {worst:.1e} of its largest, so M along some direction is "
            f"about {worst**-2:.0e} times M along another; such values (the largest M) describe the "
            "singular posture, not a grasp to rely on"
        )
    if twist is not None and twist.reachable_dim < 6:
        warnings.append(
            f"the object's 6-D twist is reachable only in a {twist.reachable_dim}-D subspace under the {model} model"
        )
    if twist is not None and twist.free_dim:
        warnings.append(
            f"the contacts leave a {twist.free_dim}-D subspace of the object's twist unconstrained under the {model} "
            "model (e.g. the spin about the line through two hard-finger contacts): those motions need no joint motion"
        )
    return GraspAnalysis(
        grasp=grasp,
        model=model,
        coupling=coupling,
        p_world_reference=p_ref,
        contact_jacobians=Js,
        velocity=summaries[Metric.VELOCITY],
        angular=summaries[Metric.ANGULAR],
        force=summaries[Metric.FORCE],
        twist=twist,
        G=G,
        J=J,
        Q=Q,
        warnings=tuple(warnings),
    )


def contact_kinematics_many(
    grasp: PlacedGrasp, configurations: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Contact-point Jacobians, positions and object normals at N postures, contacts fixed on their links.

    Each contact stays at its point ``p_link`` of its link (where the placed grasp put it); the object and
    the reference point stay where they are. One Pinocchio pass per posture: ``computeJointJacobians``
    (joint placements ``oMi`` and the ``WORLD`` Jacobians ``data.J`` of every joint), read as a view. The
    rest is vectorised over postures: the contact point p = oMi (jMf p_link) of its parent joint i, and its
    ``LOCAL_WORLD_ALIGNED`` Jacobian J_p = [J_v - [p x] J_w; J_w] on the columns of the joints that
    support i (zero elsewhere), which is what ``getFrameJacobian`` gives at the point.

    Returns
    -------
    J, p_world, normals
        ``LOCAL_WORLD_ALIGNED`` Jacobians in the hand's independent coordinates (N, k, 6, n_z), contact
        positions (N, k, 3) [m] and the object's outward normals there (N, k, 3), world axes.
    """
    import pinocchio as pin

    hand = grasp.hand
    Q = np.asarray(configurations, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != hand.nq:
        raise ConfigurationError(f"configurations must have shape (N, {hand.nq}), got {Q.shape}")
    if not np.all(np.isfinite(Q)):
        raise ConfigurationError("configurations have non-finite entries")
    model, data = hand.model, hand.model.createData()
    frames = [model.frames[hand.frame_id(s.contact.link)] for s in grasp.contact_states]
    parents = [f.parentJoint for f in frames]
    # the contact point in its parent joint's frame (constant), and the joint columns that move it
    p_joint = np.stack([f.placement.act(s.p_link) for f, s in zip(frames, grasp.contact_states, strict=True)])
    support = np.zeros((len(frames), hand.nv), dtype=bool)
    for c, j in enumerate(parents):
        for a in model.supports[j]:
            if a > 0:
                support[c, model.joints[a].idx_v : model.joints[a].idx_v + model.joints[a].nv] = True
    N, k = Q.shape[0], len(frames)
    J_world = np.empty((N, 6, hand.nv))
    H = np.empty((N, k, 4, 4))
    oMi = data.oMi
    for i in range(N):
        pin.computeJointJacobians(model, data, Q[i])
        J_world[i] = data.J  # a view of Pinocchio's data: copied here
        for c, j in enumerate(parents):
            H[i, c] = oMi[j].homogeneous
    p_world = (H[:, :, :3, :3] @ p_joint[None, :, :, None])[..., 0] + H[:, :, :3, 3]
    J = shift_jacobian(J_world[:, None] * support[None, :, None, :], p_world)
    if hand.is_coupled:
        J = J @ hand.coupling_map.B
    return J, p_world, grasp.obj.normals(p_world)


def analyze_many(
    grasp: Grasp | PlacedGrasp,
    configurations: np.ndarray,
    *,
    metrics: Sequence[Metric | str] = (Metric.VELOCITY,),
    coupling: Coupling | str = Coupling.PURE,
    reference_point: str | Sequence[float] | np.ndarray | None = None,
) -> Assembly:
    """The metrics of a grasp at N postures at once (contacts fixed on their links): batched :func:`assemble`.

    Parameters
    ----------
    grasp
        The grasp (placed first if needed): its contacts, object, model and reference point.
    configurations
        Joint configurations (N, n_q) [rad].
    metrics
        Which metrics to compute.
    coupling
        ``pure`` or ``free`` (standard contact models).
    reference_point
        Override the grasp's reference point A (``"com"`` or a point in the object frame [m]).

    Returns
    -------
    Assembly
        ``result[Metric.VELOCITY]`` is a :class:`~dexmanip.manipulability.assembly.MetricBatch`: costs,
        Problem 1 at every posture (``maximum``, ``max_axis``, ...) and ``values(directions)``.
    """
    placed = place(grasp) if isinstance(grasp, Grasp) else grasp
    J, p_world, normals = contact_kinematics_many(placed, configurations)
    r = p_world - placed.p_world_reference(reference_point)
    return assemble(J, r, normals, model=placed.model, coupling=coupling, metrics=metrics)
