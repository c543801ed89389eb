"""The local, continuous stage along a path: SLSQP over the start posture q_0, every waypoint constrained.

The variables are the start posture q_0 [rad] (and the epigraph variable s for ``objective="min"``). At
each evaluation the posture follows the path as :func:`dexmanip.trajectory.follow` makes it follow: IK
(:func:`dexmanip.ik.solve_position_ik`, no restarts) from q_{k-1} onto the contacts fixed on the object,

    c_i(q_k) = p_k + R_k R_0^T (c_i(q_0) - p_0),

each contact's link point fixed (its point at q_0). Rows, in the evaluators' units (lengths / L):

- at waypoint 0, every constraint of the single-instant local solve (:mod:`~.local`): surface, couplings,
  regions, link segments, finger distances, collision geometry, stability;
- at every waypoint k: M(t_k; q_k) / scale >= s (``min``; ``mean`` maximises the mean of M(t_k) / scale);
- at every waypoint k >= 1: link segments, finger distances and collision geometry at the object's pose k,
  and the joint limits of q_k (force closure does not change along a path: the contacts are fixed on the
  object).

Gradients. Differentiating the contact equation, C(q_k) dq_k = B_k C(q_0) dq_0 with C the stacked linear
Jacobians of the contact points (3k, n) and B_k = blockdiag(R_k R_0^T), so

    dq_k / dq_0 = D_k = C(q_k)^+ B_k C(q_0)

(the minimum-norm branch: for a finger with more joints than a point needs, the follower's IK picks its
own null-space motion, so D_k is then an approximation). A row g at waypoint k has gradient (dg/dq_k) D_k.
A waypoint IK cannot reach makes its rows and every later one's -1 with a zero gradient (violated).

The solve is a proposal: every start and every end point is judged by following the path
(:func:`~.path.judge`), and the better of the two is kept.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .constraints import finger_distances, geometry_constraints, object_clearance
from .evaluator import _Evaluator, _Kin
from .local import _Local

__all__: list[str] = []

#: Value of a row at a waypoint the posture does not reach (violated), with a zero gradient.
UNREACHED = -1.0


class _PathLocal(_Local):
    """One local solve along a path: x = q_0 (or (q_0, s)); ``evs[k]`` has the object at pose k, axis t_k."""

    def __init__(self, evs: list[_Evaluator], scale: float, objective: str) -> None:
        super().__init__(evs[0], scale, epigraph=objective == "min")
        self.evs = evs
        self.path_objective = objective
        ev0 = evs[0]
        R0 = ev0.obj.rotation
        self.turns = [ev.obj.rotation @ R0.T for ev in evs]
        self.links = [c.link for c in ev0.problem.contacts]
        self.lo, self.hi = ev0.hand.lower_limits, ev0.hand.upper_limits
        self._n_rows: int | None = None  # rows per waypoint k >= 1 (structural)
        self._path: tuple[bytes, dict[str, Any]] | None = None

    # ------------------------------------------------------------ the posture along the path
    def follow(self, q0: np.ndarray) -> dict[str, Any]:
        """Kinematics at every reachable waypoint: ``kins`` (list, from q_0) and ``D`` (dq_k/dq_0 of each)."""
        key = np.asarray(q0, float).tobytes()
        if self._path is not None and self._path[0] == key:
            return self._path[1]
        evs, ev0 = self.evs, self.evs[0]
        kin0 = ev0._kinematics(np.asarray(q0, float))
        points = ev0.link_points(kin0, range(len(self.links)))
        rel = kin0.p - ev0.obj.position  # (k, 3) world, from the CoM at waypoint 0
        C0 = ev0.point_jacobian(kin0).reshape(-1, ev0.n)
        kins, D = [kin0], [np.eye(ev0.n)]
        q_prev = kin0.q
        for k in range(1, len(evs)):
            ev = evs[k]
            ik = ev.carried_ik(self.links, points, rel, self.turns[k], q_prev)
            if not ik.is_feasible():
                break
            kin = ev._kinematics(np.asarray(ik.q, float))
            Ck = np.asarray(kin.J[:, :3, :]).reshape(-1, ev.n)  # the fixed link points' Jacobians
            B = np.kron(np.eye(len(self.links)), self.turns[k])
            D.append(np.linalg.pinv(Ck) @ B @ C0)
            kins.append(kin)
            q_prev = kin.q
        out = {"kins": kins, "D": D}
        self._path = (key, out)
        return out

    def _waypoint_rows(self, k: int, kin: _Kin, gradient: bool) -> tuple[np.ndarray, np.ndarray]:
        """Rows of waypoint k >= 1 (>= 0 when satisfied) and their Jacobian in q_k."""
        ev = self.evs[k]
        vals, grads = [], []
        parts = [object_clearance(ev, kin, gradient=gradient)]
        if self.fingers:
            parts.append(finger_distances(ev, kin, gradient=gradient))
        parts.append(geometry_constraints(ev, kin, gradient=gradient))
        for v, g in parts:
            vals.append(np.asarray(v, float).reshape(-1))
            grads.append(np.asarray(g, float).reshape(-1, ev.n) if gradient else np.zeros((len(vals[-1]), ev.n)))
        n = ev.n
        vals += [kin.q - self.lo, self.hi - kin.q]
        grads += [np.eye(n), -np.eye(n)]
        return np.concatenate(vals), np.vstack(grads)

    def _width(self, q0: np.ndarray) -> int:
        """Rows per waypoint k >= 1 (structural: the same at every posture), counted once."""
        if self._n_rows is None:
            ev = self.evs[1]
            self._n_rows = len(self._waypoint_rows(1, ev._kinematics(np.asarray(q0, float)), gradient=False)[0])
        return self._n_rows

    def _path_values(self, q0: np.ndarray) -> dict[str, Any]:
        """M(t_k) of every waypoint (NaN past the reach), the path rows, and whether every waypoint is reached."""
        path = self.follow(q0)
        kins = path["kins"]
        m = np.full(len(self.evs), np.nan)
        fast = np.zeros(len(self.evs), dtype=bool)
        for k, kin in enumerate(kins):
            v, f = self.evs[k].values_at(kin.J[None], kin.p[None], kin.normals[None])
            m[k], fast[k] = float(v[0][0]), bool(f[0])
        rows = []
        for k in range(1, len(kins)):
            rows.append(self._waypoint_rows(k, kins[k], gradient=False)[0])
        rows += [np.full(self._width(q0), UNREACHED)] * (len(self.evs) - len(kins))
        return {"m_path": m, "fast_path": fast, "path_rows": np.concatenate(rows) if rows else np.zeros(0)}

    # ------------------------------------------------------------ the solver's functions
    def _rows(self, x: np.ndarray) -> tuple[dict[str, Any], list[np.ndarray], np.ndarray]:
        """The single-instant rows at waypoint 0, then every waypoint's; F over the whole path."""
        out, ineq, _ = super()._rows(x)  # waypoint 0's rows (its epigraph rows are every waypoint's here)
        pv = self._path_values(self._q(x))
        out.update(pv)
        m = pv["m_path"]
        reached = bool(np.all(np.isfinite(m)))
        path_rows = pv["path_rows"]
        out["violation"] = max(out["violation"], -float(np.min(path_rows, initial=0.0)))
        if self.path_objective == "min":
            out["value"] = float(np.nanmin(m)) if reached else -math.inf
        else:
            out["value"] = float(np.nanmean(m)) if reached else -math.inf
        return out, [*ineq, path_rows], np.where(np.isfinite(m), m / self.scale, UNREACHED)

    def _jacobians(self, x: np.ndarray) -> tuple[dict[str, Any], list[np.ndarray], np.ndarray]:
        """Jacobians of the rows of :meth:`_rows` in x (path rows through D_k)."""
        v = self.values(x)
        out, ineq, _ = super()._jacobians(x)
        nx, n = len(x), self.n
        path = self.follow(self._q(x))
        kins, D = path["kins"], path["D"]
        rows = []
        G_m = np.zeros((len(self.evs), n))
        for k, kin in enumerate(kins):
            ev = self.evs[k]
            mk = np.array([v["m_path"][k]])
            G_m[k] = ev.gradient(kin, mk, bool(v["fast_path"][k]))[0] @ D[k]
            if k:
                rows.append(self._waypoint_rows(k, kin, gradient=True)[1] @ D[k])
        rows += [np.zeros((self._width(self._q(x)), n))] * (len(self.evs) - len(kins))
        out["m_path"] = G_m
        return out, [*ineq, self.pad(np.vstack(rows)) if rows else np.zeros((0, nx))], G_m / self.scale

    def fun(self, x: np.ndarray) -> float:
        """-s (``min``), or -mean_k M(t_k) / scale (``mean``)."""
        if self.epigraph:
            return super().fun(x)
        m = self.values(x)["m_path"]
        return -float(np.nanmean(m)) / self.scale if np.all(np.isfinite(m)) else 1e3

    def jac(self, x: np.ndarray) -> np.ndarray:
        """Gradient of :meth:`fun`."""
        if self.epigraph:
            return super().jac(x)
        return -np.mean(self.gradients(x)["m_path"], axis=0) / self.scale

    def start(self, q0: np.ndarray) -> np.ndarray:
        """x0: q0, and for ``min`` s_0 = min_k M(t_k; q0) / scale over the waypoints reached (0 at none)."""
        if not self.epigraph:
            return q0
        m0 = self.values(q0)["m_path"]
        return np.append(q0, float(np.nanmin(m0)) / self.scale if np.any(np.isfinite(m0)) else 0.0)

    def has_inequalities(self, x0: np.ndarray) -> bool:
        """Always (the waypoints' rows), without evaluating x0 first."""
        return True
