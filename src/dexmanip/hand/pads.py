"""Fingertip pads: the point of a finger's tip link that touches an object.

Menagerie and URDF "tip" bodies usually sit at the distal joint, not at the fingertip pad. This module
finds the pad in two ways, and :func:`find_pad` combines them (a declared frame wins over geometry):

- :func:`declared_pad_frame`: a frame the model declares for the pad (an MJCF site, a URDF link fixed to
  the tip link), found by a conservative naming rule;
- :func:`pad_point`: the support point of the tip link's geometry along the finger's outward direction.

Definitions used throughout (all vectors in the tip frame, positions in [m]):

*Finger base joint*: walk up the kinematic tree from the tip frame's parent joint while the parent joint
has exactly one child joint (so does not branch to another finger) and is not the universe; the joint
reached is the finger's base joint (its first own joint; a wrist shared by several fingers is excluded).

*Outward direction* u(q): the unit vector from the finger base joint's origin to the tip frame's origin
at configuration q, expressed in the tip frame. The default q is the neutral configuration clipped into
the joint limits (a straight finger for usual hands), which makes the pad a fixed point of the tip link.

*Tip link geometry*: the geometry objects rigidly attached to the tip frame's own branch: their
``parentJoint`` is the tip frame's parent joint and their ``parentFrame`` is the tip frame, one of its
ancestors in Pinocchio's frame tree down to that joint (the links it is fixed to, e.g. the distal link
that carries the mesh when the tip is a geometry-less link fixed to it), or one of its descendants
attached to the same joint (a pad link fixed below it). Geometry fixed to the same joint on another
branch of the frame tree is left out; an object without a parent frame (``parentFrame`` unset, as
Pinocchio's reduced ``GeometryObject`` constructor leaves it) counts as part of every link of its joint.

*Pad*: the support point s = argmax_{x in G} u . x of the union G of the tip link geometry: the point of
the geometry's surface farthest out along u. It lies on the surface; it is not moved back into the body.
Where several points are within a *tie length* t of the farthest (a face, an edge or a cap that u meets
nearly square), the centre of that set is the pad, so that it does not jump with rounding: t =
``PAD_TIE_RTOL`` (1e-6) times the larger of the finger's length (base joint to tip frame) and the
geometry's size. A face of half-width h counts as square to u when it is tilted by less than t / h: for a
100 mm finger and a 10 mm half-face 1e-5 rad, which covers a URDF's pi/2 written 1.5708 (3.7e-6 rad off) and
pi written 3.1416 (7.3e-6), so identical fingers get identical pads.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from ..errors import ConfigurationError, FrameNotFound, InvalidDirection, ModelLoadError, check_finite
from .policy import MAX_LENGTH

#: Tie length of a pad, relative to the larger of the finger's length and the geometry's size (see the module
#: docstring): support points within it of the farthest count as equally far, and their centre is taken.
PAD_TIE_RTOL = 1e-6
#: Least distance [m] beyond the tip frame's origin, along the outward direction, of a declared pad frame.
DECLARED_PAD_MIN_OFFSET = 1e-6
#: Least distance [m] between the finger base joint and the tip frame for an outward direction to exist.
_MIN_FINGER_LENGTH = 1e-9


@dataclass(frozen=True, eq=False)
class Pad:
    """Where a fingertip touches, as found by :func:`find_pad`.

    Attributes
    ----------
    tip_frame
        The tip frame the point is expressed in.
    p_tip_pad
        Position of the pad in the tip frame [m], shape (3,).
    source
        ``"frame 'name'"`` for a declared pad frame, ``"geometry"`` for the support point of the tip link
        geometry.
    """

    tip_frame: str
    p_tip_pad: np.ndarray
    source: str


# ---------------------------------------------------------------------- frames and directions
def _frame_id(model: pin.Model, name: str) -> int:
    if not isinstance(name, str) or not model.existFrame(name):
        raise FrameNotFound(str(name), [f.name for f in model.frames])
    fid = int(model.getFrameId(name))
    if model.frames[fid].parentJoint == 0:
        raise ModelLoadError(f"frame {name!r} is not moved by any joint (it is part of the palm); it is no fingertip")
    return fid


def _configuration(model: pin.Model, q: np.ndarray | None) -> np.ndarray:
    """The validated q, or the neutral configuration clipped into the finite joint limits."""
    if q is None:
        q0 = np.array(pin.neutral(model), dtype=float)
        lo, hi = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
        finite = np.isfinite(lo) & np.isfinite(hi)
        q0[finite] = np.clip(q0[finite], lo[finite], hi[finite])
        return q0
    arr = check_finite("q", q)
    if arr.shape != (model.nq,):
        raise ConfigurationError(f"q has shape {arr.shape}, the model has n_q = {model.nq}")
    return arr


def finger_base_joint(model: pin.Model, tip_frame: str) -> int:
    """Index of the finger base joint of ``tip_frame`` (see the module docstring for the rule)."""
    j = int(model.frames[_frame_id(model, tip_frame)].parentJoint)
    while True:
        parent = int(model.parents[j])
        if parent == 0 or len(model.children[parent]) != 1:
            return j
        j = parent


def outward_direction(model: pin.Model, tip_frame: str, q: np.ndarray | None = None) -> np.ndarray:
    """The finger's outward direction u in the tip frame, shape (3,), unit [m/m].

    u = R_world_tip^T (p_world_tip - p_world_base) / ||p_world_tip - p_world_base||, where p_world_base is
    the origin of the finger base joint and p_world_tip the tip frame's origin, at q (default: the neutral
    configuration clipped into the joint limits).

    Raises
    ------
    FrameNotFound
        An unknown tip frame.
    ModelLoadError
        A tip frame moved by no joint, or lying on the finger base joint's origin at the default q.
    ConfigurationError
        A q of the wrong shape or non-finite, or one that puts the tip on the base joint's origin.
    """
    return _outward(model, tip_frame, q)[0]


def _outward(model: pin.Model, tip_frame: str, q: np.ndarray | None) -> tuple[np.ndarray, float]:
    """:func:`outward_direction` and the finger's length [m] (finger base joint's origin to tip frame) at q."""
    fid = _frame_id(model, tip_frame)
    base = finger_base_joint(model, tip_frame)
    qq = _configuration(model, q)
    data = model.createData()
    pin.framesForwardKinematics(model, data, qq)
    oMf = data.oMf[fid]
    d_world = np.asarray(oMf.translation) - np.asarray(data.oMi[base].translation)
    length = float(np.linalg.norm(d_world))
    if length < _MIN_FINGER_LENGTH:
        where = "at the given q" if q is not None else "at the neutral configuration"
        msg = (
            f"tip frame {tip_frame!r} lies on the origin of its finger base joint {model.names[base]!r} {where}; "
            "the outward direction is undefined"
        )
        raise (ConfigurationError if q is not None else ModelLoadError)(msg)
    return np.asarray(oMf.rotation).T @ (d_world / length), length


# ---------------------------------------------------------------------- support points
def _sgn(x: float, half: float, tie: float) -> float:
    """Sign of a direction component x across a face of half-width ``half`` [m]; 0 (the centre) when half |x| <= tie."""
    return 0.0 if half * abs(x) <= tie else float(np.sign(x))


def geometry_size(geometry: coal.CollisionGeometry) -> float:
    """The geometry's size [m]: its largest half-extent, plus the swept-sphere radius.

    A box's largest half side, the larger of a radius and a half length, an ellipsoid's largest radius, a
    mesh's largest vertex coordinate in its own frame.
    """
    if isinstance(geometry, (coal.BVHModelBase, coal.ConvexBase)):
        pts = np.asarray(geometry.vertices() if isinstance(geometry, coal.BVHModelBase) else geometry.points())
        half = float(np.abs(pts).max()) if pts.size else 0.0
    elif isinstance(geometry, coal.Box):
        half = float(np.max(geometry.halfSide))
    elif isinstance(geometry, (coal.Capsule, coal.Cylinder, coal.Cone)):
        half = max(float(geometry.radius), float(geometry.halfLength))
    elif isinstance(geometry, coal.Sphere):
        half = float(geometry.radius)
    elif isinstance(geometry, coal.Ellipsoid):
        half = float(np.max(geometry.radii))
    else:
        half = 0.0
    swept = geometry.getSweptSphereRadius() if hasattr(geometry, "getSweptSphereRadius") else 0.0  # not on a BVH
    return half + float(swept)


def support_point(geometry: coal.CollisionGeometry, direction: np.ndarray, tie: float | None = None) -> np.ndarray:
    """Support point s = argmax_{x in G} d . x of a coal geometry G, in G's own frame [m], shape (3,).

    Exact for the primitives (coal's conventions: capsule, cylinder and cone along z, a cone's apex at
    z = +halfLength), plus the swept-sphere radius r_s of a shape (s + r_s d). A mesh (``BVHModel``) or
    convex (``Convex``) takes the vertex of largest projection. Where the support set is a face, an edge
    or a cap (points within ``tie`` [m] of the largest d . x: for a primitive, half-width h and direction
    component d_i with h |d_i| <= tie; for a mesh, its vertices that close), the centre of that set (a mesh:
    the mean of those vertices) is returned, so the result does not jump with rounding.

    Parameters
    ----------
    geometry
        A coal ``Sphere``, ``Box``, ``Capsule``, ``Cylinder``, ``Cone``, ``Ellipsoid``, ``Convex`` or
        ``BVHModel`` (meshes as Pinocchio loads them: ``meshScale`` already applied to the vertices).
    direction
        Direction d in G's frame, shape (3,); normalised here.
    tie
        Tie length [m]; default ``PAD_TIE_RTOL`` times :func:`geometry_size` (a pad passes one relative to
        the finger's length too, see the module docstring).

    Raises
    ------
    InvalidDirection
        A zero or non-finite direction.
    ModelLoadError
        A geometry type without a support point here (plane, half-space, height field, octree), or a mesh
        without vertices or with vertices that are not finite within ``MAX_LENGTH`` (1 km).
    """
    d = np.asarray(direction, dtype=float).reshape(-1)
    norm = float(np.linalg.norm(d)) if d.shape == (3,) and np.all(np.isfinite(d)) else 0.0
    if norm == 0.0:
        raise InvalidDirection(f"support direction must be a finite non-zero 3-vector, got {direction!r}")
    u = d / norm
    tie = PAD_TIE_RTOL * geometry_size(geometry) if tie is None else float(tie)
    if isinstance(geometry, (coal.BVHModelBase, coal.ConvexBase)):
        pts = np.asarray(geometry.vertices() if isinstance(geometry, coal.BVHModelBase) else geometry.points())
        if pts.size == 0:
            raise ModelLoadError(f"mesh geometry ({type(geometry).__name__}) has no vertices")
        if not np.all(np.isfinite(pts)) or float(np.abs(pts).max()) > MAX_LENGTH:
            raise ModelLoadError(
                f"mesh geometry ({type(geometry).__name__}) has vertices that are not finite numbers "
                f"within {MAX_LENGTH:g} m (nan, inf or huge coordinates, or a huge scale)"
            )
        heights = pts @ u
        s = np.array(pts[heights >= heights.max() - tie].mean(axis=0), dtype=float)
        if isinstance(geometry, coal.ConvexBase):
            s = s + geometry.getSweptSphereRadius() * u
        return s
    if isinstance(geometry, coal.Sphere):
        s = geometry.radius * u
    elif isinstance(geometry, coal.Box):
        half = np.asarray(geometry.halfSide, dtype=float)
        s = half * np.array([_sgn(c, h, tie) for c, h in zip(u, half, strict=True)])
    elif isinstance(geometry, coal.Capsule):
        s = np.array([0.0, 0.0, _sgn(u[2], geometry.halfLength, tie) * geometry.halfLength]) + geometry.radius * u
    elif isinstance(geometry, coal.Cylinder):
        z = _sgn(u[2], geometry.halfLength, tie) * geometry.halfLength
        s = np.array([0.0, 0.0, z]) + geometry.radius * _radial(u, geometry.radius, tie)
    elif isinstance(geometry, coal.Cone):
        apex = np.array([0.0, 0.0, geometry.halfLength])
        rim = np.array([0.0, 0.0, -geometry.halfLength]) + geometry.radius * _radial(u, geometry.radius, tie)
        s = apex if u @ apex >= u @ rim - tie else rim
    elif isinstance(geometry, coal.Ellipsoid):
        a2 = np.asarray(geometry.radii, dtype=float) ** 2
        s = a2 * u / np.sqrt(float(a2 @ (u * u)))
    else:
        raise ModelLoadError(
            f"no support point for geometry type {type(geometry).__name__}; supported: sphere, box, capsule, "
            "cylinder, cone, ellipsoid, convex, mesh"
        )
    return s + geometry.getSweptSphereRadius() * u


def _radial(u: np.ndarray, radius: float, tie: float) -> np.ndarray:
    """Unit vector of u's xy component; 0 (the cap's centre) when radius |u_xy| <= tie."""
    r = float(np.hypot(u[0], u[1]))
    return np.zeros(3) if radius * r <= tie else np.array([u[0] / r, u[1] / r, 0.0])


# ---------------------------------------------------------------------- the tip link and its pad
def _same_joint_ancestors(model: pin.Model, fid: int) -> list[int]:
    """Frame fid and its ancestors in the frame tree attached to the same joint, nearest first."""
    frames = model.frames
    joint = frames[fid].parentJoint
    chain = [fid]
    k = fid
    while True:
        parent = int(frames[k].parentFrame)
        if parent == k or parent >= len(frames) or frames[parent].parentJoint != joint:
            return chain
        chain.append(parent)
        k = parent


def _branch_frames(model: pin.Model, fid: int) -> set[int]:
    """Frames of the tip's branch: same-joint ancestors of fid, fid, and its same-joint descendants."""
    joint = model.frames[fid].parentJoint
    branch = set(_same_joint_ancestors(model, fid))
    for i, f in enumerate(model.frames):
        if f.parentJoint == joint and i not in branch and fid in _same_joint_ancestors(model, i):
            branch.add(i)
    return branch


