"""Collision checks with the hand's real geometry: coal distances through Pinocchio's ``GeometryModel``.

:mod:`dexmanip.collision` samples each finger's link *centre lines* against the object's signed distance,
which ignores the links' thickness. This module measures the hand's collision geometry
(``Hand.collision_model``: the URDF's ``<collision>`` elements, the MJCF's colliding geoms) with coal:

- **finger-object**: the signed distance [m] from every geometry object of every finger to the object,
  a coal ``Sphere``, ``Box`` or ``Cylinder`` placed at the object's pose (attached to the universe joint);
- **finger-finger**: the signed distance [m] between every pair of geometry objects of *different* fingers
  that the model lets collide (not in ``Hand.collision_exclusions``: MJCF bits, excludes, parent bodies).

Signed distance d: the length of the shortest segment between the two shapes when they are apart
(d > 0), minus the penetration depth when they overlap (d < 0: the shortest translation that separates
them). ``p_world_a`` and ``p_world_b`` are the points of the two shapes that realise it, in the world frame.
Coal measures sphere-sphere, sphere-capsule, sphere-box and sphere-cylinder pairs in closed form; the
others go through GJK/EPA, run to a tolerance of :data:`GJK_TOLERANCE`.
Meshes. An MJCF mesh collides as its convex hull (qhull, through coal's ``buildConvexHull``), as MuJoCo
collides it. A URDF mesh that is convex does too; a non-convex URDF mesh is measured against the object
triangle by triangle (coal's mesh-shape distance: exact, negative where a triangle enters the solid
object), and as its hull against other fingers (conservative). The raw vertex set is never taken for a hull:
coal's support search on it walks the triangulation and stops at local maxima of a non-convex mesh.

No geometry is excused. Every collision geometry of the hand is measured with its true signed distance to
the object, the touching links included: at a contact placed by :mod:`dexmanip.ik` the touching shape is
tangent to the object (distance 0 within the IK tolerance), and a fingertip that sinks into the object is
reported like any other link. Geometry of no finger (the palm, what only a wrist moves) is measured
against the object too (``finger_a`` None, "hand" in messages); it is not measured against the fingers,
which it touches by construction at the finger bases.

Without collision geometry (``Hand.collision_model`` is None, or holds no geometry on any finger) the
report falls back to the centre-line check, :func:`dexmanip.collision.finger_clearances`, mapped into the
same result type (``method == "centre lines"``, a ``note`` says so, no finger-finger distances).

The result types (:class:`PairDistance`, :class:`CollisionReport`) are in :mod:`dexmanip.geometry_report`.

Speed. :class:`CollisionChecker` builds the coal objects and the pair lists once per hand and object;
each :meth:`CollisionChecker.report` then updates the placements at q and asks coal for the distances.
:func:`collision_report` keeps a few checkers in a small cache. A checker holds scratch data: share one
between threads only with a lock (use one per process or thread).
"""

from __future__ import annotations

import functools
import itertools
import threading
from collections import OrderedDict
from collections.abc import Iterable
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from .collision import PENETRATION_TOLERANCE, finger_clearances
from .errors import ConfigurationError, FingerNotFound
from .geometry_report import OBJECT, CollisionReport, PairDistance
from .geometry_shapes import (
    collision_shapes,
    finger_membership,
    object_shape,
    tighten,
)
from .hand import Hand
from .hand.configuration import Configuration
from .objects import GraspedObject

#: Most checkers :func:`checker_for` keeps (each holds its hand and object).
CACHE_SIZE = 8


