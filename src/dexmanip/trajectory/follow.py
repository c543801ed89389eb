"""The object moves along a known path, the contacts stay, the posture follows: build, then solve.

:func:`trajectory_problem` builds a :class:`TrajectoryProblem` from a base grasp and N >= 2 object poses
(world frame); :func:`follow` solves it into a :class:`TrajectoryResult`. Each contact keeps its point
c_i of the object (object frame) and its point ``p_link`` of its link (where the placed base grasp attaches
it), so at waypoint k the contact must be at

    p_world_contact_i(k) = p_k + R_k c_i,

and inverse kinematics (:func:`dexmanip.ik.solve_position_ik`, the link points as ``points``) finds q_k from
q_{k-1} (the base grasp's posture for k = 0) without random restarts: the posture follows continuously. A
failed first solve is retried with the base grasp's seeded restarts, and then a joint that moves more than
``max_joint_step`` [rad] between waypoints is a failure (a branch change), never a silent flip.

At each waypoint the grasp is placed with q_k and analysed (:func:`dexmanip.analyze`, the one assembly): the
metric M along the tangent t_k (:mod:`dexmanip.trajectory.path`; M_v or M_f along the CoM's direction of
motion, M_w about the rotation axis), M(t) = 1 / (t^T J_C t) with J_C = J_Cv, J_Cf or J_Cw of the grasp,
the grasp quality (force closure, Ferrari-Canny epsilon), the joint-limit margin min_j min(q_j - lo_j,
hi_j - q_j) [rad], the deepest collision (signed distance [m]) and the conditioning s_min / s_max of the
metric's constraint Jacobian. Checks, in this order, give the waypoint's
:class:`~dexmanip.vocabulary.WaypointStatus`: unreachable / joint_limit (IK), joint_jump, joint_limit
(margin), colliding, no_force_closure, singular (M(t) = 0, or conditioning below ``singular_rtol``), ok.
The run stops at the first waypoint that is not ok and says why.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from ..analysis import analyze
from ..collision import PENETRATION_TOLERANCE
from ..errors import ConfigurationError, check_finite
from ..formatting import json_number, json_vector
from ..grasp import Grasp, PlacedGrasp, place
from ..hand import Hand
from ..ik import solve_position_ik
from ..manipulability.assembly import NEAR_SINGULAR_RTOL, assemble
from ..vocabulary import Coupling, Metric, WaypointStatus
from .path import arc_lengths, rotation_tangents, rotation_vector, translation_tangents

if TYPE_CHECKING:
    from ..analysis import GraspAnalysis
    from ..geometry_collision import PairDistance

__all__ = ["TrajectoryProblem", "TrajectoryResult", "Waypoint", "follow", "trajectory_problem"]

#: Default bound on any joint's change between consecutive waypoints [rad] (about 14 deg).
MAX_JOINT_STEP = 0.25
#: A joint within this of a limit [rad] when IK stops short counts as held by the limit.
AT_LIMIT = 1e-9


@dataclass(frozen=True)
class TrajectoryProblem:
    """A base grasp and the object's path: what :func:`follow` solves. Build it with :func:`trajectory_problem`.

    Attributes
    ----------
    base
        The base grasp (its contacts, model and reference point; its posture starts the first IK).
    positions
        The object's CoM at each waypoint, world frame [m], (N, 3).
    rotations
        The object's orientation at each waypoint (object axes in world axes), (N, 3, 3).
    metric
        The metric along the tangent: ``velocity`` and ``force`` along the CoM's direction of motion,
        ``angular`` about the rotation axis.
    name
        For reports.
    max_joint_step
        Largest change of any joint between consecutive waypoints [rad] (and from the base posture to the
        first waypoint); more is a ``joint_jump`` failure.
    min_limit_margin
        Smallest accepted distance of any joint to its limits [rad].
    penetration_tolerance
        Deepest accepted finger-object or finger-finger overlap [m].
    require_force_closure
        A waypoint whose contacts are not in force closure (mu 0.5, 8-edge pyramids) fails.
    singular_rtol
        A waypoint whose metric's constraint Jacobian has s_min / s_max below this is ``singular``.
    coupling
        ``pure`` or ``free`` (standard contact models).
    source, inputs
        The file the problem was read from, and every file read (never overwritten by outputs).
    """

    base: Grasp
    positions: np.ndarray
    rotations: np.ndarray
    metric: Metric
    name: str = "trajectory"
    max_joint_step: float = MAX_JOINT_STEP
    min_limit_margin: float = 0.0
    penetration_tolerance: float = PENETRATION_TOLERANCE
    require_force_closure: bool = True
    singular_rtol: float = NEAR_SINGULAR_RTOL
    coupling: Coupling = Coupling.PURE
    source: str = ""
    inputs: tuple[str, ...] = ()

    @property
    def turning(self) -> bool:
        """True when the tangent is a rotation axis (the angular metric)."""
        return self.metric is Metric.ANGULAR

    @cached_property
    def tangents(self) -> np.ndarray:
        """t_k, (N, 3), world frame: unit(p_{k+1} - p_{k-1}) or the axis of R_{k+1} R_{k-1}^T (one-sided at ends)."""
        t = rotation_tangents(self.rotations) if self.turning else translation_tangents(self.positions)
        t.flags.writeable = False
        return t

    @cached_property
    def s(self) -> np.ndarray:
        """Arc length from the first waypoint, (N,): [m] along the CoM's path, [rad] of turn for ``angular``."""
        s = arc_lengths(self.positions, self.rotations, turning=self.turning)
        s.flags.writeable = False
        return s

    @property
    def s_units(self) -> str:
        """Units of :attr:`s`: ``rad`` for the angular metric, else ``m``."""
        return "rad" if self.turning else "m"

    def __len__(self) -> int:
        return len(self.positions)


