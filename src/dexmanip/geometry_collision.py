"""Collision checks with the hand's real geometry: coal distances through Pinocchio's ``GeometryModel``.

:mod:`dexmanip.collision` samples each finger's link *centre lines* against the object's signed distance,
which ignores the links' thickness. This module measures the hand's collision geometry
(``Hand.collision_model``: the URDF's ``<collision>`` elements, the MJCF's colliding geoms) with coal:

- **finger-object**: the signed distance [m] from every geometry object of every finger to the object,
  a coal ``Sphere``, ``Box`` or ``Cylinder`` placed at the object's pose (attached to the universe joint);
- **finger-finger**: the signed distance [m] between every pair of geometry objects of *different*
  fingers.

Signed distance d: the length of the shortest segment between the two shapes when they are apart
(d > 0), minus the penetration depth when they overlap (d < 0: the shortest translation that separates
them). ``p_world_a`` and ``p_world_b`` are the points of the two shapes that realise it, in the world frame.
Coal measures sphere-sphere, sphere-capsule, sphere-box and sphere-cylinder pairs in closed form; the
others go through GJK/EPA, run to a tolerance of :data:`GJK_TOLERANCE`.
Triangle meshes (``BVHModel``) are replaced by their convex hull, as MuJoCo collides them, so that an
overlap has a depth.

Finger membership. A geometry object belongs to the finger whose *own* joints move it: walk up the
kinematic tree from the object's parent joint to the first joint that exactly one finger lists in its
``Finger.joint_names``; that finger owns the object. A joint shared by several fingers (a wrist) is no
finger's own, so the palm and what a wrist alone moves belong to no finger and are not checked; neither is
the geometry of fingers the hand does not name.

The touching pad. At a contact the finger touches the object by definition, and a solid fingertip through
the contact point dips into the object unless its surface normal there is the object's (the paper's
fingertips are points). So, for each contact (its link frame and its point in the world), the geometry
objects rigidly attached to that link (the same parent joint as the contact's frame) whose signed
distance to the contact point is at most ``pad_tolerance`` are the *pad*: they are left out of the
finger-object distances (``CollisionReport.excused`` names them). The rest of the contact's link is
checked like any other link: a link that enters the object away from the contact is reported. This is
why the built-in hand's link 3 collides as a cylinder that stops 4 mm short of the tip plus a pad ball at
the tip (``models/three_finger_hand.urdf.xacro``). Pads still count in finger-finger distances.

Without collision geometry (``Hand.collision_model`` is None, or holds no geometry on any finger) the
report falls back to the centre-line check, :func:`dexmanip.collision.finger_clearances`, mapped into the
same result type (``method == "centre lines"``, a ``note`` says so, no finger-finger distances).

Speed. :class:`CollisionChecker` builds the coal objects and the pair lists once per hand and object;
each :meth:`CollisionChecker.report` then updates the placements at q and asks coal for the distances.
:func:`collision_report` keeps a few checkers in a small cache. A checker holds scratch data: share one
between threads only with a lock (use one per process or thread).
"""

from __future__ import annotations

import functools
import itertools
from collections import OrderedDict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from .collision import PENETRATION_TOLERANCE, finger_clearances
from .errors import ConfigurationError, FingerNotFound, check_finite
from .hand import Hand
from .hand.configuration import Configuration
from .objects import GraspedObject

#: Default penetration tolerance of a geometry report [m]: shapes overlapping deeper than this collide.
GEOMETRY_TOLERANCE = 1e-5
#: Default pad tolerance [m]: geometry of a contact's link within this signed distance of the contact
#: point is the touching pad, left out of the finger-object distances.
PAD_TOLERANCE = 2e-4
#: Tolerance of coal's GJK and EPA iterations (pairs without a closed form: cylinders, boxes, hulls).
GJK_TOLERANCE = 1e-9
#: EPA's tolerance [m] for penetration depths (see :func:`_tighten`).
EPA_TOLERANCE = 1e-7
#: Name of the object in the report's pairs.
OBJECT = "object"
#: Most checkers :func:`collision_report` keeps (each holds its hand and object).
CACHE_SIZE = 8
#: Most contact points (per link, rounded to 1 nm) a checker remembers the pads of.
_PAD_CACHE_SIZE = 4096


