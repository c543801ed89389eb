"""The final grasps of a local solve: contacts put on the surface, IK polished, and the constraint report.

Shared by the single-instant solve (:mod:`~.solve`) and the solve along a path (:mod:`~.path_solve`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ...collision import finger_clearances
from ...grasp import Grasp, PlacedGrasp
from ...ik import solve_position_ik
from ...quality import grasp_quality
from ..sweep import surface_points
from .constraints import finger_distance_report
from .evaluator import _Evaluator
from .problem import OptimizationProblem
from .results import ConstraintReport, _angles_deg

__all__: list[str] = []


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
        # a rolling contact's shape is brought tangent at its target (IK on the shape's support point)
        normals = {c.link: obj.normals(targets[c.link]) for c, r in zip(problem.contacts, ev.rolling, strict=True) if r}
        ik = solve_position_ik(
            hand,
            targets,
            q,
            points=points,
            normals=normals,
            tolerance=problem.base.ik_tolerance,
            restarts=0,
            raise_on_failure=False,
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
    ff, ff_where = finger_distance_report(ev, kin)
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
    geo = ev.checker.report(placed.configuration)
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
