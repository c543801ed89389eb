"""Sweeps: candidate contact sets on the object's surface, solved, filtered and ranked.

A sweep bounds, for some contacts of a base grasp, a region of the object's surface; every combination of
one candidate point per contact is a candidate grasp. Each candidate is solved by inverse kinematics,
discarded when a contact is unreachable or a finger's link centre line enters the object
(:mod:`dexmanip.collision`), and ranked by a directional metric along the task direction(s). Sweep files
are read by :mod:`dexmanip.io.sweeps`; results are written by :mod:`dexmanip.io.tables`.

A :class:`Region` is a patch of directions seen from the object's CoM, in the *object frame*:
d(az, el) = (cos el cos az, cos el sin az, sin el), and the candidate point is where the ray from the CoM
along d leaves the surface (sphere: R d; box and cylinder: the first face hit). ``grid = (n_az, n_el)``
takes evenly spaced angles, both ends included (n = 1 takes the middle of the range; a full azimuth
circle leaves out its duplicate end); ``samples = n`` draws n seeded random directions, uniform in solid
angle on the patch.

Score. With task directions p_1..p_m the score is min_j M(p_j), the bottleneck along a task that needs
all of them (M(p_task) for one direction). Without a task direction it is the metric's minimum over
all directions (the worst-direction guarantee). Candidates are ranked by score, largest first (ties
keep candidate order). The metric is that of :func:`dexmanip.analysis.analyze` with the problem's coupling:
both come from :func:`dexmanip.manipulability.assembly.finish` (tests/test_studies_sweep.py checks every top-k
grasp against ``analyze``). For redundant fingers (the Allegro hand) it is the metric of the minimum-norm
joint motion.

Statuses: ``ok``; ``unreachable`` (a contact's IK residual exceeds the base grasp's ``ik_tolerance``
after ``ik_restarts`` seeded restarts); ``colliding`` (a finger's collision geometry is deeper than
``penetration_tolerance`` inside the object, its touching pad excused, or two fingers overlap by more:
:mod:`dexmanip.geometry_collision`). Fingers of one contact group are checked with every candidate of the
group; fingers of different groups meet only in a combination, so their overlaps are checked down the
ranking, best first, until ``top_k`` candidates are free of them (candidates further down are not checked
for finger-finger overlaps). Only ``ok`` candidates are ranked. The IK of a candidate
starts from the base's ``ik_start`` (else the base grasp's joints, else the neutral posture).

How the work is shared. Contacts are grouped by shared joints (one group per finger when the hand has
no wrist); each group's IK is solved once per tuple of its candidate points, with its kinematics, contact
Jacobians and collision check. The constraint Jacobian A of the metric is block-diagonal over groups, so
the unreduced cost Q = S^T (A A^T)^{-1} S is the sum of per-group costs Q_g (each from
:func:`~dexmanip.manipulability.assembly.constraint_cost`, batched over the group's tuples); a candidate's
Q is a sum of cached blocks, and :func:`~dexmanip.manipulability.assembly.finish` reduces, decomposes and,
where a block is rank deficient, takes the exact path on the stacked blocks.
"""

from __future__ import annotations

import itertools
import math
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..collision import PENETRATION_TOLERANCE
from ..errors import ConfigurationError
from ..geometry_collision import checker_for
from ..grasp import Grasp, contact_normals, contact_offset
from ..hand import Hand
from ..ik import solve_position_ik
from ..manipulability.assembly import constraint_cost, finish, metric_constraints
from ..objects import GraspedObject
from ..present import render_records
from ..vocabulary import ContactModel, Coupling, Metric, OutputFormat, Status

#: Candidates per metric chunk (the batched assembly's batch).
CHUNK = 65536
_CODES = (Status.OK, Status.UNREACHABLE, Status.COLLIDING)


# ---------------------------------------------------------------------- candidates
@dataclass(frozen=True)
class Region:
    """A patch of directions from the object's CoM (object frame, degrees) and how to sample it.

    Exactly one of ``grid`` (n_azimuth, n_elevation) and ``samples`` is given.
    """

    azimuth_deg: tuple[float, float]
    elevation_deg: tuple[float, float]
    grid: tuple[int, int] | None = None
    samples: int | None = None

    @property
    def count(self) -> int:
        """How many candidate points the region gives (a Python int: no overflow)."""
        return math.prod(self.grid) if self.grid is not None else int(self.samples or 0)