@dataclass(frozen=True, slots=True)
class PairDistance:
    """The signed distance between two shapes: a finger's geometry and the object, or two fingers' geometry.

    Attributes
    ----------
    a, b
        Geometry object names (``b`` is ``"object"`` for a finger-object pair). In a centre-line report
        ``a`` names the segment, e.g. ``"f1_joint3 -> f1_tip"``.
    distance
        Signed distance [m]: > 0 apart, < 0 overlapping (minus the penetration depth).
    p_world_a, p_world_b
        The points of ``a`` and ``b`` that realise the distance, world frame [m], shape (3,).
    finger_a, finger_b
        The fingers the shapes belong to (``finger_b`` is None for the object).
    link_a, link_b
        The links (body frames) carrying the shapes (``link_b`` is ``"object"`` for the object).

    Two pair distances compare equal when their names, fingers, links and distance are (not the points).
    """

    a: str
    b: str
    distance: float
    p_world_a: np.ndarray = field(repr=False, compare=False)
    p_world_b: np.ndarray = field(repr=False, compare=False)
    finger_a: str | None = None
    finger_b: str | None = None
    link_a: str = ""
    link_b: str = ""

    @property
    def depth(self) -> float:
        """Penetration depth [m]: max(0, -distance)."""
        return max(0.0, -self.distance)

    def penetrates(self, tolerance: float = GEOMETRY_TOLERANCE) -> bool:
        """True when the shapes overlap by more than ``tolerance`` [m]."""
        return self.distance < -tolerance

    def describe(self) -> str:
        """One line, e.g. ``finger 'f1': link f1_link3 is 3.034 mm inside the object (geometry f1_link3_0)``."""
        mm = abs(self.distance) * 1e3
        if self.b == OBJECT:
            what = f"link {self.link_a}" if self.link_a else self.a
            detail = f"geometry {self.a}" if self.link_a else "link centre line"
            if self.distance < 0:
                return f"finger {self.finger_a!r}: {what} is {mm:.3f} mm inside the object ({detail})"
            return f"finger {self.finger_a!r}: {what} is {mm:.3f} mm from the object ({detail})"
        pair = f"fingers {self.finger_a!r} and {self.finger_b!r}: links {self.link_a} and {self.link_b}"
        detail = f"geometry {self.a} and {self.b}"
        if self.distance < 0:
            return f"{pair} overlap by {mm:.3f} mm ({detail})"
        return f"{pair} are {mm:.3f} mm apart ({detail})"


