"""MJCF hands through MuJoCo's own compiler: a Pinocchio model, its geometry and joint couplings.

MuJoCo's compiler (``mujoco.MjModel.from_xml_path``) reads the file: ``<include>``, defaults and classes,
several root bodies, ``<frame>``, ``fromto``, ``euler`` sequences and ``angle="degree"`` are resolved the
way MuJoCo resolves them. The Pinocchio model is then built from the *compiled* ``MjModel``, never from
the XML, so that Pinocchio and MuJoCo agree on every number.

Conventions
-----------
Frames
    The world frame is the MJCF world frame (Pinocchio's ``universe``); the pose of every root body is
    kept. Every body becomes a ``pin.FrameType.BODY`` frame named as in the MJCF (unnamed bodies:
    ``body<id>``, the MuJoCo body id), every site an ``OP_FRAME`` (unnamed: ``<body>_site<k>``), every
    hinge, slide or ball joint a ``JOINT`` frame at its joint (unless a body or site has the same name).
    ``oMf`` of a body frame equals MuJoCo's ``data.xpos`` / ``data.xmat``, and of a site frame
    ``data.site_xpos`` / ``data.site_xmat``, after ``mujoco.mj_kinematics`` at the same configuration.
Configuration
    Pinocchio's q holds MuJoCo's ``qpos`` of the kept joints, in MuJoCo's order, in MuJoCo's units [rad]
    or [m]: q = qpos, not qpos - qpos0, so a joint's ``ref`` is folded into the joint placement. The one
    exception is a ball joint: MuJoCo stores its quaternion (w, x, y, z), Pinocchio (x, y, z, w).
    Velocities are MuJoCo's dofs: a ball joint's three dofs are its angular velocity in the body frame in
    both.
Joints
    ``hinge`` -> revolute (``JointModelRX/RY/RZ`` when ``jnt_axis`` is exactly +x, +y or +z, else
    ``JointModelRevoluteUnaligned``) about ``jnt_axis`` through ``jnt_pos``; ``slide`` -> prismatic
    (``JointModelPX/PY/PZ`` or ``JointModelPrismaticUnaligned``); ``ball`` -> ``JointModelSpherical``
    centred at ``jnt_pos``. A body with several joints chains them, in MuJoCo's order, through Pinocchio
    joints that carry no inertia but the last. A body without a joint is rigidly attached to its parent's
    joint. A body with a ``free`` joint (an object lying in a scene) is skipped with its whole subtree
    (bodies, sites, geoms); if that subtree holds any other joint the file is a floating hand, which this
    reader refuses with :class:`ModelLoadError` (remove the ``<freejoint/>`` to keep it at its MJCF pose).
Limits
    ``jnt_range`` [rad or m] when ``jnt_limited``; an unlimited hinge or slide gets (-inf, inf), Pinocchio's
    "no limit" that ``numpy.isfinite`` and scipy's bounds read as such (a finite stand-in such as
    +-pi would be a fake stop an optimiser respects). A ball joint's quaternion coordinates get [-1, 1],
    the bound of a unit quaternion's components; MuJoCo's cone limit of a ball is not represented.
Inertia
    From ``body_mass`` [kg], ``body_inertia`` [kg m^2] (principal moments in the inertial frame
    ``body_ipos`` / ``body_iquat``), expressed in the body frame and appended to the body's joint.
Geometry
    The collision model holds the geoms with ``contype`` or ``conaffinity`` nonzero, the visual model
    (``load_visuals=True``) the others. Geoms of the world body (floors, tables) and of skipped subtrees are
    left out. Shapes are coal shapes of MuJoCo's compiled sizes: ``sphere`` -> ``Sphere(r)``, ``capsule`` ->
    ``Capsule(r, 2 h)``, ``cylinder`` -> ``Cylinder(r, 2 h)``, ``box`` -> ``Box(2 a, 2 b, 2 c)``,
    ``ellipsoid`` -> ``Ellipsoid(a, b, c)`` (MuJoCo stores half-lengths and radii, coal full lengths for
    the first three), ``mesh`` -> from the compiled ``mesh_vert`` / ``mesh_face`` (MuJoCo has recentred
    the mesh on its inertial frame and moved ``geom_pos`` / ``geom_quat`` accordingly): the convex hull in
    the collision model (what MuJoCo collides with), the triangle mesh (a ``BVHModelOBBRSS``) in the
    visual model. ``meshColor`` is the geom's ``rgba``, or its material's when the geom's own rgba is
    MuJoCo's default. ``meshPath`` stays empty: the file's vertices are neither recentred nor scaled. Plane,
    height-field and SDF geoms on a hand body are a :class:`ModelLoadError`. Names: the MJCF name, else
    ``<body>_geom<k>`` with k the geom's index among its body's geoms.
    Without ``load_visuals``, the mesh files of the geoms that do not collide are not read when nothing
    that reaches Pinocchio depends on them (their body declares its inertia, see
    :func:`dexmanip.sandbox.compile_mjcf`): MuJoCo then compiles a small stand-in mesh in their place,
    which saves reading and hulling megabytes of visual meshes (Menagerie's Shadow hand).
Couplings and closures
    Joint equalities and actuated fixed tendons become joint couplings, ``connect`` and ``weld``
    equalities (loop closures) and tendon equalities become linear constraint rows, each as
    :mod:`dexmanip.hand.mjcf_equalities` describes; every other active equality is refused naming it.
Hostile input
    Before MuJoCo sees the file, the numeric attributes (``pos``, ``quat``, ``euler``, ``axis``, ``range``,
    ``size``, ...) of the main file and of every file it includes must be lists of plain decimal numbers:
    MuJoCo itself rejects ``pi`` or ``-pi/2`` but silently accepts ``nan``, ``inf`` and hexadecimal
    (``0x10`` is 16). XML entity declarations are refused. MuJoCo compiles the file in a child process
    (:func:`dexmanip.sandbox.compile_mjcf`) within the policy's time budget and its own memory budget.
    After compiling, every number that reaches Pinocchio is checked to be finite, and a joint range with
    lower > upper (which MuJoCo silently turns into an unlimited joint) is refused. MuJoCo's own errors (a
    zero joint axis, a repeated name, a missing include) become one-line :class:`ModelLoadError` messages
    in MuJoCo's words.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import coal
import mujoco
import numpy as np
import pinocchio as pin

from ..errors import ModelLoadError
from ..sandbox import Compiled, mesh_files
from ..untrusted import note_reads
from .closures import LinearConstraint
from .couplings import JointCoupling
from .expansions import compile_mjcf_file
from .mjcf_contacts import never_colliding
from .mjcf_equalities import MjcfEqualities
from .policy import MAX_LENGTH, model_policy

__all__ = ["MjcfHand", "build_from_mjcf", "mesh_files"]

_OBJ = mujoco.mjtObj
# MuJoCo's enums as plain ints: a numpy integer is not found `in` a tuple of pybind11 enum members.
_FREE, _BALL, _SLIDE, _HINGE = (int(getattr(mujoco.mjtJoint, f"mjJNT_{k}")) for k in ("FREE", "BALL", "SLIDE", "HINGE"))
_SPHERE, _CAPSULE, _CYLINDER, _BOX, _ELLIPSOID, _MESH = (
    int(getattr(mujoco.mjtGeom, f"mjGEOM_{k}")) for k in ("SPHERE", "CAPSULE", "CYLINDER", "BOX", "ELLIPSOID", "MESH")
)

_DEFAULT_GEOM_RGBA = np.array([0.5, 0.5, 0.5, 1.0])


@dataclass(frozen=True, repr=False)
class MjcfHand:
    """A hand read from MJCF through MuJoCo's compiler (see the module docstring for the conventions).

    Attributes
    ----------
    model
        Pinocchio model; q = MuJoCo's qpos of the kept joints (ball quaternions reordered to x, y, z, w).
    collision_model
        Geoms with ``contype`` or ``conaffinity`` nonzero, as coal shapes placed on their body frames.
    visual_model
        The other geoms (with ``meshColor``), or None unless ``load_visuals=True``.
    couplings
        Joint couplings from ``<equality><joint>`` and from actuated fixed tendons.
    site_frames
        Names of the ``OP_FRAME`` frames that came from MJCF sites, in MuJoCo's site order.
    closures
        Loop closures (``connect``, ``weld``) and tendon equalities as rows C q = d, linearised at
        ``reference_q``.
    reference_q
        The posture the closures are linearised at, shape (n_q,) [rad or m]: MuJoCo's ``qpos0`` moved onto
        the joint couplings (zeros when there is no closure).
    actuated
        Joints driven by an actuator (directly or through a fixed tendon), in MuJoCo's order: the
        preferred independent coordinates of a closed chain.
    """

    model: pin.Model
    collision_model: pin.GeometryModel
    visual_model: pin.GeometryModel | None
    couplings: tuple[JointCoupling, ...]
    site_frames: tuple[str, ...]
    closures: tuple[LinearConstraint, ...] = ()
    reference_q: np.ndarray | None = None
    actuated: tuple[str, ...] = ()
    collision_exclusions: frozenset[frozenset[str]] = frozenset()

    def __repr__(self) -> str:
        joints = [str(self.model.names[j]) for j in range(1, self.model.njoints)]
        bodies = sum(1 for f in self.model.frames if f.type == pin.FrameType.BODY)
        visual = "none" if self.visual_model is None else str(self.visual_model.ngeoms)
        coupled = ", ".join(f"{c.follower}={c.multiplier:g}*{c.leader}{c.offset:+g}" for c in self.couplings)
        return (
            f"MjcfHand(n_q={self.model.nq}, n_v={self.model.nv}, joints=[{', '.join(joints)}], "
            f"bodies={bodies}, sites={len(self.site_frames)}, collision geoms={self.collision_model.ngeoms}, "
            f"visual geoms={visual}, couplings=[{coupled}])"
        )


def build_from_mjcf(
    path: str | Path,
    *,
    label: str | None = None,
    load_visuals: bool = False,
    compiled: Compiled | None = None,
) -> MjcfHand:
    """Compile an MJCF file with MuJoCo and build the Pinocchio model, geometry and couplings from it.

    Parameters
    ----------
    path
        The MJCF file (``<mujoco>`` root); ``<include>`` and mesh files are found relative to it as MuJoCo
        finds them.
    label
        Name of the model in error messages (default: ``str(path)``).
    load_visuals
        Also build the visual geometry model (the geoms that do not collide).
    compiled
        The file as :func:`dexmanip.hand.expansions.compile_mjcf_file` checked and compiled it, when the
        caller has done that (with the same ``load_visuals``); else it is done here.

    Returns
    -------
    MjcfHand
        Model, collision and visual geometry, couplings and site frame names. For every kept body b and
        configuration q, ``data.oMf[frame b]`` after ``pin.framesForwardKinematics(model, data, q)`` is
        MuJoCo's (``xmat[b]``, ``xpos[b]``) [m] in the world frame at ``qpos`` = q.

    Raises
    ------
    ModelLoadError
        Missing or malformed file, a non-decimal or non-finite number, a MuJoCo compile error (in MuJoCo's
        words, on one line), a floating hand, an unsupported geom or coupling, or clashing frame names.
    """
    path = Path(path)
    label = str(path) if label is None else label
    if not path.is_file():
        raise ModelLoadError(f"{label}: MJCF file not found: {path}")
    if compiled is None:
        seconds = model_policy().xacro_seconds
        compiled = compile_mjcf_file(path, label, load_visuals=load_visuals, seconds=seconds, cache=False)
    note_reads(list(compiled.reads))  # inputs of the command (never an output)
    return _Builder(compiled.model, label).build(load_visuals)


def _quat_to_rotation(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a MuJoCo quaternion (w, x, y, z), computed by MuJoCo itself."""
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, np.ascontiguousarray(quat, dtype=float))
    return mat.reshape(3, 3)


