"""The coarse stage along a path: every combination of finger-group candidates ranked by F over the waypoints.

The single-instant coarse stage (:func:`~.starts._coarse`) pools each finger group's candidate postures at
the first waypoint. Along a path each candidate's contacts stay fixed on the object, and a group's posture
at waypoint k depends on that group's contacts alone (groups share no joints): so each candidate is followed
on its own, IK from waypoint to waypoint as :func:`dexmanip.trajectory.follow` does (no restarts, the link
points fixed), and the combinations are ranked at every waypoint through the same metric stage
(:func:`~.starts.combination_scores`, the object at pose k, the tangent t_k as the axis):

    F(combination) = min_k M(t_k)    (or the mean over k),

-inf when one of its candidates cannot follow to the end (IK fails, a joint moves more than
``max_joint_step`` between waypoints, or a finger crosses a singularity of its J_iCv between waypoints:
:func:`~.path.crossing_signs`). Collisions and stability along the path are left to the local
solve and to the judge (:func:`~.path.judge`); the picker checks them at the first waypoint.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .evaluator import _Evaluator
from .path import crossing_signs, fold
from .starts import combination_scores

__all__: list[str] = []


class _PathRanker:
    """``rank(groups, idx_q, postures)`` for :func:`~.starts._coarse`: F over the waypoints of ``evs``."""

    def __init__(self, evs: list[_Evaluator], objective: str, max_joint_step: float) -> None:
        self.evs = evs
        self.objective = objective
        self.max_joint_step = max_joint_step
        self._followed: dict[tuple[int, bytes], tuple[np.ndarray, bool]] = {}  # (group, q_0) -> path, ok

    def _follow_cached(
        self, g: int, members: Sequence[int], idx: np.ndarray, Q0: np.ndarray
    ) -> tuple[list[np.ndarray], np.ndarray]:
        """:meth:`follow_group`, each entry followed once (by its group and posture)."""
        keys = [(g, np.asarray(q, float).tobytes()) for q in Q0]
        todo = [a for a, key in enumerate(keys) if key not in self._followed]
        if todo:
            path, ok = self.follow_group(members, idx, Q0[todo])
            for j, a in enumerate(todo):
                self._followed[keys[a]] = (np.stack([P[j] for P in path]), bool(ok[j]))
        got = [self._followed[key] for key in keys]
        return [np.stack([q[k] for q, _ in got]) for k in range(len(self.evs))], np.array([o for _, o in got], bool)

    def entry_scores(
        self, groups: Sequence[Sequence[int]], idx_q: Sequence[np.ndarray], postures: Sequence[np.ndarray]
    ) -> list[np.ndarray]:
        """Per group, F over the waypoints of each entry, the other groups at the base posture (followed too)."""
        q0 = self.evs[0].problem.base.q
        base_row = np.asarray(postures[0][0] if q0 is None else q0, float)[None]
        base = [self._follow_cached(g, m, idx_q[g], base_row)[0] for g, m in enumerate(groups)]
        out = []
        for g, members in enumerate(groups):
            path, ok = self._follow_cached(g, members, idx_q[g], postures[g])
            per_k = []
            for k, ev in enumerate(self.evs):
                Q = [path[k] if h == g else base[h][k] for h in range(len(groups))]
                per_k.append(combination_scores(ev, groups, idx_q, Q))
            M = np.stack(per_k)
            F = fold(M, self.objective, axis=0)
            out.append(np.where(ok, F, -np.inf))
        return out

    def follow_group(
        self, members: Sequence[int], idx: np.ndarray, Q0: np.ndarray
    ) -> tuple[list[np.ndarray], np.ndarray]:
        """Postures (n_e, n) of the group's entries at every waypoint, and which entries follow to the end."""
        evs, ev0 = self.evs, self.evs[0]
        contacts = ev0.problem.contacts
        links = [contacts[c].link for c in members]
        R0 = ev0.obj.rotation
        out = [np.array(Q0)]
        ok = np.ones(len(Q0), dtype=bool)
        rel, points = [], []
        for a in range(len(Q0)):
            kin = ev0._kinematics(Q0[a], chain=False, normals=False)
            rel.append(kin.p[list(members)] - ev0.obj.position)
            points.append(ev0.link_points(kin, members))
        previous = []
        for a in range(len(Q0)):
            kin = ev0._kinematics(Q0[a], chain=False, normals=False)
            previous.append(crossing_signs(kin.J[list(members)], kin.p[list(members)] - ev0.p_ref, ev0.kmodel))
        for k in range(1, len(evs)):
            ev = evs[k]
            turn = ev.obj.rotation @ R0.T
            Qk = np.array(out[-1])
            for a in np.flatnonzero(ok).tolist():
                ik = ev.carried_ik(links, points[a], rel[a], turn, out[-1][a])
                step = float(np.max(np.abs(ik.q[idx] - out[-1][a][idx]), initial=0.0))
                if not ik.is_feasible() or step > self.max_joint_step:
                    ok[a] = False
                    continue
                Qk[a, idx] = ik.q[idx]
                kin = ev._kinematics(Qk[a], chain=False, normals=False)
                signs = crossing_signs(kin.J[list(members)], kin.p[list(members)] - ev.p_ref, ev.kmodel)
                if np.any(signs * previous[a] < 0):  # a singularity crossed: M falls to 0 in between
                    ok[a] = False
                    continue
                previous[a] = signs
            out.append(Qk)
        return out, ok

    def __call__(
        self, groups: Sequence[Sequence[int]], idx_q: Sequence[np.ndarray], postures: Sequence[np.ndarray]
    ) -> np.ndarray:
        """F over the waypoints of every combination, flat (C order), -inf where a candidate cannot follow."""
        followed = [self._follow_cached(g, members, idx_q[g], postures[g]) for g, members in enumerate(groups)]
        per_k = []
        for k, ev in enumerate(self.evs):
            per_k.append(combination_scores(ev, groups, idx_q, [f[0][k] for f in followed]))
        M = np.stack(per_k)  # (N, total)
        F = fold(M, self.objective, axis=0)
        ok = followed[0][1]
        for f in followed[1:]:
            ok = np.logical_and.outer(ok, f[1]).reshape(-1)
        return np.where(ok.reshape(-1), F, -np.inf)