@dataclass(frozen=True)
class CollisionReport:
    """Signed distances of a hand's fingers to the object and to each other at one posture.

    Attributes
    ----------
    finger_object
        Every finger geometry object against the object (pads excused), in geometry order.
    finger_finger
        Every pair of geometry objects of different fingers, in geometry order.
    excused
        Names of the geometry objects left out of ``finger_object`` as touching pads.
    tolerance
        Penetration tolerance [m] used by the checks below when they are given none.
    method
        ``"geometry"`` (coal) or ``"centre lines"`` (the fallback without collision geometry).
    note
        What the reader should know about how the report was made (empty when nothing).
    """

    finger_object: tuple[PairDistance, ...]
    finger_finger: tuple[PairDistance, ...]
    excused: tuple[str, ...] = ()
    tolerance: float = GEOMETRY_TOLERANCE
    method: str = "geometry"
    note: str = ""

    def min_finger_object(self) -> PairDistance | None:
        """The finger-object pair of smallest signed distance (None when no finger was checked)."""
        return min(self.finger_object, key=lambda d: d.distance, default=None)

    def min_finger_finger(self) -> PairDistance | None:
        """The finger-finger pair of smallest signed distance (None when no pair was checked)."""
        return min(self.finger_finger, key=lambda d: d.distance, default=None)

    def closest_per_finger(self) -> tuple[PairDistance, ...]:
        """For each finger, its finger-object pair of smallest signed distance, in first-seen finger order."""
        best: dict[str | None, PairDistance] = {}
        for d in self.finger_object:
            if d.finger_a not in best or d.distance < best[d.finger_a].distance:
                best[d.finger_a] = d
        return tuple(best.values())

    def closest_per_finger_pair(self) -> tuple[PairDistance, ...]:
        """For each pair of fingers, its pair of shapes of smallest signed distance, in first-seen order."""
        best: dict[tuple[str | None, str | None], PairDistance] = {}
        for d in self.finger_finger:
            key = (d.finger_a, d.finger_b)
            if key not in best or d.distance < best[key].distance:
                best[key] = d
        return tuple(best.values())

    @property
    def depth(self) -> float:
        """Deepest penetration of a finger into the object [m] (0: none)."""
        worst = self.min_finger_object()
        return 0.0 if worst is None else worst.depth

    @property
    def overlap(self) -> float:
        """Deepest overlap between two fingers [m] (0: none)."""
        worst = self.min_finger_finger()
        return 0.0 if worst is None else worst.depth

    def penetrating(self, tolerance: float | None = None) -> tuple[PairDistance, ...]:
        """The finger-object pairs overlapping by more than ``tolerance`` [m] (default: the report's)."""
        tol = self.tolerance if tolerance is None else tolerance
        return tuple(d for d in self.finger_object if d.penetrates(tol))

    def overlapping(self, tolerance: float | None = None) -> tuple[PairDistance, ...]:
        """The finger-finger pairs overlapping by more than ``tolerance`` [m] (default: the report's)."""
        tol = self.tolerance if tolerance is None else tolerance
        return tuple(d for d in self.finger_finger if d.penetrates(tol))

    def penetrates(self, tolerance: float | None = None) -> bool:
        """True when a finger enters the object deeper than ``tolerance`` [m] (default: the report's)."""
        return bool(self.penetrating(tolerance))

    def overlaps(self, tolerance: float | None = None) -> bool:
        """True when two fingers overlap by more than ``tolerance`` [m] (default: the report's)."""
        return bool(self.overlapping(tolerance))

    def collides(self, tolerance: float | None = None) -> bool:
        """True when a finger enters the object or another finger deeper than ``tolerance`` [m]."""
        return self.penetrates(tolerance) or self.overlaps(tolerance)

    def describe(self) -> list[str]:
        """Lines for a person: each finger's closest shape to the object, each finger pair's closest shapes.

        E.g. ``finger 'f1': link f1_link3 is 3.034 mm inside the object (geometry f1_link3_0)``, then the
        excused pads and the note, when there are any.
        """
        lines = [d.describe() for d in self.closest_per_finger()]
        lines += [d.describe() for d in self.closest_per_finger_pair()]
        if self.excused:
            lines.append(f"touching pads not checked against the object: {', '.join(self.excused)}")
        if self.note:
            lines.append(self.note)
        return lines