def trajectory_problem(
    base: Grasp,
    positions: np.ndarray | Sequence[Sequence[float]],
    rotations: np.ndarray | None = None,
    *,
    metric: Metric | str | None = None,
    **settings: object,
) -> TrajectoryProblem:
    """Build a :class:`TrajectoryProblem` and check it (the tangents exist for the metric).

    Parameters
    ----------
    base
        The base grasp.
    positions
        The object's CoM at each waypoint, world frame [m], (N, 3), N >= 2.
    rotations
        Orientations (N, 3, 3); default: the base object's orientation at every waypoint.
    metric
        ``velocity``, ``angular`` or ``force``; default: ``angular`` when the CoM never moves (a pure
        rotation), else ``velocity``.
    settings
        The other fields of :class:`TrajectoryProblem` (``max_joint_step``, ``name``, ...).

    Raises
    ------
    ConfigurationError
        Fewer than 2 waypoints, non-finite poses, rotations that are not rotations, or a waypoint with no
        tangent for the metric (the CoM does not move there, or the object does not turn).
    """
    P = check_finite("waypoint positions", np.asarray(positions, dtype=float))
    if P.ndim != 2 or P.shape[1] != 3:
        raise ConfigurationError(f"waypoint positions must have shape (N, 3) [m], got {P.shape}")
    if len(P) < 2:
        raise ConfigurationError(f"a trajectory needs at least 2 waypoints, got {len(P)}")
    if rotations is None:
        R = np.broadcast_to(base.obj.rotation, (len(P), 3, 3)).copy()
    else:
        R = check_finite("waypoint rotations", rotations)
        if R.shape != (len(P), 3, 3):
            raise ConfigurationError(f"waypoint rotations must have shape ({len(P)}, 3, 3), got {R.shape}")
        err = np.abs(R @ np.swapaxes(R, -1, -2) - np.eye(3)).max(axis=(1, 2))
        if np.any(err > 1e-9) or np.any(np.linalg.det(R) < 0):
            raise ConfigurationError(f"waypoint {int(np.argmax(err))}'s orientation is not a rotation matrix")
    if metric is None:
        still = float(np.max(np.linalg.norm(P - P[0], axis=1))) <= 1e-12
        metric = Metric.ANGULAR if still else Metric.VELOCITY
    kind = Metric.parse(metric, "metric")
    for key in ("max_joint_step", "min_limit_margin", "penetration_tolerance", "singular_rtol"):
        if key in settings:
            value = settings[key]
            if isinstance(value, bool) or not isinstance(value, int | float) or not 0 <= float(value) < np.inf:
                raise ConfigurationError(f"{key} must be a finite number >= 0, got {value!r}")
    if "coupling" in settings:
        settings["coupling"] = Coupling.parse(settings["coupling"], "coupling")
    problem = TrajectoryProblem(base=base, positions=P, rotations=R, metric=kind, **settings)  # type: ignore[arg-type]
    _ = problem.tangents  # a waypoint without a tangent is an error now, not halfway through the solve
    return problem