def tip_geometry_ids(model: pin.Model, geometry_model: pin.GeometryModel, tip_frame: str) -> tuple[int, ...]:
    """Indices in ``geometry_model`` of the tip link geometry (rule in the module docstring), in model order."""
    fid = _frame_id(model, tip_frame)
    joint = model.frames[fid].parentJoint
    branch = _branch_frames(model, fid)
    n_frames = len(model.frames)
    return tuple(
        i
        for i, g in enumerate(geometry_model.geometryObjects)
        if g.parentJoint == joint and (int(g.parentFrame) in branch or int(g.parentFrame) >= n_frames)
    )


def pad_point(
    model: pin.Model,
    geometry_model: pin.GeometryModel,
    tip_frame: str,
    q: np.ndarray | None = None,
) -> np.ndarray:
    """The fingertip pad: support point of the tip link geometry along the outward direction.

    p_tip_pad = argmax_{x in G} u . x, with G the union of the tip link geometry and u the outward
    direction (:func:`outward_direction`), both in the tip frame. Each geometry object's support point is
    found in its own frame (:func:`support_point`) and mapped through ``tipMg = (jMtip)^-1 jMg`` (the
    frame's and the object's placements in the parent joint frame); the object with the largest u . x
    wins (the first of those within the tie length of it). Ties (see the module docstring) are decided with
    the tie length ``PAD_TIE_RTOL`` max(finger length, geometry size).

    Parameters
    ----------
    model
        The Pinocchio model.
    geometry_model
        Geometry built for ``model`` (collision geometry is the natural choice for contact).
    tip_frame
        Name of the fingertip frame.
    q
        Configuration that fixes the outward direction, shape (n_q,) [rad or m]; default the neutral
        configuration clipped into the joint limits.

    Returns
    -------
    numpy.ndarray
        Position of the pad in the tip frame [m], shape (3,).

    Raises
    ------
    ModelLoadError
        The tip link has no geometry (the caller falls back, e.g. to the tip frame's origin; see
        :func:`find_pad`), or has a geometry type without a support point.
    FrameNotFound, ConfigurationError
        An unknown tip frame, an invalid q.
    """
    _frame_id(model, tip_frame)
    return _pad_point(model, geometry_model, tip_frame, *_outward(model, tip_frame, q))