# ---------------------------------------------------------------------- the checker
class CollisionChecker:
    """Coal geometry of one hand and one object, built once; :meth:`report` measures it at a posture.

    Parameters
    ----------
    hand
        The hand; its ``collision_model`` is copied (never modified).
    obj
        The object, at its pose (world frame).
    pad_tolerance
        Signed distance [m] to a contact point under which geometry of the contact's link is its pad.

    Attributes
    ----------
    hand, obj, pad_tolerance
        As given.
    uses_geometry
        False when the hand has no collision geometry on any finger: reports use the centre lines.
    geometry_fingers
        Finger of each geometry object of the hand's collision model (None: palm, wrist, unnamed finger).
    """

    def __init__(self, hand: Hand, obj: GraspedObject, *, pad_tolerance: float = PAD_TOLERANCE) -> None:
        self.hand = hand
        self.obj = obj
        self.pad_tolerance = float(check_finite("pad tolerance", pad_tolerance))
        source = hand.collision_model
        self.geometry_fingers: tuple[str | None, ...] = () if source is None else finger_membership(hand, source)
        self.uses_geometry = any(f is not None for f in self.geometry_fingers)
        if not self.uses_geometry:
            return
        assert source is not None
        model = hand.model
        gm = pin.GeometryModel()
        self._names: list[str] = []
        self._fingers: list[str] = []
        self._links: list[str] = []
        self._joints: list[int] = []
        for g, finger in zip(source.geometryObjects, self.geometry_fingers, strict=True):
            if finger is None:
                continue
            frame = int(g.parentFrame)
            link = str(model.frames[frame].name) if 0 <= frame < model.nframes else str(model.names[g.parentJoint])
            gm.addGeometryObject(
                pin.GeometryObject(str(g.name), int(g.parentJoint), frame, pin.SE3(g.placement), _solid(g.geometry))
            )
            self._names.append(str(g.name))
            self._fingers.append(finger)
            self._links.append(link)
            self._joints.append(int(g.parentJoint))
        n = len(self._names)
        self._object = gm.addGeometryObject(
            pin.GeometryObject(OBJECT, 0, 0, pin.SE3(obj.rotation, obj.position), object_shape(obj))
        )
        for i in range(n):
            gm.addCollisionPair(pin.CollisionPair(i, self._object))
        self._object_pair = list(range(n))  # pair index of geometry i against the object
        self._finger_pairs: list[tuple[int, int, int]] = []  # (pair index, i, j), i < j, different fingers
        for i, j in itertools.combinations(range(n), 2):
            if self._fingers[i] != self._fingers[j]:
                self._finger_pairs.append((len(gm.collisionPairs), i, j))
                gm.addCollisionPair(pin.CollisionPair(i, j))
        self._gm = gm
        self._gdata = self._geometry_data(range(len(gm.collisionPairs)))
        self._results = self._gdata.distanceResults  # a live view of the data's results
        self._data = model.createData()
        self._point = coal.Sphere(0.0)
        self._point_request = _tighten(coal.DistanceRequest())
        self._pad_cache: dict[tuple[int, ...], tuple[int, ...]] = {}

    @functools.cached_property
    def _groups(self) -> dict[tuple[str, ...], tuple[pin.GeometryData, list[int]]]:
        """One geometry data per group of pairs (a finger against the object, two fingers), only its pairs active.

        ``pin.computeDistances`` then returns the group's closest pair (``closest_only`` reports). Built on
        the first such report: a full report never needs them.
        """
        members: dict[tuple[str, ...], list[int]] = {}
        for i, finger in enumerate(self._fingers):
            members.setdefault((finger,), []).append(self._object_pair[i])
        for k, i, j in self._finger_pairs:
            members.setdefault(tuple(sorted((self._fingers[i], self._fingers[j]))), []).append(k)
        return {key: (self._geometry_data(ks), ks) for key, ks in members.items()}

    def _geometry_data(self, active: Iterable[int]) -> pin.GeometryData:
        """Geometry data of the checker's model with only the pairs ``active`` switched on, signed distances."""
        gdata = pin.GeometryData(self._gm)
        gdata.deactivateAllCollisionPairs()
        for k in active:
            gdata.activateCollisionPair(k)
        for req in gdata.distanceRequests:
            _tighten(req)
        return gdata

    def __repr__(self) -> str:
        if not self.uses_geometry:
            return f"CollisionChecker({self.hand.source!r}, {self.obj.shape}, centre lines: no finger geometry)"
        return (
            f"CollisionChecker({self.hand.source!r}, {self.obj.shape}, {len(self._names)} finger geometry objects, "
            f"{len(self._finger_pairs)} finger-finger pairs)"
        )

    @property
    def geometry_names(self) -> tuple[str, ...]:
        """Names of the finger geometry objects checked, in order."""
        return tuple(self._names) if self.uses_geometry else ()

    def report(
        self,
        conf: Configuration,
        *,
        contact_links: Sequence[str] = (),
        contact_points_world: Sequence[Sequence[float]] | np.ndarray = (),
        fingers: Iterable[str] | None = None,
        finger_pairs: Iterable[tuple[str, str]] | None = None,
        tolerance: float | None = None,
        closest_only: bool = False,
    ) -> CollisionReport:
        """Signed distances at ``conf``: each finger's geometry to the object (pads excused), and between fingers.

        Parameters
        ----------
        conf
            Kinematics of this checker's hand at the posture.
        contact_links
            The frame (link) of each contact: geometry of that link within ``pad_tolerance`` of the
            contact point is its pad and is not checked against the object.
        contact_points_world
            Each contact's point, world frame [m], shape (k, 3). Empty: each link's touching point (the
            finger's ``pad_point`` for a tip frame, else the frame's origin) at ``conf``.
        fingers
            Fingers whose geometry is checked against the object (default: all). Also the default set of
            fingers for ``finger_pairs``.
        finger_pairs
            Pairs of fingers whose geometry is checked against each other (default: every pair among
            ``fingers``); ``()`` checks none.
        tolerance
            Penetration tolerance [m] stored in the report (default: :data:`GEOMETRY_TOLERANCE`, or
            :data:`dexmanip.collision.PENETRATION_TOLERANCE` for the centre-line fallback).
        closest_only
            Keep only each finger's closest pair to the object and each finger pair's closest pair (what
            a status needs; every check of the report answers the same). Coal then runs once per group
            of pairs in C++ and the report is built from a handful of pairs: the fast path for sweeps.

        Raises
        ------
        ConfigurationError
            ``conf`` of another hand, or contact links and points of different counts.
        FingerNotFound, FrameNotFound
            An unknown finger or contact frame.
        """
        if conf.hand is not self.hand:
            raise ConfigurationError(
                f"the configuration is of hand {conf.hand.source!r}, this checker of {self.hand.source!r}"
            )
        links = list(contact_links)
        points = _contact_points(conf, links, contact_points_world)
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
        if not self.uses_geometry:
            return self._centre_lines(conf, wanted, tolerance)
        model = self.hand.model
        pin.forwardKinematics(model, self._data, conf.q)
        pin.updateGeometryPlacements(model, self._data, self._gm, self._gdata)
        excused = self._pads(links, points)
        excused_pairs = {self._object_pair[i] for i in excused}
        finger_object: list[PairDistance] = []
        finger_finger: list[PairDistance] = []
        if closest_only:
            for key, (gdata, ks) in self._groups.items():
                if (len(key) == 1 and key[0] not in wanted) or (len(key) == 2 and frozenset(key) not in pairs):
                    continue
                off = [k for k in ks if k in excused_pairs]
                for k in off:
                    gdata.deactivateCollisionPair(k)
                pin.updateGeometryPlacements(model, self._data, self._gm, gdata)
                best = int(pin.computeDistances(self._gm, gdata))
                for k in off:
                    gdata.activateCollisionPair(k)
                if best < len(self._gm.collisionPairs):
                    pair = self._gm.collisionPairs[best]
                    j = None if pair.second == self._object else int(pair.second)
                    (finger_object if j is None else finger_finger).append(
                        self._pair(gdata.distanceResults[best], int(pair.first), j)
                    )
        else:
            pin.computeDistances(self._gm, self._gdata)
            results = self._results
            for i, finger in enumerate(self._fingers):
                if finger in wanted and i not in excused:
                    finger_object.append(self._pair(results[self._object_pair[i]], i, None))
            for k, i, j in self._finger_pairs:
                if frozenset((self._fingers[i], self._fingers[j])) in pairs:
                    finger_finger.append(self._pair(results[k], i, j))
        return CollisionReport(
            finger_object=tuple(finger_object),
            finger_finger=tuple(finger_finger),
            excused=tuple(self._names[i] for i in sorted(excused)),
            tolerance=GEOMETRY_TOLERANCE if tolerance is None else float(tolerance),
        )

    # ------------------------------------------------------------------ helpers
    def _pair(self, res: Any, i: int, j: int | None) -> PairDistance:
        return PairDistance(
            a=self._names[i],
            b=OBJECT if j is None else self._names[j],
            distance=float(res.min_distance),
            p_world_a=np.array(res.getNearestPoint1(), dtype=float),
            p_world_b=np.array(res.getNearestPoint2(), dtype=float),
            finger_a=self._fingers[i],
            finger_b=None if j is None else self._fingers[j],
            link_a=self._links[i],
            link_b=OBJECT if j is None else self._links[j],
        )

    def _pads(self, links: list[str], points: np.ndarray) -> set[int]:
        """Indices of the geometry objects of each contact's link within ``pad_tolerance`` of its point.

        The test is made in the link's joint frame, where the geometry does not move, and remembered for
        the point rounded to 1 nm: a sweep's contacts sit at the same point of their link every time.
        """
        excused: set[int] = set()
        model = self.hand.model
        for link, p in zip(links, points, strict=True):
            joint = int(model.frames[self.hand.frame_id(link)].parentJoint)
            p_joint = np.asarray(self._data.oMi[joint].actInv(np.asarray(p, dtype=float)))
            key = (joint, *np.round(p_joint * 1e9).astype(np.int64).tolist())
            pads = self._pad_cache.get(key)
            if pads is None:
                at = pin.SE3(np.eye(3), p_joint)
                found = []
                for i, j in enumerate(self._joints):
                    if j != joint:
                        continue
                    g = self._gm.geometryObjects[i]
                    res = coal.DistanceResult()
                    coal.distance(self._point, at, g.geometry, g.placement, self._point_request, res)
                    if res.min_distance <= self.pad_tolerance:
                        found.append(i)
                pads = tuple(found)
                if len(self._pad_cache) >= _PAD_CACHE_SIZE:
                    self._pad_cache.clear()
                self._pad_cache[key] = pads
            excused.update(pads)
        return excused

    def _centre_lines(self, conf: Configuration, wanted: set[str], tolerance: float | None) -> CollisionReport:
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
            tolerance=PENETRATION_TOLERANCE if tolerance is None else float(tolerance),
            method="centre lines",
            note=(
                f"hand {self.hand.source!r} has no collision geometry on its fingers: link centre lines "
                "checked against the object (thickness ignored, no pad excused), fingers not checked "
                "against each other"
            ),
        )


