"""Contact groups of a sweep: contacts sharing joints, each group's IK, kinematics and collisions per point tuple.

Contacts are grouped by shared joints (one group per finger when the hand has no wrist); each group's IK is
solved once per tuple of its candidate points (:func:`solve_group_rows`, any split of the tuples into ranges
gives the same rows), with its contact Jacobians, its metric blocks (:class:`~.metrics.CostBlock`) and its
collision check. :func:`plan_groups` lays the groups out before anything is solved.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse.csgraph import connected_components

from ...errors import ConfigurationError
from ...geometry_collision import checker_for
from ...grasp import contact_normals, contact_offset
from ...hand import Hand
from ...ik import solve_position_ik
from ...vocabulary import ContactModel
from .metrics import CostBlock
from .problem import SweepProblem


@dataclass
class GroupTable:
    """IK, Jacobian blocks and collision results of one group of contacts, one entry per point tuple."""

    contacts: list[int]  # indices into the problem's contacts
    idx_q: np.ndarray  # q indices the group's IK moves
    idx_v: np.ndarray
    idx_cols: np.ndarray  # Jacobian columns of the group: v indices, or z indices on a coupled hand
    fingers: list[str]
    tuples: np.ndarray  # (T, len(contacts)): point index of each contact of the group
    code: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int8))  # 0 ok, 1 unreachable, 2 colliding
    reason: list[str] = field(default_factory=list)
    residual: np.ndarray = field(default_factory=lambda: np.zeros(0))
    depth: np.ndarray = field(default_factory=lambda: np.zeros(0))
    q: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # (T, len(idx_q))
    A: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))  # (T, m_g, len(idx_v))
    S: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))  # (T, m_g, d)
    Q: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))  # (T, d, d), NaN unless fast
    fast: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))


def moving_joints(hand: Hand, link: str) -> set[int]:
    """Pinocchio ids of the joints that move ``link`` (its supporting joints with a velocity, the universe left out)."""
    model = hand.model
    j = model.frames[hand.frame_id(link)].parentJoint
    return {int(i) for i in model.supports[j] if i > 0 and model.nvs[i] > 0}


def contact_groups(hand: Hand, contacts: Sequence) -> list[list[int]]:
    """Contacts grouped by shared joints (connected components), in contact order."""
    joint_sets = [moving_joints(hand, c.link) for c in contacts]
    shares = np.array([[bool(a & b) for b in joint_sets] for a in joint_sets]).reshape(len(contacts), len(contacts))
    n, label = connected_components(shares, directed=False)  # labelled in order of their first contact
    return [np.flatnonzero(label == g).tolist() for g in range(n)]


@dataclass(frozen=True)
class GroupRows:
    """Rows ``[start, stop)`` of one group's table, solved (plain arrays: they cross process boundaries).

    Attributes
    ----------
    group, start, stop
        Which group and which of its point tuples.
    code, reason, residual, depth, q
        Status code (index into ok, unreachable, colliding), why, IK residual [m], deepest penetration
        [m] and the group's joints [rad] of each tuple.
    A, S, Q, fast
        The group's metric constraint blocks, their unreduced cost and where it is batched.
    """

    group: int
    start: int
    stop: int
    code: np.ndarray
    reason: tuple[str, ...]
    residual: np.ndarray
    depth: np.ndarray
    q: np.ndarray
    A: np.ndarray
    S: np.ndarray
    Q: np.ndarray
    fast: np.ndarray


def solve_group_rows(
    p: SweepProblem, table: GroupTable, group: int, start: int, stop: int, progress: Callable[[], None] | None = None
) -> GroupRows:
    """IK of one group at its point tuples ``[start, stop)``, then their Jacobian blocks, costs and collisions.

    Each tuple's result depends on the tuple alone (its IK is seeded by the problem's seed), so any split
    of a group's tuples into ranges gives the rows of the whole group.
    """
    hand, obj, base = p.hand, p.obj, p.base
    p_ref = base.p_world_reference()
    contacts = [p.contacts[c] for c in table.contacts]
    tuples = table.tuples[start:stop]
    T, k = tuples.shape
    n = hand.nv
    J = np.zeros((T, k, 6, n))
    r = np.zeros((T, k, 3))
    normals = np.tile(np.array([0.0, 0.0, 1.0]), (T, k, 1))
    code = np.zeros(T, dtype=np.int8)
    residual = np.zeros(T)
    depth = np.zeros(T)
    qs = np.zeros((T, len(table.idx_q)))
    reasons = [""] * T
    offsets = {c.link: contact_offset(hand, c) for c in contacts}
    points = {link: off for link, off in offsets.items() if off is not None}
    checker = checker_for(hand, obj)
    tol = p.penetration_tolerance
    for t in range(T):
        p_world = [obj.to_world(p.candidates[ci][j]) for ci, j in zip(table.contacts, tuples[t], strict=True)]
        targets = {c.link: pw for c, pw in zip(contacts, p_world, strict=True)}
        res = solve_position_ik(
            hand,
            targets,
            p.q_start,
            points=points,
            normals=contact_normals(contacts, p_world, obj),
            tolerance=base.ik_tolerance,
            restarts=p.ik_restarts,
            seed=p.seed,
            raise_on_failure=False,
        )
        q = np.array(p.q_start, dtype=float)
        q[table.idx_q] = res.q[table.idx_q]
        qs[t] = q[table.idx_q]
        residual[t] = res.max_residual
        if progress is not None:
            progress()
        if not res.is_feasible():
            worst = max(res.residuals, key=lambda name: res.residuals[name])
            who = next(c.name for c in contacts if c.link == worst)
            code[t] = 1
            reasons[t] = (
                f"contact {who!r} (link {worst}) unreachable: best distance {res.residuals[worst]:.3e} m "
                f"> tolerance {base.ik_tolerance:.1e} m"
            )
            continue
        conf = hand.configuration(q)
        for i, (c, pw) in enumerate(zip(contacts, p_world, strict=True)):
            J[t, i] = conf.point_jacobian(c.link, conf.point_in_frame(c.link, pw))
            r[t, i] = pw - p_ref
            normals[t, i] = obj.normal(pw)
        report = checker.report(conf, fingers=table.fingers, closest_only=True)
        bad = [d for d in (*report.closest_per_part(), *report.closest_per_finger_pair()) if d.penetrates(tol)]
        depth[t] = max(report.depth, report.overlap)
        if bad:
            code[t] = 2
            reasons[t] = "; ".join(d.describe() for d in bad)
    model = ContactModel.parse(base.model)
    if hand.is_coupled:  # the metric lives in the hand's independent coordinates z (q = q0 + B z)
        J = J @ hand.coupling_map.B
    block = CostBlock.build(p.metric, model, table.contacts, table.idx_cols, J, r, normals)
    return GroupRows(
        group=group,
        start=start,
        stop=stop,
        code=code,
        reason=tuple(reasons),
        residual=residual,
        depth=depth,
        q=qs,
        A=block.A,
        S=block.S,
        Q=block.Q,
        fast=block.fast & (code == 0),
    )


def fill_table(table: GroupTable, rows: Sequence[GroupRows]) -> None:
    """Put a group's solved row ranges (covering its tuples once, in any order) into its table."""
    rows = sorted(rows, key=lambda r: r.start)
    if [r.start for r in rows] != [0, *(r.stop for r in rows[:-1])] or rows[-1].stop != len(table.tuples):
        raise RuntimeError(f"the solved rows of group {rows[0].group} do not cover its {len(table.tuples)} tuples")
    for name in ("code", "residual", "depth", "q", "A", "S", "Q", "fast"):
        setattr(table, name, np.concatenate([getattr(r, name) for r in rows]))
    table.reason = [x for r in rows for x in r.reason]