@dataclass(frozen=True)
class Waypoint:
    """One waypoint of a solved trajectory (frozen).

    Attributes
    ----------
    index
        k, from 0.
    s
        Arc length from the first waypoint ([m], or [rad] for the angular metric).
    position, rotation
        The object's pose, world frame: CoM [m] (3,), orientation (3, 3).
    tangent
        t_k, world frame (3,).
    status, reason
        The :class:`~dexmanip.vocabulary.WaypointStatus` and why (empty when ok).
    q
        The posture [rad] (n_q,), or None when IK did not keep the contacts.
    M_tangent
        M(t_k) in the metric's units (m^2, 1 or m^-2); None when there is no posture.
    ik_residual
        Largest contact-to-target distance IK left [m].
    joint_step
        Largest |q_k - q_{k-1}| over the joints [rad] (from the base posture at k = 0).
    limit_margin, limit_joint
        Smallest distance of a joint to its limits [rad] and that joint.
    force_closure, epsilon
        Force closure and the Ferrari-Canny epsilon (mu 0.5, 8-edge pyramids).
    deepest_distance, deepest
        Signed distance [m] of the deepest pair (finger-object or finger-finger; < 0: overlapping) and its
        one-line description.
    conditioning
        s_min / s_max of the metric's constraint Jacobian (1: isotropic, 0: singular).
    analysis
        The waypoint's full :class:`~dexmanip.analysis.GraspAnalysis` (None without a posture).
    """

    index: int
    s: float
    position: np.ndarray
    rotation: np.ndarray
    tangent: np.ndarray
    status: WaypointStatus
    reason: str = ""
    q: np.ndarray | None = None
    M_tangent: float | None = None
    ik_residual: float | None = None
    joint_step: float | None = None
    limit_margin: float | None = None
    limit_joint: str | None = None
    force_closure: bool | None = None
    epsilon: float | None = None
    deepest_distance: float | None = None
    deepest: str = ""
    conditioning: float | None = None
    analysis: GraspAnalysis | None = field(default=None, repr=False, compare=False)

    @property
    def ok(self) -> bool:
        """True when every check passed."""
        return self.status is WaypointStatus.OK

    def to_dict(self) -> dict[str, object]:
        """Plain JSON-able data (``"inf"`` stands for an unbounded M); ``rotation_vector`` is axis times angle [rad]."""
        joints = None
        if self.q is not None and self.analysis is not None:
            joints = self.analysis.grasp.joints_by_finger()
        return {
            "index": self.index,
            "s": self.s,
            "position": json_vector(self.position),
            "rotation_vector": json_vector(rotation_vector(self.rotation)),
            "tangent": json_vector(self.tangent),
            "M_tangent": json_number(self.M_tangent),
            "status": str(self.status),
            "reason": self.reason,
            "joints": joints,
            "q": json_vector(self.q),
            "ik_residual_m": self.ik_residual,
            "joint_step_rad": self.joint_step,
            "limit_margin_rad": self.limit_margin,
            "limit_joint": self.limit_joint,
            "force_closure": self.force_closure,
            "epsilon": self.epsilon,
            "deepest_collision_m": self.deepest_distance,
            "deepest_collision": self.deepest,
            "conditioning": json_number(self.conditioning),
        }


