"""The global, coarse stage: candidate postures per finger group, ranked combinations, diverse starts.

Candidates come from the sweep's machinery (:mod:`dexmanip.studies.sweep`, one sweep per IK seed) and from
contact-manifold samples; every combination of one candidate per finger group is ranked by F in batches
through the assembly, and starts are picked greedily down the ranking and group by group, skipping
candidates near one taken or refused. After the first round of local solves, the groups' joints are
recombined across its optima for the second round.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from ...collision import finger_clearances
from ...ik import solve_position_ik
from ..sweep import (
    CHUNK,
    CostBlock,
    MetricInputs,
    Region,
    SweepResult,
    contact_groups,
    metric_chunk,
    solve_sweep,
    surface_points,
    sweep_problem,
)
from ..sweep.groups import moving_joints
from .constraints import _violation, object_clearance
from .evaluator import _Evaluator, _Kin
from .problem import OptimizationProblem

__all__ = ["COARSE_COMBINATIONS", "combination_scores"]

#: The most combinations of pooled coarse IK solutions ranked (one entry per finger group).
COARSE_COMBINATIONS = 500_000


class Ranker(Protocol):
    """How a path ranks the coarse stage's candidates (:class:`~.path_starts._PathRanker`)."""

    def __call__(
        self, groups: Sequence[Sequence[int]], idx_q: Sequence[np.ndarray], postures: Sequence[np.ndarray]
    ) -> np.ndarray:
        """F of every combination, flat (C order)."""
        ...

    def entry_scores(
        self, groups: Sequence[Sequence[int]], idx_q: Sequence[np.ndarray], postures: Sequence[np.ndarray]
    ) -> list[np.ndarray]:
        """Per group, F of each entry with the other groups at the base posture."""
        ...


@dataclass(frozen=True)
class _Start:
    origin: str
    q: np.ndarray
    value: float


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


def combination_scores(
    ev: _Evaluator, groups: Sequence[Sequence[int]], idx_q: Sequence[np.ndarray], postures: Sequence[np.ndarray]
) -> np.ndarray:
    """F of every combination of one entry per finger group, flat (prod of the entry counts,), C order.

    ``postures[g]`` (n_g, n) are full postures holding group g's entries in its joints; each entry's cost
    block (its contacts' rows, its joints' columns) comes from ``ev``'s object pose and axes, and every
    combination goes through the sweep's metric stage (the constraint matrix is block-diagonal over groups:
    the unreduced cost is the sum of the groups' costs).
    """
    p = ev.problem
    blocks = []
    for g, members in enumerate(groups):
        J, P, N = ev.contact_kinematics_many(postures[g])
        # n_q == n_v (checked by optimization_problem): the joints' q indices are their columns
        blocks.append(
            CostBlock.build(
                p.metric, p.model, members, idx_q[g], J[:, members], P[:, members] - ev.p_ref, N[:, members]
            )
        )
    shape = tuple(len(Qg) for Qg in postures)
    total = math.prod(shape)
    scores = np.empty(total)
    inputs = MetricInputs(
        metric=p.metric,
        model=p.model,
        coupling=p.coupling,
        task_directions=ev.axes,
        n_contacts=len(p.contacts),
        n_columns=ev.n,
        shape=shape,
        blocks=tuple(blocks),
    )
    for start in range(0, total, CHUNK):  # every combination through the sweep's metric stage
        flat = np.arange(start, min(start + CHUNK, total))
        scores[flat] = ev.objective(metric_chunk(inputs, flat).task_values)
        ev.evaluations += len(flat)
    return scores


