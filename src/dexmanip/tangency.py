"""Fingertips tangent to an object: the posture and the object that put every touching shape on its surface.

For each chosen finger i, its touching part T_i (the tip's shape, :meth:`~dexmanip.hand.model.Hand.touch_shape`,
a union of convex pieces; a point for a point-tip finger) and the object O(c, sigma) (its fitted shape moved to
centre c and scaled by e^sigma about it), the signed distance

    d_i(z, c, sigma) = min over the pieces P of T_i of sd(P(q(z)), O(c, sigma)),    q(z) = q0 + B z,

is coal's signed distance (GJK, EPA when they overlap; a mesh by its convex hull). The fingers touch the
object tangentially when every d_i = 0: then each touching shape meets the surface at the closest-point
pair and no shape enters it. :func:`solve_tangent` finds such (z, c, sigma) near the start by nonlinear
least squares (scipy's trust-region reflective solver, the independent coordinates bounded by their
effective ranges, :mod:`dexmanip.hand.ranges`), first with small weights pulling towards the start
(posture ``W_POSTURE`` [m/rad], centre and size ``W_OBJECT``), then on the distances alone from there. Its
Jacobian is exact: with p the shape's closest point, y the object's and n = (p - y)/|p - y| the normal from
the object to the shape (the contact normal when they touch),

    dd/dz = n^T J_p B,        dd/dc = -n^T,        dd/dsigma = -n . (y - c),

J_p the world Jacobian of the point p fixed in its link (the envelope theorem: the closest points move, the
distance's first variation does not see it).
"""

from __future__ import annotations

from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from .geometry_shapes import EPA_TOLERANCE, GJK_TOLERANCE, collision_shapes, object_shape
from .hand import Finger, Hand
from .hand.ranges import effective_ranges
from .objects import GraspedObject

#: Weight [m per rad] of the pull towards the start posture in the first solve (0.1 rad costs as 1 mm).
W_POSTURE = 1e-2
#: Weight (dimensionless) of the pull towards the fitted object's centre and size in the first solve.
W_OBJECT = 0.1
#: Largest number of function evaluations of each solve.
MAX_EVALUATIONS = 400


@dataclass(frozen=True)
class Piece:
    """A convex piece of the hand's geometry on its joint: placement jMg in the joint frame and coal shape."""

    joint: int
    jMg: pin.SE3
    shape: coal.CollisionGeometry
    triangles: coal.CollisionGeometry | None = None  # a non-convex URDF mesh, measured by triangles to a ball


def _piece(hand: Hand, g: pin.GeometryObject) -> Piece:
    """A geometry object as the collision check measures it (:func:`~dexmanip.geometry_shapes.collision_shapes`)."""
    hull_only = str(hand.source).lower().endswith((".xml", ".mjcf"))
    solid, triangles = collision_shapes(g.geometry, hull_only)
    return Piece(int(g.parentJoint), pin.SE3(g.placement), solid, triangles)


@dataclass(frozen=True)
class Touch:
    """Where one finger touches: signed distance [m], points on the hand and on the object (world) [m]."""

    finger: str
    distance: float
    p_world_hand: np.ndarray
    p_world_object: np.ndarray


@dataclass(frozen=True)
class TangentSolution:
    """The result of :func:`solve_tangent`: posture q [rad], object, and each finger's :class:`Touch`."""

    q: np.ndarray
    obj: GraspedObject
    touches: tuple[Touch, ...]

    @property
    def max_distance(self) -> float:
        """Largest |d_i| [m]."""
        return max(abs(t.distance) for t in self.touches)


def _pieces(hand: Hand, finger: Finger) -> tuple[Piece, ...]:
    """The convex pieces of a finger's touching shape as coal shapes on their joints (a mesh: its hull).

    A point-tip finger's piece is a ball of radius 0 at its pad (the tip frame's origin without one).
    """
    pieces = touch_pieces(hand, finger.tip_frame)
    if pieces:
        return pieces
    frame = hand.model.frames[hand.frame_id(finger.tip_frame)]
    pad = np.zeros(3) if finger.pad_point is None else np.asarray(finger.pad_point, dtype=float)
    return (Piece(int(frame.parentJoint), frame.placement * pin.SE3(np.eye(3), pad), coal.Sphere(0.0)),)


def touch_pieces(hand: Hand, link: str) -> tuple[Piece, ...]:
    """The convex pieces of a link's touching shape as coal shapes on their joints; () without a shape.

    The shape is :meth:`~dexmanip.hand.model.Hand.touch_shape`'s, each piece as the collision check
    measures it (a mesh: its hull).
    """
    shape = hand.touch_shape(link)
    if shape is None:
        return ()
    geometry = hand.collision_model if shape.source == "collision geometry" else hand.visual_model
    assert geometry is not None
    return tuple(_piece(hand, geometry.geometryObjects[geometry.getGeometryId(p.name)]) for p in shape.pieces)