def _axis_angle_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation (3, 3) by ``angle`` [rad] about the unit ``axis``, through MuJoCo's quaternion."""
    quat = np.empty(4)
    mujoco.mju_axisAngle2Quat(quat, np.ascontiguousarray(axis, dtype=float), float(angle))
    return _quat_to_rotation(quat)


def _se3(quat: np.ndarray, pos: np.ndarray) -> pin.SE3:
    return pin.SE3(_quat_to_rotation(quat), np.array(pos, dtype=float))


def _unit_axis_index(axis: np.ndarray) -> int | None:
    """0, 1 or 2 when ``axis`` is exactly +x, +y or +z, else None."""
    for i in range(3):
        e = np.zeros(3)
        e[i] = 1.0
        if np.array_equal(axis, e):
            return i
    return None


def _revolute(axis: np.ndarray) -> pin.JointModel:
    i = _unit_axis_index(axis)
    if i is not None:
        return (pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ)[i]()
    return pin.JointModelRevoluteUnaligned(axis / np.linalg.norm(axis))


def _prismatic(axis: np.ndarray) -> pin.JointModel:
    i = _unit_axis_index(axis)
    if i is not None:
        return (pin.JointModelPX, pin.JointModelPY, pin.JointModelPZ)[i]()
    return pin.JointModelPrismaticUnaligned(axis / np.linalg.norm(axis))


