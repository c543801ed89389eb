"""Solving a sweep: its two stages on an executor, then the combinations, the ranking and the finger overlaps.

Stage one solves each contact group's point tuples in ranges (:func:`~.groups.solve_group_rows`), stage two
the metric of chunks of candidates (:func:`~.metrics.metric_chunk`); both run as tasks of one
:class:`~dexmanip.run.executor.Executor` (in this process by default, or on Dask), whose results are put in
place, so every executor gives the table of the serial run. How a task gets the sweep is its
:class:`SweepSource`: in this process the problem itself (:class:`Planned`); on a cluster the recipe each
worker rebuilds it from (:class:`dexmanip.distributed.SweepRecipe`: no Pinocchio object crosses the wire).
"""

from __future__ import annotations

import itertools
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ...errors import DexmanipError
from ...formatting import one_line
from ...geometry_collision import checker_for
from ...run.executor import Executor, InProcess
from ...vocabulary import ContactModel
from .groups import GroupRows, GroupTable, fill_table, plan_groups, solve_group_rows
from .metrics import CHUNK, ChunkMetrics, CostBlock, MetricInputs, metric_chunk
from .problem import SweepProblem
from .result import SweepResult, SweepSummary

#: A first-stage task: ``fn(shared, (group, start, stop))`` gives those rows of the group (:class:`GroupRows`).
GroupTask = Callable[[Any, tuple[int, int, int]], GroupRows]


class SweepSource(Protocol):
    """How the first stage's tasks get their sweep: a task function, and the data every task shares."""

    def group_task(self) -> tuple[GroupTask, Any]:
        """``(fn, shared)``: on a cluster, a module-level function and plain data (nothing to import to scatter)."""
        ...


@dataclass(frozen=True)
class Planned:
    """The sweep itself, planned: the source of tasks that run in this process."""

    problem: SweepProblem
    tables: Sequence[GroupTable]

    def group_task(self) -> tuple[GroupTask, Any]:
        """:func:`planned_rows`, shared this plan."""
        return planned_rows, self


def planned_rows(planned: Planned, task: tuple[int, int, int]) -> GroupRows:
    """A first-stage task in this process: the IK rows ``(group, start, stop)`` of the planned sweep."""
    g, start, stop = task
    return solve_group_rows(planned.problem, planned.tables[g], g, start, stop)


def _task_result(result: Any) -> Any:
    """A stage's result, or its task's exception raised (a cluster yields them in place of results)."""
    if isinstance(result, DexmanipError):
        raise result
    if isinstance(result, BaseException):
        raise DexmanipError(f"a sweep task failed: {type(result).__name__}: {one_line(str(result))}") from result
    return result


def metric_inputs(p: SweepProblem, tables: Sequence[GroupTable]) -> MetricInputs:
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


def split_tasks(tables: Sequence[GroupTable], size: int) -> list[tuple[int, int, int]]:
    """Each group's tuples in ranges of at most ``size``: the first stage's tasks ``(group, start, stop)``."""
    return [(g, a, min(a + size, len(t.tuples))) for g, t in enumerate(tables) for a in range(0, len(t.tuples), size)]


def solve_sweep(
    problem: SweepProblem,
    *,
    progress: bool | None = False,
    executor: Executor | None = None,
    source: SweepSource | None = None,
    group_task_size: int = 64,
    chunk_size: int = CHUNK,
) -> SweepResult:
    """Evaluate every candidate of a sweep (see :mod:`dexmanip.studies.sweep` for how the work is shared).

    Parameters
    ----------
    problem
        The sweep.
    progress
        Show tqdm progress bars on stderr: True, False, or None (only on a terminal).
    executor
        Where the two stages run, entered (:class:`~dexmanip.run.executor.InProcess` by default; a
        :class:`~dexmanip.distributed.DaskCluster` runs them on Dask). The result does not depend on it.
    source
        How the first stage's tasks get the sweep: the problem itself by default (:class:`Planned`); on a
        cluster the recipe the workers rebuild it from (:class:`~dexmanip.distributed.SweepRecipe`).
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
    source = Planned(p, tables) if source is None else source

    # ---- per-group IK, kinematics, blocks, collisions (once per group and point tuple)
    t0 = time.perf_counter()
    n_solves = sum(len(t.tuples) for t in tables)
    bar = tqdm(total=n_solves, desc="IK + Jacobians", unit="solve", file=sys.stderr, disable=_disable(progress))
    solved: list[list[GroupRows]] = [[] for _ in tables]
    tasks = split_tasks(tables, max(1, group_task_size))
    fn, shared = source.group_task()
    for _, result in executor.map_unordered(fn, shared, tasks, name="sweep-ik"):
        rows: GroupRows = _task_result(result)
        solved[rows.group].append(rows)
        bar.update(rows.stop - rows.start)
    bar.close()
    for table, rows_of_group in zip(tables, solved, strict=True):
        fill_table(table, rows_of_group)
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
    metrics = {"task_values": np.full((N, n_dir), np.nan), "reachable_dim": np.zeros(N, dtype=np.int8)}
    metrics |= {name: np.full(N, np.nan) for name in ("maximum", "minimum", "isotropy")}
    metrics |= {name: np.full((N, 3), np.nan) for name in ("max_axis", "min_axis")}
    ok_idx = np.flatnonzero(code == 0)
    n_exact = 0
    bar = tqdm(total=len(ok_idx), desc="metrics", unit="cand", file=sys.stderr, disable=_disable(progress))
    chunks = [ok_idx[a : a + chunk_size] for a in range(0, len(ok_idx), max(1, chunk_size))]
    for _, chunk in executor.map_unordered(metric_chunk, metric_inputs(p, tables), chunks, name="sweep-metrics"):
        part: ChunkMetrics = _task_result(chunk)
        for name, values in metrics.items():
            values[part.index] = getattr(part, name)
        n_exact += part.n_exact
        bar.update(len(part.index))
    bar.close()
    t2 = time.perf_counter()

    score = np.full(N, np.nan)
    score[ok_idx] = metrics["task_values"][ok_idx].min(axis=1) if n_dir else metrics["minimum"][ok_idx]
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
        score=score,
        rank=rank,
        summary=summary,
        groups=tuple(tables),
        group_index=gidx,
        overlaps=overlap_reason,
        **metrics,
    )


def _disable(progress: bool | None) -> bool | None:
    return None if progress is None else not progress
