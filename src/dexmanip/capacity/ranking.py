"""A solved sweep's candidates ranked by a capacity (force along d by default): one LP per ``ok`` candidate.

The LP of a candidate joins its contacts' blocks (:mod:`dexmanip.capacity.generators`): each contact's
generators, joint torques and velocity rows depend on that contact's point and its finger's joints only, so
they are built once per (contact group, point tuple) of the sweep (its IK solutions, :mod:`dexmanip.studies.
sweep`) and joined per candidate. Candidates the sweep found unreachable or colliding get NaN. Finger-finger
overlaps between groups are checked by the sweep only down its own ranking: check the top of this ranking
with ``dexmanip analyze`` (or place) before relying on it.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from ..directions import normalize_directions
from ..studies.sweep import SweepResult
from ..vocabulary import Capacity, ContactModel
from .generators import DEFAULT_CONE_EDGES, DEFAULT_FRICTION, DEFAULT_TORSIONAL_FRICTION, ContactBlocks, contact_blocks
from .limits import JointLimits, joint_limits
from .lp import CapacityProblem

__all__ = ["CapacityRanking", "rank_by_capacity"]


@dataclass(frozen=True)
class CapacityRanking:
    """Every candidate's capacity along one direction, and the ``ok`` candidates ranked by it.

    Attributes
    ----------
    kind, direction
        The capacity and its unit direction d (or axis k), world axes.
    values
        The capacity of each candidate [N, N m, m/s or rad/s], (N,); NaN unless ``ok``, inf if unbounded.
    order
        The ``ok`` candidates, largest capacity first (ties keep candidate order).
    seconds_blocks, seconds_lp
        Time building the contact blocks, and solving the LPs (wall clock) [s].
    workers
        Processes that solved the LPs.
    """

    kind: Capacity
    direction: np.ndarray
    values: np.ndarray = field(repr=False)
    order: np.ndarray = field(repr=False)
    seconds_blocks: float
    seconds_lp: float
    workers: int

    def top(self, k: int = 5) -> np.ndarray:
        """The k best candidates, best first."""
        return self.order[:k]


def rank_by_capacity(
    result: SweepResult,
    direction: Sequence[float] | np.ndarray,
    *,
    kind: Capacity | str = Capacity.FORCE,
    model: ContactModel | str = ContactModel.HARD_FINGER,
    friction: float = DEFAULT_FRICTION,
    cone_edges: int = DEFAULT_CONE_EDGES,
    torsional_friction: float = DEFAULT_TORSIONAL_FRICTION,
    limits: JointLimits | None = None,
    workers: int = 0,
) -> CapacityRanking:
    """Rank a solved sweep's ``ok`` candidates by ``kind`` along ``direction`` (module notes).

    ``limits`` default to the base grasp's (the model's, with the grasp file's overrides); ``workers`` >= 2
    solves the LPs in that many processes (chunks of candidates; the same values as in-process).
    """
    t0 = time.perf_counter()
    kind = Capacity.parse(kind, "capacity")
    d = normalize_directions(direction)
    p = result.problem
    base, hand, obj = p.base, p.hand, p.obj
    lim = joint_limits(hand, base.limits) if limits is None else limits
    p_ref = base.p_world_reference()
    B = hand.coupling_map.B if hand.is_coupled else None
    settings = {
        "model": model,
        "friction": friction,
        "cone_edges": cone_edges,
        "torsional_friction": torsional_friction,
    }
    tables: list[list[ContactBlocks | None]] = []
    for table in result.groups:
        rows: list[ContactBlocks | None] = []
        for t in range(len(table.tuples)):
            if int(table.code[t]) != 0:  # unreachable or colliding: no candidate of it is ok
                rows.append(None)
                continue
            q = np.array(p.q_start, dtype=float)
            q[table.idx_q] = table.q[t]
            conf = hand.configuration(q)
            J, pts, normals = [], [], []
            for pos, c in enumerate(table.contacts):
                link = p.contacts[c].link
                p_world = obj.to_world(p.candidates[c][int(table.tuples[t, pos])])
                Jc = conf.point_jacobian(link, conf.point_in_frame(link, p_world))
                J.append(Jc if B is None else Jc @ B)
                pts.append(p_world)
                normals.append(obj.normal(p_world))
            rows.append(contact_blocks(np.stack(J), np.stack(pts), np.stack(normals), p_ref, **settings))  # type: ignore[arg-type]
        tables.append(rows)
    names = tuple(p.contacts[c].name for table in result.groups for c in table.contacts)
    ok = np.flatnonzero(result.status_code == 0)
    t1 = time.perf_counter()
    job = _Job(tables, result.group_index[ok], names, p_ref, lim, kind, d)
    if workers >= 2 and len(ok) > 1:
        chunks = np.array_split(np.arange(len(ok)), workers * 4)
        with ProcessPoolExecutor(max_workers=workers) as pool:
            parts = list(pool.map(job.solve, chunks))
        ok_values = np.concatenate(parts)
    else:
        ok_values = job.solve(np.arange(len(ok)))
    values = np.full(len(result), np.nan)
    values[ok] = ok_values
    order = ok[np.argsort(-ok_values, kind="stable")]
    return CapacityRanking(kind, d, values, order, t1 - t0, time.perf_counter() - t1, max(1, workers))


@dataclass(frozen=True)
class _Job:
    """What a worker needs (plain arrays): the blocks by group and tuple, and the candidates' tuples."""

    tables: list[list[ContactBlocks | None]]
    group_index: np.ndarray  # (n_ok, G)
    names: tuple[str, ...]
    p_ref: np.ndarray
    limits: JointLimits
    kind: Capacity
    direction: np.ndarray

    def solve(self, rows: np.ndarray) -> np.ndarray:
        out = np.empty(len(rows))
        for j, i in enumerate(rows):
            blocks = [self.tables[g][int(t)] for g, t in enumerate(self.group_index[i])]
            problem = CapacityProblem.from_blocks(
                blocks,  # type: ignore[arg-type]
                name="candidate",
                contact_names=self.names,
                p_world_reference=self.p_ref,
                limits=self.limits,
            )
            out[j] = problem.solve(self.direction, kinds=[self.kind])[self.kind].value
        return out