# ---------------------------------------------------------------------- the one-call API
_CHECKERS: OrderedDict[tuple[Any, ...], CollisionChecker] = OrderedDict()


def checker_for(hand: Hand, obj: GraspedObject, *, pad_tolerance: float = PAD_TOLERANCE) -> CollisionChecker:
    """A :class:`CollisionChecker` of ``hand`` and ``obj``, from a small cache (the last few built).

    The key is the hand's identity and the object's shape, dimensions and pose, so a sweep that asks
    for the same hand and object thousands of times builds its coal objects once.
    """
    key = (id(hand), _object_key(obj), float(pad_tolerance))
    checker = _CHECKERS.get(key)
    if checker is not None and checker.hand is hand:
        _CHECKERS.move_to_end(key)
        return checker
    checker = CollisionChecker(hand, obj, pad_tolerance=pad_tolerance)
    _CHECKERS[key] = checker
    while len(_CHECKERS) > CACHE_SIZE:
        _CHECKERS.popitem(last=False)
    return checker


def collision_report(
    conf: Configuration,
    obj: GraspedObject,
    *,
    contact_links: Sequence[str] = (),
    contact_points_world: Sequence[Sequence[float]] | np.ndarray = (),
    tolerance: float | None = None,
    pad_tolerance: float = PAD_TOLERANCE,
    fingers: Iterable[str] | None = None,
    finger_pairs: Iterable[tuple[str, str]] | None = None,
    closest_only: bool = False,
) -> CollisionReport:
    """Signed distances of the hand's fingers to ``obj`` and to each other at ``conf`` (pads excused).

    ``checker_for(conf.hand, obj, pad_tolerance=...).report(conf, ...)``: see
    :meth:`CollisionChecker.report` for the parameters and the module docstring for the rules.
    """
    checker = checker_for(conf.hand, obj, pad_tolerance=pad_tolerance)
    return checker.report(
        conf,
        contact_links=contact_links,
        contact_points_world=contact_points_world,
        fingers=fingers,
        finger_pairs=finger_pairs,
        tolerance=tolerance,
        closest_only=closest_only,
    )