# ---------------------------------------------------------------------------- building
class _Builder:
    """One pass over a compiled MjModel: bodies in order, their joints, frames, geoms and couplings."""

    def __init__(self, mj: mujoco.MjModel, label: str) -> None:
        self.mj = mj
        self.label = label
        self.body_names = [self._name(_OBJ.mjOBJ_BODY, b) or f"body{b}" for b in range(mj.nbody)]
        self.joint_names = [self._joint_name(j) for j in range(mj.njnt)]
        self.site_names = [self._site_name(s) for s in range(mj.nsite)]
        self.skipped = self._skipped_bodies()
        self.frame_names_taken: set[str] = set()
        self._hulls: dict[int, coal.ConvexBase] = {}  # convex hull of each collision mesh, by mesh id

    # ------------------------------------------------------------ names
    def _name(self, objtype: mujoco.mjtObj, i: int) -> str | None:
        name = mujoco.mj_id2name(self.mj, objtype, i)
        return name or None

    def _site_name(self, s: int) -> str:
        name = self._name(_OBJ.mjOBJ_SITE, s)
        if name:
            return name
        b = int(self.mj.site_bodyid[s])
        return f"{self.body_names[b]}_site{int(np.count_nonzero(self.mj.site_bodyid[:s] == b))}"

    def _joint_name(self, j: int) -> str:
        name = self._name(_OBJ.mjOBJ_JOINT, j)
        if name:
            return name
        b = int(self.mj.jnt_bodyid[j])
        return f"{self.body_names[b]}_joint{j - int(self.mj.body_jntadr[b])}"

    def _check_unique_names(self) -> None:
        kept_bodies = [b for b in range(1, self.mj.nbody) if not self.skipped[b]]
        kept_sites = [s for s in range(self.mj.nsite) if not self.skipped[self.mj.site_bodyid[s]]]
        kept_joints = [j for j in range(self.mj.njnt) if not self.skipped[self.mj.jnt_bodyid[j]]]
        owner: dict[str, str] = {"universe": "Pinocchio's world frame"}
        for kind, names in (
            ("body", [self.body_names[b] for b in kept_bodies]),
            ("site", [self.site_names[s] for s in kept_sites]),
        ):
            for name in names:
                if name in owner:
                    raise ModelLoadError(
                        f"{self.label}: {kind} {name!r} has the same name as {owner[name]}; "
                        "Pinocchio frames are found by name: rename one"
                    )
                owner[name] = f"{kind} {name!r}"
        kept_geoms = [
            g for g in range(self.mj.ngeom) if self.mj.geom_bodyid[g] and not self.skipped[self.mj.geom_bodyid[g]]
        ]
        for kind, names in (
            ("joints", [self.joint_names[j] for j in kept_joints]),
            ("geoms", [self._geom_name(g) for g in kept_geoms]),
        ):
            seen: set[str] = set()
            for name in names:
                if name in seen:
                    raise ModelLoadError(
                        f"{self.label}: two {kind} are named {name!r} (one of them unnamed in the MJCF)"
                    )
                seen.add(name)
        self.frame_names_taken = set(owner)

    # ------------------------------------------------------------ free bodies
    def _skipped_bodies(self) -> np.ndarray:
        mj = self.mj
        skipped = np.zeros(mj.nbody, dtype=bool)
        free_root = np.full(mj.nbody, -1)
        for b in range(1, mj.nbody):
            parent = int(mj.body_parentid[b])
            adr, num = int(mj.body_jntadr[b]), int(mj.body_jntnum[b])
            has_free = any(int(mj.jnt_type[j]) == _FREE for j in range(adr, adr + num))
            if skipped[parent]:
                skipped[b], free_root[b] = True, free_root[parent]
            elif has_free:
                skipped[b], free_root[b] = True, b
        for j in range(mj.njnt):
            b = int(mj.jnt_bodyid[j])
            if skipped[b] and int(mj.jnt_type[j]) != _FREE:
                root = int(free_root[b])
                free = next(
                    k
                    for k in range(int(mj.body_jntadr[root]), int(mj.body_jntadr[root] + mj.body_jntnum[root]))
                    if int(mj.jnt_type[k]) == _FREE
                )
                raise ModelLoadError(
                    f"{self.label}: body {self.body_names[root]!r} has a free joint {self.joint_names[free]!r} "
                    f"and carries the joint {self.joint_names[j]!r}: a floating hand; dexmanip builds fixed-base "
                    "hands: remove the <freejoint/> to keep the body at its MJCF pose"
                )
        return skipped

    # ------------------------------------------------------------ checks
    def _finite(self, what: str, values: np.ndarray) -> None:
        arr = np.asarray(values, dtype=float)
        if not np.all(np.isfinite(arr)):
            shown = " ".join(f"{x:g}" for x in arr.reshape(-1)[:12])
            raise ModelLoadError(f"{self.label}: {what} has a non-finite value ({shown}); every number must be finite")

    def _bounded(self, what: str, position: np.ndarray) -> None:
        """A position [m] within the model's length bound (a site at 1e300 m became a pad of 1e303 mm)."""
        if float(np.max(np.abs(position))) > MAX_LENGTH:
            shown = " ".join(f"{x:g}" for x in np.asarray(position).reshape(-1))
            raise ModelLoadError(f"{self.label}: {what} ({shown}) is beyond {MAX_LENGTH:g} m: not a hand")

    def _check_numbers(self) -> None:
        mj = self.mj
        for b in range(1, mj.nbody):
            if self.skipped[b]:
                continue
            name = self.body_names[b]
            self._finite(f"body {name!r} placement (pos, quat)", np.r_[mj.body_pos[b], mj.body_quat[b]])
            self._bounded(f"body {name!r} pos", mj.body_pos[b])
            self._finite(
                f"body {name!r} inertia (mass, inertia, ipos, iquat)",
                np.r_[mj.body_mass[b], mj.body_inertia[b], mj.body_ipos[b], mj.body_iquat[b]],
            )
        for j in range(mj.njnt):
            if self.skipped[mj.jnt_bodyid[j]]:
                continue
            name = self.joint_names[j]
            self._finite(f"joint {name!r} pos", mj.jnt_pos[j])
            self._finite(f"joint {name!r} axis", mj.jnt_axis[j])
            self._finite(f"joint {name!r} range", mj.jnt_range[j])
            adr = int(mj.jnt_qposadr[j])
            nq = 4 if int(mj.jnt_type[j]) == _BALL else 1
            self._finite(f"joint {name!r} ref", mj.qpos0[adr : adr + nq])
            if int(mj.jnt_type[j]) in (_HINGE, _SLIDE):
                if np.linalg.norm(mj.jnt_axis[j]) < 1e-12:
                    raise ModelLoadError(f"{self.label}: joint {name!r} has a zero axis")
                lo, hi = (float(x) for x in mj.jnt_range[j])
                if lo > hi:
                    raise ModelLoadError(
                        f"{self.label}: joint {name!r} has range lower {lo:g} > upper {hi:g} "
                        "(MuJoCo would silently make it unlimited)"
                    )
        for s in range(mj.nsite):
            if not self.skipped[mj.site_bodyid[s]]:
                self._finite(
                    f"site {self.site_names[s]!r} placement (pos, quat)", np.r_[mj.site_pos[s], mj.site_quat[s]]
                )
                self._bounded(f"site {self.site_names[s]!r} pos", mj.site_pos[s])
        for g in range(mj.ngeom):
            b = int(mj.geom_bodyid[g])
            if b == 0 or self.skipped[b]:
                continue
            what = f"geom {self._geom_name(g)!r}"
            self._finite(f"{what} (pos, quat, size, rgba)", np.r_[mj.geom_pos[g], mj.geom_quat[g], mj.geom_size[g]])
            self._finite(f"{what} rgba", mj.geom_rgba[g])
            self._bounded(f"{what} pos and size", np.r_[mj.geom_pos[g], mj.geom_size[g]])
            if int(mj.geom_type[g]) == _MESH:
                self._finite(f"{what} mesh vertices", self._mesh(int(mj.geom_dataid[g]))[0])

    # ------------------------------------------------------------ the model
    def build(self, load_visuals: bool) -> MjcfHand:
        self._check_numbers()
        self._check_unique_names()
        mj = self.mj
        model = pin.Model()
        model.name = bytes(mj.names).split(b"\0", 1)[0].decode(errors="replace")
        lower: list[float] = []
        upper: list[float] = []
        # Per body: the Pinocchio joint it moves with, its placement in that joint's frame, its frame id.
        self.body_joint = np.zeros(mj.nbody, dtype=int)
        self.body_frame = np.zeros(mj.nbody, dtype=int)
        self.body_placement: list[pin.SE3] = [pin.SE3.Identity() for _ in range(mj.nbody)]
        for b in range(1, mj.nbody):
            if self.skipped[b]:
                continue
            parent = int(mj.body_parentid[b])
            joint = int(self.body_joint[parent])
            prev_frame = int(self.body_frame[parent])
            placement = self.body_placement[parent] * _se3(mj.body_quat[b], mj.body_pos[b])
            for j in range(int(mj.body_jntadr[b]), int(mj.body_jntadr[b] + mj.body_jntnum[b])):
                pre, jmodel, post, lo, hi = self._joint(j)
                joint = model.addJoint(joint, jmodel, placement * pre, self.joint_names[j])
                lower.extend(lo)
                upper.extend(hi)
                if self.joint_names[j] not in self.frame_names_taken:
                    prev_frame = model.addJointFrame(joint, prev_frame)
                placement = post
            frame = pin.Frame(self.body_names[b], joint, prev_frame, placement, pin.FrameType.BODY)
            fid = model.addFrame(frame, False)
            model.appendBodyToJoint(joint, self._inertia(b), placement)
            self.body_joint[b], self.body_frame[b], self.body_placement[b] = joint, fid, placement
        model.lowerPositionLimit = np.array(lower, dtype=float)
        model.upperPositionLimit = np.array(upper, dtype=float)
        sites = []
        for s in range(mj.nsite):
            b = int(mj.site_bodyid[s])
            if self.skipped[b]:
                continue
            placement = self.body_placement[b] * _se3(mj.site_quat[s], mj.site_pos[s])
            frame = pin.Frame(
                self.site_names[s], int(self.body_joint[b]), int(self.body_frame[b]), placement, pin.FrameType.OP_FRAME
            )
            model.addFrame(frame, False)
            sites.append(self.site_names[s])
        collision = self._geometry(collide=True)
        visual = self._geometry(collide=False) if load_visuals else None
        equalities = MjcfEqualities(mj, self.label, self.joint_names, self.body_names, self.skipped)
        couplings = equalities.couplings()
        closures, q_ref = equalities.closures(model, couplings)
        closures += equalities.spring_stops(model, couplings, closures, q_ref)
        return MjcfHand(
            model=model,
            collision_model=collision,
            visual_model=visual,
            couplings=couplings,
            site_frames=tuple(sites),
            closures=closures,
            reference_q=q_ref,
            actuated=equalities.actuated_joints(),
            collision_exclusions=self._never_colliding(),
        )

    def _joint(self, j: int) -> tuple[pin.SE3, pin.JointModel, pin.SE3, list[float], list[float]]:
        """Pinocchio's version of MuJoCo joint j: (pre, joint model, post, lower, upper).

        ``pre`` is the joint's placement in the body frame before it, ``post`` the body frame's placement
        in the joint frame after it, ``lower`` / ``upper`` the limits of its q coordinates [rad or m].

        MuJoCo moves the body frame B by B <- B T(p) R(a, q - q0) T(-p) for a hinge (p = ``jnt_pos``,
        a = ``jnt_axis``, q0 = ``ref``), B <- B T(a (q - q0)) for a slide and B <- B T(p) R(quat) T(-p) for a
        ball; so the joint sits at B T(p) R(a, -q0) (hinge), B T(-a q0) (slide), B T(p) (ball).
        """
        mj = self.mj
        name = self.joint_names[j]
        jtype = int(mj.jnt_type[j])
        axis = np.array(mj.jnt_axis[j], dtype=float)
        p = np.array(mj.jnt_pos[j], dtype=float)
        ref = float(mj.qpos0[mj.jnt_qposadr[j]])
        limited = bool(mj.jnt_limited[j])
        lo, hi = (float(x) for x in mj.jnt_range[j]) if limited else (-math.inf, math.inf)
        if jtype == _HINGE:
            pre = pin.SE3(_axis_angle_rotation(axis, -ref), p)
            return pre, _revolute(axis), pin.SE3(np.eye(3), -p), [lo], [hi]
        if jtype == _SLIDE:
            pre = pin.SE3(np.eye(3), -ref * axis)
            return pre, _prismatic(axis), pin.SE3.Identity(), [lo], [hi]
        if jtype == _BALL:
            return pin.SE3(np.eye(3), p), pin.JointModelSpherical(), pin.SE3(np.eye(3), -p), [-1.0] * 4, [1.0] * 4
        raise ModelLoadError(f"{self.label}: joint {name!r} has unsupported type {jtype}")  # free: skipped before

    def _inertia(self, b: int) -> pin.Inertia:
        mj = self.mj
        R = _quat_to_rotation(mj.body_iquat[b])
        inertia = R @ np.diag(np.asarray(mj.body_inertia[b], dtype=float)) @ R.T
        return pin.Inertia(float(mj.body_mass[b]), np.array(mj.body_ipos[b], dtype=float), 0.5 * (inertia + inertia.T))

    # ------------------------------------------------------------ geometry
    def _geom_name(self, g: int) -> str:
        name = self._name(_OBJ.mjOBJ_GEOM, g)
        if name:
            return name
        b = int(self.mj.geom_bodyid[g])
        return f"{self.body_names[b]}_geom{g - int(self.mj.body_geomadr[b])}"

    def _mesh(self, mesh_id: int) -> tuple[np.ndarray, np.ndarray]:
        mj = self.mj
        v0, nv = int(mj.mesh_vertadr[mesh_id]), int(mj.mesh_vertnum[mesh_id])
        f0, nf = int(mj.mesh_faceadr[mesh_id]), int(mj.mesh_facenum[mesh_id])
        verts = np.array(mj.mesh_vert[v0 : v0 + nv], dtype=float)
        faces = np.array(mj.mesh_face[f0 : f0 + nf], dtype=np.int64)
        return verts, faces

    def _shape(self, g: int, name: str, collide: bool) -> coal.CollisionGeometry:
        mj = self.mj
        gtype = int(mj.geom_type[g])
        size = [float(x) for x in mj.geom_size[g]]
        if gtype == _SPHERE:
            return coal.Sphere(size[0])
        if gtype == _CAPSULE:
            return coal.Capsule(size[0], 2.0 * size[1])
        if gtype == _CYLINDER:
            return coal.Cylinder(size[0], 2.0 * size[1])
        if gtype == _BOX:
            return coal.Box(2.0 * size[0], 2.0 * size[1], 2.0 * size[2])
        if gtype == _ELLIPSOID:
            return coal.Ellipsoid(size[0], size[1], size[2])
        if gtype == _MESH:
            mesh_id = int(mj.geom_dataid[g])
            if collide:
                # one hull per mesh (a mesh shared by several geoms, as the fingers' distal links share
                # theirs, is hulled once); each geom gets its own copy
                hull = self._hulls.get(mesh_id)
                if hull is not None:
                    return hull.clone()
                points = coal.StdVec_Vec3s()
                points.extend(list(self._mesh(mesh_id)[0]))  # one call: the same points, in order
                hull = coal.Convex.convexHull(points, True, "Qt")
                self._hulls[mesh_id] = hull
                return hull
            verts, faces = self._mesh(mesh_id)
            bvh = coal.BVHModelOBBRSS()
            bvh.beginModel(len(faces), len(verts))
            bvh.addVertices(verts)
            bvh.addTriangles(faces)
            bvh.endModel()
            return bvh
        kind = mujoco.mjtGeom(gtype).name.removeprefix("mjGEOM_").lower()
        raise ModelLoadError(
            f"{self.label}: geom {name!r} of body {self.body_names[int(mj.geom_bodyid[g])]!r} is a {kind}, "
            "which a hand body cannot carry here (supported: sphere, capsule, cylinder, box, ellipsoid, mesh)"
        )

    def _rgba(self, g: int) -> np.ndarray:
        mj = self.mj
        rgba = np.array(mj.geom_rgba[g], dtype=float)
        mat = int(mj.geom_matid[g])
        if mat >= 0 and np.allclose(rgba, _DEFAULT_GEOM_RGBA, rtol=0.0, atol=1e-7):
            rgba = np.array(mj.mat_rgba[mat], dtype=float)
        return rgba

    def _never_colliding(self) -> frozenset[frozenset[str]]:
        """Name pairs of colliding geoms that MuJoCo never collides (:func:`~.mjcf_contacts.never_colliding`)."""
        kept = [
            g for g in range(self.mj.ngeom) if self.mj.geom_bodyid[g] != 0 and not self.skipped[self.mj.geom_bodyid[g]]
        ]
        return never_colliding(self.mj, kept, self._geom_name)

    def _geometry(self, *, collide: bool) -> pin.GeometryModel:
        mj = self.mj
        geometry = pin.GeometryModel()
        for g in range(mj.ngeom):
            b = int(mj.geom_bodyid[g])
            if b == 0 or self.skipped[b]:
                continue
            if bool(mj.geom_contype[g] or mj.geom_conaffinity[g]) != collide:
                continue
            name = self._geom_name(g)
            placement = self.body_placement[b] * _se3(mj.geom_quat[g], mj.geom_pos[g])
            obj = pin.GeometryObject(
                name,
                int(self.body_joint[b]),
                int(self.body_frame[b]),
                placement,
                self._shape(g, name, collide),
                "",
                np.ones(3),
                False,
                self._rgba(g),
            )
            geometry.addGeometryObject(obj)
        return geometry