def plan_groups(p: SweepProblem) -> tuple[list[GroupTable], str]:
    """The sweep's contact groups, each with its joints, fingers and point tuples (not solved yet).

    Also returns why the fingers that carry no contact collide with the object at the IK start ("" when
    they do not). Deterministic: every process that plans the same problem gets the same groups.
    """
    hand = p.hand
    if hand.nq != hand.nv:
        raise ConfigurationError(f"sweeps need n_q == n_v (revolute/prismatic joints); {hand.source} has not")
    contacts = p.contacts
    groups = contact_groups(hand, contacts)
    for members in groups:
        links = [contacts[c].link for c in members]
        if len(set(links)) != len(links):
            raise ConfigurationError(
                f"two contacts on one link among {[contacts[c].name for c in members]}: IK cannot bring one point to "
                "two places; sweep one of them only"
            )
    tables = []
    mdl = hand.model
    for members in groups:
        jids = sorted(set().union(*(moving_joints(hand, contacts[c].link) for c in members)))
        idx_q = np.array([int(mdl.idx_qs[j]) for j in jids], dtype=int)
        idx_v = np.array([int(mdl.idx_vs[j]) for j in jids], dtype=int)
        fingers = [f.name for f in hand.fingers if set(f.idx_v) & set(idx_v.tolist())]
        tuples = np.array(list(itertools.product(*(range(len(p.candidates[c])) for c in members))), dtype=int)
        cols = np.flatnonzero(np.abs(hand.coupling_map.B[idx_v]).sum(axis=0) > 0) if hand.is_coupled else idx_v
        tables.append(
            GroupTable(contacts=members, idx_q=idx_q, idx_v=idx_v, idx_cols=cols, fingers=fingers, tuples=tuples)
        )
    grouped = {f for t in tables for f in t.fingers}
    static = [f.name for f in hand.fingers if f.name not in grouped]
    static_reason = ""
    if static:
        report0 = checker_for(hand, p.obj).report(hand.configuration(p.q_start), fingers=static, closest_only=True)
        pen = [d for d in report0.closest_per_part() if d.penetrates(p.penetration_tolerance)]
        static_reason = "; ".join(d.describe() for d in pen)
    return tables, static_reason
