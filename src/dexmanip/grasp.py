"""Grasps: a hand, an object, contacts and a posture; grasp matrices and contact Jacobians.

Kinematics of the contacts (shared-notes conventions). With r_i the vector from the reference point A
(default: the CoM C) to contact C_i, in world axes, rigid-body kinematics gives v_i = v_A + w x r_i, so the
object twist u_A = [v_A; w] and the twist of the object at C_i are related by

    t_i = G_i u_A,   G_i = [[I, [r_i x]^T], [0, I]],

and the finger's contact Jacobian J_i (6 x n_v, ``LOCAL_WORLD_ALIGNED`` at C_i) maps to the object by

    J_iC = G_i^{-1} J_i,   J_iCv = J_iv + [r_i x] J_iw,   J_iCw = J_iw.

(The paper prints -[r_i x]^T in G_i: a sign slip, erratum E2.)

For the standard contact models the grasp matrix G (6 x c) maps contact forces (world axes) to the
object wrench [f; m] at A, and its transpose maps the object twist to the constrained contact velocity
components: G^T u_A = H t. The stacked hand Jacobian J (c x n_v) holds the same rows of each J_i.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .collision import PENETRATION_WARNING, FingerClearance, finger_clearances
from .contacts import CONTACT_MODELS, Contact, constraint_rows
from .errors import ConfigurationError, FrameNotFound, UnreachableContact, check_finite
from .hand import Hand
from .ik import IKResult, solve_position_ik
from .objects import GraspedObject

if TYPE_CHECKING:
    pass


def skew(r: np.ndarray) -> np.ndarray:
    """[r x], the 3 x 3 matrix with [r x] a = r x a."""
    x, y, z = np.asarray(r, float).reshape(3)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def contact_twist_map(r_ref_contact: np.ndarray) -> np.ndarray:
    """G_i = [[I, [r x]^T], [0, I]] (6 x 6): object twist at A -> object twist at C_i = A + r."""
    G = np.eye(6)
    G[:3, 3:] = skew(r_ref_contact).T
    return G


def object_jacobian(J_contact: np.ndarray, r_ref_contact: np.ndarray) -> np.ndarray:
    """J_iC = G_i^{-1} J_i (6 x n_v): the twist at A of a body welded to the finger link at C_i.

    J_iCv = J_iv + [r_i x] J_iw, J_iCw = J_iw, r_i from A to C_i [m], world axes.
    """
    J = np.asarray(J_contact, float)
    out = J.copy()
    out[:3] = J[:3] + skew(r_ref_contact) @ J[3:]
    return out


def grasp_matrix(
    r_ref_contacts: np.ndarray, normals_world: np.ndarray, model: str
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Grasp matrix G (6 x c) of a standard contact model, and each contact's rows H_i (c_i x 6).

    G = [G_1 ... G_k], G_i = (H_i G_i_twist)^T with G_i_twist = [[I, [r_i x]^T], [0, I]]: column block i maps
    contact i's constrained force components (world axes) to the wrench [f; m] at the reference point.
    """
    blocks, rows = [], []
    for r, n in zip(r_ref_contacts, normals_world, strict=True):
        H = constraint_rows(model, n)
        rows.append(H)
        blocks.append((H @ contact_twist_map(r)).T)
    return np.hstack(blocks), rows


@dataclass(frozen=True)
class ContactState:
    """A contact at the grasp's posture.

    Attributes
    ----------
    contact
        The contact (name, link, point in the object frame).
    frame
        Name of the ``OP_FRAME`` at the contact point on the link.
    p_world
        Contact point in the world frame [m].
    normal_world
        Object's outward unit normal at the contact, world axes.
    surface_distance
        Signed distance of the contact point to the object's surface [m] (> 0 outside).
    link_offset
        Distance [m] between the contact point and the origin of its link frame at q.
    ik_residual
        Distance [m] left by inverse kinematics, or None when the joints were given.
    """

    contact: Contact
    frame: str
    p_world: np.ndarray
    normal_world: np.ndarray
    surface_distance: float
    link_offset: float
    ik_residual: float | None


