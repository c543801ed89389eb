"""A first grasp in one step: fit an object through the fingertip pads of a hand at a posture.

At a posture q the chosen fingers' touching points (their pads, :attr:`~dexmanip.hand.model.Finger.pad_point`,
world frame [m]) are known. :func:`fit_object` fits a sphere, box or cylinder through them:

- sphere: the least-squares sphere |p - c|^2 = R^2, linear in (c, R^2 - |c|^2); when the points are
  coplanar (three fingers, or four in a plane), or so nearly so that the least-squares sphere is more than
  ``SPHERE_SIZE_RATIO`` times their extent, the sphere through their best-fit circle with its centre in
  their plane (the smallest sphere through them);
- cylinder: its axis along the normal of the points' best-fit plane (their direction of least spread), the
  circle fitted in that plane for centre and radius, length 2 R;
- box: axes along the points' principal directions, each edge spanning the points' extent along its axis
  (centred between the extremes, so the outermost point on each side lies on a face); along a direction of
  little spread (coplanar or nearly coplanar points: half an edge under a quarter of the smaller other) the
  box is a slab a quarter of its smaller other edge thick (at least 1 mm), the points inside its thickness.

:func:`place_object` fits the object through the pads first, then solves the object (its centre and a
scale) and the hand's independent coordinates together so that every chosen fingertip's shape is tangent
to it, the rest of the hand outside it (:func:`dexmanip.tangency.solve_tangent`: coal signed distances,
exact Jacobians, scipy's trust-region least squares within each coordinate's effective range). Each contact
is the closest-point pair of its tip and the object. A hand with coupled fingers (mimic joints, tendons)
moves its coupled joints together in that solve, so the object goes where the coupled tips can all touch
it. When the tips can touch only with part of the hand inside the object,
:class:`~dexmanip.errors.CollidingGrasp` says which geometry and how deep. It returns the grasp with its
explicit joints: a grasp file of it reads back with ``dexmanip analyze``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .contacts import Contact
from .errors import CollidingGrasp, ConfigurationError, UnreachableContact
from .grasp import Grasp, PlacedGrasp, check_couplings, place
from .hand import Finger, Hand
from .objects import GraspedObject
from .tangency import solve_tangent
from .vocabulary import ContactModel, Shape


def _plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centroid, principal axes (columns, most spread first) and spreads (singular values) of points (k, 3)."""
    c = points.mean(axis=0)
    _, s, vt = np.linalg.svd(points - c, full_matrices=True)
    s = np.concatenate([s, np.zeros(3 - s.size)])
    return c, vt.T, s