def distance_request() -> coal.DistanceRequest:
    """A coal request for signed distances at the collision check's GJK and EPA tolerances."""
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    request.gjk_tolerance = GJK_TOLERANCE
    request.epa_tolerance = EPA_TOLERANCE
    return request


def piece_distance(
    data: pin.Data,
    piece: Piece,
    obj: GraspedObject,
    oshape: coal.ShapeBase,
    T_obj: coal.Transform3s,
    request: coal.DistanceRequest,
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance [m] of a piece to the object, the closest points (hand, object) and the normal n.

    ``data`` holds the joint placements oMi of the posture; the piece is at oMg = oMi jMg. n is the unit
    normal from the object to the piece (world axes): dd/dq = n^T J_p (the envelope theorem, J_p the linear
    Jacobian of the hand's closest point fixed in its link). A non-convex mesh against a ball: the ball
    centre's distance to its triangles minus R (exact while the centre is outside the mesh), as the
    collision check measures it.
    """
    oMg = data.oMi[piece.joint] * piece.jMg
    T = coal.Transform3s(oMg.rotation, oMg.translation)
    res = coal.DistanceResult()
    if piece.triangles is not None and obj.shape == "sphere":
        centre = coal.Transform3s(np.eye(3), np.asarray(obj.position, dtype=float))
        coal.distance(piece.triangles, T, coal.Sphere(0.0), centre, coal.DistanceRequest(), res)
        p = np.array(res.getNearestPoint1())
        n = (p - obj.position) / max(float(np.linalg.norm(p - obj.position)), 1e-300)
        return float(res.min_distance) - float(obj.radius), p, obj.position + obj.radius * n, n
    dist = float(coal.distance(piece.shape, T, oshape, T_obj, request, res))
    return dist, np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2()), -np.asarray(res.normal)


def _scaled(obj: GraspedObject, centre: np.ndarray, sigma: float) -> GraspedObject:
    k = float(np.exp(sigma))
    size = None if obj.size is None else np.asarray(obj.size) * k
    return GraspedObject(obj.shape, centre, obj.rotation, radius=obj.radius * k, size=size, length=obj.length * k)


def _others(hand: Hand, touching: set[str]) -> tuple[Piece, ...]:
    """Every other collision geometry of the hand (a mesh by its hull): it must stay out of the object."""
    if hand.collision_model is None:
        return ()
    return tuple(_piece(hand, g) for g in hand.collision_model.geometryObjects if str(g.name) not in touching)


class _Problem:
    """The distances d_i, the clearances of the other geometry, and their Jacobian in x = (z, c, sigma)."""

    def __init__(self, hand: Hand, fingers: list[Finger], obj0: GraspedObject) -> None:
        self.hand, self.fingers, self.obj0 = hand, fingers, obj0
        self.pieces = [_pieces(hand, f) for f in fingers]
        touching = {p.name for f in fingers if (t := hand.touch_shape(f.tip_frame)) is not None for p in t.pieces}
        self.others = _others(hand, touching)
        self.cmap = hand.coupling_map
        self.data = hand.model.createData()
        self.request = distance_request()
        self.nz = self.cmap.n_independent

    def split(self, x: np.ndarray) -> tuple[np.ndarray, GraspedObject]:
        return self.cmap.q(x[: self.nz]), _scaled(self.obj0, x[self.nz : self.nz + 3], float(x[-1]))

    def _posed(self, x: np.ndarray) -> tuple[GraspedObject, coal.ShapeBase, coal.Transform3s]:
        """The hand's joint Jacobians computed at x's q; the object of x, its coal shape and placement."""
        q, obj = self.split(x)
        pin.computeJointJacobians(self.hand.model, self.data, q)
        T_obj = coal.Transform3s(np.asarray(obj.rotation, dtype=float), np.asarray(obj.position, dtype=float))
        return obj, object_shape(obj), T_obj

    def distance(
        self, piece: Piece, obj: GraspedObject, oshape: coal.ShapeBase, T_obj: coal.Transform3s
    ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """Signed distance [m] of a piece to the object, the closest points (hand, object) and the normal n."""
        return piece_distance(self.data, piece, obj, oshape, T_obj, self.request)

    def clearances(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """min(d_g, 0) for every other geometry g and its Jacobian (zero rows where g is clear)."""
        obj, oshape, T_obj = self._posed(x)
        r = np.zeros(len(self.others))
        jac = np.zeros((len(self.others), x.size))
        for k, piece in enumerate(self.others):
            dist, p, y, n = self.distance(piece, obj, oshape, T_obj)
            if dist >= 0.0:
                continue
            r[k] = dist
            self._rows(jac[k], piece.joint, p, y, n, obj)
        return r, jac

    def _rows(
        self, row: np.ndarray, joint: int, p: np.ndarray, y: np.ndarray, n: np.ndarray, obj: GraspedObject
    ) -> None:
        model, data = self.hand.model, self.data
        J = np.array(pin.getJointJacobian(model, data, joint, pin.LOCAL_WORLD_ALIGNED)).reshape(6, model.nv)
        Jp = J[:3] + np.cross(J[3:].T, p - data.oMi[joint].translation).T
        row[: self.nz] = n @ self.cmap.jacobian(Jp)
        row[self.nz : self.nz + 3] = -n
        row[-1] = -float(n @ (y - obj.position))

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[Touch]]:
        obj, oshape, T_obj = self._posed(x)
        d = np.empty(len(self.fingers))
        jac = np.zeros((len(self.fingers), x.size))
        touches = []
        for i, (finger, pieces) in enumerate(zip(self.fingers, self.pieces, strict=True)):
            best: tuple[float, int, np.ndarray, np.ndarray, np.ndarray] | None = None
            for piece in pieces:
                dist, p, y, n = self.distance(piece, obj, oshape, T_obj)
                if best is None or dist < best[0]:
                    best = (dist, piece.joint, p, y, n)
            assert best is not None
            dist, joint, p, y, n = best
            d[i] = dist
            self._rows(jac[i], joint, p, y, n, obj)
            touches.append(Touch(finger.name, dist, p, y))
        return d, jac, touches


def solve_tangent(
    hand: Hand, fingers: list[Finger], q_start: np.ndarray, obj: GraspedObject, *, clear: bool = True
) -> TangentSolution:
    """The posture near ``q_start`` and the object near ``obj`` at which every finger touches it (d_i = 0).

    With ``clear`` the hand's other collision geometry is kept out of the object (residuals min(d_g, 0));
    without, only the touching shapes count (the collision check then reports what enters the object).
    Returns the best found; the caller checks :attr:`TangentSolution.max_distance` against its tolerance.
    """
    problem = _Problem(hand, fingers, obj)
    nz = problem.nz
    z0 = problem.cmap.z(q_start)
    ranges = effective_ranges(problem.cmap)
    lower = np.array([r.lower for r in ranges] + [-np.inf] * 4)
    upper = np.array([r.upper for r in ranges] + [np.inf] * 4)
    x0 = np.concatenate([np.clip(z0, lower[:nz], upper[:nz]), obj.position, [0.0]])
    size = obj.characteristic_length
    weights = np.concatenate([np.full(nz, W_POSTURE), np.full(3, W_OBJECT), [W_OBJECT * size]])

    def residuals(x: np.ndarray, pull: bool) -> np.ndarray:
        parts = [problem.evaluate(x)[0], problem.clearances(x)[0] if clear else np.zeros(0)]
        return np.concatenate([*parts, weights * (x - x0)] if pull else parts)

    def jacobian(x: np.ndarray, pull: bool) -> np.ndarray:
        parts = [problem.evaluate(x)[1], problem.clearances(x)[1] if clear else np.zeros((0, x.size))]
        return np.vstack([*parts, np.diag(weights)] if pull else parts)

    from scipy.optimize import least_squares  # lazily: its import is ~80 ms of start-up

    x = x0
    for pull, tol in ((True, 1e-8), (False, 1e-15)):
        x = least_squares(
            residuals,
            x,
            jac=jacobian,
            bounds=(lower, upper),
            method="trf",
            xtol=tol,
            ftol=tol,
            gtol=tol,
            max_nfev=MAX_EVALUATIONS,
            args=(pull,),
        ).x
    q, placed_obj = problem.split(x)
    _, _, touches = problem.evaluate(x)
    return TangentSolution(q=q, obj=placed_obj, touches=tuple(touches))


def shape_point_distance(hand: Hand, link: str, q: np.ndarray, p_world: np.ndarray) -> float:
    """Distance [m] from a world point to the surface of ``link``'s touching shape at q (0 on it).

    |sd(point, T)| with T the union of the shape's pieces as the collision check measures them (coal; a
    non-convex mesh by its triangles): the contact point of a tangent contact lies on the shape. Raises
    ``ValueError`` when the link has no touching shape.
    """
    shape = hand.touch_shape(link)
    if shape is None:
        raise ValueError(f"link {link!r} has no touching shape")
    geometry = hand.collision_model if shape.source == "collision geometry" else hand.visual_model
    assert geometry is not None
    data = hand.model.createData()
    pin.forwardKinematics(hand.model, data, np.asarray(q, dtype=float))
    point = coal.Sphere(0.0)
    at = coal.Transform3s(np.eye(3), np.asarray(p_world, dtype=float))
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    best = np.inf
    for p in shape.pieces:
        piece = _piece(hand, geometry.geometryObjects[geometry.getGeometryId(p.name)])
        oMg = data.oMi[piece.joint] * piece.jMg
        T = coal.Transform3s(oMg.rotation, oMg.translation)
        solid = piece.triangles if piece.triangles is not None else piece.shape
        d = abs(float(coal.distance(solid, T, point, at, request, coal.DistanceResult())))
        best = min(best, d)
    return float(best)
