"""The evaluator of the local solve: kinematics, the metric along the task axes and its gradient.

One evaluator per problem (its own Pinocchio data and collision checker) gives, at joints q [rad], the
contact points c_i(q) and their Jacobians (``LOCAL_WORLD_ALIGNED``), M(p_j; q) through the one assembly
(:func:`~dexmanip.manipulability.assembly.assemble`) and dM/dq (exact, :func:`~.gradient.metric_gradient`,
where the assembly takes its fast path; central differences of step ``FD_STEP_Q`` elsewhere). The
constraint functions of the local solve are in :mod:`dexmanip.studies.optimize.constraints`.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ...grasp import contact_offset
from ...hand import LOCAL_WORLD_ALIGNED
from ...manipulability.assembly import assemble, skew_batch
from .gradient import FD_STEP_Q, _hessian_order, metric_gradient
from .problem import OptimizationProblem

__all__: list[str] = []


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
