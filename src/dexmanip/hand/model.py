"""A hand in Pinocchio: loading any model, its fingers, frames and kinematics.

Frames follow Pinocchio's naming: the *world* frame is the model's universe, which for a fixed-base hand
is the palm (root link) frame {B}. ``oMf`` is the placement of frame f in the world. Every Jacobian this
module returns is a 6 x n_v frame Jacobian in ``LOCAL_WORLD_ALIGNED``: rows [v; w], v the linear velocity
of the frame's origin [m/s per rad/s], w the angular velocity [rad/s per rad/s], both in world axes.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import (
    ConfigurationError,
    FingerNotFound,
    FrameNotFound,
    ModelLoadError,
    NoFingerFound,
    NotWithinJointLimits,
    check_finite,
)
from ..formatting import resolved_path, shown_path
from ..resources import BUILTIN_HANDS
from .closures import LinearConstraint, constrained_map
from .configuration import Configuration
from .couplings import CouplingMap, JointCoupling
from .fingers import (
    automatic_tips,
    finger_name_from_tip,
    frames_at_or_below,
    leaf_body_frames,
    under_root,
)
from .pads import find_pad, tip_geometry_ids
from .ranges import effective_ranges
from .tips import ON_SHAPE_RELATIVE, TouchShape, origin_distance, touch_shape


@dataclass(frozen=True)
class HandOrigin:
    """Where a hand came from, to write it back into a grasp file and to cache it.

    Attributes
    ----------
    source
        A built-in name or the model file's path, as given to :func:`load_hand`.
    xacro_args
        xacro arguments, sorted (name, value as text).
    fingers
        The finger specification given (finger name -> tip frame), sorted, or None (automatic).
    package_dirs
        Extra package folders given.
    """

    source: str
    xacro_args: tuple[tuple[str, str], ...] = ()
    fingers: tuple[tuple[str, str], ...] | None = None
    package_dirs: tuple[str, ...] = ()
    locked_joints: tuple[tuple[str, float], ...] = ()
    root: str | None = None

    @property
    def is_builtin(self) -> bool:
        """True for a built-in hand name."""
        return self.source in BUILTIN_HANDS


@dataclass(frozen=True)
class Finger:
    """A kinematic chain from the palm to a leaf frame (its tip).

    Attributes
    ----------
    name
        Finger name (e.g. ``"f1"``, ``"index"``).
    tip_frame
        Name of the Pinocchio frame at the fingertip.
    joint_names
        Actuated joints from the palm to the tip, in chain order (shared joints such as a wrist included).
    idx_q, idx_v
        Indices of those joints in the configuration vector q and velocity vector v.
    pad_point
        Where the fingertip touches, in the tip frame [m] (:func:`dexmanip.hand.pads.find_pad`: a declared
        pad frame or site, else the point of the tip link's collision geometry farthest out along the
        finger), or None: the tip frame's origin is the contact point (the built-in hand's point tips).
    pad_source
        How ``pad_point`` was found (``"frame 'name'"``, ``"geometry"``), or ``"tip frame origin"``.
    """

    name: str
    tip_frame: str
    joint_names: tuple[str, ...]
    idx_q: tuple[int, ...]
    idx_v: tuple[int, ...]
    pad_point: np.ndarray | None = None
    pad_source: str = "tip frame origin"


class Hand:
    """A multi-fingered hand: its Pinocchio model, geometry and fingers. Immutable.

    Build one with :func:`load_hand`. A hand holds no configuration: kinematics at a q live in a
    :class:`~dexmanip.hand.configuration.Configuration` (:meth:`configuration`), and no query changes the
    hand or its Pinocchio model.
    """

    def __init__(
        self,
        model: pin.Model,
        visual_model: pin.GeometryModel | None,
        *,
        source: str,
        fingers: Mapping[str, str] | Sequence[str] | None = None,
        collision_model: pin.GeometryModel | None = None,
        couplings: Sequence[JointCoupling] = (),
        locked_joints: Mapping[str, float] | None = None,
        point_tips: bool = False,
        root: str | None = None,
        closures: Sequence[LinearConstraint] = (),
        reference_q: np.ndarray | None = None,
        prefer_independent: Sequence[str] = (),
        collision_exclusions: Iterable[frozenset[str]] = (),
    ) -> None:
        self.model = model
        self.visual_model = visual_model
        self.collision_model = collision_model
        #: Pairs of collision geometry names the model never collides (MJCF: contype/conaffinity bits,
        #: ``<contact><exclude>``, welded and parent-child bodies): not measured against each other.
        self.collision_exclusions: frozenset[frozenset[str]] = frozenset(collision_exclusions)
        self.source = source
        if model.nv == 0:
            raise ModelLoadError(f"{source}: the model has no actuated joint; a hand needs at least one")
        self.origin = HandOrigin(source=source)
        self.root = root
        locks = dict(locked_joints or {})
        if root is not None:  # the arm above the hand's root frame: its joints are held (at neutral unless given)
            if not model.existFrame(root):
                raise FrameNotFound(root, [f.name for f in model.frames], kind="root frame")
            j = model.frames[model.getFrameId(root)].parentJoint
            q_neutral = pin.neutral(model)
            for jid in model.supports[j]:
                if jid > 0 and model.nvs[jid] == 1 and model.nqs[jid] == 1:
                    locks.setdefault(model.names[jid], float(q_neutral[model.idx_qs[jid]]))
        try:
            if closures:  # loop closures: B spans the null space of couplings and closures together
                q_ref = pin.neutral(model) if reference_q is None else reference_q
                cmap = constrained_map(model, couplings, closures, q_ref, prefer_independent)
            elif couplings:
                cmap = CouplingMap.from_couplings(model, couplings)
            else:
                cmap = CouplingMap.identity(model)
            if locks:
                cmap = cmap.locked(locks)
        except (ConfigurationError, ModelLoadError) as exc:
            raise ModelLoadError(f"{source}: {exc}") from None
        self.coupling_map: CouplingMap = cmap
        self.point_tips = point_tips
        self._touch: dict[str, TouchShape | None] = {}
        self._touch_lock = threading.Lock()
        self.fingers: tuple[Finger, ...] = self._make_fingers(fingers, point_tips)
        if not self.fingers:
            raise NoFingerFound(
                source, [t for t in leaf_body_frames(self.model) if under_root(self.model, self.root, t)]
            )

    # ------------------------------------------------------------------ structure
    @property
    def nq(self) -> int:
        """Dimension of the configuration vector."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Dimension of the velocity vector (number of Jacobian columns)."""
        return int(self.model.nv)

    @property
    def n_independent(self) -> int:
        """Number of independent coordinates z (joints minus couplings and locks): q = q0 + B z."""
        return int(self.coupling_map.n_independent)

    @property
    def is_coupled(self) -> bool:
        """True when some joints follow others, close a loop or are locked (B is not the identity)."""
        cmap = self.coupling_map
        return bool(cmap.couplings or cmap.constraints or cmap.locks)

    def finger_of_frame(self, frame: str) -> Finger | None:
        """The finger whose tip frame is ``frame`` (None for any other frame)."""
        return next((f for f in self.fingers if f.tip_frame == frame), None)

    @property
    def joint_names(self) -> list[str]:
        """Names of the actuated joints (those with n_v > 0), in model order."""
        return [self.model.names[j] for j in range(1, self.model.njoints) if self.model.nvs[j] > 0]

    @property
    def frame_names(self) -> list[str]:
        """Names of all Pinocchio frames."""
        return [f.name for f in self.model.frames]

    @property
    def lower_limits(self) -> np.ndarray:
        """Lower joint limits, shape (n_q,) [rad or m]."""
        return np.array(self.model.lowerPositionLimit, dtype=float)

    @property
    def upper_limits(self) -> np.ndarray:
        """Upper joint limits, shape (n_q,) [rad or m]."""
        return np.array(self.model.upperPositionLimit, dtype=float)

    @property
    def palm_frame(self) -> str:
        """Name of the root body frame (the palm, frame {B})."""
        for f in self.model.frames:
            if f.type == pin.FrameType.BODY:
                return str(f.name)
        return "universe"

    def touch_shape(self, link: str) -> TouchShape | None:
        """The solid part of ``link`` that touches an object (:mod:`dexmanip.hand.tips`), or None.

        The link's own collision geometry (the objects attached to the link's frame or to links fixed below
        it; without any, those of the links it is fixed to, as for pads: :mod:`dexmanip.hand.pads`);
        its visual geometry only on a hand without collision geometry on any link. None for a point-tip
        hand (the built-in one), a link of the palm, or a link without such geometry: a hand that collides
        elsewhere but gives the tip no shape, or puts a bare tip frame in free space beyond the shape of
        the links it is fixed to (farther than :data:`~dexmanip.hand.tips.ON_SHAPE_RELATIVE` of its size,
        as the built-in hand's copies do: the tip 4 mm beyond link 3), touches with a point fixed in the
        link. Computed once per link.
        """
        with self._touch_lock:
            if link not in self._touch:
                self._touch[link] = self._find_touch_shape(link)
            return self._touch[link]

    def _find_touch_shape(self, link: str) -> TouchShape | None:
        fid = self.frame_id(link)
        if self.point_tips or self.model.frames[fid].parentJoint == 0:
            return None
        collides = self.collision_model is not None and any(
            g.parentJoint > 0 for g in self.collision_model.geometryObjects
        )
        geometry, source = (
            (self.collision_model, "collision geometry") if collides else (self.visual_model, "visual geometry")
        )
        if geometry is None:
            return None
        ids = self._touch_ids(geometry, link)
        return touch_shape(self.model, geometry, link, ids, source) if ids else None

    def _touch_ids(self, geometry: pin.GeometryModel | None, link: str) -> tuple[int, ...]:
        """The objects of ``geometry`` that ``link`` touches with (the rule of :meth:`touch_shape`); () for none.

        The geometry on the link itself (or links fixed below it), else on the links it is fixed to, but
        only when the link's origin lies on that shape: a bare frame in free space is a point.
        """
        if geometry is None:
            return ()
        fid = self.frame_id(link)
        branch = tip_geometry_ids(self.model, geometry, link)
        below = frames_at_or_below(self.model, fid)
        own = tuple(i for i in branch if geometry.geometryObjects[i].parentFrame in below)
        if not own and branch:
            distance, size = origin_distance(self.model, geometry, link, branch)
            if distance > ON_SHAPE_RELATIVE * size:
                return ()
        return own or branch

    def finger(self, name: str) -> Finger:
        """The finger called ``name``; raises :class:`FingerNotFound` listing the valid names."""
        for f in self.fingers:
            if f.name == name:
                return f
        raise FingerNotFound(name, [f.name for f in self.fingers])

    def frame_id(self, name: str) -> int:
        """Index of frame ``name``; raises :class:`FrameNotFound` listing the valid names."""
        if not isinstance(name, str) or not self.model.existFrame(name):
            raise FrameNotFound(str(name), self.frame_names)
        return int(self.model.getFrameId(name))

    def joint_q_index(self, name: str) -> int:
        """Index in q of the one-dimensional joint ``name``."""
        if not self.model.existJointName(name):
            raise FrameNotFound(name, self.joint_names, kind="joint")
        j = self.model.getJointId(name)
        if self.model.nqs[j] != 1:
            raise ConfigurationError(f"joint {name!r} has {self.model.nqs[j]} coordinates, not 1")
        return int(self.model.idx_qs[j])

    def neutral(self) -> np.ndarray:
        """Neutral configuration, clipped into the joint limits."""
        q = np.array(pin.neutral(self.model), dtype=float)
        lo, hi = self.lower_limits, self.upper_limits
        finite = np.isfinite(lo) & np.isfinite(hi)
        q[finite] = np.clip(q[finite], lo[finite], hi[finite])
        return q

    # ------------------------------------------------------------------ configurations
    def check_q(self, q: Sequence[float] | np.ndarray, *, enforce_limits: bool = False) -> np.ndarray:
        """Validate a configuration: length n_q, finite, and (optionally) within the joint limits.

        Raises
        ------
        ConfigurationError
            Naming the wrong length or the non-finite entries; :class:`~dexmanip.errors.NotWithinJointLimits`
            (a ConfigurationError) naming each joint outside its limits, with its value and limits.
        """
        arr = check_finite("q", q).reshape(-1) if np.ndim(q) <= 1 else None
        if arr is None:
            raise ConfigurationError(f"q must be a vector, got an array of shape {np.shape(q)}")
        if arr.shape[0] != self.nq:
            raise ConfigurationError(
                f"q has length {arr.shape[0]}, the hand has n_q = {self.nq} (joints: {', '.join(self.joint_names)})"
            )
        if enforce_limits:
            lo, hi = self.lower_limits, self.upper_limits
            eps = 1e-9
            bad = np.flatnonzero((arr < lo - eps) | (arr > hi + eps))
            if bad.size:
                names = self._q_index_names()
                raise NotWithinJointLimits([names[i] for i in bad], arr[bad], lo[bad], hi[bad])
        return arr

    def _q_index_names(self) -> list[str]:
        names = [""] * self.nq
        for j in range(1, self.model.njoints):
            for k in range(self.model.nqs[j]):
                names[self.model.idx_qs[j] + k] = self.model.names[j]
        return names

    def q_from_fingers(
        self,
        joints: Mapping[str, Sequence[float] | float],
        q0: np.ndarray | None = None,
    ) -> np.ndarray:
        """Configuration from joint angles given by finger name (a list) or by joint name (a number).

        Joints not mentioned keep their value in ``q0`` (default: the neutral configuration). A joint shared
        by several fingers (a wrist) may be given by each of them, with the same value.

        Raises
        ------
        ConfigurationError
            A wrong count of values, or a shared joint given two different values (both fingers named).
        """
        q = self.neutral() if q0 is None else self.check_q(q0).copy()
        given: dict[int, tuple[str, float]] = {}

        def put(iq: int, value: float, who: str) -> None:
            if iq in given and abs(given[iq][1] - value) > 1e-12:
                names = self._q_index_names()
                raise ConfigurationError(
                    f"joint {names[iq]!r} is given {given[iq][1]:.6g} by {given[iq][0]} and {value:.6g} by {who}; "
                    "a shared joint takes one value"
                )
            given[iq] = (who, value)
            q[iq] = value

        for key, value in joints.items():
            if any(f.name == key for f in self.fingers):
                finger = self.finger(key)
                vals = check_finite(f"joints of finger {key!r}", value).reshape(-1)
                if vals.shape[0] != len(finger.idx_q):
                    raise ConfigurationError(
                        f"finger {key!r} has {len(finger.idx_q)} joints "
                        f"({', '.join(finger.joint_names)}), got {vals.shape[0]} values"
                    )
                for iq, v in zip(finger.idx_q, vals, strict=True):
                    put(iq, float(v), f"finger {key!r}")
            elif self.model.existJointName(key):
                val = check_finite(f"joint {key!r}", value).reshape(-1)
                if val.shape[0] != 1:
                    raise ConfigurationError(f"joint {key!r} takes one value, got {val.shape[0]}")
                put(self.joint_q_index(key), float(val[0]), f"joint {key!r}")
            else:
                raise FrameNotFound(key, [f.name for f in self.fingers] + self.joint_names, kind="finger or joint")
        return q

    # ------------------------------------------------------------------ kinematics
    def configuration(self, q: Sequence[float] | np.ndarray) -> Configuration:
        """Kinematics at q (forward kinematics and joint Jacobians computed once, read-only)."""
        return Configuration(self, np.asarray(q, dtype=float))

    def frame_placement(self, frame: str, q: Sequence[float] | np.ndarray) -> pin.SE3:
        """Placement ``oMf`` of ``frame`` in the world frame at q."""
        return self.configuration(q).placement(frame)

    def frame_position(self, frame: str, q: Sequence[float] | np.ndarray) -> np.ndarray:
        """Position [m] of ``frame``'s origin in the world frame at q, shape (3,)."""
        return self.configuration(q).position(frame)

    def frame_jacobian(self, frame: str, q: Sequence[float] | np.ndarray) -> np.ndarray:
        """Frame Jacobian in ``LOCAL_WORLD_ALIGNED`` at q, shape (6, n_v).

        Rows [v; w]: v = d(p_world_frame)/dt, w the frame's angular velocity, both in world axes, so
        that [v; w] = J q_dot.
        """
        return self.configuration(q).jacobian(frame)

    def fingertip_positions(self, q: Sequence[float] | np.ndarray) -> dict[str, np.ndarray]:
        """World position [m] of each finger's tip frame at q, keyed by finger name."""
        conf = self.configuration(q)
        return {f.name: conf.position(f.tip_frame) for f in self.fingers}

    # ------------------------------------------------------------------ fingers
    def _make_fingers(self, fingers: Mapping[str, str] | Sequence[str] | None, point_tips: bool) -> tuple[Finger, ...]:
        if fingers is None:
            named = {
                finger_name_from_tip(t): t
                for t in automatic_tips(self.model, self.root, (self.collision_model, self.visual_model))
            }
        elif isinstance(fingers, Mapping):
            named = dict(fingers)
        else:
            named = {finger_name_from_tip(t): t for t in fingers}
        out = []
        for fname, tip in named.items():
            fid = self.frame_id(tip)
            joints = []
            j = self.model.frames[fid].parentJoint
            while j > 0:
                if self.model.nvs[j] > 0:
                    joints.append(j)
                j = self.model.parents[j]
            joints.reverse()
            if not joints:
                raise ModelLoadError(f"finger {fname!r}: tip frame {tip!r} has no actuated joint")
            idx_q = tuple(int(self.model.idx_qs[j]) + k for j in joints for k in range(self.model.nqs[j]))
            idx_v = tuple(int(self.model.idx_vs[j]) + k for j in joints for k in range(self.model.nvs[j]))
            pad, source = None, "tip frame origin"
            if not point_tips:  # the collision geometry's pad; the visual geometry's where the tip has none
                for geometry, kind in ((self.collision_model, ""), (self.visual_model, "visual ")):
                    if geometry is not None and tip_geometry_ids(self.model, geometry, tip):
                        if not self._touch_ids(geometry, tip):  # a bare tip frame in free space: a point
                            break
                    pad = find_pad(self.model, geometry, tip)
                    if pad is not None:
                        source = pad.source if pad.source != "geometry" else f"{kind}geometry"
                        break
            out.append(
                Finger(
                    name=fname,
                    tip_frame=tip,
                    joint_names=tuple(self.model.names[j] for j in joints),
                    idx_q=idx_q,
                    idx_v=idx_v,
                    pad_point=None if pad is None else np.array(pad.p_tip_pad, dtype=float),
                    pad_source=source,
                )
            )
        return tuple(out)

    # ------------------------------------------------------------------ printing
    def __repr__(self) -> str:
        fingers = ", ".join(f"{f.name}({len(f.idx_v)} joints -> {f.tip_frame})" for f in self.fingers)
        return (
            f"Hand(source={self.source!r}, n_q={self.nq}, n_v={self.nv}, "
            f"frames={len(self.model.frames)}, fingers=[{fingers}])"
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able description: sizes, joints with limits, fingers with their tip frames, frames."""
        lo, hi = self.lower_limits, self.upper_limits
        joints = []
        for name in self.joint_names:
            j = self.model.getJointId(name)
            iq = int(self.model.idx_qs[j])
            joints.append(
                {
                    "name": name,
                    "type": self.model.joints[j].shortname(),
                    "lower": float(lo[iq]) if np.isfinite(lo[iq]) else None,
                    "upper": float(hi[iq]) if np.isfinite(hi[iq]) else None,
                }
            )
        return {
            "source": resolved_path(self.source),
            "n_q": self.nq,
            "n_v": self.nv,
            "palm_frame": self.palm_frame,
            "units": {"length": "m", "angle": "rad", "pad_point": "m, in the tip link's frame"},
            "joints": joints,
            "n_independent": self.n_independent,
            "independent": list(self.coupling_map.independent),
            "independent_ranges": [
                {
                    "name": r.name,
                    "lower": r.lower if math.isfinite(r.lower) else None,
                    "upper": r.upper if math.isfinite(r.upper) else None,
                    "lower_from": r.lower_from or None,
                    "upper_from": r.upper_from or None,
                }
                for r in effective_ranges(self.coupling_map)
            ],
            "constraints": list(self.coupling_map.constraints),
            "couplings": [
                {
                    "follower": c.follower,
                    "leader": c.leader,
                    "multiplier": c.multiplier,
                    "offset": c.offset,
                    "source": c.source,
                }
                for c in self.coupling_map.couplings
            ],
            "locked_joints": {name: value for name, value in self.coupling_map.locks},
            "fingers": [
                {
                    "name": f.name,
                    "tip_link": f.tip_frame,
                    "pad_point": [0.0, 0.0, 0.0] if f.pad_point is None else [float(x) for x in f.pad_point],
                    "pad_source": f.pad_source,
                    "joints": list(f.joint_names),
                }
                for f in self.fingers
            ],
            "frames": [str(f.name) for f in self.model.frames],
        }

    def describe(self) -> str:
        """Multi-line description: joints with limits, fingers and tips, frames."""
        lines = [
            f"hand: {shown_path(self.source)}",
            f"  n_q = {self.nq}, n_v = {self.nv}, independent coordinates n_z = {self.n_independent}, "
            f"palm frame: {self.palm_frame}",
        ]
        for c in self.coupling_map.couplings:
            lines.append(f"  coupling: {c.follower} = {c.offset:+.6g} + {c.multiplier:.6g} * {c.leader}  ({c.source})")
        for source in self.coupling_map.constraints:
            lines.append(f"  constraint: {source}")
        for name, value in self.coupling_map.locks:
            lines.append(f"  locked: {name} = {value:.6g}")
        lines.append(
            "independent coordinates (effective range in rad, or m: every joint's limits through q = q0 + B z):"
        )
        for r in effective_ranges(self.coupling_map):
            ends = (
                "empty: no value keeps every joint within its limits"
                if r.is_empty
                else f"[{round(r.lower, 9) + 0.0: .4f}, {round(r.upper, 9) + 0.0: .4f}]"  # no -0.0000 of a LP
            )
            by = ", ".join(  # the joints, other than the coordinate's own, that narrow its range
                f"{end} from {joint}"
                for end, joint in (("lower", r.lower_from), ("upper", r.upper_from))
                if joint and joint != r.name
            )
            lines.append(f"  {r.name:<24} {ends}" + (f"  ({by})" if by else ""))
        lines.append("joints (limits in rad, or m for prismatic):")
        lo, hi = self.lower_limits, self.upper_limits
        for name in self.joint_names:
            j = self.model.getJointId(name)
            iq = self.model.idx_qs[j]
            lines.append(f"  {name:<24} [{lo[iq]: .4f}, {hi[iq]: .4f}]  {self.model.joints[j].shortname()}")
        lines.append(f"fingers ({len(self.fingers)}):")
        for f in self.fingers:
            pad = "tip frame origin" if f.pad_point is None else f"pad {np.round(f.pad_point * 1e3, 2).tolist()} mm"
            lines.append(
                f"  {f.name:<10} tip frame {f.tip_frame:<18} {pad} ({f.pad_source}); joints: {', '.join(f.joint_names)}"
            )
        lines.append(f"frames ({len(self.model.frames)}):")
        for f in self.model.frames:
            lines.append(f"  {f.name:<24} {str(f.type).split('.')[-1]}")
        return "\n".join(lines)