def _circle(points: np.ndarray, centroid: np.ndarray, e1: np.ndarray, e2: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares circle of points projected on the plane (centroid, e1, e2): centre (world) and radius."""
    xy = np.stack([(points - centroid) @ e1, (points - centroid) @ e2], axis=1)
    M = np.column_stack([2 * xy, np.ones(len(xy))])
    sol, *_ = np.linalg.lstsq(M, np.sum(xy**2, axis=1), rcond=None)
    cx, cy, d = sol
    radius = float(np.sqrt(max(d + cx**2 + cy**2, 0.0)))
    return centroid + cx * e1 + cy * e2, radius


#: A least-squares sphere larger than this many times the pads' extent (their largest distance) is refused
#: for the sphere on their best-fit circle: nearly coplanar pads give a sphere metres wide.
SPHERE_SIZE_RATIO = 2.0


def _extent(points: np.ndarray) -> float:
    """Largest distance between two of the points (k, 3) [m]."""
    d = points[:, None, :] - points[None, :, :]
    return float(np.sqrt(np.max(np.sum(d * d, axis=-1))))


def fit_object(p_world_points: np.ndarray, shape: Shape | str = Shape.SPHERE) -> GraspedObject:
    """The sphere, cylinder or box through (or near) the points (k, 3) [m]; see the module docstring.

    Raises
    ------
    ConfigurationError
        Fewer than 2 points, or points that span no object (all at one place, or collinear for a box or
        cylinder).
    """
    shape = Shape.parse(shape, "object shape")
    P = np.asarray(p_world_points, dtype=float).reshape(-1, 3)
    if len(P) < 2:
        raise ConfigurationError("fitting an object needs the pads of at least 2 fingers")
    c, axes, spread = _plane(P)
    if spread[0] < 1e-6:
        raise ConfigurationError("the pads are all at one place: no object fits between them")
    if shape is Shape.SPHERE:
        if len(P) == 2:
            return GraspedObject.sphere(float(np.linalg.norm(P[1] - P[0])) / 2, (P[0] + P[1]) / 2)
        if len(P) >= 4 and spread[2] > 1e-6 * spread[0]:
            M = np.column_stack([2 * P, np.ones(len(P))])
            sol, *_ = np.linalg.lstsq(M, np.sum(P**2, axis=1), rcond=None)
            centre = sol[:3]
            radius = float(np.sqrt(max(sol[3] + centre @ centre, 0.0)))
            if radius <= SPHERE_SIZE_RATIO * _extent(P):
                return GraspedObject.sphere(radius, centre)
            # nearly coplanar pads (four fingers side by side): the sphere through them is huge and far off
        centre, radius = _circle(P, c, axes[:, 0], axes[:, 1])
        return GraspedObject.sphere(radius, centre)
    if len(P) == 2:
        raise ConfigurationError(f"a {shape} is fitted through the pads of 3 fingers or more; with 2, use a sphere")
    if spread[1] < 1e-6 * spread[0]:
        raise ConfigurationError(f"the pads are collinear: no {shape} fits between them; use a sphere")
    R = axes.copy()
    if np.linalg.det(R) < 0:
        R[:, 2] = -R[:, 2]
    if shape is Shape.CYLINDER:
        centre, radius = _circle(P, c, R[:, 0], R[:, 1])
        return GraspedObject("cylinder", centre, R, radius=radius, length=2 * radius)
    local = (P - c) @ R
    lo, hi = local.min(axis=0), local.max(axis=0)
    half = (hi - lo) / 2
    # a flat spread (coplanar pads): a slab of a quarter of its smaller edge, at least 1 mm thick
    floor = max(0.25 * float(np.min(half[:2])), 1e-3)
    half = np.maximum(half, floor)
    return GraspedObject("box", c + R @ ((lo + hi) / 2), R, size=2 * half)


def nearest_surface_point(obj: GraspedObject, p_world: np.ndarray) -> np.ndarray:
    """The point of the object's surface nearest a world point (object frame [m]), for each of (k, 3)."""
    pts = obj.to_object(np.asarray(p_world, dtype=float))
    out = []
    for p in np.atleast_2d(pts):
        if obj.shape == "sphere":
            out.append(obj.radius * p / np.linalg.norm(p))
            continue
        if obj.shape == "cylinder":
            rho = float(np.linalg.norm(p[:2]))
            side = p.copy()
            side[:2] = obj.radius * p[:2] / rho if rho > 0 else [obj.radius, 0.0]
            side[2] = np.clip(p[2], -obj.length / 2, obj.length / 2)
            cap = p.copy()
            cap[2] = np.sign(p[2] or 1.0) * obj.length / 2
            if rho > obj.radius:
                cap[:2] = obj.radius * p[:2] / rho
            cands = [side, cap]
        else:
            half = np.asarray(obj.size, dtype=float) / 2
            inside = np.clip(p, -half, half)
            cands = []
            for axis in range(3):
                for sign in (-1.0, 1.0):
                    q = inside.copy()
                    q[axis] = sign * half[axis]
                    cands.append(q)
        out.append(min(cands, key=lambda q: float(np.linalg.norm(q - p))))
    return np.array(out)


@dataclass(frozen=True)
class Placement:
    """An object fitted through a hand's pads, and the grasp that touches it there.

    Attributes
    ----------
    grasp
        The grasp with explicit joints (what a grasp file of it holds).
    placed
        The same grasp placed (kinematics, contacts, warnings).
    fit_residual
        Largest distance [m] from a pad at the requested posture to the fitted surface, before IK.
    joint_change
        Largest joint change [rad] IK needed to put the pads on the surface.
    """

    grasp: Grasp
    placed: PlacedGrasp
    fit_residual: float
    joint_change: float

    @property
    def warnings(self) -> tuple[str, ...]:
        """The placed grasp's warnings, and one when the object is far larger than the pads' spread.

        Pads nearly in a line (straight fingers side by side) fit only a huge object: the grasp is then not
        one a hand makes, and its metrics are dominated by the distance to a far-away centre.
        """
        pads = np.stack([self.grasp.obj.to_world(c.p_object) for c in self.grasp.contacts])
        size, spread = self.grasp.obj.characteristic_length, _extent(pads)
        out = list(self.placed.warnings)
        if spread > 0 and size > SPHERE_SIZE_RATIO * spread:
            out.append(
                f"the fitted {self.grasp.obj.shape} ({size * 1e3:.1f} mm) is {size / spread:.1f} times as large as "
                f"the pads' spread ({spread * 1e3:.1f} mm): the pads are nearly in a line at this posture; try "
                "another --posture (mid, a keyframe), --joints or --fingers"
            )
        return tuple(out)


def hand_with_fingers(
    source: str | Path, names: Sequence[str] | None = None, **load_args: Any
) -> tuple[Hand, list[str] | None]:
    """The hand of ``source`` and which of its fingers touch, from names that are fingers or tip frames.

    With no ``names``: the hand with its automatic fingers (:func:`~dexmanip.hand.load_hand`), all touching
    (None). When every name is a finger of that hand, by finger name or by tip frame: that hand, and those
    fingers touch. Otherwise (a name that is no finger of it, or a model in which no finger is found) the
    hand's fingers are exactly ``names`` taken as tip frames (a finger name standing for its tip frame), and
    all of them touch. ``load_args`` go to :func:`~dexmanip.hand.load_hand`.
    """
    from .errors import NoFingerFound
    from .hand import load_hand

    if not names:
        return load_hand(source, **load_args), None
    try:
        hand: Hand | None = load_hand(source, **load_args)
    except NoFingerFound:
        hand = None
    tips = {} if hand is None else {f.name: f.tip_frame for f in hand.fingers}
    by_tip = {tip: name for name, tip in tips.items()}
    if hand is not None and all(n in tips or n in by_tip for n in names):
        return hand, [by_tip.get(n, n) for n in names]
    tipped = load_hand(source, fingers=[tips.get(n, n) for n in names], **load_args)
    return tipped, [f.name for f in tipped.fingers]


def place_object(
    hand: Hand,
    q: np.ndarray,
    *,
    fingers: Sequence[str] | None = None,
    shape: Shape | str = Shape.SPHERE,
    name: str = "grasp",
    model: ContactModel | str = ContactModel.PAPER,
) -> Placement:
    """Fit an object through the pads of ``fingers`` (default: all) at posture q and touch it there.

    Raises
    ------
    FingerNotFound
        An unknown finger name.
    UnreachableContact
        When no posture near q brings every chosen fingertip's shape tangent to one object.
    CollidingGrasp
        When the fingertips can touch the object only with part of the hand inside it deeper than the
        collision check's tolerance (fingers overlapping each other at the posture are warnings).
    """
    if fingers is not None and not fingers:
        raise ConfigurationError("no finger chosen: name the fingers whose pads touch, or all of them by default")
    repeated = sorted({f for f in fingers or () if list(fingers or ()).count(f) > 1})
    if repeated:
        raise ConfigurationError(f"finger(s) {', '.join(map(repr, repeated))} given twice")
    chosen = [hand.finger(f) for f in fingers] if fingers else list(hand.fingers)
    q0 = hand.configuration(q).q
    pads = _pads(hand, chosen, q0)
    first = fit_object(pads, shape)
    fit_residual = float(np.max(np.linalg.norm(first.to_world(nearest_surface_point(first, pads)) - pads, axis=1)))
    solution = solve_tangent(hand, chosen, q0, first)
    if solution.max_distance > Grasp.ik_tolerance:  # no posture keeps the rest of the hand out: touch anyway
        solution = solve_tangent(hand, chosen, q0, first, clear=False)  # (the collision check will say where)
    worst = max(solution.touches, key=lambda t: abs(t.distance))
    if abs(worst.distance) > Grasp.ik_tolerance:
        finger = hand.finger(worst.finger)
        raise UnreachableContact(
            f"{worst.finger} (link {finger.tip_frame})", worst.p_world_object, abs(worst.distance), Grasp.ik_tolerance
        )
    obj = solution.obj
    contacts = [
        Contact(name=t.finger, link=hand.finger(t.finger).tip_frame, p_object=obj.to_object(t.p_world_object))
        for t in solution.touches
    ]
    grasp = Grasp(hand=hand, obj=obj, contacts=contacts, q=solution.q, name=name, model=model)
    placed = place(grasp)
    report = placed.collisions
    if report.penetrates():  # a fingertip or link inside the object: no grasp (finger overlaps are warnings)
        deepest = min(report.finger_object, key=lambda d: d.distance)
        raise CollidingGrasp(deepest.describe(), deepest.depth, report.tolerance)
    return Placement(
        grasp=grasp,
        placed=placed,
        fit_residual=fit_residual,
        joint_change=float(np.max(np.abs(solution.q - q0))),
    )


def _pads(hand: Hand, fingers: Sequence[Finger], q: np.ndarray) -> np.ndarray:
    """World positions [m] of the fingers' pads (tip frame origins where there is no pad) at q, (k, 3)."""
    conf = hand.configuration(q)
    return np.stack(
        [
            conf.position(f.tip_frame) if f.pad_point is None else conf.point_position(f.tip_frame, f.pad_point)
            for f in fingers
        ]
    )


#: Largest coupling violation [rad] accepted between joint values given together (typed to 6 digits or so).
JOINT_VALUE_TOLERANCE = 1e-6


def posture_with_joints(
    hand: Hand, q: np.ndarray, joints: Mapping[str, Sequence[float] | float], *, what: str = "the joints given"
) -> np.ndarray:
    """The posture q [rad] with the given joints put in (by finger: a list; by joint name: a number).

    On a coupled hand the values given are held and the other joints take the coupled posture nearest q
    (:meth:`~dexmanip.hand.couplings.CouplingMap.hold`: a follower given moves its leader, a leader its
    followers). The result is within the joint limits and holds the couplings.

    Raises
    ------
    ConfigurationError
        Naming ``what``: values that break a coupling between themselves by more than
        ``JOINT_VALUE_TOLERANCE``, or a joint outside its limits.
    """
    q = hand.q_from_fingers(joints, q0=q)
    if hand.is_coupled and hand.coupling_map.is_vector_space:
        fingers = {f.name: f for f in hand.fingers}
        held = [i for key in joints for i in (fingers[key].idx_q if key in fingers else [hand.joint_q_index(key)])]
        try:
            q = hand.coupling_map.hold(q, held, tol=JOINT_VALUE_TOLERANCE)
        except ConfigurationError as exc:
            names = [c.follower for c in hand.coupling_map.couplings] + [n for n, _ in hand.coupling_map.locks]
            raise ConfigurationError(
                f"{what} {exc} (coupled or locked joints: {', '.join(names[:8])}); give values that satisfy them"
            ) from None
    try:
        hand.check_q(q, enforce_limits=True)
    except ConfigurationError as exc:
        raise ConfigurationError(f"{what}: {exc}") from None
    check_couplings(hand, q, what=what)
    return q


def named_posture(hand: Hand, posture: str, keyframes: str | None = None) -> np.ndarray:
    """A posture by name [rad], shape (n_q,).

    ``neutral`` (clipped into the limits), ``mid`` (the middle of every joint's range) or the name of an MJCF
    keyframe (of the hand's MJCF file, or of ``keyframes``, an MJCF file of ``<key name=... qpos=...>``; qpos
    is matched to the joints in MuJoCo's joint order).
    """
    if posture == "neutral":
        return hand.neutral()
    if posture == "mid":
        lo, hi = hand.lower_limits, hand.upper_limits
        q = hand.neutral()
        finite = np.isfinite(lo) & np.isfinite(hi)
        q[finite] = 0.5 * (lo[finite] + hi[finite])
        return q
    from .untrusted import parse_xml_file

    if keyframes is not None and not str(keyframes).lower().endswith(".xml"):
        raise ConfigurationError(f"--keyframes {keyframes}: expected an MJCF .xml file of <key name=... qpos=...>")
    sources = [s for s in (keyframes, hand.origin.source) if s and str(s).lower().endswith(".xml")]
    names: list[str] = []
    for src in sources:
        root = parse_xml_file(src, what="MJCF keyframes")
        for key in root.iter("key"):
            if key.attrib.get("name") == posture:
                return _qpos_to_q(hand, key.attrib.get("qpos", ""), src)
            names.append(repr(key.attrib.get("name", "")))
    if keyframes is not None and not names:
        raise ConfigurationError(f"--keyframes {keyframes}: the file has no <key> element (no keyframe)")
    if names:
        more = f" and {len(names) - 30} more" if len(names) > 30 else ""
        choices = f"neutral, mid or a keyframe of {', '.join(map(str, sources))}: {', '.join(names[:30])}{more}"
    else:
        choices = "neutral, mid, or a keyframe name with --keyframes FILE (an MJCF file of <key> postures)"
    raise ConfigurationError(f"posture {posture!r} unknown; expected {choices}")


def _qpos_to_q(hand: Hand, text: str, source: str) -> np.ndarray:
    """An MJCF keyframe's qpos, by MuJoCo's joint order (every 1-DoF joint of the hand, in model order)."""
    try:
        values = [float(x) for x in text.split()]
    except ValueError:
        raise ConfigurationError(f"{source}: keyframe qpos is not a list of numbers") from None
    names = hand.joint_names
    if len(values) != len(names):
        raise ConfigurationError(f"{source}: keyframe qpos has {len(values)} values, the hand has {len(names)} joints")
    q = hand.neutral()
    for name, v in zip(names, values, strict=True):
        q[hand.joint_q_index(name)] = v
    return np.clip(q, hand.lower_limits, hand.upper_limits)