# ---------------------------------------------------------------------- building blocks
def finger_membership(hand: Hand, geometry_model: pin.GeometryModel) -> tuple[str | None, ...]:
    """The finger of each geometry object of ``geometry_model`` (None: palm, shared joints, unnamed fingers).

    Rule (module docstring): walk up from the object's parent joint to the first joint that exactly one
    finger lists in its ``joint_names``; that finger owns the object.
    """
    model = hand.model
    owners: dict[int, list[str]] = {}
    for f in hand.fingers:
        for name in f.joint_names:
            owners.setdefault(int(model.getJointId(name)), []).append(f.name)
    own = {j: names[0] for j, names in owners.items() if len(names) == 1}
    out: list[str | None] = []
    for g in geometry_model.geometryObjects:
        j = int(g.parentJoint)
        while j > 0 and j not in own:
            j = int(model.parents[j])
        out.append(own.get(j))
    return tuple(out)


def object_shape(obj: GraspedObject) -> coal.ShapeBase:
    """The coal shape of an object in its own frame {C}: ``Sphere(R)``, ``Box(size)``, ``Cylinder(R, L)`` along z."""
    if obj.shape == "sphere":
        return coal.Sphere(float(obj.radius))
    if obj.shape == "box":
        assert obj.size is not None
        return coal.Box(*(float(s) for s in obj.size))
    return coal.Cylinder(float(obj.radius), float(obj.length))