@dataclass
class Grasp:
    """A hand holding an object through contacts at a posture.

    Build it in code or from a file (:meth:`from_file`); :meth:`analyze` computes every metric.
    When ``q`` is None, inverse kinematics brings each contact's link frame to its contact point,
    starting from ``ik_start`` (default: the hand's neutral configuration).

    Attributes
    ----------
    hand
        The hand (copied; contact frames are added to the copy).
    obj
        The grasped object.
    contacts
        Contacts, in order.
    q
        Joint configuration (n_q,), or None to solve IK.
    model
        Contact model: ``paper`` (default), ``hard_finger``, ``soft_finger`` or ``complete``.
    reference_point
        ``"com"`` or a point in the object frame [m]: the point A at which twists are taken.
    name
        Grasp name for reports.
    surface_tolerance
        Contact points farther than this from the object's surface [m] get a warning.
    ik_tolerance
        Largest accepted IK residual [m].
    """

    hand: Hand
    obj: GraspedObject
    contacts: Sequence[Contact]
    q: np.ndarray | None = None
    model: str = "paper"
    reference_point: str | Sequence[float] | np.ndarray = "com"
    name: str = "grasp"
    ik_start: np.ndarray | None = None
    surface_tolerance: float = 1e-4
    ik_tolerance: float = 1e-6
    warnings: list[str] = field(default_factory=list)
    _states: list[ContactState] | None = field(default=None, repr=False)
    _ik: IKResult | None = field(default=None, repr=False)
    _clearances: list[FingerClearance] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        if self.model not in CONTACT_MODELS:
            raise ConfigurationError(f"contact model {self.model!r} unknown; expected one of {CONTACT_MODELS}")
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
        self.hand = self.hand.copy()
        self._place()

    # ------------------------------------------------------------------ set-up
    @classmethod
    def from_file(cls, path: str, **overrides: object) -> Grasp:
        """Load a grasp from a YAML grasp file (see :mod:`dexmanip.spec`)."""
        from .spec import load_grasp_file

        return load_grasp_file(path, **overrides)

    def _place(self) -> None:
        hand, obj = self.hand, self.obj
        p_world = [obj.to_world(c.p_object) for c in self.contacts]
        residuals: list[float | None] = [None] * len(self.contacts)
        if self.q is None:
            targets: dict[str, np.ndarray] = {}
            for c, p in zip(self.contacts, p_world, strict=True):
                if c.link in targets:
                    raise ConfigurationError(
                        f"two contacts on link {c.link!r} with joints omitted: IK cannot bring one frame "
                        "to two points; give the joint angles"
                    )
                targets[c.link] = p
            start = hand.neutral() if self.ik_start is None else hand.check_q(self.ik_start)
            try:
                self._ik = solve_position_ik(hand, targets, start, tolerance=self.ik_tolerance)
            except UnreachableContact as exc:
                who = next(c.name for c in self.contacts if c.link == exc.contact)
                raise UnreachableContact(
                    f"{who} (link {exc.contact})", exc.target, exc.distance, exc.tolerance
                ) from None
            self.q = self._ik.q
            residuals = [self._ik.residuals[c.link] for c in self.contacts]
        else:
            self.q = hand.check_q(self.q, enforce_limits=True)
        hand.forward_kinematics(self.q)
        states = []
        for c, p, res in zip(self.contacts, p_world, residuals, strict=True):
            offset = float(np.linalg.norm(hand.frame_position(c.link) - p))
            frame = f"contact_{c.name}"
            hand.add_frame(frame, c.link, p_world_point=p)
            dist = float(obj.signed_distance(p))
            if abs(dist) > self.surface_tolerance:
                where = "outside" if dist > 0 else "inside"
                self.warnings.append(
                    f"contact {c.name!r} is {abs(dist) * 1e3:.3f} mm {where} the object's surface "
                    f"(tolerance {self.surface_tolerance * 1e3:.3f} mm)"
                )
            if res is None and offset > self.surface_tolerance:
                self.warnings.append(
                    f"contact {c.name!r} is {offset * 1e3:.3f} mm from the origin of link frame {c.link!r} "
                    "at the given joints; it is attached rigidly to that link at the contact point"
                )
            states.append(
                ContactState(
                    contact=c,
                    frame=frame,
                    p_world=np.asarray(p, float),
                    normal_world=obj.normal(p),
                    surface_distance=dist,
                    link_offset=offset,
                    ik_residual=res,
                )
            )
        self._states = states
        self._clearances = finger_clearances(hand, obj, self.q)
        for clearance in self._clearances:
            if clearance.depth > PENETRATION_WARNING:
                self.warnings.append(f"{clearance.describe()} (link centre line)")

    # ------------------------------------------------------------------ queries
    @property
    def contact_states(self) -> list[ContactState]:
        """Each contact at the grasp's posture."""
        assert self._states is not None
        return list(self._states)

    @property
    def clearances(self) -> list[FingerClearance]:
        """Each finger's smallest distance [m] from its link centre lines to the object (< 0: inside)."""
        return list(self._clearances)

    @property
    def configuration(self) -> np.ndarray:
        """Joint configuration of the grasp (given, or found by IK), shape (n_q,)."""
        assert self.q is not None
        return np.array(self.q)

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
        return self.obj.to_world(p)

    def contact_jacobians(self) -> np.ndarray:
        """Contact Jacobians J_i in ``LOCAL_WORLD_ALIGNED`` at each contact point, shape (k, 6, n_v)."""
        self.hand.forward_kinematics(self.configuration)
        return np.stack([self.hand.frame_jacobian(s.frame) for s in self.contact_states])

    def joints_by_finger(self) -> dict[str, list[float]]:
        """Joint angles [rad] of each finger at the grasp."""
        q = self.configuration
        return {f.name: [float(q[i]) for i in f.idx_q] for f in self.hand.fingers}

    def analyze(self, **options: object):
        """Compute every metric; see :func:`dexmanip.analysis.analyze`."""
        from .analysis import analyze

        return analyze(self, **options)  # type: ignore[arg-type]

    def __repr__(self) -> str:
        contacts = ", ".join(f"{c.name}@{c.link}" for c in self.contacts)
        return (
            f"Grasp(name={self.name!r}, hand={self.hand.source!r}, object={self.obj.shape}, "
            f"model={self.model!r}, contacts=[{contacts}])"
        )


def joints_to_q(hand: Hand, joints: Mapping[str, Sequence[float] | float] | None) -> np.ndarray | None:
    """Configuration from joints by finger or joint name (None stays None)."""
    return None if joints is None else hand.q_from_fingers(joints)
