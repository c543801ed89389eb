"""A hand in Pinocchio: loading any model, its fingers, frames and kinematics.

Frames follow Pinocchio's naming: the *world* frame is the model's universe, which for a fixed-base hand
is the palm (root link) frame {B}. ``oMf`` is the placement of frame f in the world. Every Jacobian this
module returns is a 6 x n_v frame Jacobian in ``LOCAL_WORLD_ALIGNED``: rows [v; w], v the linear velocity
of the frame's origin [m/s per rad/s], w the angular velocity [rad/s per rad/s], both in world axes.
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import (
    ConfigurationError,
    FingerNotFound,
    FrameNotFound,
    ModelLoadError,
    check_finite,
)
from ..resources import BUILTIN_HANDS, builtin_path, example_robot_data_share
from .configuration import Configuration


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
    """

    name: str
    tip_frame: str
    joint_names: tuple[str, ...]
    idx_q: tuple[int, ...]
    idx_v: tuple[int, ...]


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
    ) -> None:
        self.model = model
        self.visual_model = visual_model
        self.source = source
        if model.nv == 0:
            raise ModelLoadError(f"{source}: the model has no actuated joint; a hand needs at least one")
        self.origin = HandOrigin(source=source)
        self.fingers: tuple[Finger, ...] = self._make_fingers(fingers)
        if not self.fingers:
            raise ModelLoadError(f"{source}: no finger found (no leaf frame moved by a joint); name them with fingers=")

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
            Naming the wrong length, the non-finite entries, or each joint outside its limits.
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
                parts = [f"{names[i]} = {arr[i]:.6g} not in [{lo[i]:.6g}, {hi[i]:.6g}]" for i in bad]
                raise ConfigurationError("joint outside its limits: " + "; ".join(parts))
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

        Joints not mentioned keep their value in ``q0`` (default: the neutral configuration).
        """
        q = self.neutral() if q0 is None else self.check_q(q0).copy()
        for key, value in joints.items():
            if any(f.name == key for f in self.fingers):
                finger = self.finger(key)
                vals = check_finite(f"joints of finger {key!r}", value).reshape(-1)
                if vals.shape[0] != len(finger.idx_q):
                    raise ConfigurationError(
                        f"finger {key!r} has {len(finger.idx_q)} joints "
                        f"({', '.join(finger.joint_names)}), got {vals.shape[0]} values"
                    )
                q[list(finger.idx_q)] = vals
            elif self.model.existJointName(key):
                val = check_finite(f"joint {key!r}", value).reshape(-1)
                if val.shape[0] != 1:
                    raise ConfigurationError(f"joint {key!r} takes one value, got {val.shape[0]}")
                q[self.joint_q_index(key)] = val[0]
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
    def _make_fingers(self, fingers: Mapping[str, str] | Sequence[str] | None) -> tuple[Finger, ...]:
        if fingers is None:
            tips = self._leaf_body_frames()
            named = {_finger_name_from_tip(t): t for t in tips}
        elif isinstance(fingers, Mapping):
            named = dict(fingers)
        else:
            named = {_finger_name_from_tip(t): t for t in fingers}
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
            out.append(
                Finger(
                    name=fname,
                    tip_frame=tip,
                    joint_names=tuple(self.model.names[j] for j in joints),
                    idx_q=idx_q,
                    idx_v=idx_v,
                )
            )
        return tuple(out)

    def _leaf_body_frames(self) -> list[str]:
        frames = self.model.frames
        has_child = set()
        for i, f in enumerate(frames):
            if f.type != pin.FrameType.BODY:
                continue
            k = f.parentFrame
            while True:
                if frames[k].type == pin.FrameType.BODY and k != i:
                    has_child.add(k)
                    break
                if k == 0:
                    break
                k = frames[k].parentFrame
        leaves = []
        for i, f in enumerate(frames):
            if f.type == pin.FrameType.BODY and i not in has_child and f.parentJoint > 0:
                leaves.append(str(f.name))
        return leaves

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
            "source": self.source,
            "n_q": self.nq,
            "n_v": self.nv,
            "palm_frame": self.palm_frame,
            "units": {"length": "m", "angle": "rad", "pad_point": "m, in the tip link's frame"},
            "joints": joints,
            "fingers": [{"name": f.name, "tip_link": f.tip_frame, "joints": list(f.joint_names)} for f in self.fingers],
            "frames": [str(f.name) for f in self.model.frames],
        }

    def describe(self) -> str:
        """Multi-line description: joints with limits, fingers and tips, frames."""
        lines = [f"hand: {self.source}", f"  n_q = {self.nq}, n_v = {self.nv}, palm frame: {self.palm_frame}"]
        lines.append("joints (limits in rad, or m for prismatic):")
        lo, hi = self.lower_limits, self.upper_limits
        for name in self.joint_names:
            j = self.model.getJointId(name)
            iq = self.model.idx_qs[j]
            lines.append(f"  {name:<24} [{lo[iq]: .4f}, {hi[iq]: .4f}]  {self.model.joints[j].shortname()}")
        lines.append(f"fingers ({len(self.fingers)}):")
        for f in self.fingers:
            lines.append(f"  {f.name:<10} tip frame {f.tip_frame:<18} joints: {', '.join(f.joint_names)}")
        lines.append(f"frames ({len(self.model.frames)}):")
        for f in self.model.frames:
            lines.append(f"  {f.name:<24} {str(f.type).split('.')[-1]}")
        return "\n".join(lines)


def _finger_name_from_tip(tip: str) -> str:
    return tip[: -len("_tip")] if tip.endswith("_tip") and len(tip) > 4 else tip


# ---------------------------------------------------------------------- loading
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

    @property
    def is_builtin(self) -> bool:
        """True for a built-in hand name."""
        return self.source in BUILTIN_HANDS


_CACHE: dict[tuple[Any, ...], Hand] = {}
_CACHE_SIZE = 16


def load_hand(
    source: str | Path,
    *,
    fingers: Mapping[str, str] | Sequence[str] | None = None,
    package_dirs: Sequence[str | Path] = (),
    load_visuals: bool = False,
    xacro_args: Mapping[str, object] | None = None,
    cache: bool = True,
    **more_xacro_args: object,
) -> Hand:
    """Load a hand into Pinocchio (cached: the same source and arguments give the same immutable hand).

    Parameters
    ----------
    source
        A built-in name (``"three_finger"``, ``"allegro_right"``, ``"allegro_left"``) or a path to a
        ``.urdf``, a ``.xacro`` / ``.urdf.xacro`` (processed with the ``xacro`` package, ``xacro_args``
        passed as its args) or an MJCF ``.xml``.
    fingers
        Finger names mapped to their tip frames, or a list of tip frames. Default: one finger per leaf
        body frame of the kinematic tree (the built-in hands name theirs).
    package_dirs
        Extra folders to resolve ``package://`` mesh URIs against. The model file's own folder, its
        ancestors and example-robot-data's share folder are always searched.
    load_visuals
        Build the visual geometry model (only the viewer needs it; analyses never load meshes).
    xacro_args, **more_xacro_args
        xacro arguments, e.g. ``l2=0.040``; only for xacro sources.
    cache
        Reuse a hand loaded before with the same source file (same size and modification time) and the
        same arguments. Hands are immutable, so sharing one is safe.

    Raises
    ------
    ModelLoadError
        Missing file, malformed XML, xacro error, unresolvable mesh, or a model Pinocchio rejects.
    """
    args = {**(xacro_args or {}), **more_xacro_args}
    name = str(source)
    finger_key: tuple[Any, ...] | None
    if fingers is None:
        finger_key = None
    elif isinstance(fingers, Mapping):
        finger_key = tuple(sorted((str(k), str(v)) for k, v in fingers.items()))
    else:
        finger_key = tuple(str(f) for f in fingers)
    origin = HandOrigin(
        source=name,
        xacro_args=tuple(sorted((str(k), str(v)) for k, v in args.items())),
        fingers=None if fingers is None or not isinstance(fingers, Mapping) else finger_key,  # type: ignore[arg-type]
        package_dirs=tuple(str(d) for d in package_dirs),
    )
    stamp: tuple[Any, ...] = ()
    if name not in BUILTIN_HANDS:
        try:
            st = Path(name).expanduser().stat()
            stamp = (str(Path(name).expanduser().resolve()), st.st_mtime_ns, st.st_size)
        except OSError:
            stamp = ()
    key = (name, stamp, origin.xacro_args, finger_key, origin.package_dirs, bool(load_visuals))
    if cache and key in _CACHE:
        return _CACHE[key]
    hand = _load_hand_uncached(
        source, fingers=fingers, package_dirs=package_dirs, load_visuals=load_visuals, xacro_args=args
    )
    hand.origin = origin
    if cache:
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = hand
    return hand


def _load_hand_uncached(
    source: str | Path,
    *,
    fingers: Mapping[str, str] | Sequence[str] | None = None,
    package_dirs: Sequence[str | Path] = (),
    load_visuals: bool = True,
    xacro_args: Mapping[str, object],
) -> Hand:
    """load_hand without the cache."""
    name = str(source)
    if name in BUILTIN_HANDS:
        path, builtin_fingers = builtin_path(name)
        if fingers is None:
            fingers = builtin_fingers
        label = name
    else:
        path = Path(source).expanduser()
        label = str(source)
        if not path.is_file():
            known = ", ".join(BUILTIN_HANDS)
            raise ModelLoadError(f"hand model {label!r} not found: not a file, nor a built-in hand ({known})")
    suffix = path.name.lower()
    if xacro_args and not suffix.endswith(".xacro"):
        raise ModelLoadError(f"{label}: xacro args {sorted(xacro_args)} given, but the model is not a xacro file")
    if suffix.endswith(".xacro"):
        xml = _process_xacro(path, label, xacro_args)
        return _hand_from_urdf_string(xml, path, label, fingers, package_dirs, load_visuals)
    if suffix.endswith(".urdf"):
        xml = path.read_text()
        return _hand_from_urdf_string(xml, path, label, fingers, package_dirs, load_visuals)
    if suffix.endswith(".xml") or suffix.endswith(".mjcf"):
        return _hand_from_mjcf(path, label, fingers, load_visuals)
    raise ModelLoadError(f"{label}: unknown model type; expected .urdf, .xacro / .urdf.xacro or an MJCF .xml")


def _process_xacro(path: Path, label: str, args: Mapping[str, object]) -> str:
    import xacro

    mappings = {str(k): str(v) for k, v in args.items()}
    try:
        declared = _xacro_declared_args(path)
    except ET.ParseError as exc:
        raise ModelLoadError(f"{label}: malformed XML: {exc}") from exc
    unknown = sorted(set(mappings) - declared)
    if unknown:
        raise ModelLoadError(
            f"{label}: unknown xacro arg(s) {unknown}; the file declares: {', '.join(sorted(declared))}"
        )
    try:
        doc = xacro.process_file(str(path), mappings=mappings)
    except Exception as exc:  # xacro raises many exception types (XacroException, ParseError, ...)
        raise ModelLoadError(f"{label}: xacro failed: {exc}") from exc
    return str(doc.toxml())


def _xacro_declared_args(path: Path) -> set[str]:
    root = ET.parse(path).getroot()
    return {el.attrib["name"] for el in root.iter() if el.tag.split("}")[-1] == "arg" and "name" in el.attrib}


def _resolve_mesh(uri: str, model_dir: Path, package_dirs: Sequence[Path]) -> Path | None:
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        pkg, _, rel = rest.partition("/")
        candidates = [d / pkg / rel for d in package_dirs]
        for anc in [model_dir, *model_dir.parents]:
            if anc.name == pkg:
                candidates.append(anc / rel)
            candidates.append(anc / pkg / rel)
        for c in candidates:
            if c.is_file():
                return c.resolve()
        return None
    if uri.startswith("file://"):
        uri = uri[len("file://") :]
    p = Path(uri)
    p = p if p.is_absolute() else model_dir / p
    return p.resolve() if p.is_file() else None


def _hand_from_urdf_string(
    xml: str,
    path: Path,
    label: str,
    fingers: Mapping[str, str] | Sequence[str] | None,
    package_dirs: Sequence[str | Path],
    load_visuals: bool,
) -> Hand:
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise ModelLoadError(f"{label}: malformed XML: {exc}") from exc
    if root.tag != "robot":
        raise ModelLoadError(f"{label}: not a URDF (root element <{root.tag}>, expected <robot>)")
    _check_urdf_structure(root, label)
    dirs = [Path(d) for d in package_dirs]
    try:
        dirs.append(example_robot_data_share())
    except ModelLoadError:
        pass
    missing = []
    for mesh in root.iter("mesh"):
        uri = mesh.attrib.get("filename", "")
        resolved = _resolve_mesh(uri, path.parent.resolve(), dirs)
        if resolved is None:
            missing.append(uri)
        else:
            mesh.attrib["filename"] = str(resolved)
    if missing and load_visuals:
        raise ModelLoadError(
            f"{label}: cannot find mesh file(s) {missing[:3]} (searched the model's folder, its "
            f"ancestors and {[str(d) for d in dirs]}); pass package_dirs or load_visuals=False"
        )
    resolved_xml = ET.tostring(root, encoding="unicode")
    model = _native_build(label, "Pinocchio could not build the model", pin.buildModelFromXML, resolved_xml)
    visual = None
    if load_visuals:
        visual = _native_build(
            label,
            "could not build the visual geometry",
            pin.buildGeomFromUrdfString,
            model,
            resolved_xml,
            pin.GeometryType.VISUAL,
        )
    return Hand(model, visual, source=label, fingers=fingers)


def _check_urdf_structure(root: ET.Element, label: str) -> None:
    """Name the culprit in the mistakes urdfdom reports obscurely (dangling links, missing tags)."""
    links = [el.attrib.get("name") for el in root.findall("link")]
    if not links:
        raise ModelLoadError(f"{label}: URDF has no <link>")
    if any(not n for n in links):
        raise ModelLoadError(f"{label}: a <link> has no name attribute")
    linkset = set(links)
    children = set()
    for joint in root.findall("joint"):
        jname = joint.attrib.get("name", "?")
        jtype = joint.attrib.get("type")
        if jtype not in {"revolute", "continuous", "prismatic", "fixed", "floating", "planar"}:
            raise ModelLoadError(f"{label}: joint {jname!r} has invalid type {jtype!r}")
        for tag in ("parent", "child"):
            el = joint.find(tag)
            if el is None or "link" not in el.attrib:
                raise ModelLoadError(f"{label}: joint {jname!r} has no <{tag} link=...>")
            if el.attrib["link"] not in linkset:
                raise ModelLoadError(
                    f"{label}: joint {jname!r} names {tag} link {el.attrib['link']!r}, which the URDF does not define"
                )
        parent_link = joint.find("parent").attrib["link"]  # type: ignore[union-attr]
        child_link = joint.find("child").attrib["link"]  # type: ignore[union-attr]
        if parent_link == child_link:
            raise ModelLoadError(f"{label}: joint {jname!r} has link {child_link!r} as both parent and child")
        if child_link in children:
            raise ModelLoadError(f"{label}: link {child_link!r} is the child of more than one joint")
        children.add(child_link)
        axis = joint.find("axis")
        if jtype in {"revolute", "continuous", "prismatic"} and axis is not None:
            text = axis.attrib.get("xyz", "")
            vals = text.split()
            if len(vals) != 3 or not _is_numbers(text) or all(float(v) == 0.0 for v in vals):
                raise ModelLoadError(f"{label}: joint {jname!r} has axis xyz={text!r}; expected a non-zero 3-vector")
        if jtype in {"revolute", "prismatic"}:
            lim = joint.find("limit")
            if lim is None or "lower" not in lim.attrib or "upper" not in lim.attrib:
                raise ModelLoadError(f"{label}: {jtype} joint {jname!r} has no <limit lower upper>")
            lo_text, hi_text = lim.attrib["lower"], lim.attrib["upper"]
            if _is_numbers(lo_text) and _is_numbers(hi_text) and float(lo_text) > float(hi_text):
                raise ModelLoadError(f"{label}: joint {jname!r} has lower limit {lo_text} > upper limit {hi_text}")
        for el in joint.iter():
            for attr in ("xyz", "rpy", "lower", "upper"):
                if attr in el.attrib and not _is_numbers(el.attrib[attr]):
                    raise ModelLoadError(
                        f"{label}: joint {jname!r}: attribute {attr}={el.attrib[attr]!r} is not numeric"
                    )
    roots = [n for n in links if n not in children]
    if len(roots) != 1:
        raise ModelLoadError(f"{label}: URDF must have exactly one root link, found {roots}")


_NUMBER = re.compile(r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*$")


def _is_numbers(text: str) -> bool:
    parts = text.split()
    return bool(parts) and all(_NUMBER.match(p) for p in parts)


def _hand_from_mjcf(
    path: Path,
    label: str,
    fingers: Mapping[str, str] | Sequence[str] | None,
    load_visuals: bool,
) -> Hand:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelLoadError(f"{label}: malformed XML: {exc}") from exc
    if root.tag != "mujoco":
        raise ModelLoadError(f"{label}: not an MJCF file (root element <{root.tag}>, expected <mujoco>)")
    model = _native_build(label, "Pinocchio could not build the MJCF model", pin.buildModelFromMJCF, str(path))
    visual = None
    if load_visuals:
        visual = _native_build(
            label,
            "could not build the MJCF visual geometry",
            pin.buildGeomFromMJCF,
            model,
            str(path),
            pin.GeometryType.VISUAL,
        )
    return Hand(model, visual, source=label, fingers=fingers)


def _native_build(label: str, what: str, build: Any, *args: Any) -> Any:
    """Call a Pinocchio builder; its exceptions and the errors its C++ parsers print become ModelLoadError."""
    with _native_stderr() as native:
        try:
            result = build(*args)
        except Exception as exc:  # Pinocchio raises RuntimeError / ValueError from urdfdom, MJCF, assimp
            raise ModelLoadError(f"{label}: {what}: {_first_line(exc)}") from exc
    _raise_native_errors(native, label)
    return result


@contextlib.contextmanager
def _native_stderr() -> Iterator[list[str]]:
    """Capture what C++ code (urdfdom, assimp) writes to file descriptor 2 while the block runs."""
    lines: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines.extend(tmp.read().decode(errors="replace").splitlines())


def _raise_native_errors(lines: list[str], label: str) -> None:
    """Turn native parser errors into a ModelLoadError; pass other native output on to stderr."""
    errors = [ln.strip() for ln in lines if "error" in ln.lower() and ln.strip()]
    if errors:
        raise ModelLoadError(f"{label}: the model parser reported: {errors[0]}")
    for ln in lines:
        print(ln, file=sys.stderr)


def _first_line(exc: BaseException) -> str:
    """The informative part of a (possibly multi-line) native exception message, on one line.

    Pinocchio/coal messages start with "From file: / in function: / at line:" headers; what follows
    "message:" is what the user needs.
    """
    text = str(exc).strip()
    if not text:
        return type(exc).__name__
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    skip = ("from file:", "in function:", "at line:")
    body = [ln for ln in lines if not ln.lower().startswith(skip)]
    body = [ln[len("message:") :].strip() if ln.lower().startswith("message:") else ln for ln in body]
    return " ".join(ln for ln in body if ln) or lines[0]