# ---------------------------------------------------------------------- the checker
class CollisionChecker:
    """Coal geometry of one hand and one object, built once; :meth:`report` measures it at a posture.

    Parameters
    ----------
    hand
        The hand; its ``collision_model`` is copied (never modified).
    obj
        The object, at its pose (world frame).

    Attributes
    ----------
    hand, obj
        As given.
    uses_geometry
        False when the hand has no collision geometry on any finger: reports use the centre lines.
    geometry_fingers
        Finger of each geometry object of the hand's collision model (None: palm, wrist, unnamed finger).

    A checker holds scratch data behind a lock: threads may share one, one report at a time.
    """

    def __init__(self, hand: Hand, obj: GraspedObject) -> None:
        self.hand = hand
        self.obj = obj
        source = hand.collision_model
        self.geometry_fingers: tuple[str | None, ...] = () if source is None else finger_membership(hand, source)
        self.uses_geometry = any(f is not None for f in self.geometry_fingers)
        self._lock = threading.Lock()
        if not self.uses_geometry:
            return
        assert source is not None
        model = hand.model
        hull_only = str(hand.source).lower().endswith((".xml", ".mjcf"))  # MuJoCo collides meshes as hulls
        gm = pin.GeometryModel()
        self._names: list[str] = []
        self._fingers: list[str | None] = []
        self._links: list[str] = []
        ids: list[tuple[int, int]] = []  # (against the object, against other fingers) geometry index
        self._triangles: dict[int, tuple[int, coal.BVHModelBase]] = {}  # shape -> (geometry index, triangles)
        for g, finger in zip(source.geometryObjects, self.geometry_fingers, strict=True):
            frame = int(g.parentFrame)
            link = str(model.frames[frame].name) if 0 <= frame < model.nframes else str(model.names[g.parentJoint])
            solid, triangles = collision_shapes(g.geometry, hull_only)
            joint, placement = int(g.parentJoint), pin.SE3(g.placement)
            placed = [
                int(gm.addGeometryObject(pin.GeometryObject(name, joint, frame, placement, shape)))
                for name, shape in ((str(g.name), solid), (f"{g.name}#triangles", triangles))
                if shape is not None
            ]
            ids.append((placed[-1], placed[0]))
            if triangles is not None and obj.shape == "sphere":
                self._triangles[len(self._names)] = (placed[-1], triangles)
            self._names.append(str(g.name))
            self._fingers.append(finger)
            self._links.append(link)
        self._object = gm.addGeometryObject(
            pin.GeometryObject(OBJECT, 0, 0, pin.SE3(obj.rotation, obj.position), object_shape(obj))
        )
        self._object_pair: list[int] = []  # pair index of shape i against the object
        for k_obj, _ in ids:
            self._object_pair.append(len(gm.collisionPairs))
            gm.addCollisionPair(pin.CollisionPair(k_obj, self._object))
        self._finger_pairs: list[tuple[int, int, int]] = []  # (pair index, i, j), i < j, different fingers
        for i, j in itertools.combinations(range(len(ids)), 2):
            fi, fj = self._fingers[i], self._fingers[j]
            allowed = frozenset((self._names[i], self._names[j])) not in hand.collision_exclusions
            if fi is not None and fj is not None and fi != fj and allowed:
                self._finger_pairs.append((len(gm.collisionPairs), i, j))
                gm.addCollisionPair(pin.CollisionPair(ids[i][1], ids[j][1]))
        self._pair_shapes = {k: i for i, k in enumerate(self._object_pair)}
        self._gm = gm
        self._gdata = self._geometry_data(range(len(gm.collisionPairs)))
        self._results = self._gdata.distanceResults  # a live view of the data's results
        self._data = model.createData()

    @functools.cached_property
    def _groups(self) -> dict[tuple[str, ...], tuple[pin.GeometryData, list[int]]]:
        """One geometry data per group of pairs (a finger or the palm against the object, two fingers).

        Only the group's pairs are active, so ``pin.computeDistances`` returns the group's closest pair
        (``closest_only`` reports). Built on the first such report: a full report never needs them.
        """
        members: dict[tuple[str, ...], list[int]] = {}
        for i, finger in enumerate(self._fingers):
            members.setdefault(("" if finger is None else finger,), []).append(self._object_pair[i])
        for k, i, j in self._finger_pairs:
            members.setdefault(tuple(sorted((str(self._fingers[i]), str(self._fingers[j])))), []).append(k)
        return {key: (self._geometry_data(ks), ks) for key, ks in members.items()}

    def _geometry_data(self, active: Iterable[int]) -> pin.GeometryData:
        """Geometry data of the checker's model with only the pairs ``active`` switched on, signed distances."""
        gdata = pin.GeometryData(self._gm)
        gdata.deactivateAllCollisionPairs()
        for k in active:
            gdata.activateCollisionPair(k)
        for req in gdata.distanceRequests:
            tighten(req)
        return gdata

    def __repr__(self) -> str:
        if not self.uses_geometry:
            return f"CollisionChecker({self.hand.source!r}, {self.obj.shape}, centre lines: no finger geometry)"
        return (
            f"CollisionChecker({self.hand.source!r}, {self.obj.shape}, {len(self._names)} geometry objects, "
            f"{len(self._finger_pairs)} finger-finger pairs)"
        )

    @property
    def geometry_names(self) -> tuple[str, ...]:
        """Names of the geometry objects checked against the object, in order."""
        return tuple(self._names) if self.uses_geometry else ()

    def report(
        self,
        conf: Configuration,
        *,
        fingers: Iterable[str] | None = None,
        finger_pairs: Iterable[tuple[str, str]] | None = None,
        tolerance: float | None = None,
        closest_only: bool = False,
    ) -> CollisionReport:
        """Signed distances at ``conf``: every geometry of the hand to the object, and between fingers.

        Parameters
        ----------
        conf
            Kinematics of this checker's hand at the posture.
        fingers
            Fingers whose geometry is checked against the object (default: all); the palm's geometry is
            always checked. Also the default set of fingers for ``finger_pairs``.
        finger_pairs
            Pairs of fingers whose geometry is checked against each other (default: every pair among
            ``fingers``); ``()`` checks none.
        tolerance
            Penetration tolerance [m] stored in the report (default:
            :data:`dexmanip.collision.PENETRATION_TOLERANCE`, 0.2 mm).
        closest_only
            Keep only each finger's (and the palm's) closest pair to the object and each finger pair's
            closest pair (what a status needs; every check of the report answers the same). Coal then runs
            once per group of pairs in C++: the fast path for sweeps.

        Raises
        ------
        ConfigurationError
            ``conf`` of another hand.
        FingerNotFound
            An unknown finger.
        """
        if conf.hand is not self.hand:
            raise ConfigurationError(
                f"the configuration is of hand {conf.hand.source!r}, this checker of {self.hand.source!r}"
            )
        names = [f.name for f in self.hand.fingers]
        wanted = set(names) if fingers is None else set(fingers)
        for f in wanted:
            if f not in names:
                raise FingerNotFound(f, names)
        if finger_pairs is None:
            pairs = {frozenset(p) for p in itertools.combinations(sorted(wanted), 2)}
        else:
            pairs = set()
            for a, b in finger_pairs:
                for f in (a, b):
                    if f not in names:
                        raise FingerNotFound(f, names)
                if a != b:
                    pairs.add(frozenset((a, b)))
        tol = PENETRATION_TOLERANCE if tolerance is None else float(tolerance)
        if not self.uses_geometry:
            return self._centre_lines(conf, wanted, tol)
        wanted_groups = wanted | {""}
        with self._lock:
            model = self.hand.model
            pin.forwardKinematics(model, self._data, conf.q)
            finger_object: list[PairDistance] = []
            finger_finger: list[PairDistance] = []
            if closest_only:
                for key, (gdata, _) in self._groups.items():
                    if (len(key) == 1 and key[0] not in wanted_groups) or (
                        len(key) == 2 and frozenset(key) not in pairs
                    ):
                        continue
                    pin.updateGeometryPlacements(model, self._data, self._gm, gdata)
                    best = int(pin.computeDistances(self._gm, gdata))
                    if best < len(self._gm.collisionPairs):
                        self._collect(best, gdata, finger_object, finger_finger)
            else:
                pin.updateGeometryPlacements(model, self._data, self._gm, self._gdata)
                pin.computeDistances(self._gm, self._gdata)
                for i, finger in enumerate(self._fingers):
                    if finger is None or finger in wanted:
                        finger_object.append(self._pair(self._results[self._object_pair[i]], i, None, self._gdata))
                for k, i, j in self._finger_pairs:
                    if frozenset((self._fingers[i], self._fingers[j])) in pairs:
                        finger_finger.append(self._pair(self._results[k], i, j))
        return CollisionReport(finger_object=tuple(finger_object), finger_finger=tuple(finger_finger), tolerance=tol)

    @functools.cached_property
    def pair_shapes(self) -> tuple[tuple[str, str, str, str], ...]:
        """(shape a, shape b, link a, link b) of every pair :meth:`signed_distances` measures, in its order.

        First every geometry of the hand against the object (b is ``"object"``), in geometry order, then every
        pair of shapes of different fingers. Empty without collision geometry.
        """
        if not self.uses_geometry:
            return ()
        rows = [(self._names[i], OBJECT, self._links[i], OBJECT) for i in range(len(self._names))]
        rows += [(self._names[i], self._names[j], self._links[i], self._links[j]) for _, i, j in self._finger_pairs]
        return tuple(rows)

    @property
    def n_object_pairs(self) -> int:
        """How many of :attr:`pair_shapes` are against the object (they come first)."""
        return len(self._names) if self.uses_geometry else 0

    def signed_distances(
        self, q: np.ndarray, *, finger_pairs: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The distances of :meth:`report` as arrays, for callers that measure many postures (optimisers).

        Signed distance d [m] of every pair of :attr:`pair_shapes` at joints ``q`` (the object pairs alone
        when ``finger_pairs`` is False), and the witness points of shape a and shape b (world frame [m]);
        shapes (m,), (m, 3), (m, 3). The same numbers :meth:`report` gives, without building its records.
        Without collision geometry: empty arrays.
        """
        if not self.uses_geometry:
            return np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
        keys = list(self._object_pair)
        if finger_pairs:
            keys += [k for k, _, _ in self._finger_pairs]
        with self._lock:
            model = self.hand.model
            pin.forwardKinematics(model, self._data, np.asarray(q, dtype=float))
            pin.updateGeometryPlacements(model, self._data, self._gm, self._gdata)
            pin.computeDistances(self._gm, self._gdata)
            res = [self._results[k] for k in keys]
            d = np.array([r.min_distance for r in res], dtype=float)
            p_a = np.array([r.getNearestPoint1() for r in res], dtype=float).reshape(-1, 3)
            p_b = np.array([r.getNearestPoint2() for r in res], dtype=float).reshape(-1, 3)
            for i in self._triangles:  # the triangle rule of :meth:`_pair` (a non-convex mesh into a ball)
                if d[i] < 0:
                    d[i] = self._pair(res[i], i, None, self._gdata).distance
        return d, p_a, p_b

    # ------------------------------------------------------------------ helpers
    def _collect(
        self, k: int, gdata: pin.GeometryData, finger_object: list[PairDistance], finger_finger: list[PairDistance]
    ) -> None:
        """Append collision pair ``k``'s distance result (in ``gdata``) to the list of its kind."""
        res = gdata.distanceResults[k]
        i = self._pair_shapes.get(k)
        if i is not None:
            finger_object.append(self._pair(res, i, None, gdata))
            return
        _, a, b = next(t for t in self._finger_pairs if t[0] == k)
        finger_finger.append(self._pair(res, a, b))

    def _pair(self, res: Any, i: int, j: int | None, gdata: pin.GeometryData | None = None) -> PairDistance:
        distance = float(res.min_distance)
        if j is None and i in self._triangles and distance < 0 and gdata is not None:
            # triangles into a ball: the depth is R minus the ball centre's distance to the triangles (coal's
            # per-triangle depth is the shortest way out for one flat triangle, less than that)
            k, triangles = self._triangles[i]
            point = coal.DistanceResult()
            coal.distance(
                triangles, gdata.oMg[k], coal.Sphere(0.0), gdata.oMg[self._object], coal.DistanceRequest(), point
            )
            distance = min(distance, float(point.min_distance) - float(self.obj.radius))
        return PairDistance(
            a=self._names[i],
            b=OBJECT if j is None else self._names[j],
            distance=distance,
            p_world_a=np.array(res.getNearestPoint1(), dtype=float),
            p_world_b=np.array(res.getNearestPoint2(), dtype=float),
            finger_a=self._fingers[i],
            finger_b=None if j is None else self._fingers[j],
            link_a=self._links[i],
            link_b=OBJECT if j is None else self._links[j],
        )

    def _centre_lines(self, conf: Configuration, wanted: set[str], tolerance: float) -> CollisionReport:
        """The centre-line check of :mod:`dexmanip.collision` in the report's type (no finger-finger)."""
        out = []
        for c in finger_clearances(conf, self.obj, fingers=sorted(wanted)):
            p_a = np.array(c.p_world_deepest, dtype=float)
            n = self.obj.normals(p_a)
            p_b = p_a - c.clearance * n if np.all(np.isfinite(n)) else p_a.copy()
            out.append(
                PairDistance(
                    a=f"{c.segment[0]} -> {c.segment[1]}",
                    b=OBJECT,
                    distance=float(c.clearance),
                    p_world_a=p_a,
                    p_world_b=np.asarray(p_b, dtype=float),
                    finger_a=c.finger,
                    link_a="",
                    link_b=OBJECT,
                )
            )
        return CollisionReport(
            finger_object=tuple(out),
            finger_finger=(),
            tolerance=tolerance,
            method="centre lines",
            note=(
                f"hand {self.hand.source!r} has no collision geometry on its fingers: link centre lines "
                "checked against the object (thickness ignored), fingers not checked against each other"
            ),
        )


# ---------------------------------------------------------------------- the checker cache
class CheckerCache:
    """The last few :class:`CollisionChecker` built, by hand identity and object; thread-safe.

    Its lifetime is the object's (the module keeps one, :data:`CHECKERS`, for the process); a sweep that
    asks for the same hand and object thousands of times builds its coal objects once.
    """

    def __init__(self, size: int = CACHE_SIZE) -> None:
        self.size = int(size)
        self._items: OrderedDict[tuple[Any, ...], CollisionChecker] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, hand: Hand, obj: GraspedObject) -> CollisionChecker:
        """The checker of ``hand`` and ``obj`` (built on a miss)."""
        key = (id(hand), _object_key(obj))
        with self._lock:
            checker = self._items.get(key)
            if checker is not None and checker.hand is hand:
                self._items.move_to_end(key)
                return checker
        checker = CollisionChecker(hand, obj)
        with self._lock:
            self._items[key] = checker
            while len(self._items) > self.size:
                self._items.popitem(last=False)
        return checker

    def clear(self) -> None:
        """Forget every checker."""
        with self._lock:
            self._items.clear()