def _pad_point(
    model: pin.Model, geometry_model: pin.GeometryModel, tip_frame: str, u: np.ndarray, length: float
) -> np.ndarray:
    """:func:`pad_point` along the outward direction ``u`` (tip frame) of a finger ``length`` [m] long."""
    fid = _frame_id(model, tip_frame)
    ids = tip_geometry_ids(model, geometry_model, tip_frame)
    if not ids:
        raise ModelLoadError(
            f"tip frame {tip_frame!r}: its link carries no geometry in this geometry model; no pad point"
        )
    jMtip = model.frames[fid].placement
    supports, ties = [], []
    for i in ids:
        g = geometry_model.geometryObjects[i]
        tipMg = jMtip.actInv(g.placement)
        tie = PAD_TIE_RTOL * max(length, geometry_size(g.geometry))
        try:
            s_geom = support_point(g.geometry, np.asarray(tipMg.rotation).T @ u, tie)
        except ModelLoadError as exc:
            mesh = f" (mesh {g.meshPath})" if getattr(g, "meshPath", "") else ""
            raise ModelLoadError(f"tip frame {tip_frame!r}, geometry {g.name!r}{mesh}: {exc}") from exc
        supports.append(np.asarray(tipMg.act(s_geom), dtype=float))
        ties.append(tie)
    heights = np.array([float(u @ s) for s in supports])
    return supports[int(np.flatnonzero(heights >= heights.max() - min(ties))[0])]


