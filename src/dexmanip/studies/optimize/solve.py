"""Solving Problem 2: the base grasp, the coarse and local stages, and the checked final grasps.

:func:`optimize` runs the stages of :mod:`dexmanip.studies.optimize` in order. Each optimum's contacts are
put exactly on the surface, IK polishes q onto them, the grasp is placed and checked (its
:class:`~dexmanip.studies.optimize.results.ConstraintReport`), and every final grasp is evaluated in one
assembly, as :func:`dexmanip.analysis.analyze` evaluates it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ...errors import ConfigurationError, DexmanipError
from ...grasp import Grasp, PlacedGrasp, place
from ...manipulability.assembly import assemble
from .constraints import _violation
from .evaluator import _Evaluator
from .final import _base, _Budget, _Progress, _report, _result, _scale, _surface_grasp, _top, _with_base
from .local import _solve_local
from .path import fold
from .problem import OptimizationProblem
from .results import OptimizationResult, StartResult
from .starts import _coarse, _recombine, _Start

__all__ = ["optimize"]


def _placed_values(problem: OptimizationProblem, placed: Sequence[PlacedGrasp]) -> np.ndarray:
    """M(p_j) of placed grasps (N, m) in ONE assembly, exactly as :func:`dexmanip.analysis.analyze` has them."""
    J = np.stack([g.contact_jacobians() for g in placed])
    r = np.stack([np.stack([s.p_world for s in g.contact_states]) - g.p_world_reference() for g in placed])
    N = np.stack([np.stack([s.normal_world for s in g.contact_states]) for g in placed])
    asm = assemble(J, r, N, model=problem.model, coupling=problem.coupling, metrics=(problem.metric,))
    return np.atleast_2d(asm[problem.metric].values(problem.directions))


# ---------------------------------------------------------------------- solving
def optimize(
    problem: OptimizationProblem, *, progress: bool | None = False, max_seconds: float | None = None
) -> OptimizationResult:
    """Solve Problem 2: coarse seeded multi-start, local constrained refinement, checked final grasps.

    Parameters
    ----------
    problem
        The optimisation (:func:`optimization_problem`).
    progress
        tqdm progress bars on stderr: True, False, or None (only on a terminal): the coarse sweeps', then
        one of the local solves with the best feasible value so far.
    max_seconds
        Time budget [s] (None: none). It is checked before the coarse stage, before every local solve and
        at every iteration of one; when it runs out the stages left are skipped and the best feasible grasp
        found so far is returned (``budget_exhausted``). A budget of 0 runs no stage: the result is the base
        grasp, checked (or an error when it cannot be placed). The coarse sweeps themselves are not
        interrupted. A problem with a ``trajectory`` is solved by
        :func:`~dexmanip.studies.optimize.path_solve.optimize_path` (each start judged along the path).

    Returns
    -------
    OptimizationResult
        The best grasp (explicit joints), its value, the base grasp's value, every start, the constraint
        report. Same problem and seed, same numbers (without a budget; a budget makes it depend on the
        machine's speed).

    Raises
    ------
    ConfigurationError
        A negative budget; no start at all (the base grasp cannot be placed and the coarse stage found
        none, or did not run within the budget).
    """
    if max_seconds is not None and not (math.isfinite(max_seconds) and max_seconds >= 0):
        raise ConfigurationError(f"max_seconds must be a number >= 0 [s], got {max_seconds!r}")
    if problem.trajectory is not None or problem.placement is not None:  # judged along the path
        from .path_solve import optimize_path

        return optimize_path(problem, progress=progress, max_seconds=max_seconds)
    clock = _Budget(max_seconds)
    deadline, out_of_time = clock.deadline, clock.out
    p = problem
    ev = _Evaluator(p)
    exhausted = False

    # ---- the base grasp
    base_placed, base_report = _base(p, ev)
    base_value = None if base_placed is None else float(fold(_placed_values(p, [base_placed]), p.objective)[0])

    # ---- coarse: the sweep's machinery, one sweep per IK seed
    coarse: list[Any] = []
    chosen: list[_Start] = []
    if out_of_time():
        exhausted = True
    else:
        coarse, chosen = _coarse(p, ev, progress)
    t1 = time.perf_counter()
    starts = _with_base(ev, base_placed, chosen)
    if not starts:
        budget = f" within the time budget of {max_seconds:g} s" if exhausted else ""
        raise ConfigurationError(
            f"optimisation {p.name!r}: no start{budget}: the base grasp cannot be placed and no coarse candidate "
            "is reachable without collision; widen the regions or raise samples_per_contact"
            + (" or the budget" if exhausted else "")
        )
    top = _top(starts)

    # ---- local refinement: round 1 from the starts, round 2 from recombined optima
    finals: list[tuple[Grasp, float, Any, bool, int, float]] = []
    bar = _Progress(len(starts) + p.search.recombinations, "local solves", progress, p.metric.units)

    def solve(st: _Start, local: bool = True) -> None:
        nonlocal exhausted
        ts = time.perf_counter()
        e0 = ev.evaluations
        q, raw, converged = np.array(st.q), None, False
        if local:
            try:
                q, raw = _solve_local(ev, st.q, _scale(st, top), deadline)
                converged = bool(raw.success)
            except (np.linalg.LinAlgError, ValueError, DexmanipError):
                q, raw, converged = np.array(st.q), None, False
            exhausted = exhausted or out_of_time()
        grasp, residual = _surface_grasp(p, ev, q, f"{p.name}_start{len(finals)}")
        finals.append((grasp, residual, raw, converged, ev.evaluations - e0, time.perf_counter() - ts))
        assert grasp.q is not None
        kin = ev._kinematics(grasp.q)
        feasible = _violation(ev, kin) <= 1e-4
        bar.update(
            float(ev.objective(ev.values_at(kin.J[None], kin.p[None], kin.normals[None])[0][0])) if feasible else None
        )

    for st in starts:
        if out_of_time():
            exhausted = True
            break
        solve(st)
    if not finals:  # a budget of 0: the first start (the base grasp) as it is, checked
        solve(starts[0], local=False)
    starts = starts[: len(finals)]
    optima = []
    for grasp, *_ in finals:
        assert grasp.q is not None
        kin = ev._kinematics(grasp.q)
        value = float(ev.objective(ev.values_at(kin.J[None], kin.p[None], kin.normals[None])[0][0]))
        optima.append((np.array(grasp.q), value if _violation(ev, kin) <= 1e-4 else -math.inf))
    extra = (
        []
        if exhausted
        else _recombine(ev, optima, [st.q for st in starts] + [q for q, _ in optima], p.search.recombinations)
    )
    for st in extra:
        if out_of_time():
            exhausted = True
            break
        solve(st)
    bar.close()
    starts += extra[: len(finals) - len(starts)]

    # ---- final grasps: placed, checked, evaluated in one assembly
    placed = [place(g) for g, *_ in finals]
    values = _placed_values(p, placed)
    ev.evaluations += len(placed)
    objective = fold(values, p.objective)
    results = []
    for idx, ((grasp, residual, raw, converged, n_eval, secs), pg) in enumerate(zip(finals, placed, strict=True)):
        rep = _report(p, ev, pg, residual)
        results.append(
            StartResult(
                index=idx,
                origin=starts[idx].origin,
                start_value=float(starts[idx].value),
                value=float(objective[idx]),
                status=rep.status(p.constraints),
                reason="; ".join(rep.violations(p.constraints)),
                converged=converged,
                grasp=grasp,
                report=rep,
                raw=raw,
                evaluations=n_eval,
                seconds=secs,
            )
        )
    feasible = [r for r in results if r.ok]
    best = max(feasible or results, key=lambda r: (r.value, -r.index))
    return _result(
        p,
        results,
        best.index,
        values[best.index],
        (base_value, base_report),
        clock,
        t1,
        coarse,
        exhausted,
        ev.evaluations,
    )
