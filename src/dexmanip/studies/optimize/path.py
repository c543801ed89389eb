"""Problem 2 along a known object path, and the workpiece's placement: the task, and how a grasp is judged.

A :class:`PathTask` is the object's path, N >= 2 poses (p_k, R_k) in the world (palm) frame, and the
objective over its waypoints. A start grasp (posture q_0 and contacts at the first waypoint) is judged by
following the path with :func:`dexmanip.trajectory.follow` (the one path follower: IK from waypoint to
waypoint with the contacts fixed on the object and on the links, M along the tangent t_k), at the
optimisation's own constraints: ``penetration_tolerance`` (+ the optimiser's 1e-6 m slack), force closure
when ``stability: force_closure``, the joint limits, ``max_joint_step``. Its value is

    F = min_k M(t_k; q_k)      (``objective="min"``, the default)
    F = mean_k M(t_k; q_k)     (``objective="mean"``)

over the judged poses, when every one is ok. The judge follows the path refined ``refine`` times (default
:data:`REFINE`): ``refine - 1`` poses between consecutive waypoints (the CoM on the straight line between
them, the orientation turning about one axis), so that a bottleneck between two waypoints is not missed (a
near-singular passage is narrow: an optimum judged on the 11 waypoints of a 10 mm push alone read
6.8e-5 m^2 where the same grasp passes 1.8e-6 m^2 between two of them). The coarse ranking and the local
solve see the waypoints alone; the judge ranks. A grasp whose path fails at waypoint k
(unreachable, joint limit or jump, colliding, no force closure, singular) is **infeasible**: it ranks below
every grasp that follows the whole path, and among infeasible grasps the one that gets further ranks first,
then by F over its ok waypoints (:meth:`PathOutcome.rank`).

A singularity crossed between two judged poses is a failure too (``singular``): under the paper model
M_v(t) = 1 / sum_i |J_iCv^-1 t|^2 falls to 0 where a finger's square block J_iCv = J_iv + [r_i x] J_iw is
singular, and a path that crosses such a point passes M = 0 whatever the spacing of its poses (the dip only
looks shallow because no pose lands on it). :func:`crossing_signs` gives sign det J_iCv of every contact whose
block is square (3 joints); a sign change between consecutive poses is a crossing. (Other contact models, and
fingers with more joints than a point needs, are not checked: for them rank loss is not a sign change.)

A :class:`Placement` moves the workpiece rigidly relative to the palm within bounds: x = (t, rpy), t [m] in
the world (palm) frame, rpy [rad] roll, pitch, yaw about the world axes (R = Rz(y) Ry(p) Rx(r)) through the
object's first CoM p_0:

    p_k' = p_0 + t + R (p_k - p_0),    R_k' = R R_k,    t_k' = R t_k

(a task direction turns with the workpiece too). x = 0 is the workpiece where the file puts it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import ConfigurationError, UnknownChoice
from ...formatting import json_number, json_vector
from ...grasp import Grasp
from ...objects import GraspedObject
from ...trajectory.follow import MAX_JOINT_STEP, TrajectoryProblem, TrajectoryResult, follow, trajectory_problem
from ...trajectory.path import straight_path, translation_tangents
from ...vocabulary import ContactModel, Metric, Status, WaypointStatus

__all__ = ["OBJECTIVES", "PathOutcome", "PathTask", "Placement", "crossing_signs", "judge", "moved_grasp"]

#: Objective choices over the waypoints.
OBJECTIVES = ("min", "mean")


def fold(values: np.ndarray, objective: str, axis: int = -1) -> np.ndarray:
    """F of M values along ``axis``: their min (``objective="min"``) or their mean (``"mean"``)."""
    return np.min(values, axis=axis) if objective == "min" else np.mean(values, axis=axis)


#: Default refinement of the judged path: poses per segment between consecutive waypoints.
REFINE = 4
#: The optimiser's slack on its distance constraints [m] (its constraint report's ``tol``).
SLACK = 1e-6
#: How a path's failure reads as an optimisation start's status.
_STATUS = {
    WaypointStatus.UNREACHABLE: Status.UNREACHABLE,
    WaypointStatus.JOINT_LIMIT: Status.UNREACHABLE,
    WaypointStatus.JOINT_JUMP: Status.UNREACHABLE,
    WaypointStatus.COLLIDING: Status.COLLIDING,
    WaypointStatus.NO_FORCE_CLOSURE: Status.INVALID,
    WaypointStatus.SINGULAR: Status.SINGULAR,
}


@dataclass(frozen=True)
class Placement:
    """Bounds of the workpiece's placement x = (t [m], rpy [rad]) relative to the palm (module docstring).

    Attributes
    ----------
    translation
        (3, 2) [m]: lo, hi of t along the world x, y, z axes (lo <= 0 <= hi is not required; x = 0 is always
        tried first, as the workpiece's own placement).
    rotation
        (3, 2) [rad]: lo, hi of roll, pitch, yaw about the world axes through the first CoM.
    """

    translation: np.ndarray
    rotation: np.ndarray

    def __post_init__(self) -> None:
        for name in ("translation", "rotation"):
            b = np.asarray(getattr(self, name), dtype=float)
            if b.shape != (3, 2):
                raise ConfigurationError(f"placement.{name} must be 3 pairs [lo, hi], got shape {b.shape}")
            if not np.all(np.isfinite(b)):
                raise ConfigurationError(f"placement.{name} must be finite, got {b.tolist()}")
            bad = np.flatnonzero(b[:, 0] > b[:, 1])
            if bad.size:
                i = int(bad[0])
                raise ConfigurationError(f"placement.{name}[{i}]: lo {b[i, 0]:g} > hi {b[i, 1]:g}")
            object.__setattr__(self, name, b)

    @property
    def bounds(self) -> np.ndarray:
        """(6, 2): t [m] then rpy [rad]."""
        return np.vstack([self.translation, self.rotation])

    @property
    def free(self) -> np.ndarray:
        """Indices of the coordinates with lo < hi (the others are fixed at their bound, or 0 when inside)."""
        b = self.bounds
        return np.flatnonzero(b[:, 1] > b[:, 0])

    def start(self) -> np.ndarray:
        """The placement x = 0 clipped into the bounds (0 itself whenever the bounds hold it), (6,)."""
        b = self.bounds
        return np.clip(np.zeros(6), b[:, 0], b[:, 1])

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data: the bounds in [m] and [deg]."""
        return {
            "translation_m": self.translation.tolist(),
            "rotation_deg": np.degrees(self.rotation).tolist(),
            "frame": "world (palm) axes; rotation rpy (R = Rz Ry Rx) about the first CoM",
        }


def placement_text(x: np.ndarray, digits: int = 2) -> str:
    """``t [x, y, z] mm, rpy [r, p, y] deg`` of a placement x = (translation [m], roll, pitch, yaw [rad])."""
    t = ", ".join(f"{v * 1e3:.{digits}f}" for v in x[:3])
    r = ", ".join(f"{math.degrees(v):.{digits}f}" for v in x[3:])
    return f"t [{t}] mm, rpy [{r}] deg"


def place_poses(x: np.ndarray, positions: np.ndarray, rotations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The poses moved by placement x = (t, rpy): p_k' = p_0 + t + R (p_k - p_0), R_k' = R R_k; (N, 3), (N, 3, 3)."""
    x = np.asarray(x, dtype=float).reshape(6)
    R = GraspedObject.rotation_from_rpy(x[3:])
    p0 = positions[0]
    return p0 + x[:3] + (positions - p0) @ R.T, R @ rotations


@dataclass(frozen=True)
class PathTask:
    """The object's path of a trajectory optimisation and its objective over the waypoints.

    Attributes
    ----------
    positions, rotations
        The CoM (N, 3) [m] and the orientation (N, 3, 3) at each waypoint, world frame (unplaced).
    objective
        ``min`` or ``mean`` of M(t_k) over the waypoints.
    max_joint_step
        Largest change of a joint between waypoints [rad] (more: a branch jump, a failure).
    refine
        Poses per segment the judge follows (1: the waypoints alone), see the module docstring.
    """

    positions: np.ndarray
    rotations: np.ndarray
    objective: str = "min"
    max_joint_step: float = MAX_JOINT_STEP
    refine: int = REFINE

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise UnknownChoice("trajectory_objective", self.objective, list(OBJECTIVES))
        if isinstance(self.refine, bool) or int(self.refine) != self.refine or not 1 <= self.refine <= 100:
            raise ConfigurationError(f"refine must be an integer from 1 to 100, got {self.refine!r}")
        P = np.asarray(self.positions, dtype=float)
        if P.ndim != 2 or P.shape[1] != 3 or len(P) < 2 or not np.all(np.isfinite(P)):
            raise ConfigurationError(f"a trajectory needs N >= 2 finite positions (N, 3) [m], got shape {P.shape}")

    def __len__(self) -> int:
        return len(self.positions)

    def poses(self, x: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The poses, placed by x (None: as given)."""
        if x is None:
            return np.asarray(self.positions, float), np.asarray(self.rotations, float)
        return place_poses(x, np.asarray(self.positions, float), np.asarray(self.rotations, float))

    def tangents(self, x: np.ndarray | None = None) -> np.ndarray:
        """t_k (N, 3), world frame, of the (placed) path: unit(p_{k+1} - p_{k-1}), one-sided at the ends."""
        return translation_tangents(self.poses(x)[0])

    def judged_poses(self, x: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The (placed) path refined: ``refine`` steps per segment, waypoint k at index k * refine."""
        positions, rotations = self.poses(x)
        r = int(self.refine)
        if r == 1:
            return positions, rotations
        P, R = [positions[:1]], [rotations[:1]]
        for k in range(len(positions) - 1):
            p, q = straight_path(positions[k], rotations[k], positions[k + 1], rotations[k + 1], r + 1)
            P.append(p[1:])
            R.append(q[1:])
        return np.concatenate(P), np.concatenate(R)

    def trajectory(
        self,
        base: Grasp,
        metric: Metric,
        *,
        penetration_tolerance: float,
        force_closure: bool,
        x: np.ndarray | None = None,
        name: str = "trajectory",
    ) -> TrajectoryProblem:
        """The trajectory problem that judges ``base``: the (placed, refined) path at the optimisation's constraints."""
        positions, rotations = self.judged_poses(x)
        return trajectory_problem(
            base,
            positions,
            rotations,
            metric=metric,
            name=name,
            max_joint_step=self.max_joint_step,
            penetration_tolerance=penetration_tolerance + SLACK,
            require_force_closure=force_closure,
        )


@dataclass(frozen=True)
class PathOutcome:
    """A start grasp followed along the path (frozen): per-waypoint values, the first failure, F.

    Attributes
    ----------
    values
        M(t_k) at every waypoint (N,), NaN from the first failing waypoint on (metric units).
    n_ok
        Waypoints ok, from the first (N when the path is followed to its end; a waypoint counts when every
        judged pose up to it is ok).
    failure
        The first failing waypoint as (index, status, reason), None when completed (a pose between waypoints
        k - 1 and k fails waypoint k, its reason says where).
    value
        F over the ok judged poses (``min`` or ``mean``), -inf when none is ok.
    judged
        M(t) at every judged pose ((N - 1) refine + 1,), NaN past the first failure.
    placement
        x = (t [m], rpy [rad]) the path was placed by, (6,).
    result
        The follower's :class:`~dexmanip.trajectory.TrajectoryResult`.
    """

    values: np.ndarray
    n_ok: int
    failure: tuple[int, WaypointStatus, str] | None
    value: float
    placement: np.ndarray
    judged: np.ndarray
    result: TrajectoryResult = dataclasses.field(repr=False, compare=False)

    @property
    def completed(self) -> bool:
        """True when every waypoint is ok."""
        return self.failure is None

    def rank(self) -> tuple[int, int, float]:
        """Sort key, larger is better: (completed, waypoints ok, F)."""
        return (int(self.completed), self.n_ok, self.value)

    @property
    def status(self) -> Status:
        """The path's verdict as an optimisation status (ok, or the first failure's kind)."""
        return Status.OK if self.failure is None else _STATUS[self.failure[1]]

    def reason(self) -> str:
        """'' when completed, else ``path: waypoint k: status: reason``."""
        if self.failure is None:
            return ""
        k, status, why = self.failure
        return f"path: waypoint {k}: {status}: {why}"

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data: value, completed, per-waypoint values, first failure, placement (t [m], rpy [deg])."""
        fail = self.failure
        return {
            "value": json_number(self.value),
            "completed": self.completed,
            "n_ok": self.n_ok,
            "values": [None if math.isnan(v) else json_number(float(v)) for v in self.values],
            "judged_poses": len(self.judged),
            "min_judged_index": None if np.all(np.isnan(self.judged)) else int(np.nanargmin(self.judged)),
            "first_failure": None if fail is None else {"index": fail[0], "status": str(fail[1]), "reason": fail[2]},
            "placement": {
                "translation_m": json_vector(self.placement[:3]),
                "rotation_rpy_deg": json_vector(np.degrees(self.placement[3:])),
            },
        }


def crossing_signs(J: np.ndarray, r: np.ndarray, model: ContactModel | str) -> np.ndarray:
    """Sign of det J_iCv per contact (k,), J_iCv = J_iv + [r_i x] J_iw on its own joints (NaN: not square).

    Parameters
    ----------
    J
        Contact Jacobians (k, 6, n), ``LOCAL_WORLD_ALIGNED`` at the contact points, [linear; angular].
    r
        r_i from the reference point (the CoM) to contact i [m], world frame, (k, 3).
    model
        The contact model: only the paper model's blocks are checked (NaN otherwise).
    """
    k = len(J)
    out = np.full(k, np.nan)
    if ContactModel.parse(model) is not ContactModel.PAPER:
        return out
    for i in range(k):
        cols = np.flatnonzero(np.abs(J[i]).max(axis=0) > 0.0)
        if len(cols) != 3:
            continue
        x, y, z = r[i]
        rx = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
        out[i] = np.sign(np.linalg.det(J[i, :3][:, cols] + rx @ J[i, 3:][:, cols]))
    return out


def _crossing(result: TrajectoryResult) -> tuple[int, str] | None:
    """The first judged pose j whose contacts' sign det J_iCv differs from pose j - 1's, and a reason."""
    previous = None
    for w in result.waypoints:
        if not w.ok or w.analysis is None:
            break
        pg = w.analysis.grasp
        signs = crossing_signs(pg.contact_jacobians(), pg.p_world_contacts - pg.p_world_reference(), pg.model)
        if previous is not None:
            flip = np.flatnonzero((signs * previous) < 0)
            if flip.size:
                name = pg.contact_states[int(flip[0])].contact.name
                return w.index, (
                    f"contact {name}'s J_iCv passes a singularity before this pose (det J_iCv changes sign: M along "
                    "the path falls to 0 in between)"
                )
        previous = signs
    return None


def judge(trajectory: TrajectoryProblem, grasp: Grasp, objective: str, x: np.ndarray, refine: int = 1) -> PathOutcome:
    """Follow the judged path from ``grasp`` (:func:`dexmanip.trajectory.follow`) and read its outcome.

    ``trajectory`` holds the refined path (:meth:`PathTask.judged_poses`), waypoint k at pose k * ``refine``.
    """
    result = follow(dataclasses.replace(trajectory, base=grasp))
    n_judged = len(trajectory)
    judged = np.full(n_judged, np.nan)
    for w in result.waypoints:
        if w.ok and w.M_tangent is not None:
            judged[w.index] = float(w.M_tangent)
    n = (n_judged - 1) // refine + 1
    values = judged[::refine].copy()
    fail = result.first_failure
    if fail is None and len(result.waypoints) < n_judged:  # not expected: follow stops only at a failure
        j, status, why = len(result.waypoints), WaypointStatus.UNREACHABLE, "not reached"
    elif fail is not None:
        j, status, why = fail.index, fail.status, fail.reason
    else:
        j = -1
    crossed = _crossing(result)
    if crossed is not None and (j < 0 or crossed[0] < j):
        j, status, why = crossed[0], WaypointStatus.SINGULAR, crossed[1]
    if j >= 0:
        judged[j:] = np.nan
    failure = None
    n_ok = n
    if j >= 0:
        k = -(-j // refine)  # the waypoint that ends the segment of pose j
        n_ok = k
        where = "" if j % refine == 0 else f" ({j % refine}/{refine} of the way from waypoint {k - 1})"
        failure = (k, status, f"{why}{where}")
        values[k:] = np.nan
    good = judged[~np.isnan(judged)]
    value = float(fold(good, objective)) if good.size else -math.inf
    return PathOutcome(
        values=values,
        n_ok=n_ok,
        failure=failure,
        value=value,
        placement=np.asarray(x, float),
        judged=judged,
        result=result,
    )


def moved_grasp(grasp: Grasp, position: np.ndarray, rotation: np.ndarray, name: str | None = None) -> Grasp:
    """The grasp with its object at (position, rotation) and the same contacts on it; its posture starts the IK.

    The contacts keep their object-frame points; ``q`` becomes the IK start (``ik_start``), so that placing
    the grasp solves IK from it onto the moved contacts (the grasp itself when the pose is its own).
    """
    position, rotation = np.array(position, float), np.array(rotation, float)
    if np.array_equal(position, grasp.obj.position) and np.array_equal(rotation, grasp.obj.rotation):
        return grasp if name is None else dataclasses.replace(grasp, name=name)
    obj = dataclasses.replace(grasp.obj, position=position, rotation=rotation)
    q = grasp.q if grasp.q is not None else grasp.ik_start
    start = None if q is None else np.array(q)
    return dataclasses.replace(grasp, obj=obj, q=None, ik_start=start, name=name or grasp.name)