# ---------------------------------------------------------------------- declared pad frames
def _name_rank(name: str) -> int | None:
    """0 if a token of the name ends in "pad", 1 if one ends in "tip" (tip, fingertip, fftip), else None."""
    tokens = [t for t in re.split(r"[^0-9a-z]+", name.lower()) if t]
    if any(t.endswith("pad") for t in tokens):
        return 0
    if any(t.endswith("tip") for t in tokens):
        return 1
    return None


def declared_pad_frame(model: pin.Model, tip_frame: str) -> str | None:
    """A frame the model declares for the pad of ``tip_frame``, or None.

    A candidate is a frame f other than the tip frame that

    1. is an ``OP_FRAME`` (an MJCF site, a frame added to the model) or a ``BODY`` frame (a URDF link
       fixed to the tip link, URDF's only way to declare a point);
    2. descends from the tip frame in Pinocchio's frame tree and is attached to the same joint (a child
       of the tip link, rigidly);
    3. has a name with a ``_``/``.``/``-``-separated token ending in ``"pad"`` (rank 0) or ``"tip"``
       (rank 1: ``tip``, ``fingertip``, ``fftip``), case-insensitive;
    4. lies beyond the tip frame's origin: p_tip_f . u > ``DECLARED_PAD_MIN_OFFSET`` (1 micrometre), with
       p_tip_f its position in the tip frame and u the outward direction at the neutral configuration.

    The candidate of the best rank is returned when it is the only one of that rank; several of the best
    rank are ambiguous and give None, as does no candidate (the caller then uses :func:`pad_point`).
    Call it on the model as loaded: frames added later (contact frames) can match the rule too.
    """
    _frame_id(model, tip_frame)
    return _declared_pad_frame(model, tip_frame, outward_direction(model, tip_frame))