def surface_points(obj: GraspedObject, azimuth: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """Object-frame points [m] where rays from the CoM along d(az, el) leave the surface, shape (..., 3).

    d = (cos el cos az, cos el sin az, sin el), angles [rad] in the object frame. Sphere: R d; box: the
    first face hit, t = min_i (size_i / 2) / |d_i|; cylinder (axis z): t = min(R / |d_xy|, (L / 2) / |d_z|).
    """
    az, el = np.broadcast_arrays(np.asarray(azimuth, float), np.asarray(elevation, float))
    d = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)
    with np.errstate(divide="ignore"):
        if obj.shape == "sphere":
            t = np.full(az.shape, obj.radius)
        elif obj.shape == "box":
            size = np.asarray(obj.size, dtype=float)
            t = np.min((size / 2.0) / np.abs(d), axis=-1)
        else:
            t = np.minimum(obj.radius / np.linalg.norm(d[..., :2], axis=-1), (obj.length / 2.0) / np.abs(d[..., 2]))
    return d * t[..., None]


def sample_region(region: Region, rng: np.random.Generator) -> np.ndarray:
    """(azimuth, elevation) pairs [deg] of a region's candidates, shape (n, 2) (grid or seeded random)."""
    a0, a1 = region.azimuth_deg
    e0, e1 = region.elevation_deg
    if region.grid is not None:
        na, ne = region.grid
        full = a1 - a0 >= 360.0 - 1e-9
        az = np.array([(a0 + a1) / 2]) if na == 1 else np.linspace(a0, a1, na, endpoint=not full)
        el = np.array([(e0 + e1) / 2]) if ne == 1 else np.linspace(e0, e1, ne)
        A, E = np.meshgrid(az, el, indexing="ij")
        return np.stack([A.ravel(), E.ravel()], axis=1)
    n = int(region.samples or 0)
    az = rng.uniform(a0, a1, n)
    s = rng.uniform(np.sin(np.radians(e0)), np.sin(np.radians(e1)), n)
    return np.stack([az, np.degrees(np.arcsin(s))], axis=1)


# ---------------------------------------------------------------------- the problem
@dataclass(frozen=True)
class SweepProblem:
    """A sweep, built: the base grasp, candidate points per contact, what to rank by.

    Build one with :func:`sweep_problem` (or read a sweep file with :func:`dexmanip.io.sweeps.load_sweep`);
    solve it with :func:`solve_sweep`.

    Attributes
    ----------
    name
        Sweep name (prefix of the top-k grasp names).
    base
        The base grasp (hand, object, contacts, model, tolerances).
    candidates
        Per contact of the base, candidate points in the object frame [m], shape (n_i, 3).
    angles_deg
        Per contact, (azimuth, elevation) [deg] of each candidate (NaN for a fixed contact), (n_i, 2).
    metric
        The metric ranked by.
    task_directions
        Unit task directions (m, 3), world frame, or None.
    q_start
        Where each IK starts, shape (n_q,).
    coupling
        ``pure`` or ``free`` (standard contact models).
    inputs
        The files it was read from (sweep, base grasp, hand model): outputs never go over them.
    """

    name: str
    base: Grasp
    candidates: tuple[np.ndarray, ...]
    angles_deg: tuple[np.ndarray, ...]
    metric: Metric = Metric.VELOCITY
    task_directions: np.ndarray | None = None
    q_start: np.ndarray = field(default_factory=lambda: np.zeros(0))
    seed: int = 0
    top_k: int = 5
    ik_restarts: int = 4
    penetration_tolerance: float = PENETRATION_TOLERANCE
    coupling: Coupling = Coupling.PURE
    source: str = ""
    inputs: tuple[str, ...] = ()

    @property
    def hand(self) -> Hand:
        """The hand."""
        return self.base.hand

    @property
    def obj(self) -> GraspedObject:
        """The grasped object."""
        return self.base.obj

    @property
    def contacts(self) -> tuple:
        """The base grasp's contacts (their links; points come from ``candidates``)."""
        return tuple(self.base.contacts)

    @property
    def n_candidates(self) -> int:
        """Number of contact-set candidates: the product of the per-contact counts."""
        return math.prod(len(c) for c in self.candidates)


