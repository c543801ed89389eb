"""The constraint functions of the local solve, each with its exact Jacobian in q, lengths divided by L.

Each function takes the problem's evaluator and the kinematics of one posture and returns values (r,)
(>= 0 when satisfied, = 0 for the surface) and their Jacobian (r, n) (see :mod:`dexmanip.studies.optimize`
for the formulas): the surface, the regions, link segments against the object, finger segments apart,
the collision geometry (coal, :mod:`dexmanip.geometry_collision`), stability; :func:`constraint_values`
lists all their values at a posture, and :func:`_violation` is the largest violation of them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...collision import SEGMENT_SPACING
from ...manipulability.assembly import shift_jacobian
from ...quality import epsilon_quality, primitive_wrenches
from .evaluator import _Evaluator, _Kin
from .segments import _point_segment, _segment_segment

__all__ = ["FORCE_CLOSURE_MARGIN", "STABILITY_TIE"]

#: The local solve asks for epsilon's surrogate >= min_quality + this margin (dimensionless), so that the
#: final grasp is strictly force closure for both the qhull and the LP test.
FORCE_CLOSURE_MARGIN = 1e-3
#: Facet offsets within this of the smallest count as tied (their gradients are averaged), units of epsilon.
STABILITY_TIE = 1e-9
_FD_STEP_P = 1e-7  # [m], wrench derivatives with respect to a contact point


def surface(ev: _Evaluator, kin: _Kin) -> tuple[np.ndarray, np.ndarray]:
    """Each contact on the surface, values (k,) = 0, and the Jacobian (k, n), lengths / L.

    A fixed point: sdf(c_i) / L, Jacobian n_i^T J_iv / L (n_i the outward normal at c_i). A rolling contact
    (:meth:`~dexmanip.studies.optimize.evaluator._Evaluator._touch_setup`): its touching shape's signed
    distance d_i / L (coal), Jacobian u_i^T J_iv / L by the envelope theorem (u_i the unit normal from the
    object to the shape, J_iv the linear Jacobian of the shape's closest point c_i fixed in its link).
    """
    sd = np.asarray(ev.obj.signed_distance(kin.p), dtype=float)
    normals = kin.normals
    if kin.d_shape is not None and kin.n_shape is not None:
        sd = np.where(ev.rolling, kin.d_shape, sd)
        normals = np.where(ev.rolling[:, None], kin.n_shape, normals)
    grad = np.einsum("ki,kin->kn", normals, kin.J[:, :3, :]) / ev.L
    return sd / ev.L, grad


def couplings(ev: _Evaluator, kin: _Kin) -> tuple[np.ndarray, np.ndarray]:
    """The hand's couplings and locks (q = q0 + B z), values N^T r(q) = 0 [rad] and the constant Jacobian N^T.

    r(q) = (q - q0) - B z(q) is :meth:`~dexmanip.hand.couplings.CouplingMap.residual`, the part of q - q0
    outside range(B), and N (n, n - n_z) an orthonormal basis of range(B)'s complement: n - n_z independent
    linear equations (empty for a hand without couplings).
    """
    N = ev.coupling_basis
    if N is None:
        return np.zeros(0), np.zeros((0, ev.n))
    return N.T @ ev.hand.coupling_map.residual(kin.q), N.T


def regions(ev: _Evaluator, kin: _Kin, gradient: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Azimuth and elevation bounds of the restricted regions [rad] (>= 0 inside), Jacobian through dc_i/dq."""
    vals, grads = [], []
    R = ev.obj.rotation
    JC = ev.point_jacobian(kin) if gradient and ev.region_rows else np.zeros((len(ev.fids), 3, ev.n))
    for i, kind, lo, hi in ev.region_rows:
        d = R.T @ (kin.p[i] - ev.obj.position)
        x, y, z = d
        rho2 = x * x + y * y
        rho = math.sqrt(rho2)
        Jv = JC[i]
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
    return np.array(vals), np.array(grads).reshape(-1, ev.n)


def object_clearance(
    ev: _Evaluator, kin: _Kin, gradient: bool = True, all_segments: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Link segments against the object (see :mod:`dexmanip.studies.optimize`), >= 0 when satisfied, lengths / L."""
    tol = ev.problem.constraints.penetration_tolerance
    vals, grads = [], []
    for s in ev.object_segments:
        a, b = ev.segments[s]
        end = [(pt, other) for pt, other in ((a, b), (b, a)) if pt in ev.contact_at_point]
        if not end and ev.geometry and not all_segments:
            continue  # the link's collision geometry holds its centre line: geometry_constraints()
        if end:
            pt, other = end[0]
            i = ev.contact_at_point[pt]
            n_i = kin.normals[i]
            d = kin.X[other] - kin.X[pt]
            vals.append(float(n_i @ d) / ev.L)
            if gradient:
                dn = _normal_derivative_one(ev, kin, i)  # (3, n)
                grads.append((d @ dn + n_i @ (kin.JX[other] - kin.JX[pt])) / ev.L)
            continue
        xa, xb = kin.X[a], kin.X[b]
        if ev.obj.shape == "sphere":
            dist, t, u = _point_segment(xa, xb, ev.obj.position)
            vals.append((float(dist) - ev.obj.radius + tol) / ev.L)
            if gradient:
                grads.append(u @ ((1 - t) * kin.JX[a] + t * kin.JX[b]) / ev.L)
        else:
            length = float(np.linalg.norm(xb - xa))
            ts = np.linspace(0.0, 1.0, int(max(2, math.ceil(length / SEGMENT_SPACING) + 1)))
            samples = xa + np.outer(ts, xb - xa)
            sd = np.asarray(ev.obj.signed_distance(samples))
            j = int(np.argmin(sd))
            vals.append((float(sd[j]) + tol) / ev.L)
            if gradient:
                nrm = ev.obj.normals(samples[j])
                t = ts[j]
                grads.append(nrm @ ((1 - t) * kin.JX[a] + t * kin.JX[b]) / ev.L)
    return np.array(vals), np.array(grads).reshape(-1, ev.n)


def _normal_derivative_one(ev: _Evaluator, kin: _Kin, i: int) -> np.ndarray:
    Jv = kin.J[i, :3, :]
    n_i = kin.normals[i]
    if ev.obj.shape == "sphere":
        d = float(np.linalg.norm(kin.p[i] - ev.obj.position))
        return (np.eye(3) - np.outer(n_i, n_i)) @ Jv / d
    h = 1e-6
    steps = Jv.T * h  # (n, 3)
    return ((ev.obj.normals(kin.p[i] + steps) - ev.obj.normals(kin.p[i] - steps)) / (2 * h)).T


def finger_distances(
    ev: _Evaluator, kin: _Kin, gradient: bool = True, always: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """(distance - 2 link radius) / L of every segment pair of different fingers, and its Jacobian.

    Without collision geometry only, unless ``always`` (with it, :meth:`geometry_constraints` measures the
    fingers' real shapes).
    """
    if not len(ev.pairs) or (ev.geometry and not always):
        return np.zeros(0), np.zeros((0, ev.n))
    seg = ev.segments
    s1, s2 = ev.pairs[:, 0], ev.pairs[:, 1]
    a1, b1 = seg[s1, 0], seg[s1, 1]
    a2, b2 = seg[s2, 0], seg[s2, 1]
    X = kin.X
    dist, s, t, u = _segment_segment(X[a1], X[b1], X[a2], X[b2])
    vals = (dist - 2.0 * ev.problem.constraints.link_radius) / ev.L
    if not gradient:
        return vals, np.zeros((0, ev.n))
    JX = kin.JX
    Jc = (
        (1 - s)[:, None, None] * JX[a1]
        + s[:, None, None] * JX[b1]
        - (1 - t)[:, None, None] * JX[a2]
        - t[:, None, None] * JX[b2]
    )
    return vals, np.einsum("pi,pin->pn", u, Jc) / ev.L


def finger_distance_report(ev: _Evaluator, kin: _Kin) -> tuple[float | None, str]:
    """Smallest centre-line distance minus 2 link radii [m] over finger pairs, and where."""
    if not len(ev.pairs):
        return None, ""
    vals, _ = finger_distances(ev, kin, gradient=False, always=True)
    j = int(np.argmin(vals))
    s1, s2 = ev.pairs[j]
    names = [f"{ev.point_specs[a][2]} -> {ev.point_specs[b][2]}" for a, b in (ev.segments[s1], ev.segments[s2])]
    return float(vals[j]) * ev.L, f"segments {names[0]} and {names[1]}"


def geometry_constraints(ev: _Evaluator, kin: _Kin, gradient: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The hand's collision geometry (coal, :mod:`dexmanip.geometry_collision`), >= 0 when satisfied, / L.

    Every shape of the hand against the object, (d + penetration_tolerance) / L (a rolling contact's touching
    shape is held at d = 0 by :func:`surface` instead: the same coal distance), and with
    ``finger_collisions`` every pair of shapes of different fingers, d / L; d the signed distance [m]. Its
    gradient by the envelope theorem: n . (J_v(p_a) - J_v(p_b)) with p_a, p_b the witness points (each
    moving with its link; the object does not move) and n = sign(d) (p_a - p_b) / |p_a - p_b| (the object's
    normal when the shapes touch). A pair coal fails to measure (EPA can return -DBL_MAX for an overlap, or
    NaN witness points) counts as -L (violated) with no gradient. Empty without collision geometry.
    """
    if not ev.geometry:
        return np.zeros(0), np.zeros((0, ev.n))
    c = ev.problem.constraints
    dist, pa, pb = ev.checker.signed_distances(kin.q, finger_pairs=c.finger_collisions)
    # a rolling contact's touching shape is held on the object by its surface equation (min over its pieces = 0)
    rows = ev.geo_object_rows if not c.finger_collisions else np.concatenate([ev.geo_object_rows, ev.geo_pair_rows])
    dist, pa, pb = dist[rows], pa[rows], pb[rows]
    n_obj = len(ev.geo_object_rows)
    # coal's EPA can return -DBL_MAX for an overlap, or NaN witness points: such a pair is not measured
    failed = ~np.isfinite(dist) | (np.abs(dist) > 1e3) | ~np.isfinite(pa).all(axis=1) | ~np.isfinite(pb).all(axis=1)
    pa, pb = np.where(failed[:, None], 0.0, pa), np.where(failed[:, None], 0.0, pb)
    dist = np.where(failed, -ev.L, dist)
    vals = (dist + np.where(np.arange(len(rows)) < n_obj, c.penetration_tolerance, 0.0)) / ev.L
    if not gradient or not len(rows):
        return vals, np.zeros((len(rows), ev.n))
    # one frame Jacobian per link (LOCAL_WORLD_ALIGNED), shifted to every witness point (v_p = v_o + w x (p - o))
    frames = ev.frame_jacobians(kin.q, ev.geo_links)
    shapes = ev.checker.pair_shapes
    Ja = np.stack([frames[shapes[r][2]][0] for r in rows])
    oa = np.stack([frames[shapes[r][2]][1] for r in rows])
    J = shift_jacobian(Ja, pa - oa)[:, :3, :]
    if len(rows) > n_obj:
        other = rows[n_obj:]
        Jb = np.stack([frames[shapes[r][3]][0] for r in other])
        ob = np.stack([frames[shapes[r][3]][1] for r in other])
        J[n_obj:] -= shift_jacobian(Jb, pb[n_obj:] - ob)[:, :3, :]
    diff = pa - pb
    norm = np.linalg.norm(diff, axis=1)
    u = np.where(dist[:, None] < 0, -1.0, 1.0) * diff / np.where(norm > 1e-12, norm, 1.0)[:, None]
    touching = (norm <= 1e-12) & ~failed  # shapes in contact: the object's normal, or no direction between fingers
    if touching.any():
        at = np.flatnonzero(touching)
        u[at] = np.where((at < n_obj)[:, None], ev.obj.normals(pb[at]), 0.0)
    u[failed] = 0.0  # no distance, no direction: the violation stays until another constraint moves it
    return vals, np.einsum("pi,pin->pn", u, J) / ev.L


# ---------------------------------------------------------------------- stability
def wrenches(ev: _Evaluator, p: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Primitive wrenches (k m, 6) of contacts at p (k, 3) (:func:`dexmanip.quality.primitive_wrenches`)."""
    c = ev.problem.constraints
    return primitive_wrenches(p, normals, ev.p_ref, friction=c.friction, cone_edges=c.cone_edges, torque_length=ev.L)


def stability(ev: _Evaluator, kin: _Kin, gradient: bool = True, hull: Any = None) -> tuple[float, np.ndarray, Any]:
    """The smallest facet offset g of conv(W) (epsilon when positive), dg/dq (n,) and the hull (reuse).

    ``hull``: the (W, ConvexHull) of this posture from an earlier call, to compute only the gradient.
    """
    from scipy.spatial import ConvexHull, QhullError

    if hull is None:
        W = wrenches(ev, kin.p, kin.normals)
        try:
            hull = (W, ConvexHull(W))
        except (QhullError, ValueError):
            hull = (W, None)
    W, ch = hull
    if ch is None:
        return float(epsilon_quality(W)), np.zeros(ev.n), hull
    d = -ch.equations[:, -1]
    a = ch.equations[:, :-1]
    g = float(d.min())
    if not gradient:
        return g, np.zeros(ev.n), hull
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
    # dW / dc_i by central differences of the wrench formula (each contact's rows depend on its own point
    # and normal alone: all 6 k perturbed points in one call), then times J_iv
    k = kin.p.shape[0]
    m = W.shape[0] // k
    steps = _FD_STEP_P * np.concatenate([np.eye(3), -np.eye(3)])  # (6, 3)
    pts = (kin.p[:, None, :] + steps[None]).reshape(-1, 3)  # (6 k, 3), contact-major
    dW = wrenches(ev, pts, ev.obj.normals(pts)).reshape(k, 6, m, 6)
    rows = G_W.reshape(k, 1, m, 6)
    gp = np.einsum("kamw,kamw->ka", rows, dW[:, :3] - dW[:, 3:]) / (2 * _FD_STEP_P)  # (k, 3)
    grad = np.einsum("ka,kan->n", gp, ev.point_jacobian(kin))
    return g, grad, hull


def constraint_values(ev: _Evaluator, kin: _Kin) -> tuple[np.ndarray, list[np.ndarray], tuple[float, Any] | None]:
    """Every constraint's values at a posture, without Jacobians (the local solve's and :func:`_violation`'s).

    Returns the equalities (surface, couplings; = 0 when satisfied), the inequality rows (regions, link
    segments against the object, finger distances when checked, collision geometry; >= 0 when satisfied)
    and, when stability is asked for, its smallest facet offset g (units of epsilon) with the hull.
    """
    c = ev.problem.constraints
    eq = np.concatenate([surface(ev, kin)[0], couplings(ev, kin)[0]])
    ineq = [regions(ev, kin, gradient=False)[0], object_clearance(ev, kin, gradient=False)[0]]
    if c.finger_collisions:
        ineq.append(finger_distances(ev, kin, gradient=False)[0])
    ineq.append(geometry_constraints(ev, kin, gradient=False)[0])
    if not c.stable:
        return eq, ineq, None
    g, _, hull = stability(ev, kin, gradient=False)
    return eq, ineq, (g, hull)


def _violation(ev: _Evaluator, kin: _Kin) -> float:
    """Largest constraint violation at a posture (scaled by L; stability in units of epsilon), >= 0."""
    c = ev.problem.constraints
    eq, ineq, stable = constraint_values(ev, kin)
    worst = max(float(np.max(np.abs(eq), initial=0.0)), -float(np.min(np.concatenate(ineq), initial=0.0)))
    if stable is not None:
        worst = max(worst, c.min_quality + FORCE_CLOSURE_MARGIN - stable[0])
    return worst
