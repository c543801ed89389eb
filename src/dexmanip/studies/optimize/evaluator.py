"""The functions of the local solve: the metric along the task axes, its gradient, every constraint.

One evaluator per problem (its own Pinocchio data and collision checker) gives, at joints q [rad], the
contact points c_i(q) and their Jacobians, M(p_j; q) through the one assembly
(:func:`~dexmanip.manipulability.assembly.assemble`), dM/dq (exact, :func:`metric_gradient`, where the
assembly takes its fast path; central differences of step ``FD_STEP_Q`` elsewhere) and every constraint of
the local solve with its exact Jacobian, lengths divided by L (see :mod:`dexmanip.studies.optimize`):
surface, regions, link segments against the object, finger segments apart, collision geometry, stability.
:func:`task_values`, :func:`task_gradient` and :class:`LocalFunctions` are its public entry points.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import pinocchio as pin

from ...collision import SEGMENT_SPACING
from ...errors import ConfigurationError
from ...grasp import contact_offset
from ...hand import LOCAL_WORLD_ALIGNED
from ...manipulability.assembly import assemble, metric_constraints, shift_jacobian, skew_batch
from ...quality import epsilon_quality, primitive_wrenches
from ...vocabulary import ContactModel, Coupling, Metric
from .problem import OptimizationProblem

__all__ = [
    "CONSTRAINT_FUNCTIONS",
    "FD_STEP_Q",
    "FORCE_CLOSURE_MARGIN",
    "STABILITY_TIE",
    "LocalFunctions",
    "metric_gradient",
    "task_gradient",
    "task_values",
]

#: The local solve asks for epsilon's surrogate >= min_quality + this margin (dimensionless), so that the
#: final grasp is strictly force closure for both the qhull and the LP test.
FORCE_CLOSURE_MARGIN = 1e-3
#: Facet offsets within this of the smallest count as tied (their gradients are averaged), units of epsilon.
STABILITY_TIE = 1e-9
#: Central-difference step in q [rad] where the metric takes the assembly's exact path.
FD_STEP_Q = 1e-6
_FD_STEP_P = 1e-7  # [m], wrench derivatives with respect to a contact point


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
        from ...geometry_collision import CollisionChecker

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
        """Link segments against the object (see :mod:`dexmanip.studies.optimize`), >= 0 when satisfied, lengths / L."""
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
        rep = self.checker.report(conf, finger_pairs=None if c.finger_collisions else ())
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


# ---------------------------------------------------------------------- constraint violation, checking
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


#: The constraint functions of the local solve that :meth:`LocalFunctions.constraint` evaluates, by name.
CONSTRAINT_FUNCTIONS = ("surface", "regions", "object", "fingers", "geometry", "stability")


class LocalFunctions:
    """The local solve's functions of one problem at any joints q [rad], for checking them.

    The evaluator the local solve uses (its own Pinocchio data and collision checker), with each contact at
    its link point c_i(q) (not placed on the surface): M(p_j; q) along every task direction of the problem,
    in order, through the one assembly; dM(p_j)/dq, exact or by central differences; and each constraint
    function of the local solve with its exact Jacobian in q (see :mod:`dexmanip.studies.optimize`).

    Parameters
    ----------
    problem
        The optimisation (:func:`~dexmanip.studies.optimize.optimization_problem`).
    """

    def __init__(self, problem: OptimizationProblem) -> None:
        self.problem = problem
        self._ev = _Evaluator(problem)
        self._rows = [int(np.argmax(np.abs(self._ev.axes @ d))) for d in problem.directions]

    @property
    def uses_geometry(self) -> bool:
        """True when the hand has collision geometry (it then replaces the link centre lines)."""
        return self._ev.geometry

    def values(self, q: np.ndarray) -> tuple[np.ndarray, bool]:
        """M(p_j) at q, shape (m,), and whether the assembly took its exact (fast) path there."""
        ev = self._ev
        kin = ev.kin(np.asarray(q, float))
        vals, fast = ev.values_at(kin.J[None], kin.p[None], kin.normals[None])
        return vals[0][self._rows], bool(fast[0])

    def gradient(self, q: np.ndarray, method: str = "auto") -> np.ndarray:
        """dM(p_j)/dq at q, shape (m, n), in the metric's units per radian.

        Parameters
        ----------
        q
            Joints [rad], (n,).
        method
            ``"exact"``: :func:`metric_gradient` with Pinocchio's kinematic Hessians (only where the assembly
            takes its fast path); ``"differences"``: central differences of step ``FD_STEP_Q`` in one batched
            assembly, (M(q + h e_k) - M(q - h e_k)) / 2h; ``"auto"``: exact where possible, as
            :func:`task_gradient` and the local solve.

        Raises
        ------
        ConfigurationError
            An unknown method, or ``"exact"`` where the assembly does not take its fast path.
        """
        if method not in ("auto", "exact", "differences"):
            raise ConfigurationError(f"method {method!r} unknown; expected auto, exact or differences")
        ev = self._ev
        kin = ev.kin(np.asarray(q, float))
        vals, fast = ev.values_at(kin.J[None], kin.p[None], kin.normals[None])
        if method == "exact" and not fast[0]:
            raise ConfigurationError("the exact gradient needs the assembly's fast path, which it does not take here")
        exact = bool(fast[0]) if method == "auto" else method == "exact"
        return ev.gradient(kin, vals[0], exact)[self._rows]

    def constraint(self, name: str, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One constraint function at q: its values (r,) and its Jacobian (r, n), lengths divided by L.

        Parameters
        ----------
        name
            One of :data:`CONSTRAINT_FUNCTIONS`: ``"surface"`` sdf(c_i) / L (= 0 on the surface);
            ``"regions"`` the azimuth and elevation bounds of the restricted regions [rad]; ``"object"``
            every moving link segment against the object (a segment ending at a contact: the half-space of
            its tangent plane; centre lines also where collision geometry replaces them in the local solve);
            ``"fingers"`` the centre-line distance minus 2 ``link_radius`` of every segment pair of different
            fingers (also with collision geometry); ``"geometry"`` the collision geometry's signed distances
            (empty without geometry); ``"stability"`` the smallest facet offset g of conv(W) (epsilon when
            positive), before the margin ``min_quality + FORCE_CLOSURE_MARGIN``. Each is >= 0 when satisfied.
        q
            Joints [rad], (n,).

        Raises
        ------
        ConfigurationError
            An unknown name.
        """
        ev = self._ev
        kin = ev._kinematics(np.asarray(q, float))
        if name == "surface":
            return ev.surface(kin)
        if name == "regions":
            return ev.regions(kin)
        if name == "object":
            return ev.object_clearance(kin, all_segments=True)
        if name == "fingers":
            return ev.finger_distances(kin, always=True)
        if name == "geometry":
            return ev.geometry_constraints(kin)
        if name == "stability":
            g, grad, _ = ev.stability(kin)
            return np.array([g]), grad[None, :]
        raise ConfigurationError(f"constraint {name!r} unknown; expected one of {', '.join(CONSTRAINT_FUNCTIONS)}")