@dataclass(frozen=True)
class TrajectoryResult:
    """A solved trajectory (frozen): the waypoints up to and including the first failure.

    Attributes
    ----------
    problem
        What was solved.
    base
        The base grasp, placed.
    waypoints
        The waypoints evaluated, in order; all ok when the run completed, else the last one failed.
    """

    problem: TrajectoryProblem
    base: PlacedGrasp
    waypoints: tuple[Waypoint, ...]

    @property
    def completed(self) -> bool:
        """True when every waypoint of the path is ok."""
        return len(self.waypoints) == len(self.problem) and all(w.ok for w in self.waypoints)

    def is_feasible(self) -> bool:
        """Same as :attr:`completed`: the posture followed the whole path."""
        return self.completed

    @property
    def first_failure(self) -> Waypoint | None:
        """The first waypoint that is not ok (None when the run completed)."""
        return next((w for w in self.waypoints if not w.ok), None)

    @property
    def M_tangent(self) -> np.ndarray:
        """M(t_k) of the ok waypoints, in order (n_ok,), in the metric's units."""
        return np.array([w.M_tangent for w in self.waypoints if w.ok and w.M_tangent is not None], dtype=float)

    @property
    def min_M_tangent(self) -> float | None:
        """The smallest M along the tangent over the ok waypoints (None when none is ok)."""
        m = self.M_tangent
        return float(np.min(m)) if m.size else None

    @property
    def min_index(self) -> int | None:
        """The waypoint where M along the tangent is smallest (None when none is ok)."""
        ok = [w for w in self.waypoints if w.ok and w.M_tangent is not None]
        return min(ok, key=lambda w: float(w.M_tangent or 0.0)).index if ok else None

    def to_dict(self) -> dict[str, object]:
        """``trajectory.json``'s data: completed, first_failure, min_M_tangent, waypoints, and what was solved."""
        p = self.problem
        fail = self.first_failure
        return {
            "name": p.name,
            "base": p.base.name,
            "source": p.source,
            "metric": str(p.metric),
            "metric_units": p.metric.units,
            "tangent": "rotation axis (world frame)" if p.turning else "CoM direction of motion (world frame)",
            "s_units": p.s_units,
            "n_waypoints": len(p),
            "completed": self.completed,
            "first_failure": None
            if fail is None
            else {"index": fail.index, "status": str(fail.status), "reason": fail.reason},
            "min_M_tangent": json_number(self.min_M_tangent),
            "min_M_index": self.min_index,
            "settings": {
                "max_joint_step_rad": p.max_joint_step,
                "min_limit_margin_rad": p.min_limit_margin,
                "penetration_tolerance_m": p.penetration_tolerance,
                "require_force_closure": p.require_force_closure,
                "singular_rtol": p.singular_rtol,
                "model": str(p.base.model),
                "coupling": str(p.coupling),
            },
            "waypoints": [w.to_dict() for w in self.waypoints],
        }

    def records(self) -> list[dict[str, object]]:
        """One row per waypoint for tables: index, s, M along t, epsilon, margin [deg], deepest [mm], status."""
        p = self.problem
        unit = "deg" if p.turning else "mm"
        scale = 180.0 / np.pi if p.turning else 1e3
        m_key = f"{p.metric.symbol}(t) [{p.metric.units_text}]"
        rows = []
        for w in self.waypoints:
            rows.append(
                {
                    "k": w.index,
                    f"s [{unit}]": f"{w.s * scale:.3f}",
                    m_key: "" if w.M_tangent is None else f"{w.M_tangent:.6e}",
                    "epsilon": "" if w.epsilon is None else f"{w.epsilon:.4f}",
                    "limit margin [deg]": "" if w.limit_margin is None else f"{np.degrees(w.limit_margin):.2f}",
                    "deepest [mm]": "" if w.deepest_distance is None else f"{w.deepest_distance * 1e3:.3f}",
                    "status": str(w.status),
                }
            )
        return rows

    def describe(self) -> str:
        """Two lines: how far the posture followed, the smallest M along the tangent, and why it stopped."""
        p = self.problem
        n_ok = sum(w.ok for w in self.waypoints)
        head = (
            f"Trajectory {p.name!r} of grasp {p.base.name!r}: {n_ok} of {len(p)} waypoints ok, "
            f"{p.metric.symbol} along the tangent"
        )
        m = self.min_M_tangent
        sym = p.metric.symbol
        low = (
            "no waypoint ok"
            if m is None
            else f"min {sym}(t) = {m:.6e} {p.metric.units_text} at waypoint {self.min_index}"
        )
        fail = self.first_failure
        end = "completed" if fail is None else f"stopped at waypoint {fail.index}: {fail.status}: {fail.reason}"
        return f"{head}; {low}\n{end}"