def _solid(geometry: coal.CollisionGeometry) -> coal.CollisionGeometry:
    """The shape coal measures: a triangle mesh's convex hull (an overlap then has a depth), else the shape."""
    if isinstance(geometry, coal.BVHModelBase):
        hull = geometry.clone()
        hull.buildConvexRepresentation(False)
        if hull.convex is not None:
            return hull.convex
    return geometry


def _tighten(request: coal.DistanceRequest) -> coal.DistanceRequest:
    """Ask coal for signed distances, GJK to :data:`GJK_TOLERANCE` and EPA to :data:`EPA_TOLERANCE`.

    Coal's default GJK tolerance (1e-6) leaves up to 1 um; its EPA returns -DBL_MAX on deep cylinder overlaps
    at 1e-9 (48 of 1,051 random overlapping pairs of the built-in hand), never at 1e-7.
    """
    request.enable_signed_distance = True
    request.gjk_tolerance = GJK_TOLERANCE
    request.epa_tolerance = EPA_TOLERANCE
    return request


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


def _contact_points(
    conf: Configuration, links: list[str], points: Sequence[Sequence[float]] | np.ndarray
) -> np.ndarray:
    """Contact points, world frame [m], (k, 3): as given, or each link's touching point at ``conf``."""
    hand = conf.hand
    for link in links:
        hand.frame_id(link)  # FrameNotFound names the valid frames
    if len(points) == 0:
        out = []
        for link in links:
            finger = hand.finger_of_frame(link)
            pad = None if finger is None else finger.pad_point
            out.append(conf.position(link) if pad is None else conf.point_position(link, pad))
        return np.array(out, dtype=float).reshape(len(links), 3)
    arr = check_finite("contact points", points)  # type: ignore[arg-type]
    if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] != len(links):
        raise ConfigurationError(
            f"contact points must have shape ({len(links)}, 3), one per contact link; got {arr.shape}"
        )
    return arr