def _declared_pad_frame(model: pin.Model, tip_frame: str, u: np.ndarray) -> str | None:
    """:func:`declared_pad_frame` with the outward direction ``u`` at the neutral configuration, already computed."""
    fid = _frame_id(model, tip_frame)
    joint = model.frames[fid].parentJoint
    jMtip = model.frames[fid].placement
    by_rank: dict[int, list[str]] = {}
    for i, f in enumerate(model.frames):
        if i == fid or f.parentJoint != joint or f.type not in (pin.FrameType.OP_FRAME, pin.FrameType.BODY):
            continue
        rank = _name_rank(str(f.name))
        if rank is None or fid not in _same_joint_ancestors(model, i):
            continue
        p_tip_f = np.asarray(jMtip.actInv(f.placement).translation)
        if float(u @ p_tip_f) > DECLARED_PAD_MIN_OFFSET:
            by_rank.setdefault(rank, []).append(str(f.name))
    if not by_rank:
        return None
    best = by_rank[min(by_rank)]
    return best[0] if len(best) == 1 else None


def find_pad(
    model: pin.Model,
    geometry_model: pin.GeometryModel | None,
    tip_frame: str,
    q: np.ndarray | None = None,
) -> Pad | None:
    """The pad of ``tip_frame``: a declared pad frame if there is one, else the geometry's support point.

    Returns None when the model declares no pad frame and ``geometry_model`` is None or has no geometry
    on the tip link: the caller falls back (to the tip frame's origin, say). ``q`` fixes the outward
    direction for the geometric pad, as in :func:`pad_point`.
    """
    fid = _frame_id(model, tip_frame)
    u_neutral, length = _outward(model, tip_frame, None)
    declared = _declared_pad_frame(model, tip_frame, u_neutral)
    if declared is not None:
        jMtip = model.frames[fid].placement
        jMf = model.frames[model.getFrameId(declared)].placement
        return Pad(tip_frame, np.asarray(jMtip.actInv(jMf).translation), f"frame {declared!r}")
    if geometry_model is None or not tip_geometry_ids(model, geometry_model, tip_frame):
        return None
    u, length = (u_neutral, length) if q is None else _outward(model, tip_frame, q)
    return Pad(tip_frame, _pad_point(model, geometry_model, tip_frame, u, length), "geometry")