def sweep_problem(
    base: Grasp,
    regions: dict[str, Region],
    *,
    name: str = "sweep",
    metric: Metric | str = Metric.VELOCITY,
    task_directions: np.ndarray | None = None,
    seed: int = 0,
    top_k: int = 5,
    ik_restarts: int = 4,
    penetration_tolerance: float = PENETRATION_TOLERANCE,
    coupling: Coupling | str = Coupling.PURE,
    max_candidates: int = 2_000_000,
    source: str = "",
    inputs: Sequence[str] = (),
) -> SweepProblem:
    """Build a sweep: sample each region (seeded), place the candidate points on the object's surface.

    The candidate count is checked against ``max_candidates`` before anything is sampled.

    Raises
    ------
    ConfigurationError
        An unknown contact in ``regions``, or more candidates than ``max_candidates``.
    """
    names = [c.name for c in base.contacts]
    unknown = sorted(set(regions) - set(names))
    if unknown:
        raise ConfigurationError(
            f"regions.{unknown[0]}: the base grasp has no contact {unknown[0]!r}; contacts: {names}"
        )
    total = math.prod(r.count for r in regions.values())
    if total > max_candidates:
        raise ConfigurationError(
            f"{total} candidates exceed the budget of {max_candidates}; shrink the regions or raise --max-candidates"
        )
    rng = np.random.default_rng(seed)
    candidates, angles = [], []
    for c in base.contacts:
        region = regions.get(c.name)
        if region is None:
            candidates.append(np.asarray(c.p_object, float).reshape(1, 3))
            angles.append(np.full((1, 2), np.nan))
            continue
        ang = sample_region(region, rng)
        candidates.append(surface_points(base.obj, np.radians(ang[:, 0]), np.radians(ang[:, 1])))
        angles.append(ang)
    if base.ik_start is not None:
        q_start = np.array(base.ik_start)
    elif base.q is not None:
        q_start = np.array(base.q)
    else:
        q_start = base.hand.neutral()
    dirs = None if task_directions is None else np.atleast_2d(np.asarray(task_directions, dtype=float))
    return SweepProblem(
        name=name,
        base=base,
        candidates=tuple(candidates),
        angles_deg=tuple(angles),
        metric=Metric.parse(metric, "metric"),  # type: ignore[arg-type]
        task_directions=dirs,
        q_start=q_start,
        seed=seed,
        top_k=top_k,
        ik_restarts=ik_restarts,
        penetration_tolerance=penetration_tolerance,
        coupling=Coupling.parse(coupling, "coupling"),  # type: ignore[arg-type]
        source=source,
        inputs=tuple(inputs),
    )


# ---------------------------------------------------------------------- per-group tables
@dataclass
class _GroupTable:
    """IK, Jacobian blocks and collision results of one group of contacts, one entry per point tuple."""

    contacts: list[int]  # indices into the problem's contacts
    idx_q: np.ndarray  # q indices the group's IK moves
    idx_v: np.ndarray
    idx_cols: np.ndarray  # Jacobian columns of the group: v indices, or z indices on a coupled hand
    fingers: list[str]
    tuples: np.ndarray  # (T, len(contacts)): point index of each contact of the group
    code: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int8))  # index into _CODES
    reason: list[str] = field(default_factory=list)
    residual: np.ndarray = field(default_factory=lambda: np.zeros(0))
    depth: np.ndarray = field(default_factory=lambda: np.zeros(0))
    q: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # (T, len(idx_q))
    A: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))  # (T, m_g, len(idx_v))
    S: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))  # (T, m_g, d)
    Q: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))  # (T, d, d), NaN unless fast
    fast: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))


