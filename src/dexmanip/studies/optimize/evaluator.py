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
from collections.abc import Sequence
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from ...geometry_collision import object_shape
from ...grasp import contact_offset
from ...hand import LOCAL_WORLD_ALIGNED
from ...ik import IKResult, solve_position_ik
from ...manipulability.assembly import assemble, skew_batch
from ...tangency import distance_request, piece_distance, touch_pieces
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
    #: (k,) signed distance [m] of each rolling contact's touching shape to the object (NaN: a fixed point)
    d_shape: np.ndarray | None = None
    #: (k, 3) unit normal from the object to each rolling contact's shape, world (NaN: a fixed point)
    n_shape: np.ndarray | None = None
    #: (k, 3, n) dc_i/dq of the contact points (rolling: central differences), once asked for
    JC: np.ndarray | None = None
    #: the contact kinematics (J, p, normals) at q +- FD_STEP_Q e_k, (2n, ...), once computed
    fd: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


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
        self._touch_setup()
        self._geometry_setup()
        self.coupling_basis: np.ndarray | None = None  # N (n, n - n_z): the couplings' equations N^T r(q) = 0
        if hand.is_coupled:
            B = np.asarray(hand.coupling_map.B, dtype=float)
            U, sv, _ = np.linalg.svd(B, full_matrices=True)
            rank = int(np.sum(sv > 1e-10 * max(float(sv.max(initial=0.0)), 1.0)))
            self.coupling_basis = U[:, rank:] if rank < self.n else None
        self._chain_setup()
        self._region_setup()
        self.evaluations = 0
        self._cache: tuple[bytes, _Kin] | None = None

    # ------------------------------------------------------------ set-up
    def _touch_setup(self) -> None:
        """Which contacts roll: a contact without ``offset`` on a link with a touching shape (hand with geometry).

        Its point c_i(q) is the shape's point closest to the object (coal, as the collision check measures
        it: :func:`dexmanip.tangency.piece_distance`), so that the shape meets the object where the contact
        is; its surface equation is the shape's signed distance d_i(q) = 0. Other contacts are a point fixed
        in their link (``offset``, the pad, the frame origin).
        """
        hand, obj = self.hand, self.obj
        self.rolling = np.array(
            [
                c.offset is None and self.geometry and hand.touch_shape(c.link) is not None
                for c in self.problem.contacts
            ],
            dtype=bool,
        )
        self.rolling_any = bool(self.rolling.any())
        contacts = self.problem.contacts
        self.pieces = [touch_pieces(hand, c.link) if r else () for c, r in zip(contacts, self.rolling, strict=True)]
        shapes = [hand.touch_shape(c.link) for c, r in zip(contacts, self.rolling, strict=True) if r]
        self.touch_names = {piece.name for shape in shapes if shape is not None for piece in shape.pieces}
        self._oshape = object_shape(obj)
        self._T_obj = coal.Transform3s(np.asarray(obj.rotation, dtype=float), np.asarray(obj.position, dtype=float))
        self._request = distance_request()

    def _geometry_setup(self) -> None:
        """The rows of the checker's pairs that the geometry constraints keep, and the links they move with.

        Rows of :meth:`~dexmanip.geometry_collision.CollisionChecker.signed_distances`: every shape against the
        object but a rolling contact's touching shape (its surface equation holds it), then every pair of
        shapes of different fingers.
        """
        shapes, n_obj = self.checker.pair_shapes, self.checker.n_object_pairs
        self.geo_object_rows = np.array([i for i in range(n_obj) if shapes[i][0] not in self.touch_names], dtype=int)
        self.geo_pair_rows = np.arange(n_obj, len(shapes), dtype=int)
        self.geo_links = tuple(sorted({s[2] for s in shapes} | {s[3] for s in shapes[n_obj:]}))

    def frame_jacobians(self, q: np.ndarray, links: tuple[str, ...]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Link -> (Jacobian (6, n) ``LOCAL_WORLD_ALIGNED`` at its frame origin, that origin (3,) [m]) at q."""
        mdl, data, n = self.model, self.data, self.n
        pin.computeJointJacobians(mdl, data, q)
        pin.updateFramePlacements(mdl, data)
        out = {}
        for name in links:
            fid = self.hand.frame_id(name)
            out[name] = (
                np.array(pin.getFrameJacobian(mdl, data, fid, LOCAL_WORLD_ALIGNED)).reshape(6, n),
                np.array(data.oMf[fid].translation),
            )
        return out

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
            if self.rolling[i]:
                continue  # its point moves over its shape: no chain point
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
        o = np.empty((k, 3))
        for i, (fid, off) in enumerate(zip(self.fids, self.offsets, strict=True)):
            oMf = data.oMf[fid]
            J[i] = np.array(pin.getFrameJacobian(mdl, data, fid, LOCAL_WORLD_ALIGNED)).reshape(6, n)
            o[i] = oMf.translation
            p[i] = oMf.translation + oMf.rotation @ off
        d_shape = n_shape = None
        if self.rolling_any:
            d_shape, n_shape = np.full(k, np.nan), np.full((k, 3), np.nan)
            for c in np.flatnonzero(self.rolling).tolist():
                best = min(
                    (
                        piece_distance(data, pc, self.obj, self._oshape, self._T_obj, self._request)
                        for pc in self.pieces[c]
                    ),
                    key=lambda t: t[0],
                )
                d_shape[c], p[c], n_shape[c] = best[0], best[1], best[3]
        if self.has_offsets or self.rolling_any:  # J_point = [J_v - [r x] J_w; J_w], r from the frame origin
            J[:, :3, :] -= skew_batch(p - o) @ J[:, 3:, :]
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
        return _Kin(q=np.array(q), p=p, J=J, X=X, JX=JX, normals=nrm, d_shape=d_shape, n_shape=n_shape)

    def link_points(self, kin: _Kin, members: Sequence[int]) -> dict[str, np.ndarray]:
        """The contact points ``members`` of ``kin`` (just computed by this evaluator) in their link frames [m]."""
        contacts = self.problem.contacts
        return {contacts[c].link: np.asarray(self.data.oMf[self.fids[c]].actInv(kin.p[c]), float) for c in members}

    def carried_ik(
        self, links: Sequence[str], points: dict, r: np.ndarray, turn: np.ndarray, q: np.ndarray
    ) -> IKResult:
        """IK from q (no restarts) onto contacts carried with the object to this evaluator's pose.

        Targets c_i = p_k + turn r_i [m], world frame, one per link of ``links``: ``r`` (k, 3) from the CoM at
        the first pose, ``turn`` = R_k R_0^T; ``points`` each link's point (:meth:`link_points`).
        """
        targets = dict(zip(links, self.obj.position + r @ turn.T, strict=True))
        tol = self.problem.base.ik_tolerance
        return solve_position_ik(
            self.hand, targets, q, points=points, tolerance=tol, restarts=0, raise_on_failure=False
        )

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
        """dM_j / dq (m_u, n): exact on the fast path, central differences in one assembly otherwise.

        With a rolling contact the contact point moves over its shape as q changes (its Jacobian's
        derivative is not the fixed point's kinematic Hessian): central differences, each posture with its
        own closest points.
        """
        if fast and not self.rolling_any:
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
        v, _ = self.values_at(*self._differences(kin))
        return ((v[:n] - v[n:]) / (2 * FD_STEP_Q)).T

    def _differences(self, kin: _Kin) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Contact Jacobians, points and normals at q + h e_k, then q - h e_k (2n postures), cached on ``kin``."""
        if kin.fd is None:
            n = self.n
            Q = np.concatenate([kin.q + FD_STEP_Q * np.eye(n), kin.q - FD_STEP_Q * np.eye(n)])
            kin.fd = self.contact_kinematics_many(Q)
        return kin.fd

    def point_jacobian(self, kin: _Kin) -> np.ndarray:
        """dc_i/dq (k, 3, n) [m/rad], world axes: how each contact point moves with the joints.

        A fixed point: the linear rows J_iv of its Jacobian. A rolling contact moves over its shape as well
        (its point is the shape's closest point to the object): central differences of c_i(q), step
        ``FD_STEP_Q`` (the postures the metric's differences use). The stability and region constraints
        move with it; the surface equation needs only J_iv (envelope theorem).
        """
        if kin.JC is None:
            JC = np.array(kin.J[:, :3, :])
            if self.rolling_any:
                n = self.n
                P = self._differences(kin)[1]
                dc = np.moveaxis((P[:n] - P[n:]) / (2 * FD_STEP_Q), 0, -1)  # (k, 3, n)
                JC[self.rolling] = dc[self.rolling]
            kin.JC = JC
        return kin.JC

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