def follow(problem: TrajectoryProblem) -> TrajectoryResult:
    """Solve a trajectory: follow the object waypoint by waypoint from the base posture; see the module docstring."""
    base = problem.base
    hand = base.hand
    placed = place(base)
    links = [s.contact.link for s in placed.contact_states]
    if len(set(links)) != len(links):
        raise ConfigurationError("two contacts on one link: IK cannot keep one link point on two object points")
    points = {s.contact.link: s.p_link for s in placed.contact_states}
    p_object = np.stack([s.contact.p_object for s in placed.contact_states])
    lo, hi = hand.lower_limits, hand.upper_limits
    names = _q_names(hand)
    q_prev = placed.q
    out: list[Waypoint] = []
    for k in range(len(problem)):
        w = _waypoint(problem, k, placed, points, p_object, q_prev, lo, hi, names)
        out.append(w)
        if not w.ok:
            break
        assert w.q is not None  # an ok waypoint has its posture
        q_prev = w.q
    return TrajectoryResult(problem=problem, base=placed, waypoints=tuple(out))


def _waypoint(
    problem: TrajectoryProblem,
    k: int,
    base: PlacedGrasp,
    points: dict[str, np.ndarray],
    p_object: np.ndarray,
    q_prev: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    names: list[str],
) -> Waypoint:
    """Solve and check waypoint k from the posture q_prev."""
    hand, grasp = base.hand, base.grasp
    pos, rot = problem.positions[k], problem.rotations[k]
    targets_world = pos + p_object @ rot.T
    links = list(points)
    targets = dict(zip(links, targets_world, strict=True))
    head = {
        "index": k,
        "s": float(problem.s[k]),
        "position": pos.copy(),
        "rotation": rot.copy(),
        "tangent": problem.tangents[k].copy(),
    }
    first = solve_position_ik(
        hand, targets, q_prev, points=points, tolerance=grasp.ik_tolerance, restarts=0, raise_on_failure=False
    )
    ik = first
    if not first.is_feasible() and grasp.ik_restarts > 0:  # another start may reach: the joint step then judges it
        retry = solve_position_ik(
            hand,
            targets,
            q_prev,
            points=points,
            tolerance=grasp.ik_tolerance,
            restarts=grasp.ik_restarts,
            raise_on_failure=False,
        )
        if retry.is_feasible():
            ik = retry
    if not ik.is_feasible():  # why, from the solve that followed the posture (not a random restart)
        worst = max(first.residuals, key=lambda n: first.residuals[n])
        who = next(s.contact.name for s in base.contact_states if s.contact.link == worst)
        far = f"contact {who} (link {worst}) stays {first.residuals[worst] * 1e3:.3f} mm from its point of the object"
        q = first.q
        moving = _moving_joints(hand, worst)
        held = [i for i in moving if q[i] <= lo[i] + AT_LIMIT or q[i] >= hi[i] - AT_LIMIT]
        if held:
            i = held[0]
            side, value = ("lower", lo[i]) if q[i] <= lo[i] + AT_LIMIT else ("upper", hi[i])
            why = f"{far}: joint {names[i]} is held at its {side} limit {value:.4f} rad"
            return Waypoint(**head, status=WaypointStatus.JOINT_LIMIT, reason=why, ik_residual=first.max_residual)
        why = f"{far}: outside the finger's workspace"
        return Waypoint(**head, status=WaypointStatus.UNREACHABLE, reason=why, ik_residual=first.max_residual)
    q = ik.q
    dq = np.abs(q - q_prev)
    j = int(np.argmax(dq))
    margins = np.minimum(q - lo, hi - q)
    m = int(np.argmin(margins))
    obj = dataclasses.replace(grasp.obj, position=pos.copy(), rotation=rot.copy())
    moved = dataclasses.replace(grasp, obj=obj, q=q, ik_start=None)
    placed = place(moved)
    analysis = analyze(placed, coupling=problem.coupling)
    M = float(analysis.metric(problem.metric, problem.tangents[k]))
    asm = assemble(
        placed.contact_jacobians(),
        placed.p_world_contacts - placed.p_world_reference(),
        placed.normals_world,
        model=placed.model,
        coupling=problem.coupling,
        metrics=(problem.metric,),
    )
    cond = float(asm.conditioning(problem.metric)[0])
    quality = analysis.quality
    worst_pair: PairDistance | None = placed.collisions.deepest()
    fields = {
        **head,
        "q": q.copy(),
        "M_tangent": M,
        "ik_residual": ik.max_residual,
        "joint_step": float(dq[j]),
        "limit_margin": float(margins[m]),
        "limit_joint": names[m],
        "force_closure": bool(quality.force_closure),
        "epsilon": float(quality.epsilon),
        "deepest_distance": None if worst_pair is None else float(worst_pair.distance),
        "deepest": "" if worst_pair is None else worst_pair.describe(),
        "conditioning": cond,
        "analysis": analysis,
    }
    status, reason = WaypointStatus.OK, ""
    frm = "the base posture" if k == 0 else f"waypoint {k - 1}"
    if dq[j] > problem.max_joint_step:
        status = WaypointStatus.JOINT_JUMP
        reason = (
            f"joint {names[j]} moves {dq[j]:.4f} rad from {frm} (bound {problem.max_joint_step:g} rad): a branch "
            "change, or too coarse a path; add waypoints"
        )
    elif margins[m] < problem.min_limit_margin:
        status = WaypointStatus.JOINT_LIMIT
        reason = f"joint {names[m]} is {margins[m]:.4g} rad from its limit (at least {problem.min_limit_margin:g})"
    elif placed.collisions.collides(problem.penetration_tolerance) and worst_pair is not None:
        status = WaypointStatus.COLLIDING
        reason = f"{worst_pair.describe()} (tolerance {problem.penetration_tolerance * 1e3:g} mm)"
    elif problem.require_force_closure and not quality.force_closure:
        status = WaypointStatus.NO_FORCE_CLOSURE
        reason = (
            f"force closure lost: epsilon = {quality.epsilon:.4g} (mu {quality.friction:g}, "
            f"{quality.cone_edges}-edge pyramids)"
        )
    elif M == 0.0 or cond < problem.singular_rtol:  # NaN (no SVD kept): not known to be singular
        status = WaypointStatus.SINGULAR
        reason = (
            f"{problem.metric.symbol} along the tangent is 0 (outside the reachable subspace)"
            if M == 0.0
            else f"near a kinematic singularity: s_min / s_max = {cond:.2e} (< {problem.singular_rtol:g})"
        )
    return Waypoint(**fields, status=status, reason=reason)  # type: ignore[arg-type]


def _q_names(hand: Hand) -> list[str]:
    """The joint name of each configuration coordinate, (n_q,) (``name[k]`` for a joint of several)."""
    model = hand.model
    out = [""] * model.nq
    for jid in range(1, model.njoints):
        for k in range(model.nqs[jid]):
            out[model.idx_qs[jid] + k] = model.names[jid] if model.nqs[jid] == 1 else f"{model.names[jid]}[{k}]"
    return out


def _moving_joints(hand: Hand, link: str) -> list[int]:
    """Configuration indices of the joints that move ``link`` (its chain from the root), root first."""
    model = hand.model
    joint = model.frames[hand.frame_id(link)].parentJoint
    return [model.idx_qs[j] + k for j in model.supports[joint] if j > 0 for k in range(model.nqs[j])]
