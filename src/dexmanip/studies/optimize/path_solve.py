"""Solving Problem 2 along a known path (and over the workpiece's placement): the stages and the result.

:func:`optimize_path` is what :func:`~dexmanip.studies.optimize.optimize` runs for a problem with a
``trajectory`` (or a ``placement``). The optimiser chooses the start grasp: the posture q_0 and the contacts
at the first waypoint; every candidate is judged by following the path (:func:`~.path.judge`, i.e.
:func:`dexmanip.trajectory.follow`, on the path refined ``refine`` times, with the singularity-crossing check
of :func:`~.path.crossing_signs`), and a candidate whose path fails anywhere is infeasible.

1. The base grasp, moved onto the first waypoint, is judged (its per-waypoint values and first failure are
   reported).
2. Coarse: the single-instant coarse stage's candidates (:mod:`~.starts`) at the first waypoint, each
   followed along the path and every combination ranked by F over the waypoints (:mod:`~.path_starts`),
   give ``starts`` diverse start grasps; the base grasp is one more.
3. Local: from each start, SLSQP over q_0 with every waypoint's rows (:mod:`~.path_local`); the start and
   the end point (contacts put on the surface, IK polished, as the single-instant solve does) are both
   judged by following the path, and the better is that start's result (so the local stage never loses
   what its start had).
4. Placement (with ``placement``): from the best grasp at x = 0, a coordinate pattern search over the free
   placement coordinates (steps of half each range, halved 4 times when no move improves): each trial moves
   the workpiece, solves IK for the same contacts from the current posture and follows the moved path; a
   move is kept only when it ranks better. Then one local solve at the placement found. Since x = 0 is the
   search's start and a move is kept only when better, the result is at least the x = 0 optimum.

Ranking (:meth:`~.path.PathOutcome.rank`): a grasp that follows the whole path and meets the start's
constraints (its :class:`~.results.ConstraintReport`) beats every other; then more waypoints ok; then F.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from ...errors import DexmanipError
from ...grasp import Grasp, place
from ...vocabulary import Status
from .evaluator import _Evaluator
from .final import _base, _Budget, _Progress, _report, _result, _scale, _surface_grasp, _top, _with_base
from .local import _minimize
from .path import PathOutcome, PathTask, judge, moved_grasp, placement_text
from .path_local import _PathLocal
from .path_starts import _PathRanker
from .problem import OptimizationProblem
from .results import OptimizationResult, StartResult
from .starts import _coarse, _Start

__all__ = ["PATTERN_LEVELS", "optimize_path"]

#: How many times the placement search halves its steps.
PATTERN_LEVELS = 4


@dataclasses.dataclass
class _Stage:
    """One placement x: its problems, evaluators and the trajectory that judges a grasp there."""

    x: np.ndarray
    problem: OptimizationProblem  # the base at the first (placed) waypoint, every tangent as a direction
    ev: _Evaluator
    evs: list[_Evaluator]  # one per waypoint: the object at its pose, its tangent the one axis
    trajectory: Any
    refine: int = 1


def _stage(problem: OptimizationProblem, task: PathTask, x: np.ndarray, base: Grasp | None = None) -> _Stage:
    """Build the problems of placement x (``base``: the grasp to move onto the first waypoint)."""
    positions, rotations = task.poses(x)
    tangents = task.tangents(x)
    start = moved_grasp(problem.base if base is None else base, positions[0], rotations[0])
    p0 = dataclasses.replace(problem, base=start, directions=tangents, trajectory=None, placement=None)
    evs = []
    for k in range(len(task)):
        at = moved_grasp(start, positions[k], rotations[k])
        evs.append(_Evaluator(dataclasses.replace(p0, base=at, directions=tangents[k : k + 1], objective="min")))
    traj = _trajectory(problem, task, start, x)
    return _Stage(x=np.asarray(x, float), problem=p0, ev=_Evaluator(p0), evs=evs, trajectory=traj, refine=task.refine)


def _trajectory(problem: OptimizationProblem, task: PathTask, start: Grasp, x: np.ndarray) -> Any:
    """The trajectory problem that judges ``start`` (its object at the first waypoint of placement x)."""
    c = problem.constraints
    return task.trajectory(
        start,
        problem.metric,
        penetration_tolerance=c.penetration_tolerance,
        force_closure=c.stable,
        x=x,
        name=f"{problem.name}_path",
    )


def _judge(stage: _Stage, grasp: Grasp, objective: str) -> PathOutcome | None:
    try:
        return judge(stage.trajectory, grasp, objective, stage.x, stage.refine)
    except DexmanipError:
        return None


def _key(report_ok: bool, outcome: PathOutcome | None) -> tuple[int, int, int, float]:
    if outcome is None:
        return (0, 0, -1, -math.inf)
    done, n_ok, value = outcome.rank()
    return (int(report_ok and bool(done)), done, n_ok, value)


@dataclasses.dataclass
class _Final:
    grasp: Grasp
    residual: float
    outcome: PathOutcome | None
    report: Any
    report_ok: bool
    origin: str
    start_value: float
    raw: Any = None
    converged: bool = False
    evaluations: int = 0
    seconds: float = 0.0

    @property
    def key(self) -> tuple[int, int, int, float]:
        return _key(self.report_ok, self.outcome)


def _candidate(stage: _Stage, q: np.ndarray, name: str, origin: str, start_value: float) -> _Final:
    """The grasp at q (contacts on the surface, IK polished), its start report and its path."""
    p = stage.problem
    grasp, residual = _surface_grasp(p, stage.ev, q, name)
    placed = place(grasp)
    report = _report(p, stage.ev, placed, residual)
    outcome = _judge(stage, grasp, _objective(p))
    ok = not report.violations(p.constraints)
    return _Final(grasp, residual, outcome, report, ok, origin, start_value)


def _objective(problem: OptimizationProblem) -> str:
    return "min" if problem.trajectory is None else problem.trajectory.objective


def _local(stage: _Stage, st: _Start, objective: str, top: float, deadline: float | None, index: int) -> _Final:
    """Judge a start, solve locally from it, judge the end point; the better of the two."""
    ts = time.perf_counter()
    e0 = sum(ev.evaluations for ev in stage.evs)
    before = _candidate(stage, st.q, f"{stage.problem.name}_start{index}", st.origin, st.value)
    start_value = before.outcome.value if before.outcome is not None else -math.inf
    before.start_value = start_value
    try:
        q, raw, _ = _minimize(_PathLocal(stage.evs, _scale(st, top), objective), st.q, deadline)
    except (np.linalg.LinAlgError, ValueError, DexmanipError):
        q, raw = np.array(st.q), None
    after = _candidate(stage, q, f"{stage.problem.name}_start{index}", st.origin, start_value)
    best = after if after.key >= before.key else before
    best.raw, best.converged = raw, bool(raw is not None and raw.success)
    best.evaluations = sum(ev.evaluations for ev in stage.evs) - e0
    best.seconds = time.perf_counter() - ts
    return best


def _placement_search(
    problem: OptimizationProblem, task: PathTask, best: _Final, deadline: float | None
) -> tuple[np.ndarray, Grasp, PathOutcome | None, int]:
    """Coordinate pattern search over the free placement coordinates from x = 0 (module docstring, step 4)."""
    pl = problem.placement
    assert pl is not None
    b = pl.bounds
    x = pl.start()
    grasp, outcome = best.grasp, best.outcome
    key = _key(True, outcome)
    trials = 0
    free = pl.free
    steps = (b[:, 1] - b[:, 0]) / 2.0
    objective = task.objective
    hand = problem.hand
    for _ in range(PATTERN_LEVELS + 1):
        improved = True
        while improved:
            improved = False
            for d in free:
                for sign in (1.0, -1.0):
                    if deadline is not None and time.perf_counter() >= deadline:
                        return x, grasp, outcome, trials
                    x_try = x.copy()
                    x_try[d] = np.clip(x[d] + sign * steps[d], b[d, 0], b[d, 1])
                    if x_try[d] == x[d]:
                        continue
                    trials += 1
                    moved = _move(hand, grasp, task, x_try)
                    if moved is None:
                        continue
                    try:
                        out = judge(_trajectory(problem, task, moved, x_try), moved, objective, x_try, task.refine)
                    except DexmanipError:
                        continue
                    k = _key(True, out)
                    if k > key:
                        x, grasp, outcome, key, improved = x_try, moved, out, k, True
        steps = steps / 2.0
    return x, grasp, outcome, trials


def _move(hand: Any, grasp: Grasp, task: PathTask, x: np.ndarray) -> Grasp | None:
    """The grasp moved onto the first waypoint of the path placed by x: IK for the same contacts from its q."""
    positions, rotations = task.poses(x)
    moved = moved_grasp(grasp, positions[0], rotations[0])
    try:
        placed = place(moved)
    except DexmanipError:
        return None
    if placed.ik is not None and not placed.ik.is_feasible():
        return None
    return dataclasses.replace(moved, q=np.array(placed.q), ik_start=None)


def optimize_path(
    problem: OptimizationProblem, *, progress: bool | None = False, max_seconds: float | None = None
) -> OptimizationResult:
    """Solve Problem 2 along the problem's path (and placement): see the module docstring.

    Returns
    -------
    OptimizationResult
        ``best`` is the start grasp (its object at the first, placed, waypoint), ``value`` its F over the
        path, ``values`` its M(t_k) per waypoint, ``path`` / ``base_path`` the best and the base grasp
        followed along the path (per-waypoint values, first failure, placement).
    """
    clock = _Budget(max_seconds)
    deadline = clock.deadline
    task = problem.trajectory
    if task is None:  # optimization_problem refuses a placement without a trajectory
        raise DexmanipError("a workpiece placement needs a trajectory (not supported for task directions yet)")
    objective = task.objective
    zero = np.zeros(6) if problem.placement is None else problem.placement.start()
    stage = _stage(problem, task, zero)

    # ---- the base grasp, moved onto the first waypoint
    base_placed, base_report = _base(stage.problem, stage.ev)
    base_outcome = _judge(stage, stage.problem.base, objective) if base_placed is not None else None

    # ---- coarse starts at the first waypoint
    exhausted = clock.out()
    ranker = _PathRanker(stage.evs, objective, task.max_joint_step)
    coarse, chosen = ([], []) if exhausted else _coarse(stage.problem, stage.ev, progress, rank=ranker)
    t1 = time.perf_counter()
    starts = _with_base(stage.ev, base_placed, chosen)
    if not starts:
        raise DexmanipError(
            f"optimisation {problem.name!r}: no start: the base grasp cannot be placed at the first waypoint and no "
            "coarse candidate is reachable without collision; widen the regions or raise samples_per_contact"
        )
    top = _top(starts)

    # ---- local solves along the path
    finals: list[_Final] = []
    bar = _Progress(len(starts), "local solves (path)", progress, problem.metric.units, label="best path")
    for i, st in enumerate(starts):
        if clock.out() and finals:
            exhausted = True
            break
        fin = _local(stage, st, objective, top, deadline, i)
        finals.append(fin)
        bar.update(fin.key[3] if fin.key[0] else None)
    bar.close()
    best_i = max(range(len(finals)), key=lambda i: (finals[i].key, -i))

    # ---- placement
    evaluations = stage.ev.evaluations + sum(ev.evaluations for ev in stage.evs)
    placement_trials = 0
    if problem.placement is not None and problem.placement.free.size and not exhausted:
        x, grasp, outcome, placement_trials = _placement_search(problem, task, finals[best_i], deadline)
        if not np.array_equal(x, zero):
            placed_stage = _stage(problem, task, x, base=grasp)
            assert grasp.q is not None
            st = _Start(f"placement {placement_text(x)}", np.array(grasp.q), finals[best_i].start_value)
            fin = _local(placed_stage, st, objective, top, deadline, len(finals))
            if fin.key < _key(True, outcome):  # the local solve did not help: the moved grasp itself
                fin = _candidate(placed_stage, np.array(grasp.q), f"{problem.name}_start{len(finals)}", st.origin, 0)
            evaluations += placed_stage.ev.evaluations + sum(ev.evaluations for ev in placed_stage.evs)
            if fin.key > finals[best_i].key:
                finals.append(fin)
                best_i = len(finals) - 1
    best = finals[best_i]

    results = []
    for idx, fin in enumerate(finals):
        rep = fin.report
        violations = rep.violations(problem.constraints)
        outcome = fin.outcome
        if violations:
            status, reason = rep.status(problem.constraints), "; ".join(violations)
        elif outcome is None or not outcome.completed:
            status = outcome.status if outcome is not None else Status.UNREACHABLE
            reason = outcome.reason() if outcome is not None else "path: the grasp cannot be followed"
        else:
            status, reason = rep.status(problem.constraints), ""
        results.append(
            StartResult(
                index=idx,
                origin=fin.origin,
                start_value=float(fin.start_value),
                value=float(outcome.value) if outcome is not None else -math.inf,
                status=status,
                reason=reason,
                converged=fin.converged,
                grasp=fin.grasp,
                report=rep,
                raw=fin.raw,
                evaluations=fin.evaluations,
                seconds=fin.seconds,
                path=outcome,
            )
        )
    outcome = best.outcome
    values = outcome.values if outcome is not None else np.full(len(task), np.nan)
    base = (None if base_outcome is None else float(base_outcome.value), base_report)
    path = {"path": outcome, "base_path": base_outcome, "placement_trials": placement_trials}
    return _result(problem, results, best_i, values, base, clock, t1, coarse, exhausted, evaluations, **path)
