"""What the single-instant solve (:mod:`~.solve`) and the solve along a path (:mod:`~.path_solve`) share.

The base grasp placed and checked, the starts (the base grasp first), each local solve's objective scale,
the time budget, the local solves' progress bar, and the final grasps: contacts put on the surface, IK
polished, and the constraint report.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ...collision import finger_clearances
from ...errors import DexmanipError
from ...grasp import Grasp, PlacedGrasp, place
from ...ik import solve_position_ik
from ...quality import grasp_quality
from ..sweep import surface_points
from .constraints import finger_distance_report
from .evaluator import _Evaluator
from .problem import OptimizationProblem
from .results import ConstraintReport, OptimizationResult, StartResult, _angles_deg
from .starts import _Start

__all__: list[str] = []


class _Budget:
    """The time budget: ``deadline`` (``time.perf_counter()`` seconds, None: none) from ``max_seconds``."""

    def __init__(self, max_seconds: float | None) -> None:
        self.t0 = time.perf_counter()
        self.max_seconds = None if max_seconds is None else float(max_seconds)
        self.deadline = None if self.max_seconds is None else self.t0 + self.max_seconds

    def out(self) -> bool:
        """Whether the budget has run out."""
        return self.deadline is not None and time.perf_counter() >= self.deadline


class _Progress:
    """The local solves' tqdm bar on stderr, its postfix the best feasible value so far (``label``)."""

    def __init__(self, total: int, desc: str, progress: bool | None, units: str, label: str = "best") -> None:
        from tqdm import tqdm

        disable = None if progress is None else not progress
        self.bar = tqdm(total=total, desc=desc, unit="start", file=sys.stderr, disable=disable)
        self.units, self.label = units, label
        self.best = -math.inf

    def update(self, value: float | None) -> None:
        """One solve done; ``value`` its feasible value (None: not feasible)."""
        if value is not None:
            self.best = max(self.best, value)
        shown = "none feasible yet" if not math.isfinite(self.best) else f"{self.best:.4e} {self.units}"
        self.bar.set_postfix_str(f"{self.label} {shown}", refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        """Close the bar."""
        self.bar.close()


def _base(problem: OptimizationProblem, ev: _Evaluator) -> tuple[PlacedGrasp | None, ConstraintReport | None]:
    """The base grasp placed, and its constraint report (None, None when it cannot be placed)."""
    try:
        placed = place(problem.base)
    except DexmanipError:
        return None, None
    residual = placed.ik.max_residual if placed.ik is not None else 0.0
    return placed, _report(problem, ev, placed, residual)


def _with_base(ev: _Evaluator, base_placed: PlacedGrasp | None, chosen: Sequence[_Start]) -> list[_Start]:
    """The starts: the base grasp (when placed, valued by ``ev``), then the coarse stage's."""
    starts: list[_Start] = []
    if base_placed is not None:
        kin = ev._kinematics(base_placed.q)
        v, _ = ev.values_at(kin.J[None], kin.p[None], kin.normals[None])
        starts.append(_Start("base", base_placed.q, float(ev.objective(v[0]))))
    return starts + list(chosen)


def _top(starts: Sequence[_Start]) -> float:
    """The largest positive finite value of the starts (1 when none is), the fallback objective scale."""
    return max((abs(st.value) for st in starts if math.isfinite(st.value) and st.value > 0), default=1.0)


def _scale(st: _Start, top: float) -> float:
    """A local solve's objective scale: its start's value, or ``top`` when that is not above 1e-6 top."""
    return st.value if math.isfinite(st.value) and st.value > 1e-6 * top else top


def _result(
    problem: OptimizationProblem,
    starts: Sequence[StartResult],
    best: int,
    values: np.ndarray,
    base: tuple[float | None, ConstraintReport | None],
    clock: _Budget,
    t1: float,
    coarse: Sequence[Any],
    exhausted: bool,
    evaluations: int,
    **path: Any,
) -> OptimizationResult:
    """The result: start ``best`` (its grasp renamed ``<name>_best``), every start, base value and report, times."""
    top = starts[best]
    return OptimizationResult(
        problem=problem,
        best=replace(top.grasp, name=f"{problem.name}_best"),
        value=top.value,
        values=values,
        base_value=base[0],
        base_report=base[1],
        best_start=best,
        starts=tuple(starts),
        report=top.report,
        evaluations=evaluations,
        seconds=time.perf_counter() - clock.t0,
        seconds_coarse=t1 - clock.t0,
        coarse=tuple(coarse),
        max_seconds=clock.max_seconds,
        budget_exhausted=exhausted,
        **path,
    )


def _surface_grasp(problem: OptimizationProblem, ev: _Evaluator, q: np.ndarray, name: str) -> tuple[Grasp, float]:
    """The grasp at q with its contacts on the surface (and q polished by IK onto them); its IK residual."""
    obj, hand = problem.obj, problem.hand
    kin = ev._kinematics(q, chain=False)
    pts_obj = obj.to_object(kin.p)
    az = np.arctan2(pts_obj[:, 1], pts_obj[:, 0])
    el = np.arctan2(pts_obj[:, 2], np.hypot(pts_obj[:, 0], pts_obj[:, 1]))
    surf = surface_points(obj, az, el)  # (k, 3) object frame, exactly on the surface
    targets = {c.link: obj.to_world(sp) for c, sp in zip(problem.contacts, surf, strict=True)}
    points = {c.link: ev.offsets[i] for i, c in enumerate(problem.contacts)}
    before = float(np.max(np.linalg.norm(kin.p - obj.to_world(surf), axis=1)))
    q_out = np.array(q)
    if before > 0.0:
        # a rolling contact's shape is brought tangent at its target (IK on the shape's support point)
        normals = {c.link: obj.normals(targets[c.link]) for c, r in zip(problem.contacts, ev.rolling, strict=True) if r}
        ik = solve_position_ik(
            hand,
            targets,
            q,
            points=points,
            normals=normals,
            tolerance=problem.base.ik_tolerance,
            restarts=0,
            raise_on_failure=False,
        )
        if ik.max_residual < before:
            q_out, before = np.array(ik.q), ik.max_residual
    q_out = np.clip(q_out, hand.lower_limits, hand.upper_limits)
    after = ev._kinematics(q_out, chain=False)
    residual = float(np.max(np.linalg.norm(after.p - obj.to_world(surf), axis=1)))
    contacts = [replace(c, p_object=np.array(sp)) for c, sp in zip(problem.contacts, surf, strict=True)]
    grasp = replace(problem.base, contacts=contacts, q=q_out, ik_start=None, name=name)
    return grasp, residual


def _report(problem: OptimizationProblem, ev: _Evaluator, placed: PlacedGrasp, ik_residual: float) -> ConstraintReport:
    """The constraint report of a placed grasp."""
    c = problem.constraints
    states = placed.contact_states
    P = np.stack([s.p_world for s in states])
    N = np.stack([s.normal_world for s in states])
    quality = grasp_quality(
        P,
        N,
        placed.p_world_reference(),
        friction=c.friction,
        cone_edges=c.cone_edges,
        torque_length=problem.torque_length,
    )
    worst = min(finger_clearances(placed.configuration, problem.obj), key=lambda fc: fc.clearance)
    kin = ev._kinematics(placed.q)
    ff, ff_where = finger_distance_report(ev, kin)
    q = placed.q
    lo, hi = problem.hand.lower_limits, problem.hand.upper_limits
    margins = np.minimum(q - lo, hi - q)
    j = int(np.argmin(margins))
    names = problem.hand._q_index_names()
    region = 0.0
    for cont, st in zip(problem.contacts, states, strict=True):
        reg = problem.regions[cont.name]
        az, el = _angles_deg(problem.obj.to_object(st.p_world))
        a0, a1 = reg.azimuth_deg
        if a1 - a0 < 360.0 - 1e-9:
            mid, half = (a0 + a1) / 2, (a1 - a0) / 2
            delta = (az - mid + 180.0) % 360.0 - 180.0
            region = max(region, abs(delta) - half)
        e0, e1 = reg.elevation_deg
        region = max(region, e0 - el, el - e1)
    # the collision report place() makes (compare's check), from this run's own checker
    geo = ev.checker.report(placed.configuration)
    g_fo, g_ff = geo.min_finger_object(), geo.min_finger_finger()
    return ConstraintReport(
        geometry_method=str(geo.method),
        geometry_finger_object=None if g_fo is None else float(g_fo.distance),
        geometry_finger_object_where="" if g_fo is None else g_fo.describe(),
        geometry_finger_finger=None if g_ff is None else float(g_ff.distance),
        geometry_finger_finger_where="" if g_ff is None else g_ff.describe(),
        epsilon=float(quality.epsilon),
        force_closure=bool(quality.force_closure),
        finger_object_clearance=float(worst.clearance),
        finger_object=f"finger {worst.finger!r} segment {worst.segment[0]} -> {worst.segment[1]}",
        finger_finger_distance=ff,
        finger_finger=ff_where,
        ik_residual=ik_residual,
        surface_distance=float(max(abs(s.surface_distance) for s in states)),
        joint_limit_margin=float(margins[j]),
        joint_limit_joint=names[j],
        region_violation_deg=max(0.0, float(region)),
    )