def _coarse(
    problem: OptimizationProblem,
    ev: _Evaluator,
    progress: bool | None,
    rank: Ranker | None = None,
) -> tuple[list[SweepResult], list[_Start]]:
    """The coarse sweeps (one per IK seed) and the starts chosen from their pooled combinations.

    Each sweep solves IK once per finger group and point tuple from its own IK start. The groups' solutions of
    every sweep are pooled (each group's pool ordered by the best candidate it appears in, cut so that the
    combinations stay within ``COARSE_COMBINATIONS``), and every combination of one entry per group is ranked
    in batches through the assembly: the constraint matrix is block-diagonal over groups, so the unreduced
    cost is the sum of the groups' costs (``constraint_cost``), reduced by ``finish`` (as in the sweep).
    ``rank(groups, idx_q, postures)`` replaces :func:`combination_scores` (a path's ranking, :mod:`~.path_starts`),
    and its ``entry_scores`` the order in which each group's pool is cut.
    """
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
    if rank is None:
        entries = [sorted(e, key=lambda t: -t[0])[:per_group] for e in entries]
    else:  # along a path: each entry by its path's F, the other groups at the base posture
        path_keys = rank.entry_scores(groups, idx_q, _postures(ev._start_q(), entries, idx_q))
        entries = [
            [entries[g][int(i)] for i in np.lexsort((np.arange(len(k)), -k))[:per_group]]
            for g, k in enumerate(path_keys)
        ]

    # ---- each entry's posture, every combination's F (along a path: ``rank`` gives it)
    q_base = ev._start_q()
    postures = _postures(q_base, entries, idx_q)
    shape = tuple(len(e) for e in entries)
    scores = combination_scores(ev, groups, idx_q, postures) if rank is None else rank(groups, idx_q, postures)
    total = math.prod(shape)
    blocks = [(None, Qg) for Qg in postures]

    # ---- starts: half down the overall ranking, then each group's best distinct solutions in turn
    order = np.lexsort((np.arange(total), -scores))
    order = order[np.isfinite(scores[order])]
    picker = _Picker(ev, s.starts)

    def posture(flat: int) -> np.ndarray:
        gi = np.unravel_index(int(flat), shape)
        q = q_base.copy()
        for g in range(len(groups)):
            q[idx_q[g]] = blocks[g][1][gi[g]][idx_q[g]]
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
                if np.min(object_clearance(ev, kin, gradient=False, all_segments=True)[0][segs]) < -0.1:
                    continue
            pts = obj.to_object(P[a, members])
            az = np.arctan2(pts[:, 1], pts[:, 0])
            el = np.arctan2(pts[:, 2], np.hypot(pts[:, 0], pts[:, 1]))
            if not all(_in_region(p.regions[p.contacts[c].name], az[j], el[j]) for j, c in enumerate(members)):
                continue
            surf = surface_points(obj, az, el)
            targets = {p.contacts[c].link: obj.to_world(surf[j]) for j, c in enumerate(members)}
            points = {p.contacts[c].link: ev.offsets[c] for c in members}
            normals = {p.contacts[c].link: obj.normals(targets[p.contacts[c].link]) for c in members if ev.rolling[c]}
            ik = solve_position_ik(
                hand,
                targets,
                Q[a],
                points=points,
                normals=normals,
                tolerance=p.base.ik_tolerance,
                restarts=0,
                raise_on_failure=False,
            )
            if not ik.is_feasible():
                continue
            q = np.clip(ik.q, lo, hi)
            conf = hand.configuration(q)
            if not ev.geometry and any(fc.penetrates(tol) for fc in finger_clearances(conf, obj, fingers=fingers)):
                continue
            if ev.geometry:
                rep = ev.checker.report(
                    conf,
                    fingers=fingers,
                    finger_pairs=(),
                    closest_only=True,
                )
                if rep.penetrates(tol):
                    continue
            out[g].append((-math.inf, q[idx], np.array(surf)))
    return out


def _postures(
    q_base: np.ndarray, entries: Sequence[Sequence[tuple[float, np.ndarray, np.ndarray]]], idx_q: Sequence[np.ndarray]
) -> list[np.ndarray]:
    """Per group, its entries' full postures (n_g, n): ``q_base`` with the group's joints set to the entry's."""
    postures = []
    for g, pool in enumerate(entries):
        Qg = np.tile(q_base, (len(pool), 1))
        Qg[:, idx_q[g]] = np.stack([q for _, q, _ in pool])
        postures.append(Qg)
    return postures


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
    hand, contacts = ev.hand, ev.problem.contacts
    out = []
    for members in contact_groups(hand, contacts):
        jids = set().union(*(moving_joints(hand, contacts[c].link) for c in members))
        out.append(np.array(sorted(int(ev.model.idx_qs[j]) for j in jids), dtype=int))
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
