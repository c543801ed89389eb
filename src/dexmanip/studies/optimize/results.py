"""What an optimisation returns: the constraint report of a grasp, each local solve, the whole result.

All frozen. :class:`OptimizationResult` holds the best grasp (explicit joints, contacts on the surface), its
value F as :func:`dexmanip.analysis.analyze` computes it, the base grasp's value, every start
(:class:`StartResult`) and the best grasp's :class:`ConstraintReport`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...formatting import json_number, shown_path
from ...grasp import Grasp
from ...present import render_records
from ...vocabulary import ContactModel, OutputFormat, Status
from ..sweep import SweepResult
from .path import PathOutcome, placement_text
from .problem import Constraints, OptimizationProblem

__all__ = ["ConstraintReport", "OptimizationResult", "StartResult"]


@dataclass(frozen=True)
class ConstraintReport:
    """Where a grasp stands against every constraint.

    Attributes
    ----------
    epsilon
        Ferrari-Canny epsilon (signed, dimensionless) and ``force_closure`` (epsilon > 1e-9), from
        :func:`dexmanip.quality.grasp_quality`.
    finger_object_clearance
        Smallest signed distance [m] of a link centre line to the object (< 0: inside), and ``finger_object``
        the finger and segment where it occurs (:func:`dexmanip.collision.finger_clearances`); a constraint
        only for a hand without collision geometry (the geometry is then the one model checked).
    finger_finger_distance
        Smallest distance [m] between the centre lines of two fingers minus 2 link radii (< 0: they
        overlap), and ``finger_finger`` the two segments; None for a hand of one finger.
    ik_residual
        Largest distance [m] between a contact's link point and its point on the surface.
    surface_distance
        Largest distance [m] of a written contact point from the object's surface.
    joint_limit_margin
        Smallest distance [rad] of a joint to one of its limits (< 0: outside) and ``joint_limit_joint`` which.
    region_violation_deg
        Largest angle [deg] by which a contact lies outside its region (0: inside).
    geometry_method, geometry_finger_object, geometry_finger_finger
        The placed grasp's collision report (:mod:`dexmanip.geometry_collision`: the hand's collision
        geometry through coal, every shape, or link centre lines without geometry): the smallest
        finger-object and finger-finger signed distances [m] and where (None when not measured). Checked as
        ``compare`` checks them, at ``penetration_tolerance`` (finger-finger only with ``finger_collisions``).
    """

    epsilon: float
    force_closure: bool
    finger_object_clearance: float
    finger_object: str
    finger_finger_distance: float | None
    finger_finger: str
    ik_residual: float
    surface_distance: float
    joint_limit_margin: float
    joint_limit_joint: str
    region_violation_deg: float
    geometry_method: str = ""
    geometry_finger_object: float | None = None
    geometry_finger_object_where: str = ""
    geometry_finger_finger: float | None = None
    geometry_finger_finger_where: str = ""

    def problems(self, constraints: Constraints, tol: float = 1e-6) -> list[tuple[Status, str]]:
        """Every constraint violated by more than ``tol`` [m]: (status, what), unreachable first."""
        out: list[tuple[Status, str]] = []
        if self.ik_residual > tol or self.surface_distance > tol:
            far = max(self.ik_residual, self.surface_distance)
            out.append((Status.UNREACHABLE, f"a contact is {far:.2e} m from its point on the surface"))
        if self.geometry_method != "geometry" and self.finger_object_clearance < -(
            constraints.penetration_tolerance + tol
        ):  # with collision geometry, the geometry below is the one model of the hand's shape
            depth = -self.finger_object_clearance * 1e3
            out.append((Status.COLLIDING, f"{self.finger_object} is {depth:.3f} mm inside the object"))
        if (
            constraints.finger_collisions
            and self.finger_finger_distance is not None
            and self.geometry_method != "geometry"
        ):
            if self.finger_finger_distance < -tol:
                out.append(
                    (
                        Status.COLLIDING,
                        f"{self.finger_finger} overlap by {-self.finger_finger_distance * 1e3:.3f} mm "
                        f"(link radius {constraints.link_radius * 1e3:.2f} mm)",
                    )
                )
        if self.geometry_finger_object is not None and self.geometry_finger_object < -(
            constraints.penetration_tolerance + tol
        ):
            out.append((Status.COLLIDING, _with_method(self.geometry_finger_object_where, self.geometry_method)))
        if (
            constraints.finger_collisions
            and self.geometry_finger_finger is not None
            and self.geometry_finger_finger < -(constraints.penetration_tolerance + tol)
        ):
            out.append((Status.COLLIDING, _with_method(self.geometry_finger_finger_where, self.geometry_method)))
        if self.joint_limit_margin < -1e-9:
            out.append(
                (
                    Status.FAILED,
                    f"joint {self.joint_limit_joint} is {-self.joint_limit_margin:.2e} rad outside its limits",
                )
            )
        if self.region_violation_deg > 1e-6:
            out.append((Status.FAILED, f"a contact is {self.region_violation_deg:.4f} deg outside its region"))
        if constraints.stable and not (self.force_closure and self.epsilon > constraints.min_quality):
            out.append(
                (
                    Status.FAILED,
                    f"not force closure with epsilon > {constraints.min_quality:g} (epsilon {self.epsilon:.4g})",
                )
            )
        return out

    def violations(self, constraints: Constraints, tol: float = 1e-6) -> list[str]:
        """Every constraint violated by more than ``tol`` [m] (regions: by more than 1e-6 deg), as text."""
        return [text for _, text in self.problems(constraints, tol)]

    def status(self, constraints: Constraints, tol: float = 1e-6) -> Status:
        """``ok``, else the first problem's status: ``unreachable``, ``colliding`` or ``failed``."""
        found = self.problems(constraints, tol)
        return found[0][0] if found else Status.OK

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data (lengths in m, angles in rad unless the key says deg)."""
        return {
            "epsilon": float(self.epsilon),
            "force_closure": bool(self.force_closure),
            "finger_object_clearance_m": float(self.finger_object_clearance),
            "finger_object_where": self.finger_object,
            "finger_finger_distance_m": json_number(self.finger_finger_distance),
            "finger_finger_where": self.finger_finger,
            "ik_residual_m": float(self.ik_residual),
            "surface_distance_m": float(self.surface_distance),
            "joint_limit_margin_rad": float(self.joint_limit_margin),
            "joint_limit_joint": self.joint_limit_joint,
            "region_violation_deg": float(self.region_violation_deg),
            "geometry_method": self.geometry_method,
            "geometry_finger_object_m": json_number(self.geometry_finger_object),
            "geometry_finger_object_where": self.geometry_finger_object_where,
            "geometry_finger_finger_m": json_number(self.geometry_finger_finger),
            "geometry_finger_finger_where": self.geometry_finger_finger_where,
        }


@dataclass(frozen=True)
class StartResult:
    """One local solve.

    Attributes
    ----------
    index
        Start number (0 is the base grasp when it could be placed).
    origin
        ``"base"`` or ``"coarse candidate <i>"``.
    start_value, value
        Objective at the start and at the final, polished grasp (metric units).
    status, reason
        :class:`~dexmanip.vocabulary.Status` of the final grasp and why (empty when ok).
    converged
        The local solver reported success.
    grasp
        The final grasp with explicit joints.
    report
        Its constraint report.
    raw
        The scipy ``OptimizeResult`` of the local solve (None if it raised).
    evaluations
        Metric evaluations of this solve (postures assembled).
    seconds
        Time of this solve [s].
    path
        With a trajectory: the final grasp followed along the path (``value`` is then its F over the path).
    """

    index: int
    origin: str
    start_value: float
    value: float
    status: Status
    reason: str
    converged: bool
    grasp: Grasp
    report: ConstraintReport
    raw: Any = field(repr=False, default=None)
    evaluations: int = 0
    seconds: float = 0.0
    path: PathOutcome | None = field(repr=False, default=None)

    @property
    def ok(self) -> bool:
        """True when the final grasp satisfies every constraint."""
        return self.status is Status.OK


@dataclass(frozen=True)
class OptimizationResult:
    """The result of :func:`optimize` (frozen): the best grasp, its value, every start, the constraint report.

    Attributes
    ----------
    problem
        The problem solved.
    best
        The best grasp found (explicit joints, contact points on the surface): the best feasible start, or the
        best start of all when none is feasible (then :meth:`is_feasible` is False).
    value
        Objective at ``best`` (metric units), as :func:`dexmanip.analysis.analyze` computes it.
    values
        M(p_j) at ``best`` for every task direction, (m,).
    base_value
        Objective at the base grasp, or None when it cannot be placed (IK fails).
    base_report
        The base grasp's constraint report (None when it cannot be placed).
    best_start
        Index into ``starts`` of ``best``.
    starts
        Every local solve.
    report
        Constraint report of ``best``.
    evaluations
        Metric evaluations in all (coarse candidates plus local postures).
    seconds, seconds_coarse
        Total and coarse-stage time [s].
    coarse
        The coarse sweeps' results (one per IK seed).
    max_seconds
        The time budget [s] the run was given (``optimize(max_seconds=...)``, ``--max-seconds``), None: none.
    budget_exhausted
        True when the budget ran out before every stage was done: ``best`` is the best grasp found so far
        (the starts not solved are not in ``starts``; a budget of 0 solves none and returns the base grasp).
    path, base_path
        With a trajectory: the best and the base grasp followed along the path (per-waypoint M(t_k), first
        failing waypoint, placement x); ``value`` and ``values`` are then the path's F and M(t_k).
    placement_trials
        Placements tried by the placement search.
    """

    problem: OptimizationProblem
    best: Grasp
    value: float
    values: np.ndarray
    base_value: float | None
    base_report: ConstraintReport | None
    best_start: int
    starts: tuple[StartResult, ...]
    report: ConstraintReport
    evaluations: int
    seconds: float
    seconds_coarse: float
    coarse: tuple[SweepResult, ...] = field(default=(), repr=False)
    max_seconds: float | None = None
    budget_exhausted: bool = False
    path: PathOutcome | None = field(default=None, repr=False)
    base_path: PathOutcome | None = field(default=None, repr=False)
    placement_trials: int = 0

    def budget_line(self) -> str:
        """One line about the time budget ('' without one), e.g. ``time budget 30 s used up: ...``."""
        if self.max_seconds is None:
            return ""
        budget = f"time budget {self.max_seconds:g} s"
        if not self.budget_exhausted:
            return f"{budget}: every stage done in {self.seconds:.2f} s"
        if not self.is_feasible():
            return (
                f"{budget} used up: no feasible grasp within the budget (the best found so far violates a constraint)"
            )
        solved = sum(1 for st in self.starts if st.raw is not None)
        return f"{budget} used up: the best feasible grasp found so far is returned ({solved} local solve(s) run)"

    @property
    def raw(self) -> tuple[Any, ...]:
        """The scipy ``OptimizeResult`` of every start."""
        return tuple(s.raw for s in self.starts)

    @property
    def start_values(self) -> np.ndarray:
        """Final objective of every start, (n_starts,)."""
        return np.array([s.value for s in self.starts])

    @property
    def n_converged(self) -> int:
        """Starts whose local solve converged to a feasible grasp."""
        return sum(1 for s in self.starts if s.converged and s.ok)

    @property
    def improvement(self) -> float | None:
        """Value / base_value (None without a base value; inf when the base value is 0)."""
        if self.base_value is None:
            return None
        return math.inf if self.base_value == 0 else self.value / self.base_value

    def is_feasible(self, tol: float = 1e-6) -> bool:
        """True when ``best`` satisfies every constraint, distances within ``tol`` [m] (and follows the path)."""
        if self.problem.trajectory is not None and (self.path is None or not self.path.completed):
            return False
        return not self.report.violations(self.problem.constraints, tol)

    def optimum_distances(self) -> np.ndarray:
        """Per start, the largest distance [m] between one of its contacts and the best grasp's, (n_starts,)."""
        best = _points(self.best)
        return np.array([float(np.max(np.linalg.norm(_points(s.grasp) - best, axis=1))) for s in self.starts])

    def records(self) -> list[dict[str, str]]:
        """Every start as a row of text cells.

        Origin, value before and after the local solve, convergence, distance of its contacts from the best's,
        status.
        """
        units = self.problem.metric.units
        dist = self.optimum_distances()
        return [
            {
                "start": str(s.index),
                "origin": s.origin,
                f"start value [{units}]": f"{s.start_value:.4e}",
                f"value [{units}]": f"{s.value:.4e}",
                "converged": "yes" if s.converged else "no",
                "from the best [mm]": f"{dist[s.index] * 1e3:.1f}",
                "status": "ok" if s.ok else f"{s.status}: {s.reason}",
            }
            for s in self.starts
        ]

    def describe(self, fmt: OutputFormat | str = OutputFormat.TABLE) -> str:
        """A few lines for the terminal: the value, the improvement over the base grasp, the starts.

        The starts are an aligned table (``fmt="markdown"``: a Markdown table).
        """
        p = self.problem
        units = p.metric.units
        lines = [
            f"Optimisation {p.name!r}: {p.describe_objective()}, {p.metric} metric, {p.model} model, "
            f"hand {shown_path(p.hand.source)}",
            f"constraints: {p.constraints.describe(p.torque_length, self.report.geometry_method == 'geometry')}",
        ]
        feasible = self.is_feasible()
        best = f"best: {self.value:.4e} {units} (start {self.best_start}, {self.starts[self.best_start].origin})"
        if not feasible:
            best += " -- NO START SATISFIES THE CONSTRAINTS: " + "; ".join(self.report.violations(p.constraints))
        lines.append(best)
        if self.base_value is None:
            lines.append("base grasp: cannot be placed (IK fails), no comparison")
        else:
            ratio = self.improvement
            times = "inf" if ratio is None or math.isinf(ratio) else f"{ratio:.2f}"
            base_ok = (
                ""
                if self.base_report is None or not self.base_report.violations(p.constraints)
                else (" (the base violates: " + "; ".join(self.base_report.violations(p.constraints)) + ")")
            )
            gain = "no ratio (both are 0)" if self.base_value == 0 and self.value == 0 else f"{times}x the base"
            lines.append(f"base grasp: {self.base_value:.4e} {units}; improvement {gain}{base_ok}")
        lines += self._path_lines()
        r = self.report
        ff = "n/a" if r.finger_finger_distance is None else f"{r.finger_finger_distance * 1e3:.3f} mm"
        role = "not a constraint: the geometry is" if r.geometry_method == "geometry" else "the constraint"
        lines.append(
            f"at the best: epsilon {r.epsilon:.4f} ({'force closure' if r.force_closure else 'not force closure'}), "
            f"centre-line clearance ({role}) {r.finger_object_clearance * 1e3:.4f} mm, "
            f"finger-finger {ff}, "
            f"IK residual {r.ik_residual:.1e} m, joint-limit margin {r.joint_limit_margin:.3f} rad"
        )
        if r.geometry_method:
            fo = "n/a" if r.geometry_finger_object is None else f"{r.geometry_finger_object * 1e3:.3f} mm"
            gg = "n/a" if r.geometry_finger_finger is None else f"{r.geometry_finger_finger * 1e3:.3f} mm"
            lines.append(f"collision check ({r.geometry_method}): finger-object {fo}, finger-finger {gg}")
        ok = [s for s in self.starts if s.ok]
        dist = self.optimum_distances()
        kinds: dict[str, int] = {}
        for st in self.starts:  # "base", "coarse combination 28", "recombined 2+2+1"
            kind = "the base grasp" if st.origin == "base" else st.origin.rsplit(" ", 1)[0]
            kinds[kind] = kinds.get(kind, 0) + 1
        plural = {"coarse combination": "coarse combinations", "recombined": "recombinations"}
        single = {"recombined": "recombination"}
        made = ", ".join(
            k if k == "the base grasp" else f"{n} {plural.get(k, k) if n > 1 else single.get(k, k)}"
            for k, n in kinds.items()
        )
        lines.append(
            f"starts: {len(self.starts)} ({made}); {self.n_converged} converged to a feasible grasp, {len(ok)} "
            "feasible in all"
        )
        if ok:
            vals = np.array([s.value for s in ok])
            near = sum(1 for s in ok if abs(s.value - self.value) <= 1e-3 * abs(self.value))
            lines.append(
                f"feasible end points: {vals.min():.4e} .. {vals.max():.4e} {units}; {near} within 0.1% of the best; "
                f"contacts up to {max(float(dist[s.index]) for s in ok) * 1e3:.1f} mm from the best's"
            )
        if self.max_seconds is not None:
            lines.append(self.budget_line())
        lines += ["", render_records(self.records(), fmt), ""]
        local = self.seconds - self.seconds_coarse
        rate = self.evaluations / self.seconds if self.seconds > 0 else math.inf
        lines.append(
            f"time: {self.seconds:.2f} s (coarse {self.seconds_coarse:.2f} s, local {local:.2f} s); "
            f"{self.evaluations} metric evaluations, {rate:.0f}/s"
        )
        return "\n".join(lines)

    def _path_lines(self) -> list[str]:
        """With a trajectory: the best and the base grasp along the path (waypoints ok, first failure), placement."""
        p = self.problem
        if p.trajectory is None:
            return []
        units = p.metric.units
        out = []
        for who, path in (("best", self.path), ("base", self.base_path)):
            if path is None:
                out.append(f"path ({who}): cannot be followed (the grasp cannot be placed)")
                continue
            m = path.values[~np.isnan(path.values)]
            low = f"min {np.min(m):.4e} {units} at waypoint {int(np.nanargmin(path.values))}" if m.size else "no value"
            end = "completed" if path.failure is None else f"stops at waypoint {path.failure[0]}: {path.failure[1]}"
            out.append(f"path ({who}): {path.n_ok} of {len(p.trajectory)} waypoints ok, {low}; {end}")
        if p.placement is not None and self.path is not None:
            out.append(
                f"placement found: {placement_text(self.path.placement, 3)} (world axes, about the first CoM; "
                f"{self.placement_trials} placements tried from 0)"
            )
        return out

    def to_dict(self, *, best_grasp: str | None = "best.yaml") -> dict[str, Any]:
        """Plain JSON data: value, base value, the best grasp's file name, the constraint report, every start."""
        p = self.problem
        dist = self.optimum_distances()
        best_placed_contacts = [
            {
                "name": c.name,
                "link": c.link,
                "point_object": [float(x) for x in c.p_object],
                "azimuth_elevation_deg": [float(x) for x in _angles_deg(np.asarray(c.p_object, float))],
            }
            for c in self.best.contacts
        ]
        assert self.best.q is not None
        return {
            "name": p.name,
            "source": p.source,
            "metric": str(p.metric),
            "units": p.metric.units,
            "model": str(p.model),
            "coupling": str(p.coupling) if p.model is not ContactModel.PAPER else None,
            "objective": p.objective,
            "task_directions": [[float(x) for x in d] for d in p.directions],
            "value": json_number(self.value),
            "values": [None if math.isnan(float(v)) else json_number(v) for v in self.values],  # None: not reached
            "base_value": json_number(self.base_value),
            "improvement": json_number(self.improvement),
            "feasible": self.is_feasible(),
            "best_grasp": best_grasp,
            "best_start": self.best_start,
            "joints": {f.name: [float(self.best.q[i]) for i in f.idx_q] for f in p.hand.fingers},
            "contacts": best_placed_contacts,
            "constraints": {**p.constraints.to_dict(), "torque_length_used": p.torque_length},
            "constraint_report": self.report.to_dict(),
            "base_constraint_report": None if self.base_report is None else self.base_report.to_dict(),
            "search": p.search.to_dict(),
            "n_starts": len(self.starts),
            "n_converged": self.n_converged,
            "start_values": [json_number(s.value) for s in self.starts],
            "starts": [
                {
                    "index": s.index,
                    "origin": s.origin,
                    "start_value": json_number(s.start_value),
                    "value": json_number(s.value),
                    "status": str(s.status),
                    "reason": s.reason,
                    "converged": s.converged,
                    "iterations": None if s.raw is None else int(getattr(s.raw, "nit", 0) or 0),
                    "message": None if s.raw is None else str(getattr(s.raw, "message", "")),
                    "distance_to_best_m": float(dist[s.index]),
                    "evaluations": s.evaluations,
                    "seconds": s.seconds,
                }
                for s in self.starts
            ],
            "evaluations": self.evaluations,
            "seconds": self.seconds,
            "seconds_coarse": self.seconds_coarse,
            "max_seconds": json_number(self.max_seconds),
            "budget_exhausted": self.budget_exhausted,
            "trajectory": self._trajectory_dict(),
        }

    def _trajectory_dict(self) -> dict[str, Any] | None:
        """The path section of ``result.json`` (None for a single instant)."""
        p = self.problem
        if p.trajectory is None:
            return None
        pl = p.placement
        return {
            "objective": p.trajectory.objective,
            "n_waypoints": len(p.trajectory),
            "infeasible_when": "the posture fails to follow the path at any waypoint (dexmanip.trajectory.follow)",
            "best": None if self.path is None else self.path.to_dict(),
            "base": None if self.base_path is None else self.base_path.to_dict(),
            "placement_bounds": None if pl is None else pl.to_dict(),
            "placement_trials": self.placement_trials,
        }


def _points(grasp: Grasp) -> np.ndarray:
    return np.stack([np.asarray(c.p_object, float) for c in grasp.contacts])


def _angles_deg(p_object: np.ndarray) -> tuple[float, float]:
    """(azimuth, elevation) [deg] of an object-frame point seen from the CoM."""
    x, y, z = p_object
    return math.degrees(math.atan2(y, x)), math.degrees(math.atan2(z, math.hypot(x, y)))


def _with_method(where: str, method: str) -> str:
    """A collision's description with the check that found it, once (it may name it already)."""
    return where if f"({method}" in where else f"{where} ({method})"