def contact_groups(hand: Hand, contacts: Sequence) -> list[list[int]]:
    """Contacts grouped by shared joints (connected components), in contact order."""
    model = hand.model
    joint_sets = []
    for c in contacts:
        j = model.frames[hand.frame_id(c.link)].parentJoint
        joint_sets.append({int(i) for i in model.supports[j] if i > 0 and model.nvs[i] > 0})
    parent = list(range(len(contacts)))

    def find(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for i, j in itertools.combinations(range(len(contacts)), 2):
        if joint_sets[i] & joint_sets[j]:
            parent[find(j)] = find(i)
    groups: dict[int, list[int]] = {}
    for i in range(len(contacts)):
        groups.setdefault(find(i), []).append(i)
    return list(groups.values())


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
    p: SweepProblem,
    table: _GroupTable,
    group: int,
    start: int,
    stop: int,
    progress: Callable[[], None] | None = None,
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
        report = checker.report(
            conf,
            fingers=table.fingers,
            closest_only=True,
        )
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


def _fill(table: _GroupTable, rows: Sequence[GroupRows]) -> None:
    """Put a group's solved row ranges (covering its tuples once, in any order) into its table."""
    rows = sorted(rows, key=lambda r: r.start)
    if [r.start for r in rows] != [0, *(r.stop for r in rows[:-1])] or rows[-1].stop != len(table.tuples):
        raise RuntimeError(f"the solved rows of group {rows[0].group} do not cover its {len(table.tuples)} tuples")
    table.code = np.concatenate([r.code for r in rows])
    table.reason = [x for r in rows for x in r.reason]
    table.residual = np.concatenate([r.residual for r in rows])
    table.depth = np.concatenate([r.depth for r in rows])
    table.q = np.concatenate([r.q for r in rows])
    table.A = np.concatenate([r.A for r in rows])
    table.S = np.concatenate([r.S for r in rows])
    table.Q = np.concatenate([r.Q for r in rows])
    table.fast = np.concatenate([r.fast for r in rows])


# ---------------------------------------------------------------------- results
@dataclass(frozen=True)
class SweepSummary:
    """Counts and timing of a sweep."""

    evaluated: int
    ok: int
    unreachable: int
    colliding: int
    best_score: float | None
    best_index: int | None
    ik_solves: int
    seconds_ik: float
    seconds_metrics: float
    exact_path: int
    metric: Metric = Metric.VELOCITY

    @property
    def seconds(self) -> float:
        """Total solve time [s]."""
        return self.seconds_ik + self.seconds_metrics

    @property
    def candidates_per_second(self) -> float:
        """Evaluated candidates per second of solve time."""
        return self.evaluated / self.seconds if self.seconds > 0 else math.inf

    def describe(self) -> str:
        """A few lines for the terminal."""
        best = (
            "none"
            if self.best_score is None
            else f"{self.best_score:.4e} {self.metric.units} (candidate {self.best_index})"
        )
        return "\n".join(
            [
                f"evaluated {self.evaluated} candidates: {self.ok} ok, {self.unreachable} unreachable, "
                f"{self.colliding} colliding",
                f"best score: {best}",
                f"{self.ik_solves} IK solves (one per group and point tuple) in {self.seconds_ik:.2f} s; metrics in "
                f"{self.seconds_metrics:.3f} s ({self.exact_path} on the exact path); "
                f"{self.candidates_per_second:.0f} candidates/s",
            ]
        )


@dataclass(frozen=True)
class SweepResult:
    """Every candidate of a sweep with its status and metrics (arrays over candidates, shape (N, ...)).

    Attributes
    ----------
    problem
        The sweep.
    point_indices
        Candidate point index of each contact, (N, k).
    status_code
        Index into (ok, unreachable, colliding) per candidate, (N,) int8; :attr:`status` spells it.
    ik_residual
        Largest IK distance [m] over the contacts, (N,).
    penetration
        Deepest link centre line inside the object [m] (0: none), (N,).
    task_values
        M along each task direction, (N, m) (NaN unless ok; m = 0 without task directions).
    score
        min_j M(p_j), or the metric's minimum without task directions; NaN unless ok.
    maximum, max_axis, minimum, min_axis, isotropy, reachable_dim
        The metric's extrema (axes (N, 3), world frame), M_min / M_max and reachable dimension.
    rank
        1 for the best candidate, 0 for candidates not ranked.
    """

    problem: SweepProblem
    point_indices: np.ndarray
    status_code: np.ndarray
    ik_residual: np.ndarray
    penetration: np.ndarray
    task_values: np.ndarray
    score: np.ndarray
    maximum: np.ndarray
    max_axis: np.ndarray
    minimum: np.ndarray
    min_axis: np.ndarray
    isotropy: np.ndarray
    reachable_dim: np.ndarray
    rank: np.ndarray
    summary: SweepSummary
    groups: tuple[_GroupTable, ...] = field(repr=False)
    group_index: np.ndarray = field(repr=False)  # (N, G) tuple index of each group
    overlaps: dict[int, str] = field(default_factory=dict, repr=False)  # candidate -> fingers overlapping

    def __len__(self) -> int:
        return int(self.status_code.shape[0])

    def __repr__(self) -> str:
        s = self.summary
        best = "none" if s.best_score is None else f"{s.best_score:.4e} {s.metric.units} (candidate {s.best_index})"
        return (
            f"SweepResult({self.problem.name!r}, {s.evaluated} candidates: {s.ok} ok, {s.unreachable} unreachable, "
            f"{s.colliding} colliding; best {best})"
        )

    @property
    def status(self) -> np.ndarray:
        """Status of each candidate (``ok``, ``unreachable``, ``colliding``), (N,) strings."""
        return np.array([str(s) for s in _CODES])[self.status_code]

    def top(self, k: int | None = None) -> np.ndarray:
        """Candidate indices of the k best (default: the sweep's top_k), best first."""
        k = self.problem.top_k if k is None else k
        ranked = np.flatnonzero(self.rank > 0)
        return ranked[np.argsort(self.rank[ranked])][:k]

    def joint_configurations(self, idx: np.ndarray | None = None) -> np.ndarray:
        """Joint configurations [rad] of candidates ``idx`` (default: all), shape (n, n_q)."""
        idx = np.arange(len(self)) if idx is None else np.asarray(idx)
        q = np.tile(np.asarray(self.problem.q_start, dtype=float), (len(idx), 1))
        for g, table in enumerate(self.groups):
            q[:, table.idx_q] = table.q[self.group_index[idx, g]]
        return q

    def q(self, i: int) -> np.ndarray:
        """Joint configuration [rad] of candidate i, shape (n_q,)."""
        return self.joint_configurations(np.array([i]))[0]

    def points_object(self, i: int) -> np.ndarray:
        """Contact points [m] of candidate i in the object frame, shape (k, 3)."""
        return np.stack([c[int(j)] for c, j in zip(self.problem.candidates, self.point_indices[i], strict=True)])

    def reason(self, i: int) -> str:
        """Why candidate i is unreachable or colliding (empty when ok)."""
        msgs = [t.reason[int(self.group_index[i, g])] for g, t in enumerate(self.groups)]
        msgs.append(self.overlaps.get(int(i), ""))
        return "; ".join(m for m in msgs if m)

    def why_none_ok(self) -> str:
        """Why no candidate is ok ("" when some is): the counts, and the first unreachable or colliding one."""
        s = self.summary
        if s.ok or not len(self):
            return ""
        code = 1 if s.unreachable else 2
        first = int(np.flatnonzero(self.status_code == code)[0])
        return (
            f"no candidate is ok: {s.unreachable} of {s.evaluated} unreachable, {s.colliding} colliding; "
            f"e.g. candidate {first}: {self.reason(first)}"
        )

    def grasp(self, i: int, name: str | None = None) -> Grasp:
        """Candidate i as a :class:`Grasp` with its explicit joints (what the top-k files hold)."""
        from dataclasses import replace as dc_replace

        base = self.problem.base
        pts = self.points_object(i)
        contacts = [dc_replace(c, p_object=np.array(pt)) for c, pt in zip(base.contacts, pts, strict=True)]
        return dc_replace(
            base,
            contacts=contacts,
            q=self.q(i),
            ik_start=None,
            name=name or f"{self.problem.name}_candidate{i}",
        )

    def record_columns(self) -> list[str]:
        """The columns of :meth:`records`."""
        p = self.problem
        cols = ["rank", "candidate", f"score [{p.metric.units}]", f"max {p.metric.symbol}", "max axis (world)"]
        return cols + ["isotropy"] + [f"{c.name} (az, el) [deg]" for c in p.contacts]

    def records(self, k: int | None = None) -> list[dict[str, str]]:
        """The top-k candidates as rows of text cells (rank, candidate, score, max M and axis, isotropy, points)."""
        p = self.problem
        cols = self.record_columns()
        rows = []
        for i in self.top(k):
            ax = " ".join(f"{x:+.3f}" for x in np.where(np.abs(self.max_axis[i]) < 5e-4, 0.0, self.max_axis[i]))
            cells = [str(int(self.rank[i])), str(int(i)), f"{self.score[i]:.4e}", f"{self.maximum[i]:.4e}", f"[{ax}]"]
            cells.append(f"{self.isotropy[i]:.4f}")
            for c in range(len(p.contacts)):
                az, el = p.angles_deg[c][int(self.point_indices[i, c])]
                cells.append("fixed" if np.isnan(az) else f"{az:.1f}, {el:.1f}")
            rows.append(dict(zip(cols, cells, strict=True)))
        return rows

    def table(self, k: int | None = None, fmt: OutputFormat | str = OutputFormat.TABLE) -> str:
        """The top-k candidates as aligned text (or ``markdown``, ``csv``, ``json``); a header when there is none."""
        return render_records(self.records(k), fmt, columns=self.record_columns())


# ---------------------------------------------------------------------- solving
def plan_groups(p: SweepProblem) -> tuple[list[_GroupTable], str]:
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
        jids = sorted(
            {
                int(i)
                for c in members
                for i in mdl.supports[mdl.frames[hand.frame_id(contacts[c].link)].parentJoint]
                if i > 0 and mdl.nvs[i] > 0
            }
        )
        idx_q = np.array([int(mdl.idx_qs[j]) for j in jids], dtype=int)
        idx_v = np.array([int(mdl.idx_vs[j]) for j in jids], dtype=int)
        fingers = [f.name for f in hand.fingers if set(f.idx_v) & set(idx_v.tolist())]
        tuples = np.array(list(itertools.product(*(range(len(p.candidates[c])) for c in members))), dtype=int)
        cols = np.flatnonzero(np.abs(hand.coupling_map.B[idx_v]).sum(axis=0) > 0) if hand.is_coupled else idx_v
        tables.append(
            _GroupTable(contacts=members, idx_q=idx_q, idx_v=idx_v, idx_cols=cols, fingers=fingers, tuples=tuples)
        )
    grouped = {f for t in tables for f in t.fingers}
    static = [f.name for f in hand.fingers if f.name not in grouped]
    static_reason = ""
    if static:
        report0 = checker_for(hand, p.obj).report(hand.configuration(p.q_start), fingers=static, closest_only=True)
        pen = [d for d in report0.closest_per_part() if d.penetrates(p.penetration_tolerance)]
        static_reason = "; ".join(d.describe() for d in pen)
    return tables, static_reason


@dataclass(frozen=True)
class CostBlock:
    """One contact group's metric blocks at T point tuples (or solutions): what a combination sums.

    Attributes
    ----------
    contacts
        The group's contacts (indices into the problem's contacts, in the rows' order).
    idx_cols
        The columns of the full constraint matrix its rows occupy (joints, or z on a coupled hand).
    A, S
        Constraint blocks (T, m_g, len(idx_cols)) and (T, m_g, d) (:func:`metric_constraints`).
    Q, fast
        Their unreduced costs (T, d, d) (:func:`constraint_cost`) and where those are batched (T,).
    """

    contacts: Sequence[int]
    idx_cols: np.ndarray
    A: np.ndarray
    S: np.ndarray
    Q: np.ndarray
    fast: np.ndarray

    @classmethod
    def build(
        cls,
        metric: Metric,
        model: ContactModel,
        contacts: Sequence[int],
        idx_cols: np.ndarray,
        J_contacts: np.ndarray,
        r_ref_contacts: np.ndarray,
        normals_world: np.ndarray,
    ) -> CostBlock:
        """The group's blocks from its contacts' Jacobians (T, k_g, 6, n), r and normals (T, k_g, 3).

        ``metric_constraints`` on the group's contacts, cut to its columns ``idx_cols``, then their costs
        from one batched SVD (``constraint_cost``).
        """
        A, S = metric_constraints(metric, model, J_contacts, r_ref_contacts, normals_world)
        A = np.ascontiguousarray(A[:, :, idx_cols])
        S = np.ascontiguousarray(np.broadcast_to(S, (A.shape[0], *S.shape[-2:])) if S.ndim == 2 else S)
        Q, fast = constraint_cost(A, S)
        return cls(contacts, idx_cols, A, S, Q, fast)


@dataclass(frozen=True)
class MetricInputs:
    """What the metric stage needs, as plain arrays (no hand): the groups' cost blocks.

    A candidate's unreduced cost is the sum of its groups' blocks Q_g (see the module docstring); the exact
    path stacks the groups' constraint blocks A_g, S_g. ``shape`` is the number of entries per group; a
    candidate's index is its position in the C-order grid of one entry per group.
    """

    metric: Metric
    model: ContactModel
    coupling: Coupling
    task_directions: np.ndarray | None
    n_contacts: int
    n_columns: int
    shape: tuple[int, ...]
    blocks: tuple[CostBlock, ...]


@dataclass(frozen=True)
class ChunkMetrics:
    """The metric at candidates ``index`` (their extrema, task values and how many took the exact path)."""

    index: np.ndarray
    maximum: np.ndarray
    max_axis: np.ndarray
    minimum: np.ndarray
    min_axis: np.ndarray
    isotropy: np.ndarray
    reachable_dim: np.ndarray
    task_values: np.ndarray
    n_exact: int


def metric_inputs(p: SweepProblem, tables: Sequence[_GroupTable]) -> MetricInputs:
    """The metric stage's inputs of a sweep whose groups are solved (only their metric blocks are kept)."""
    return MetricInputs(
        metric=p.metric,
        model=ContactModel.parse(p.base.model),  # type: ignore[arg-type]
        coupling=p.coupling,
        task_directions=p.task_directions,
        n_contacts=len(p.contacts),
        n_columns=p.hand.n_independent,
        shape=tuple(len(t.tuples) for t in tables),
        blocks=tuple(CostBlock(t.contacts, t.idx_cols, t.A, t.S, t.Q, t.fast) for t in tables),
    )


def metric_chunk(inputs: MetricInputs, index: np.ndarray) -> ChunkMetrics:
    """The metric at candidates ``index`` (all reachable and clear): sums of group blocks, then ``finish``.

    Each candidate's numbers depend on that candidate alone, so any split into chunks gives the same table.
    """
    idx = np.asarray(index, dtype=np.int64)
    gi = np.stack(np.unravel_index(idx, inputs.shape), axis=1) if len(idx) else np.zeros((0, len(inputs.shape)), int)
    tables = inputs.blocks
    Q = sum(t.Q[gi[:, g]] for g, t in enumerate(tables))
    fast = np.logical_and.reduce([t.fast[gi[:, g]] for g, t in enumerate(tables)])

    def stacked(i: int) -> tuple[np.ndarray, np.ndarray]:
        return _stacked_constraints(tables, gi[i], inputs.n_contacts, inputs.n_columns)

    batch = finish(inputs.metric, inputs.model, inputs.coupling, np.asarray(Q), fast, stacked)
    dirs = inputs.task_directions
    return ChunkMetrics(
        index=idx,
        maximum=batch.maximum,
        max_axis=batch.max_axis,
        minimum=batch.minimum,
        min_axis=batch.min_axis,
        isotropy=batch.isotropy,
        reachable_dim=batch.reachable_dim,
        task_values=np.zeros((len(idx), 0)) if dirs is None else batch.values(dirs).reshape(len(idx), -1),
        n_exact=batch.n_exact,
    )


class SweepExecutor(Protocol):
    """Where a sweep's two stages run: in this process (the default), or on a Dask cluster.

    Both methods yield results as they finish, in any order; :func:`solve_sweep` puts them in place, so
    every executor gives the table of the serial run.
    """

    def solve_groups(
        self, problem: SweepProblem, tables: Sequence[_GroupTable], tasks: Sequence[tuple[int, int, int]]
    ) -> Iterator[GroupRows]:
        """Solve each ``(group, start, stop)`` (:func:`solve_group_rows`)."""
        ...

    def metric_chunks(self, inputs: MetricInputs, chunks: Sequence[np.ndarray]) -> Iterator[ChunkMetrics]:
        """The metric of each chunk of candidates (:func:`metric_chunk`)."""
        ...


class InProcess:
    """Both stages one task after another in this process."""

    def solve_groups(
        self, problem: SweepProblem, tables: Sequence[_GroupTable], tasks: Sequence[tuple[int, int, int]]
    ) -> Iterator[GroupRows]:
        """Solve each ``(group, start, stop)`` here, in order."""
        for g, a, b in tasks:
            yield solve_group_rows(problem, tables[g], g, a, b)

    def metric_chunks(self, inputs: MetricInputs, chunks: Sequence[np.ndarray]) -> Iterator[ChunkMetrics]:
        """The metric of each chunk here, in order."""
        for idx in chunks:
            yield metric_chunk(inputs, idx)


def split_tasks(tables: Sequence[_GroupTable], size: int) -> list[tuple[int, int, int]]:
    """Each group's tuples in ranges of at most ``size``: the first stage's tasks ``(group, start, stop)``."""
    return [(g, a, min(a + size, len(t.tuples))) for g, t in enumerate(tables) for a in range(0, len(t.tuples), size)]


def solve_sweep(
    problem: SweepProblem,
    *,
    progress: bool | None = False,
    executor: SweepExecutor | None = None,
    group_task_size: int = 64,
    chunk_size: int = CHUNK,
) -> SweepResult:
    """Evaluate every candidate of a sweep (see the module docstring for how the work is shared).

    Parameters
    ----------
    problem
        The sweep.
    progress
        Show tqdm progress bars on stderr: True, False, or None (only on a terminal).
    executor
        Where the two stages run (:class:`InProcess` by default; :mod:`dexmanip.distributed` runs them on
        Dask). The result does not depend on it.
    group_task_size, chunk_size
        Point tuples per first-stage task, candidates per metric chunk.

    Returns
    -------
    SweepResult
        Status and metrics of every candidate, ranked.
    """
    from tqdm import tqdm

    p = problem
    hand = p.hand
    executor = InProcess() if executor is None else executor
    contacts = p.contacts
    tables, static_reason = plan_groups(p)

    # ---- per-group IK, kinematics, blocks, collisions (once per group and point tuple)
    t0 = time.perf_counter()
    n_solves = sum(len(t.tuples) for t in tables)
    bar = tqdm(total=n_solves, desc="IK + Jacobians", unit="solve", file=sys.stderr, disable=_disable(progress))
    solved: list[list[GroupRows]] = [[] for _ in tables]
    for rows in executor.solve_groups(p, tables, split_tasks(tables, max(1, group_task_size))):
        solved[rows.group].append(rows)
        bar.update(rows.stop - rows.start)
    bar.close()
    for table, rows_of_group in zip(tables, solved, strict=True):
        _fill(table, rows_of_group)
    t1 = time.perf_counter()

    # ---- combinations
    shape = tuple(len(t.tuples) for t in tables)
    N = math.prod(shape)
    gidx = np.indices(shape).reshape(len(shape), -1).T  # (N, G), last group fastest
    point_idx = np.zeros((N, len(contacts)), dtype=int)
    code = np.zeros(N, dtype=np.int8)
    residual = np.zeros(N)
    depth = np.zeros(N)
    for g, table in enumerate(tables):
        point_idx[:, table.contacts] = table.tuples[gidx[:, g]]
        st = table.code[gidx[:, g]]
        code = np.where(st == 1, 1, np.where((st == 2) & (code == 0), 2, code)).astype(np.int8)
        residual = np.maximum(residual, table.residual[gidx[:, g]])
        depth = np.maximum(depth, table.depth[gidx[:, g]])
    if static_reason:
        code = np.where(code == 0, 2, code).astype(np.int8)
        for t in tables:
            t.reason = [r or f"a finger without contact collides: {static_reason}" for r in t.reason]
    n_dir = 0 if p.task_directions is None else p.task_directions.shape[0]
    task_values = np.full((N, n_dir), np.nan)
    maximum, minimum, isotropy = np.full(N, np.nan), np.full(N, np.nan), np.full(N, np.nan)
    max_axis, min_axis = np.full((N, 3), np.nan), np.full((N, 3), np.nan)
    reachable = np.zeros(N, dtype=np.int8)
    ok_idx = np.flatnonzero(code == 0)
    n_exact = 0
    bar = tqdm(total=len(ok_idx), desc="metrics", unit="cand", file=sys.stderr, disable=_disable(progress))
    chunks = [ok_idx[a : a + chunk_size] for a in range(0, len(ok_idx), max(1, chunk_size))]
    for part in executor.metric_chunks(metric_inputs(p, tables), chunks):
        idx = part.index
        maximum[idx], minimum[idx], isotropy[idx] = part.maximum, part.minimum, part.isotropy
        max_axis[idx], min_axis[idx] = part.max_axis, part.min_axis
        reachable[idx] = part.reachable_dim
        if n_dir:
            task_values[idx] = part.task_values
        n_exact += part.n_exact
        bar.update(len(idx))
    bar.close()
    t2 = time.perf_counter()

    score = np.full(N, np.nan)
    score[ok_idx] = task_values[ok_idx].min(axis=1) if n_dir else minimum[ok_idx]
    order = ok_idx[np.lexsort((ok_idx, -score[ok_idx]))] if len(ok_idx) else ok_idx
    # fingers of different groups meet only in a combination: check them down the ranking, best first, until
    # top_k candidates are free of finger-finger overlaps (the candidates further down are not checked)
    overlap_reason: dict[int, str] = {}
    if len(tables) > 1:
        checker = checker_for(hand, p.obj)
        cross_pairs = [(a, b) for s, t in itertools.combinations(tables, 2) for a in s.fingers for b in t.fingers]
        clean = 0
        for i in order:
            if clean >= max(p.top_k, 1):
                break
            q_i = np.array(p.q_start, dtype=float)
            for g, table in enumerate(tables):
                q_i[table.idx_q] = table.q[gidx[i, g]]
            rep = checker.report(hand.configuration(q_i), fingers=(), finger_pairs=cross_pairs, closest_only=True)
            bad = [d for d in rep.closest_per_finger_pair() if d.penetrates(p.penetration_tolerance)]
            if bad:
                code[i] = 2
                depth[i] = max(depth[i], rep.overlap)
                overlap_reason[int(i)] = "; ".join(d.describe() for d in bad)
            else:
                clean += 1
        if overlap_reason:
            ok_idx = np.flatnonzero(code == 0)
            order = np.array([i for i in order if int(i) not in overlap_reason], dtype=int)
            score[list(overlap_reason)] = np.nan
    rank = np.zeros(N, dtype=np.int64)
    rank[order] = np.arange(1, len(order) + 1)
    best = int(order[0]) if len(order) else None
    summary = SweepSummary(
        evaluated=N,
        ok=int(np.sum(code == 0)),
        unreachable=int(np.sum(code == 1)),
        colliding=int(np.sum(code == 2)),
        best_score=None if best is None else float(score[best]),
        best_index=best,
        ik_solves=n_solves,
        seconds_ik=t1 - t0,
        seconds_metrics=t2 - t1,
        exact_path=n_exact,
        metric=p.metric,
    )
    return SweepResult(
        problem=p,
        point_indices=point_idx,
        status_code=code,
        ik_residual=residual,
        penetration=depth,
        task_values=task_values,
        score=score,
        maximum=maximum,
        max_axis=max_axis,
        minimum=minimum,
        min_axis=min_axis,
        isotropy=isotropy,
        reachable_dim=reachable,
        rank=rank,
        summary=summary,
        groups=tuple(tables),
        group_index=gidx,
        overlaps=overlap_reason,
    )


def _stacked_constraints(
    tables: Sequence[CostBlock], gi: np.ndarray, n_contacts: int, nv: int
) -> tuple[np.ndarray, np.ndarray]:
    """The full (A, S) of one candidate, in contact order, from its groups' cached blocks (exact path).

    ``nv`` is the number of Jacobian columns (joints, or independent coordinates of a coupled hand).
    """
    rows: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for g, table in enumerate(tables):
        t = int(gi[g])
        m_c = table.A.shape[1] // len(table.contacts)
        for j, c in enumerate(table.contacts):
            A_c = np.zeros((m_c, nv))
            A_c[:, table.idx_cols] = table.A[t, j * m_c : (j + 1) * m_c]
            rows[c] = (A_c, table.S[t, j * m_c : (j + 1) * m_c])
    A = np.vstack([rows[c][0] for c in range(n_contacts)])
    S = np.vstack([rows[c][1] for c in range(n_contacts)])
    return A, S


def _disable(progress: bool | None) -> bool | None:
    return None if progress is None else not progress
