"""Grasps: a hand, an object, contacts and a posture; placing a grasp solves its kinematics once.

A :class:`Grasp` is what the user describes (hand, object, contacts, joints or not). Building one solves
nothing. :func:`place` (or :meth:`Grasp.place`) runs inverse kinematics when the joints are omitted,
computes the kinematics at the posture once (:class:`~dexmanip.hand.configuration.Configuration`), and
returns a :class:`PlacedGrasp`: contact points, normals, contact-point Jacobians, clearances, warnings.

Kinematics of the contacts (shared-notes conventions). With r_i the vector from the reference point A
(default: the CoM C) to contact C_i, in world axes, rigid-body kinematics gives v_i = v_A + w x r_i, so the
object twist u_A = [v_A; w] and the twist of the object at C_i are related by

    t_i = G_i u_A,   G_i = [[I, [r_i x]^T], [0, I]],

and the finger's contact Jacobian J_i (6 x n_v, ``LOCAL_WORLD_ALIGNED`` at C_i) maps to the object by

    J_iC = G_i^{-1} J_i,   J_iCv = J_iv + [r_i x] J_iw,   J_iCw = J_iw.

(The paper prints -[r_i x]^T in G_i: a sign slip, erratum E2.) These maps are written once, in
:mod:`dexmanip.manipulability.assembly`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from .collision import PENETRATION_WARNING
from .contacts import Contact
from .errors import ConfigurationError, FrameNotFound, UnreachableContact, check_finite
from .geometry_collision import CollisionReport, collision_report
from .hand import Hand
from .hand.configuration import Configuration
from .ik import IKResult, solve_position_ik
from .objects import GraspedObject
from .tangency import shape_point_distance
from .vocabulary import ContactModel

if TYPE_CHECKING:
    from .capacity.limits import LimitOverrides


@dataclass(frozen=True)
class ContactState:
    """A contact at the grasp's posture.

    Attributes
    ----------
    contact
        The contact (name, link, point in the object frame).
    p_world
        Contact point in the world frame [m].
    p_link
        The same point in the link's frame [m]: where the contact is attached to the link.
    normal_world
        Object's outward unit normal at the contact, world axes.
    surface_distance
        Signed distance of the contact point to the object's surface [m] (> 0 outside).
    link_offset
        Distance [m] between the contact point and the link's touching point: the point of the link's
        touching shape farthest towards the object (0 when the shape is tangent to the object there), else
        its ``offset``, the finger's pad, or the link frame's origin.
    ik_residual
        Distance [m] left by inverse kinematics, or None when the joints were given.
    jacobian
        Jacobian (6, n_v) of the contact point welded to its link, ``LOCAL_WORLD_ALIGNED``.
    """

    contact: Contact
    p_world: np.ndarray
    p_link: np.ndarray
    normal_world: np.ndarray
    surface_distance: float
    link_offset: float
    ik_residual: float | None
    jacobian: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class Grasp:
    """A hand holding an object through contacts: the description. Building one solves nothing.

    :meth:`place` solves it (IK when ``q`` is None, kinematics, clearances) into a :class:`PlacedGrasp`;
    :func:`dexmanip.analyze` places and analyses it; :func:`dexmanip.load_grasp` reads one from a file.

    Attributes
    ----------
    hand
        The hand (never modified).
    obj
        The grasped object.
    contacts
        Contacts, in order.
    q
        Joint configuration (n_q,) [rad], or None to solve IK: each contact's point on its link
        (``Contact.offset``, default the link frame's origin) is brought to its point on the object.
    model
        Contact model: ``paper`` (default), ``hard_finger``, ``soft_finger`` or ``complete``.
    reference_point
        ``"com"`` or a point in the object frame [m]: the point A at which twists are taken.
    name
        Grasp name for reports.
    ik_start
        Where IK starts (default: the hand's neutral configuration), (n_q,).
    surface_tolerance
        Contact points farther than this from the object's surface [m] get a warning.
    ik_tolerance
        Largest accepted IK residual [m].
    ik_restarts
        Seeded random IK restarts after the first start fails.
    limits
        Effort and velocity limits replacing the model's for capacities (the grasp file's ``limits``;
        :mod:`dexmanip.capacity.limits`), or None.
    """

    hand: Hand
    obj: GraspedObject
    contacts: Sequence[Contact]
    q: np.ndarray | None = None
    model: ContactModel | str = ContactModel.PAPER
    reference_point: str | Sequence[float] | np.ndarray = "com"
    name: str = "grasp"
    ik_start: np.ndarray | None = None
    surface_tolerance: float = 1e-4
    ik_tolerance: float = 1e-6
    ik_restarts: int = 8
    limits: LimitOverrides | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "model", ContactModel.parse(self.model, "contact model"))
        object.__setattr__(self, "contacts", tuple(self.contacts))
        if not self.contacts:
            raise ConfigurationError("a grasp needs at least one contact")
        names = [c.name for c in self.contacts]
        if len(set(names)) != len(names):
            raise ConfigurationError(f"contact names must be unique, got {names}")
        for c in self.contacts:
            if not self.hand.model.existFrame(c.link):
                raise FrameNotFound(c.link, self.hand.frame_names, kind="link/frame")
            fid = self.hand.model.getFrameId(c.link)
            if self.hand.model.frames[fid].parentJoint == 0:
                raise ConfigurationError(
                    f"contact {c.name!r} is on {c.link!r}, which no joint moves (it is fixed to the palm); "
                    f"put it on a finger link, e.g. {', '.join(f.tip_frame for f in self.hand.fingers)}"
                )
            p = check_finite(f"point of contact {c.name!r}", c.p_object).reshape(-1)
            if p.shape != (3,):
                raise ConfigurationError(f"point of contact {c.name!r} must have 3 entries [m]")
        if self.q is not None:
            object.__setattr__(self, "q", self.hand.check_q(self.q, enforce_limits=True))
        if self.ik_start is not None:
            object.__setattr__(self, "ik_start", self.hand.check_q(self.ik_start))
        if self.limits is not None:
            self.limits.check(self.hand)

    def place(self) -> PlacedGrasp:
        """Solve the grasp's kinematics: see :func:`place`."""
        return place(self)

    def p_world_reference(self, reference_point: str | Sequence[float] | np.ndarray | None = None) -> np.ndarray:
        """The reference point A in the world frame [m] (``"com"`` or a point in the object frame)."""
        ref = self.reference_point if reference_point is None else reference_point
        if isinstance(ref, str):
            if ref != "com":
                raise ConfigurationError(f"reference point must be 'com' or [x, y, z] [m], got {ref!r}")
            return self.obj.position.copy()
        p = check_finite("reference point", ref).reshape(-1)
        if p.shape != (3,):
            raise ConfigurationError("reference point must have 3 entries [m] (object frame)")
        if float(np.max(np.abs(p))) > 1e3:
            raise ConfigurationError(f"reference point {p.tolist()} is over 1000 m from the object: not a grasp")
        return self.obj.to_world(p)

    def __repr__(self) -> str:
        contacts = ", ".join(f"{c.name}@{c.link}" for c in self.contacts)
        return (
            f"Grasp(name={self.name!r}, hand={self.hand.source!r}, object={self.obj.shape}, "
            f"model={str(self.model)!r}, contacts=[{contacts}], joints={'given' if self.q is not None else 'by IK'})"
        )


class _GraspParts:
    """The hand, object, contacts and contact model of the description ``_described`` a class holds.

    Shared by :class:`PlacedGrasp` (its ``grasp``) and the studies' problems (their ``base`` grasp).
    """

    @property
    def _described(self) -> Grasp:
        raise NotImplementedError

    @property
    def hand(self) -> Hand:
        """The hand."""
        return self._described.hand

    @property
    def obj(self) -> GraspedObject:
        """The object."""
        return self._described.obj

    @property
    def contacts(self) -> tuple[Contact, ...]:
        """The contacts (links and offsets; a study's candidate points replace their points)."""
        return tuple(self._described.contacts)

    @property
    def model(self) -> ContactModel:
        """The contact model."""
        return ContactModel.parse(self._described.model)  # type: ignore[return-value]


@dataclass(frozen=True)
class PlacedGrasp(_GraspParts):
    """A grasp at its posture: kinematics solved once. Built by :func:`place`.

    Attributes
    ----------
    grasp
        The description it was placed from.
    configuration
        Kinematics at the posture (:class:`~dexmanip.hand.configuration.Configuration`).
    contact_states
        Each contact at the posture (points, normals, Jacobians).
    collisions
        Signed distances [m] of every collision geometry of the hand to the object (none excused)
        and between fingers (:mod:`dexmanip.geometry_collision`; link centre lines for a hand without
        collision geometry).
    warnings
        Everything the user should know about the placement (off-surface contacts, penetrations).
    ik
        The IK result, or None when the joints were given.
    """

    grasp: Grasp
    configuration: Configuration
    contact_states: tuple[ContactState, ...]
    collisions: CollisionReport
    warnings: tuple[str, ...]
    ik: IKResult | None = None

    @property
    def _described(self) -> Grasp:
        return self.grasp

    @property
    def name(self) -> str:
        """Grasp name."""
        return self.grasp.name

    @property
    def q(self) -> np.ndarray:
        """Joint configuration [rad], shape (n_q,)."""
        return np.array(self.configuration.q)

    def p_world_reference(self, reference_point: str | Sequence[float] | np.ndarray | None = None) -> np.ndarray:
        """The reference point A in the world frame [m]; see :meth:`Grasp.p_world_reference`."""
        return self.grasp.p_world_reference(reference_point)

    def contact_jacobians(self) -> np.ndarray:
        """Contact-point Jacobians in the hand's independent coordinates, ``LOCAL_WORLD_ALIGNED``, (k, 6, n_z).

        J_z,i = J_i B with q = q0 + B z (:mod:`dexmanip.hand.couplings`): the joints' Jacobian itself
        (n_z = n_v, B = I) for a hand without coupled or locked joints. Every metric is computed from these.
        Computed once per placed grasp; the array is read-only.
        """
        return self._contact_arrays[0]

    @property
    def p_world_contacts(self) -> np.ndarray:
        """Contact points in the world frame [m], (k, 3), read-only."""
        return self._contact_arrays[1]

    @property
    def normals_world(self) -> np.ndarray:
        """The object's outward unit normals at the contacts, world axes, (k, 3), read-only."""
        return self._contact_arrays[2]

    @cached_property
    def _contact_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        J = np.stack([s.jacobian for s in self.contact_states])
        if self.hand.is_coupled:
            J = J @ self.hand.coupling_map.B
        p = np.stack([s.p_world for s in self.contact_states])
        n = np.stack([s.normal_world for s in self.contact_states])
        for a in (J, p, n):
            a.flags.writeable = False
        return J, p, n

    def joints_by_finger(self) -> dict[str, list[float]]:
        """Joint angles [rad] of each finger at the grasp."""
        q = self.configuration.q
        return {f.name: [float(q[i]) for i in f.idx_q] for f in self.hand.fingers}

    def __repr__(self) -> str:
        return f"PlacedGrasp({self.grasp!r}, q={np.round(self.q, 6).tolist()}, warnings={len(self.warnings)})"


def place(grasp: Grasp) -> PlacedGrasp:
    """Solve a grasp's kinematics: IK (when the joints are omitted), then kinematics, contacts, clearances.

    With the joints given, each contact is attached to its link at its point on the object (a warning
    says when that point is far from the link frame's origin). Without joints, IK brings each contact's
    point on its link (``Contact.offset`` in the link frame, default its origin) to its point on the object.

    A contact on a finger's tip link with no ``offset`` touches with the finger's pad
    (:attr:`~dexmanip.hand.model.Finger.pad_point`, found from the model: a declared pad frame or site,
    else the tip link's collision geometry), not with the link's origin; the built-in hand has point tips.
    On a hand with coupled joints IK moves the independent coordinates, and given joints must satisfy
    the couplings.

    Raises
    ------
    UnreachableContact
        Naming the contact and its best distance, when IK cannot reach it.
    ConfigurationError
        Given joints that break a coupling of the hand (the joints and the size of the violation named).
    """
    hand, obj = grasp.hand, grasp.obj
    offsets = [contact_offset(hand, c) for c in grasp.contacts]
    p_world = [obj.to_world(c.p_object) for c in grasp.contacts]
    residuals: list[float | None] = [None] * len(grasp.contacts)
    ik = None
    if grasp.q is None:
        targets: dict[str, np.ndarray] = {}
        points: dict[str, np.ndarray] = {}
        normals = contact_normals(grasp.contacts, p_world, obj)
        for c, p, off in zip(grasp.contacts, p_world, offsets, strict=True):
            if off is not None:
                points[c.link] = off
            if c.link in targets:
                raise ConfigurationError(
                    f"two contacts on link {c.link!r} with joints omitted: IK cannot bring one point to "
                    "two places; give the joint angles"
                )
            targets[c.link] = p
        start = hand.neutral() if grasp.ik_start is None else grasp.ik_start
        try:
            ik = solve_position_ik(
                hand,
                targets,
                start,
                points=points,
                normals=normals,
                tolerance=grasp.ik_tolerance,
                restarts=grasp.ik_restarts,
            )
        except UnreachableContact as exc:
            who = next(c.name for c in grasp.contacts if c.link == exc.contact)
            raise UnreachableContact(f"{who} (link {exc.contact})", exc.target, exc.distance, exc.tolerance) from None
        q = ik.q
        residuals = [ik.residuals[c.link] for c in grasp.contacts]
    else:
        q = grasp.q
        check_couplings(hand, q)
    conf = hand.configuration(q)
    warnings: list[str] = []
    states = []
    for c, p, res, off in zip(grasp.contacts, p_world, residuals, offsets, strict=True):
        p_link = conf.point_in_frame(c.link, p)
        shape = hand.touch_shape(c.link) if c.offset is None else None
        if shape is not None:  # a tangent contact's point lies on the shape's surface (a face, an edge: anywhere)
            offset = shape_point_distance(hand, c.link, q, p)
        else:
            touching = conf.position(c.link) if off is None else conf.point_position(c.link, off)
            offset = float(np.linalg.norm(touching - p))
        dist = float(obj.signed_distance(p))
        if abs(dist) > grasp.surface_tolerance:
            where = "outside" if dist > 0 else "inside"
            warnings.append(
                f"contact {c.name!r} is {abs(dist) * 1e3:.3f} mm {where} the object's surface "
                f"(tolerance {grasp.surface_tolerance * 1e3:.3f} mm)"
            )
        if res is None and offset > grasp.surface_tolerance:
            where = (
                "the origin of link frame"
                if off is None and shape is None
                else "the surface of the shape of link"
                if shape is not None
                else "the touching point (pad) of link"
            )
            warnings.append(
                f"contact {c.name!r} is {offset * 1e3:.3f} mm from {where} {c.link!r} "
                "at the given joints; it is attached rigidly to that link at the contact point"
            )
        states.append(
            ContactState(
                contact=c,
                p_world=np.asarray(p, float),
                p_link=p_link,
                normal_world=obj.normal(p),
                surface_distance=dist,
                link_offset=offset,
                ik_residual=res,
                jacobian=conf.point_jacobian(c.link, p_link),
            )
        )
    collisions = collision_report(conf, obj)
    for d in (*collisions.closest_per_part(), *collisions.closest_per_finger_pair()):
        if d.depth > PENETRATION_WARNING:
            warnings.append(d.describe())
    return PlacedGrasp(
        grasp=grasp,
        configuration=conf,
        contact_states=tuple(states),
        collisions=collisions,
        warnings=tuple(warnings),
        ik=ik,
    )


def check_couplings(hand: Hand, q: np.ndarray, what: str = "the given joints") -> None:
    """Refuse joint values that break the hand's couplings (q = q0 + B z) by more than 1e-9 rad.

    Raises
    ------
    ConfigurationError
        Naming the size of the violation and the coupled or locked joints.
    """
    if not hand.is_coupled:
        return
    violation = hand.coupling_map.residual(q)
    worst = int(np.argmax(np.abs(violation)))
    if abs(float(violation[worst])) > 1e-9:
        names = [c.follower for c in hand.coupling_map.couplings] + [n for n, _ in hand.coupling_map.locks]
        raise ConfigurationError(
            f"{what} break the hand's couplings by {abs(float(violation[worst])):.3g} rad "
            f"(coupled or locked joints: {', '.join(names[:8])}); give joints that satisfy them, "
            "e.g. from `dexmanip place` or IK"
        )


def contact_offset(hand: Hand, contact: Contact) -> np.ndarray | None:
    """The point of the contact's link that touches [m, link frame]: its ``offset``, else the finger's pad."""
    if contact.offset is not None:
        return np.asarray(contact.offset, dtype=float)
    finger = hand.finger_of_frame(contact.link)
    return None if finger is None or finger.pad_point is None else np.array(finger.pad_point)


def contact_normals(
    contacts: Sequence[Contact], p_world: Sequence[np.ndarray] | np.ndarray, obj: GraspedObject
) -> dict[str, np.ndarray]:
    """Link -> the object's outward normal at the contact, for the contacts IK brings tangent to the object.

    A contact without an explicit ``offset`` touches with its link's solid shape (its pad is only where
    IK starts): :func:`dexmanip.ik.solve_position_ik` puts that shape tangent to the object at the
    contact point. A contact with an ``offset`` is that point of the link, as given.
    """
    return {
        c.link: np.asarray(obj.normal(p), dtype=float)
        for c, p in zip(contacts, p_world, strict=True)
        if c.offset is None
    }