#: The process's checker cache (:func:`checker_for`).
CHECKERS = CheckerCache()


def checker_for(hand: Hand, obj: GraspedObject) -> CollisionChecker:
    """A :class:`CollisionChecker` of ``hand`` and ``obj`` from :data:`CHECKERS`."""
    return CHECKERS.get(hand, obj)


def collision_report(
    conf: Configuration,
    obj: GraspedObject,
    *,
    tolerance: float | None = None,
    fingers: Iterable[str] | None = None,
    finger_pairs: Iterable[tuple[str, str]] | None = None,
    closest_only: bool = False,
) -> CollisionReport:
    """Signed distances of every geometry of the hand to ``obj`` and between fingers at ``conf``.

    ``checker_for(conf.hand, obj).report(conf, ...)``: see :meth:`CollisionChecker.report` for the
    parameters and the module docstring for the rules.
    """
    return checker_for(conf.hand, obj).report(
        conf, fingers=fingers, finger_pairs=finger_pairs, tolerance=tolerance, closest_only=closest_only
    )


def _object_key(obj: GraspedObject) -> tuple[Any, ...]:
    size = None if obj.size is None else tuple(float(s) for s in obj.size)
    return (
        obj.shape,
        tuple(float(x) for x in obj.position),
        tuple(float(x) for x in np.asarray(obj.rotation).ravel()),
        float(obj.radius),
        size,
        float(obj.length),
    )
